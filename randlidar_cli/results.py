"""Analysis results: one object per result, stored as one HDF5 group with provenance.

Layout of a results file (documented for users in ``docs/results.md``)::

    /                        attrs: randlidar_results = "1" (schema), next_sequence
    /<kind>/<UTC time>-<id>  one group per result; attrs: kind, sequence, created_utc,
                             randlidar_version, command_line, parameters_json,
                             inputs_json ([{path, sha256, instrument}]), summary_json
                             (the same object as the command's --json line), and every
                             scalar figure of
                             the summary as its own attribute
        <curve>              dataset; attrs unit, and for a regular axis axis_name,
                             axis_unit, axis_start, axis_step (never an axis array)
        tables/<name>/<col>  one 1-D dataset per column, attr unit

Appending never touches existing groups: the file is copied to a temporary file beside
it, the new group is written there, and the copy replaces the original with an atomic
rename.  A run killed at any moment leaves the previous file intact and readable.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from randlidar_cli import __version__
from randlidar_cli.atomic import atomic_path
from randlidar_cli.errors import ResultsError
from randlidar_cli.jsonio import dumps, to_jsonable
from randlidar_cli.units import unit_of_key

SCHEMA = "1"


@dataclass
class Curve:
    """A curve on a regular axis: ``values[i]`` at ``axis_start + i * axis_step``.

    Attributes
    ----------
    values : numpy.ndarray
        Curve values (any shape; the axis runs along the last dimension).
    unit : str
        Unit of the values (``""`` for dimensionless).
    axis_name, axis_unit : str
        Name and SI unit of the axis, e.g. ``"lag"``, ``"s"``.
    axis_start, axis_step : float
        First axis value and spacing, SI.
    """

    values: np.ndarray
    unit: str = ""
    axis_name: str = ""
    axis_unit: str = ""
    axis_start: float | None = None
    axis_step: float | None = None

    def axis(self) -> np.ndarray:
        """The axis values (SI, float64) along the last dimension of :attr:`values`.

        Raises
        ------
        ValueError
            For a curve stored without an axis.
        """
        if self.axis_start is None or self.axis_step is None:
            raise ValueError("this curve has no axis")
        n = np.shape(self.values)[-1]
        return self.axis_start + self.axis_step * np.arange(n, dtype=np.float64)


#: Length of the trace excerpt a result stores (or a report reads), seconds (Fig. 2(a)).
TRACE_EXCERPT_S = 20e-9


def trace_excerpt(waveform, duration: float = TRACE_EXCERPT_S) -> Curve:
    """The first ``duration`` of a record (first segment) as a curve on its time axis.

    Parameters
    ----------
    waveform : randlidar_cli.waveform.Waveform
        The record; only the excerpt is read from its (possibly memory-mapped) samples.
    duration : float, s
        Length of the excerpt; at least 16 samples, at most the whole record.

    Returns
    -------
    Curve
        Float32 values in the record's units (V), axis ``time`` (s) from ``t0`` in steps
        of ``dt``.
    """
    # min() before round(): a tiny dt makes duration / dt inf, which round() cannot take
    n = min(waveform.points, max(16, round(min(duration / waveform.dt, waveform.points))))
    values = np.asarray(waveform.block(0, n, 0 if waveform.is_segmented else None),
                        dtype=np.float32)
    return Curve(values, waveform.y_units, "time", "s", float(waveform.t0),
                 float(waveform.dt))


@dataclass
class Result:
    """One analysis result, ready for JSON and for an HDF5 group.

    Attributes
    ----------
    kind : str
        Analysis name, e.g. ``"range"``, ``"spectrum"``; the HDF5 group's parent.
    summary : dict
        The figures, exactly the object the command prints with ``--json``.
    curves : dict of str to Curve or numpy.ndarray
        Curves to store as datasets.
    tables : dict of str to dict of str to numpy.ndarray
        Column tables (e.g. per-window results); columns named with unit suffixes.
    parameters : dict
        Analysis parameters in SI.
    inputs : list of Path
        Input files (hashed with SHA-256 when stored).
    instruments : dict of str to str
        The instrument of each input (``str(path)``: model, serial, date), stored with
        the input so that a report never reads the input again.
    """

    kind: str
    summary: dict[str, Any]
    curves: dict[str, Curve | np.ndarray] = field(default_factory=dict)
    tables: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    inputs: list[Path] = field(default_factory=list)
    instruments: dict[str, str] = field(default_factory=dict)


def sha256(path: str | Path, block: int = 1 << 22) -> str:
    """Hex SHA-256 of a file, read in blocks."""
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        while chunk := fh.read(block):
            digest.update(chunk)
    return digest.hexdigest()


def is_results_file(path: str | Path) -> bool:
    """True when ``path`` is an HDF5 file written by this module."""
    import h5py

    try:
        with h5py.File(path, "r") as fh:
            return fh.attrs.get("randlidar_results") is not None
    except OSError:
        return False


def append(path: str | Path, results: Result | list[Result], *, force: bool = False,
           argv: list[str] | None = None) -> list[str]:
    """Append results to a results file (created if absent), atomically.

    Parameters
    ----------
    path : str or Path
        The HDF5 results file.
    results : Result or list of Result
        Results to add, one group each, in order.
    force : bool
        Replace a file that exists but is not a results file.
    argv : list of str, optional
        The command line to record; defaults to ``sys.argv``.

    Returns
    -------
    list of str
        The HDF5 paths of the new groups.
    """
    path = Path(path)
    results = [results] if isinstance(results, Result) else list(results)
    path.parent.mkdir(parents=True, exist_ok=True)
    hashes = {Path(p): sha256(p) for result in results for p in result.inputs}
    with _exclusive(path):  # concurrent appends to one file wait for each other
        return _append_locked(path, results, force, argv, hashes)


class _exclusive:
    """An advisory lock on ``.<name>.lock`` beside ``path`` (POSIX ``flock``).

    The results file itself is replaced by a rename, so its own inode cannot carry the
    lock; a small hidden lock file beside it does.  Where ``fcntl`` does not exist the
    lock is a no-op (appends are then atomic but not serialised).
    """

    def __init__(self, path: Path) -> None:
        self.lock_path = path.with_name(f".{path.name}.lock")
        self.fh = None

    def __enter__(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        self.fh = self.lock_path.open("a")
        fcntl.flock(self.fh.fileno(), fcntl.LOCK_EX)

    def __exit__(self, *exc) -> None:
        if self.fh is not None:
            import fcntl

            fcntl.flock(self.fh.fileno(), fcntl.LOCK_UN)
            self.fh.close()


def _append_locked(path: Path, results: list[Result], force: bool, argv: list[str] | None,
                   hashes: dict[Path, str]) -> list[str]:
    import h5py

    existing = path.exists()
    if existing and not is_results_file(path):
        if not force:
            raise ResultsError(f"{path.name}: exists and is not a randlidar results file "
                               "(use --force to replace it)")
        existing = False
    command_line = " ".join(argv if argv is not None else ["randlidar", *sys.argv[1:]])
    with atomic_path(path) as tmp:
        if existing:
            shutil.copy2(path, tmp)
        with h5py.File(tmp, "a" if existing else "w") as fh:
            fh.attrs["randlidar_results"] = SCHEMA
            names = [_write_group(fh, result, command_line, hashes) for result in results]
    return names


def _write_group(fh, result: Result, command_line: str, hashes: dict[Path, str]) -> str:
    sequence = int(fh.attrs.get("next_sequence", 0))
    fh.attrs["next_sequence"] = sequence + 1
    now = time.gmtime()
    stamp = time.strftime("%Y-%m-%dT%H:%M:%SZ", now)
    name = f"{result.kind}/{stamp}-{sequence:04d}"
    group = fh.create_group(name)
    attrs = group.attrs
    attrs["kind"] = result.kind
    attrs["sequence"] = sequence
    attrs["created_utc"] = stamp
    attrs["randlidar_version"] = __version__
    attrs["command_line"] = command_line
    attrs["parameters_json"] = dumps(result.parameters)
    attrs["inputs_json"] = dumps([_input_item(p, hashes, result.instruments)
                                  for p in result.inputs])
    summary = to_jsonable(result.summary)
    attrs["summary_json"] = dumps(summary)
    for key, value in summary.items():
        if isinstance(value, bool | int | float | str) and key not in attrs:
            attrs[key] = value
    for key, curve in result.curves.items():
        if not isinstance(curve, Curve):
            curve = Curve(np.asarray(curve))
        ds = group.create_dataset(key, data=np.asarray(curve.values),
                                  compression="gzip" if np.size(curve.values) > 4096 else None)
        ds.attrs["unit"] = curve.unit
        if curve.axis_start is not None:
            ds.attrs["axis_name"] = curve.axis_name
            ds.attrs["axis_unit"] = curve.axis_unit
            ds.attrs["axis_start"] = float(curve.axis_start)
            ds.attrs["axis_step"] = float(curve.axis_step)
    for table_name, columns in result.tables.items():
        table = group.create_group(f"tables/{table_name}")
        for column, values in columns.items():
            ds = table.create_dataset(column, data=np.asarray(values))
            ds.attrs["unit"] = unit_of_key(column)
    return "/" + name


def _input_item(path, hashes: dict[Path, str], instruments: dict[str, str]) -> dict:
    item = {"path": str(Path(path).resolve()), "sha256": hashes[Path(path)]}
    if instruments.get(str(Path(path))):
        item["instrument"] = instruments[str(Path(path))]
    return item


@dataclass
class StoredResult:
    """A result group read back from a results file."""

    group: str
    kind: str
    sequence: int
    created_utc: str
    command_line: str
    summary: dict[str, Any]
    parameters: dict[str, Any]
    inputs: list[dict[str, str]]
    curves: dict[str, Curve]
    tables: dict[str, dict[str, np.ndarray]]


def load(path: str | Path) -> list[StoredResult]:
    """Every result group of a results file, in the order the results were written.

    Raises
    ------
    ResultsError
        When the file is not a randlidar results file or is damaged.
    """
    import h5py

    path = Path(path)
    if not path.exists():
        raise ResultsError(f"{path.name}: no such file")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        raise ResultsError(f"{path.name}: not an HDF5 file or damaged ({exc})") from exc
    with fh:
        if fh.attrs.get("randlidar_results") is None:
            raise ResultsError(f"{path.name}: not a randlidar results file")
        out = []
        try:
            for kind in fh:
                for name in fh[kind]:
                    out.append(_read_group(fh[kind][name]))
        except (KeyError, ValueError, OSError, json.JSONDecodeError) as exc:
            raise ResultsError(f"{path.name}: damaged results group ({exc})") from exc
    return sorted(out, key=lambda r: r.sequence)


def _read_group(group) -> StoredResult:
    attrs = group.attrs
    curves: dict[str, Curve] = {}
    tables: dict[str, dict[str, np.ndarray]] = {}
    for key, item in group.items():
        if key == "tables":
            for tname, tgroup in item.items():
                tables[tname] = {c: tgroup[c][()] for c in tgroup}
            continue
        a = item.attrs
        curves[key] = Curve(item[()], str(a.get("unit", "")), str(a.get("axis_name", "")),
                            str(a.get("axis_unit", "")),
                            float(a["axis_start"]) if "axis_start" in a else None,
                            float(a["axis_step"]) if "axis_step" in a else None)
    return StoredResult(group.name, str(attrs["kind"]), int(attrs["sequence"]),
                        str(attrs["created_utc"]), str(attrs["command_line"]),
                        json.loads(attrs["summary_json"]), json.loads(attrs["parameters_json"]),
                        json.loads(attrs["inputs_json"]), curves, tables)
