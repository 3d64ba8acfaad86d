"""Channel layouts: where each spatial channel of a parallel LiDAR looks (CSV).

Not a capture format (no samples; the dispatcher in :mod:`randlidar_cli.io` does not know
it).  One header line, then one row per channel::

    channel,x_m,y_m                 parallel beams: the spot's position (metres)
    channel,azimuth_rad,elevation_rad  diverging beams: the beam's direction (radians)

``channel`` is the channel number ``k`` (records ``S<k>`` and ``R<k>``) or
``SIGNAL:REFERENCE`` labels; optional ``signal`` and ``reference`` columns name the
records instead.  Lines starting with ``#`` and blank lines are skipped.  Every value is
checked: a missing column, a non-numeric or non-finite coordinate, or a channel named
twice is a :class:`~randlidar_cli.errors.FormatError` naming the file and line.
:func:`layout_csv` writes the same format (what ``simulate image`` puts beside its
capture).
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._text import read_text_file

#: Coordinate columns of each kind of layout.
KINDS = {"xy": ("x_m", "y_m"), "angle": ("azimuth_rad", "elevation_rad")}


@dataclass(frozen=True)
class Layout:
    """Channels and where they look.

    Attributes
    ----------
    channels : tuple of str
        The ``channel`` column as written (e.g. ``"17"``).
    signals, references : tuple of str
        Record labels of each channel's echo and reference.
    coords : numpy.ndarray, shape (n, 2)
        ``x_m, y_m`` (metres) or ``azimuth_rad, elevation_rad`` (radians).
    kind : str
        ``"xy"`` or ``"angle"`` (:data:`KINDS`).
    """

    channels: tuple[str, ...]
    signals: tuple[str, ...]
    references: tuple[str, ...]
    coords: np.ndarray
    kind: str

    def __len__(self) -> int:
        return len(self.channels)

    @property
    def columns(self) -> tuple[str, str]:
        """Names of the two coordinate columns."""
        return KINDS[self.kind]

    @property
    def pairs(self) -> list[tuple[str, str]]:
        """``(signal, reference)`` labels of every channel."""
        return list(zip(self.signals, self.references, strict=True))


def read_layout(path: str | Path) -> Layout:
    """Read and check a layout CSV file (see the module docstring)."""
    path = Path(path)
    return parse_layout(read_text_file(path, "layout file"), path)


def parse_layout(text: str, path: str | Path = "layout.csv") -> Layout:
    """Parse the text of a layout CSV (``path`` names it in errors)."""
    lines = [(n, line) for n, line in enumerate(text.splitlines(), 1)
             if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise FormatError(path, "layout is empty (need a header and one row per channel)")
    rows = list(csv.reader(io.StringIO("\n".join(line for _, line in lines))))
    header = [h.strip().lower() for h in rows[0]]
    kind = next((k for k, cols in KINDS.items() if all(c in header for c in cols)), None)
    if "channel" not in header and not {"signal", "reference"} <= set(header):
        raise FormatError(path, "layout header needs a 'channel' column (or 'signal' and "
                                f"'reference'), got {', '.join(header)}")
    if kind is None:
        raise FormatError(path, "layout header needs x_m,y_m or azimuth_rad,elevation_rad, "
                                f"got {', '.join(header)}")
    col = {name: header.index(name) for name in header}
    a, b = (col[c] for c in KINDS[kind])
    channels, signals, references, coords = [], [], [], []
    for (number, _), row in zip(lines[1:], rows[1:], strict=True):
        where = f"line {number}"
        if len(row) < len(header):
            raise FormatError(path, f"{where}: {len(row)} values for {len(header)} columns")
        values = [v.strip() for v in row]
        name = values[col["channel"]] if "channel" in col else ""
        sig, ref = _labels(name, values, col, path, where)
        channels.append(name or f"{sig}:{ref}")
        signals.append(sig)
        references.append(ref)
        coords.append([_number(values[a], KINDS[kind][0], path, where),
                       _number(values[b], KINDS[kind][1], path, where)])
    if not channels:
        raise FormatError(path, "layout has a header but no channel rows")
    for labels, what in ((signals, "signal"), (references, "reference")):
        seen: set[str] = set()
        for label in labels:
            if label in seen:
                raise FormatError(path, f"{what} record {label!r} is named twice")
            seen.add(label)
    return Layout(tuple(channels), tuple(signals), tuple(references),
                  np.asarray(coords, dtype=np.float64), kind)


def _labels(name: str, values: list[str], col: dict, path, where: str) -> tuple[str, str]:
    if "signal" in col and "reference" in col:
        sig, ref = values[col["signal"]], values[col["reference"]]
    elif ":" in name:
        sig, _, ref = name.partition(":")
    elif name.isdigit():
        sig, ref = f"S{name}", f"R{name}"
    else:
        raise FormatError(path, f"{where}: channel {name!r} is neither a number k "
                                "(records S<k>, R<k>) nor SIGNAL:REFERENCE labels")
    if not sig or not ref:
        raise FormatError(path, f"{where}: empty signal or reference label")
    return sig.strip(), ref.strip()


def _number(text: str, column: str, path, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise FormatError(path, f"{where}: {column} {text!r} is not a number") from None
    if not math.isfinite(value):
        raise FormatError(path, f"{where}: {column} is {text}, not a finite number")
    return value


def layout_csv(layout: Layout) -> str:
    """The layout as CSV text (``channel`` column, then the coordinates)."""
    numbered = all(c.isdigit() and s == f"S{c}" and r == f"R{c}" for c, s, r in
                   zip(layout.channels, layout.signals, layout.references, strict=True))
    head = ["channel"] if numbered else ["channel", "signal", "reference"]
    out = [",".join(head + list(layout.columns))]
    for i, name in enumerate(layout.channels):
        cells = [name] if numbered else [name, layout.signals[i], layout.references[i]]
        out.append(",".join(cells + [repr(float(v)) for v in layout.coords[i]]))
    return "\n".join(out) + "\n"
