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
import os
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
    from randlidar_cli.waveform import detached

    # min() before round(): a tiny dt makes duration / dt inf, which round() cannot take
    n = min(waveform.points, max(16, round(min(duration / waveform.dt, waveform.points))))
    # a copy, never a view: a view would keep the whole capture mapped (see detached)
    values = detached(np.asarray(waveform.block(0, n, 0 if waveform.is_segmented else None),
                                 dtype=np.float32))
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
    digests : dict of str to str
        SHA-256 of inputs (``str(path)``: hex) computed where they were read (a
        campaign's worker); :func:`append` hashes the others itself.
    """

    kind: str
    summary: dict[str, Any]
    curves: dict[str, Curve | np.ndarray] = field(default_factory=dict)
    tables: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    parameters: dict[str, Any] = field(default_factory=dict)
    inputs: list[Path] = field(default_factory=list)
    instruments: dict[str, str] = field(default_factory=dict)
    digests: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        """Curves and table columns that view a memory-mapped capture become copies.

        A result outlives the capture it was computed from (a campaign keeps every
        result until the end): holding a view would keep that capture mapped, its
        touched pages resident (:func:`randlidar_cli.waveform.detached`).
        """
        from randlidar_cli.waveform import detached

        for key, curve in self.curves.items():
            if isinstance(curve, Curve):
                curve.values = detached(curve.values)
            else:
                self.curves[key] = detached(curve)
        for columns in self.tables.values():
            for key, values in columns.items():
                columns[key] = detached(values)


#: Digests already computed in this process, by file identity (:func:`_identity`): a
#: watch with ``-o`` hashes each capture to skip those recorded, then its command hashes
#: it again for the provenance (a 614 MB capture: 0.4-1.3 s each time).
_DIGESTS: dict[tuple, str] = {}
_DIGESTS_KEPT = 64


def _identity(path: Path) -> tuple | None:
    """``(device, inode, size, mtime in ns, absolute path)`` of a file, or None."""
    try:
        st = os.stat(path)
    except OSError:
        return None
    return (st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, os.path.abspath(path))


def sha256(path: str | Path, block: int = 1 << 22) -> str:
    """Hex SHA-256 of a file, read in blocks (``-``: of what standard input held).

    A file hashed before in this process and unchanged since (same device, inode, size
    and modification time to the nanosecond) is not read again.
    """
    from randlidar_cli.io import stdin

    if stdin.is_stdin(path) and stdin.sha256() is not None:
        return stdin.sha256()
    before = _identity(Path(path))
    if before is not None and before in _DIGESTS:
        return _DIGESTS[before]
    digest = hashlib.sha256()
    with Path(path).open("rb") as fh:
        while chunk := fh.read(block):
            digest.update(chunk)
    hexdigest = digest.hexdigest()
    if before is not None and _identity(Path(path)) == before:   # unchanged meanwhile
        if len(_DIGESTS) >= _DIGESTS_KEPT:
            del _DIGESTS[next(iter(_DIGESTS))]
        _DIGESTS[before] = hexdigest
    return hexdigest


def is_results_file(path: str | Path) -> bool:
    """True when ``path`` is an HDF5 file written by this module."""
    import h5py

    from randlidar_cli.io._hdf5 import attribute

    try:
        with h5py.File(path, "r") as fh:
            return attribute(fh, "randlidar_results", None) is not None
    except (OSError, RuntimeError, ValueError, TypeError):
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
        Add the results to an HDF5 file that randlidar did not write: our groups go
        beside its content, which is kept as it is.  A file that is not HDF5, or whose
        top-level names clash with ours, is refused even with ``force``.
    argv : list of str, optional
        The command line to record; defaults to ``sys.argv``.

    Returns
    -------
    list of str
        The HDF5 paths of the new groups.

    Raises
    ------
    ResultsError
        The file is not ours (without ``force``), not HDF5, damaged, or read-only.
    """
    path = Path(path)
    results = [results] if isinstance(results, Result) else list(results)
    path.parent.mkdir(parents=True, exist_ok=True)
    hashes = {Path(p): result.digests.get(str(p)) or sha256(p)
              for result in results for p in result.inputs}
    with _exclusive(path):  # concurrent appends to one directory wait for each other
        return _append_locked(path, results, force, argv, hashes)


class _exclusive:
    """An advisory lock (POSIX ``flock``) on the directory that holds ``path``.

    The results file itself is replaced by a rename, so its own inode cannot carry the
    lock; the directory's inode can, and locking it leaves no lock file behind.  Appends
    to files of one directory are serialised (they take milliseconds).  Where ``fcntl``
    does not exist the lock is a no-op (appends are then atomic but not serialised).
    """

    def __init__(self, path: Path) -> None:
        self.directory = path.parent
        self.fd: int | None = None

    def __enter__(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        self.fd = os.open(self.directory, os.O_RDONLY)
        fcntl.flock(self.fd, fcntl.LOCK_EX)

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            import fcntl

            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)


def _append_locked(path: Path, results: list[Result], force: bool, argv: list[str] | None,
                   hashes: dict[Path, str]) -> list[str]:
    import h5py

    existing = path.exists()
    if existing:
        if not path.stat().st_mode & 0o222:  # mode bits: root may write, but should not
            raise ResultsError(f"{path}: is read-only; not changed")
        _check_existing(path, results, force)
    command_line = " ".join(argv if argv is not None else ["randlidar", *sys.argv[1:]])
    with atomic_path(path) as tmp:
        if existing:
            shutil.copy2(path, tmp)
        with h5py.File(tmp, "a" if existing else "w") as fh:
            fh.attrs["randlidar_results"] = SCHEMA
            names = [_write_group(fh, result, command_line, hashes) for result in results]
    return names


def _check_existing(path: Path, results: list[Result], force: bool) -> None:
    """Refuse to append to a file unless ours, or HDF5 with ``force`` and no clashing names.

    Our content is the root attributes ``randlidar_results`` / ``next_sequence`` and the
    groups ``/<kind>`` whose children carry ``randlidar_version``: a foreign object at
    ``/<kind>`` (a dataset, or a group holding anything else) is never touched.
    """
    import h5py

    from randlidar_cli.io._hdf5 import attribute

    try:
        with h5py.File(path, "r") as fh:
            ours = attribute(fh, "randlidar_results", None) is not None
            if not ours and not force:
                raise ResultsError(f"{path.name}: exists and is not a randlidar results file "
                                   "(use force=True to add results beside its content)")
            for kind in {r.kind for r in results}:
                item = fh.get(kind)
                if item is None:
                    continue
                foreign = not isinstance(item, h5py.Group) or any(
                    not isinstance(child, h5py.Group) or "randlidar_version" not in child.attrs
                    for child in item.values())
                if foreign:
                    raise ResultsError(f"{path.name}: holds /{kind}, which randlidar did not "
                                       "write; not changed (choose another file)")
    except (OSError, RuntimeError, ValueError, KeyError, TypeError) as exc:
        raise ResultsError(f"{path.name}: exists and is not a readable HDF5 file; not "
                           f"replaced, even with --force ({_first_line(exc)})") from exc


def _first_line(exc: BaseException) -> str:
    return (str(exc).strip().splitlines() or [type(exc).__name__])[0][:160]


def _next_sequence(fh) -> int:
    """The root's ``next_sequence`` when it is a sane integer, else one past the largest
    sequence stored (a damaged counter never makes two groups share a number)."""
    value = _whole_number(fh, "next_sequence", 0)
    if value is not None and 0 <= value < 2**62:
        return value
    largest = -1
    for item in fh.values():
        if hasattr(item, "values"):
            for child in item.values():
                seq = _whole_number(child, "sequence", -1)
                if seq is not None:
                    largest = max(largest, seq)
    return largest + 1


def _whole_number(obj, key: str, default: int) -> int | None:
    """Attribute ``key`` as one whole number (``default`` when absent), or ``None`` when
    it is anything else (read within bounds: :func:`randlidar_cli.io._hdf5.attribute`)."""
    from randlidar_cli.io._hdf5 import Refused, attribute

    try:
        value = np.asarray(attribute(obj, key, default))
    except (Refused, TypeError, OSError):
        return None
    if value.size == 1 and value.dtype.kind in "iu":
        return int(value.reshape(-1)[0])
    return None


def _write_group(fh, result: Result, command_line: str, hashes: dict[Path, str]) -> str:
    sequence = _next_sequence(fh)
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
    item = {"path": _input_name(path), "sha256": hashes[Path(path)]}
    if instruments.get(str(Path(path))):
        item["instrument"] = instruments[str(Path(path))]
    return item


def _input_name(path: str | Path) -> str:
    """An input's absolute path, or ``-`` for standard input."""
    return "-" if str(path) == "-" else str(Path(path).resolve())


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

    Objects that randlidar did not write (a results file may hold foreign content beside
    ours, see :func:`append`) are skipped; our groups are checked as they are read.

    Raises
    ------
    ResultsError
        When the file is not a randlidar results file or is damaged (one line).
    """
    import h5py

    from randlidar_cli.io._hdf5 import attribute

    path = Path(path)
    if not path.exists():
        raise ResultsError(f"{path}: no such file")
    try:
        fh = h5py.File(path, "r")
    except OSError as exc:
        raise ResultsError(f"{path.name}: not an HDF5 file or damaged "
                           f"({_first_line(exc)})") from exc
    # h5py raises OSError, RuntimeError, KeyError, ValueError or TypeError on damaged
    # structures; each is damage of this file here.  Every value is read within bounds
    # (randlidar_cli.io._hdf5): a damaged file is refused, never read without end.
    try:
        with fh:
            if attribute(fh, "randlidar_results", None) is None:
                raise ResultsError(f"{path.name}: not a randlidar results file")
            out = []
            for item in fh.values():
                if not isinstance(item, h5py.Group):
                    continue
                for child in item.values():
                    if isinstance(child, h5py.Group) and "randlidar_version" in child.attrs:
                        out.append(_read_group(path, child))
    except ResultsError:
        raise
    except (OSError, RuntimeError, KeyError, ValueError, TypeError) as exc:
        raise ResultsError(f"{path.name}: damaged results file ({_first_line(exc)})") from exc
    return sorted(out, key=lambda r: r.sequence)


#: Largest curve or table column read back, bytes (a damaged file can declare terabytes).
MAX_DATASET_BYTES = 1 << 30


def _read_group(path: Path, group) -> StoredResult:
    import h5py

    from randlidar_cli.io import _hdf5

    def fail(message: str) -> ResultsError:
        return ResultsError(f"{path.name}: damaged results group {group.name}: {message}")

    attrs = group.attrs

    def bounded(obj, key: str, default=None):
        try:
            return _hdf5.attribute(obj, key, default)
        except _hdf5.Refused as exc:
            message = str(exc)
            raise fail(message.removeprefix(f"{group.name}: ") if obj == group
                       else message) from None

    def text(key: str) -> str:
        if key not in attrs:
            raise fail(f"missing attribute {key}")
        value = bounded(group, key)
        if isinstance(value, bytes | np.bytes_):
            value = bytes(value).decode("utf-8", "replace")
        if not isinstance(value, str):
            raise fail(f"attribute {key} is not text")
        return value

    def parsed(key: str, kind: type):
        raw = text(key)
        try:
            value = json.loads(raw)
        except (ValueError, RecursionError) as exc:
            raise fail(f"attribute {key} is not JSON ({_first_line(exc)})") from None
        if not isinstance(value, kind):
            raise fail(f"attribute {key} is not a JSON {kind.__name__}")
        return value

    def array(dset) -> np.ndarray:
        if not isinstance(dset, h5py.Dataset):
            raise fail("a table column is not a dataset (or a broken link)")
        if dset.shape is None:
            raise fail(f"{dset.name} holds no values (null dataspace)")
        try:
            return _hdf5.dataset(dset, kinds="biufSU", max_bytes=MAX_DATASET_BYTES)
        except _hdf5.Refused as exc:
            raise fail(str(exc).removeprefix(f"{group.name}/")) from None

    def number(obj, key: str) -> float | None:
        if key not in obj.attrs:
            return None
        value = np.asarray(bounded(obj, key))
        if value.size != 1 or value.dtype.kind not in "iuf" or \
                not np.isfinite(value.reshape(-1)[0]):
            raise fail(f"attribute {key} is not a finite number")
        return float(value.reshape(-1)[0])

    def label(obj, key: str) -> str:
        value = bounded(obj, key, "")
        if isinstance(value, bytes | np.bytes_):
            value = bytes(value).decode("utf-8", "replace")
        return value if isinstance(value, str) else ""

    curves: dict[str, Curve] = {}
    tables: dict[str, dict[str, np.ndarray]] = {}
    for key, item in group.items():
        if key == "tables":
            if not isinstance(item, h5py.Group):
                raise fail("tables is not a group")
            for tname, tgroup in item.items():
                if not isinstance(tgroup, h5py.Group):
                    raise fail(f"table {tname} is not a group")
                tables[tname] = {c: array(tgroup[c]) for c in tgroup}
            continue
        if not isinstance(item, h5py.Dataset):
            raise fail(f"{key} is not a dataset (or a broken link)")
        start, step = number(item, "axis_start"), number(item, "axis_step")
        values = array(item)
        if np.ndim(values) == 0 or np.size(values) == 0:  # every curve we write has values
            raise fail(f"curve {key} holds no values along an axis (shape "
                       f"{np.shape(values)})")
        if start is not None and step is not None and \
                not np.isfinite(start + step * (np.shape(values)[-1] - 1)):
            raise fail(f"the axis of curve {key} does not stay finite (start {start}, step "
                       f"{step}, {np.shape(values)[-1]} values)")
        curves[key] = Curve(values, label(item, "unit"), label(item, "axis_name"),
                            label(item, "axis_unit"), start, step)
    sequence = np.asarray(bounded(group, "sequence", None))
    if sequence.size != 1 or sequence.dtype.kind not in "iu":
        raise fail("attribute sequence is not a whole number")
    inputs = parsed("inputs_json", list)
    if not all(isinstance(i, dict) for i in inputs):
        raise fail("attribute inputs_json is not a list of objects")
    return StoredResult(group.name, text("kind"), int(sequence.reshape(-1)[0]),
                        text("created_utc"), text("command_line"),
                        parsed("summary_json", dict), parsed("parameters_json", dict),
                        inputs, curves, tables)
