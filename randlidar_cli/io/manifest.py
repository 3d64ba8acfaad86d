"""Scan manifests: the CSV list of captures and scanned-detector positions of a scan.

Not a capture format (it holds no samples, so the dispatcher in :mod:`randlidar_cli.io`
does not know it): a text file with a header, one capture per line, units in the header
(``x_mm``, ``x [mm]``, ``x (mm)``, ``x/mm``) or in every value (``1.2mm``).
:func:`read_manifest` reads and checks a file; :func:`parse_manifest` parses its text.
The analysis of the scan is :mod:`randlidar_cli.analysis.spatial`.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._text import read_text_file

#: Fewest positions a scan may have (a 3 x 3 grid).
MIN_POSITIONS = 9
#: Length units a manifest column or value may name, in metres.
UNITS = {"m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6, "µm": 1e-6, "μm": 1e-6, "nm": 1e-9}
_COLUMN = re.compile(r"^\s*(?P<name>[a-z_]+?)\s*(?:_(?P<u1>[a-zµμ]+)|[\[(]\s*(?P<u2>[a-zµμ]+)"
                     r"\s*[\])]|/\s*(?P<u3>[a-zµμ]+))?\s*$", re.IGNORECASE)


@dataclass(frozen=True)
class Manifest:
    """A scan: capture files and the scanned detector's positions.

    Attributes
    ----------
    files : list of Path
        Capture files (relative paths resolved against the manifest's folder).
    xy_m : numpy.ndarray, shape ``(P, 2)``, metres
        Scanned detector position of each capture.
    lines : list of int
        Manifest line of each capture (for messages).
    fixed_m : tuple of float or None, metres
        Fixed detector position when the manifest states it (``fixed_x``, ``fixed_y``).
    """

    files: list[Path]
    xy_m: np.ndarray
    lines: list[int]
    fixed_m: tuple[float, float] | None = None


def _column(header: str) -> tuple[str, float | None]:
    match = _COLUMN.match(header)
    if not match:
        return header.strip().lower(), None
    unit = match["u1"] or match["u2"] or match["u3"]
    name = match["name"].lower()
    if unit is not None and unit.lower().replace("μ", "µ") not in UNITS:
        return f"{name}_{unit}".lower(), None  # e.g. "file_name": not a unit
    return name, None if unit is None else UNITS[unit.lower().replace("μ", "µ")]


def _value(text: str, scale: float | None, where: str) -> float:
    from randlidar_cli.units import parse_quantity

    text = text.strip()
    try:
        if scale is not None:
            return float(text) * scale
        return parse_quantity(text, "m", allow_bare=False)
    except ValueError:
        hint = "" if scale is not None else " (no unit: name the column x_m, x_mm or 'x [mm]')"
        raise ValueError(f"{where}: {text!r} is not a position{hint}") from None


def parse_manifest(text: str, name: str, base: Path) -> Manifest:
    """Parse a scan manifest (CSV with a header: file, x, y; units in the header).

    Units: ``x_m``/``x_mm``/``x_um`` columns, ``x [mm]``, ``x (mm)``, ``x/mm``, or units in
    every value (``1.2mm``).  Optional ``fixed_x``, ``fixed_y`` columns (same unit rules)
    give the fixed detector's position.  Lines starting with ``#`` are comments.

    Parameters
    ----------
    text : str
        The manifest's text.
    name : str
        Its name, for messages.
    base : Path
        Folder that relative capture paths are resolved against.

    Returns
    -------
    Manifest

    Raises
    ------
    FormatError
        Missing columns, unparsable values, repeated positions, too few positions.
    """
    rows = [(i, line) for i, line in enumerate(text.splitlines(), start=1)
            if line.strip() and not line.lstrip().startswith("#")]
    if not rows:
        raise FormatError(name, "empty manifest (expected a header: file,x_m,y_m)")
    header = next(csv.reader([rows[0][1]]))
    columns = [_column(h) for h in header]
    names = [c[0] for c in columns]
    index = {}
    for key, aliases in (("file", ("file", "path", "filename", "capture")), ("x", ("x",)),
                         ("y", ("y",)), ("fixed_x", ("fixed_x",)), ("fixed_y", ("fixed_y",))):
        found = [i for i, n in enumerate(names) if n in aliases]
        if found:
            index[key] = found[0]
    missing = [k for k in ("file", "x", "y") if k not in index]
    if missing:
        raise FormatError(name, f"line {rows[0][0]}: header lacks column(s) "
                                f"{', '.join(missing)} (expected e.g. file,x_m,y_m)")
    files, xy, lines, fixed = [], [], [], []
    for number, cells in zip((r[0] for r in rows[1:]),
                             csv.reader(io.StringIO("\n".join(r[1] for r in rows[1:]))),
                             strict=True):
        if len(cells) < len(header):
            raise FormatError(name, f"line {number}: {len(cells)} fields, "
                                    f"the header has {len(header)}")
        try:
            pos = [_value(cells[index[k]], columns[index[k]][1], f"line {number}")
                   for k in ("x", "y")]
            if "fixed_x" in index and "fixed_y" in index:
                fixed.append(tuple(_value(cells[index[k]], columns[index[k]][1],
                                          f"line {number}") for k in ("fixed_x", "fixed_y")))
        except ValueError as exc:
            raise FormatError(name, str(exc)) from None
        path = Path(cells[index["file"]].strip())
        files.append(path if path.is_absolute() else base / path)
        xy.append(pos)
        lines.append(number)
    xy_arr = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    if len(files) < MIN_POSITIONS:
        raise FormatError(name, f"{len(files)} positions; a scan needs at least "
                                f"{MIN_POSITIONS} (e.g. a 3 x 3 grid)")
    _check_repeats(xy_arr, lines, name)
    if fixed and len(set(fixed)) > 1:
        raise FormatError(name, "fixed_x/fixed_y change within one scan (one fixed position "
                                "per manifest)")
    return Manifest(files, xy_arr, lines, fixed[0] if fixed else None)


def _check_repeats(xy: np.ndarray, lines: list[int], name: str) -> None:
    span = float(np.ptp(xy, axis=0).max()) if len(xy) > 1 else 0.0
    tol = max(span * 1e-9, 1e-15)
    keys = np.round(xy / tol).astype(np.int64)
    _, first, inverse, counts = np.unique(keys, axis=0, return_index=True,
                                          return_inverse=True, return_counts=True)
    if np.any(counts > 1):
        dup = int(np.flatnonzero(counts[inverse.ravel()] > 1)[1])
        orig = int(first[inverse.ravel()[dup]])
        x, y = xy[dup] * 1e3
        raise FormatError(name, f"line {lines[dup]}: position ({x:.6g} mm, {y:.6g} mm) "
                                f"repeats line {lines[orig]}")


def read_manifest(path: Path) -> Manifest:
    """Read, parse and check a scan manifest file (UTF-8, a byte-order mark allowed).

    Parameters
    ----------
    path : Path
        The manifest; relative capture paths are resolved against its folder.

    Raises
    ------
    FormatError
        The manifest is missing, unreadable or malformed (:func:`parse_manifest`), or a
        capture it names does not exist.
    """
    path = Path(path)
    manifest = parse_manifest(read_text_file(path, "manifest"), path.name, path.parent)
    for file, line in zip(manifest.files, manifest.lines, strict=True):
        if not file.is_file():
            raise FormatError(path, f"line {line}: {file.name}: no such file")
    return manifest
