"""Keysight Infiniium CSV / TSV waveform files (``.csv``, ``.tsv``).

With a header: 21 ``Key:<spaces>value`` lines (Revision, Type, …, Min Bandwidth), then
``Data:``, then one ``time,volt`` row per point.  Without a header: only ``time,volt``
rows, and ``dt`` / ``t0`` come from the time column (which must be uniform); more value
columns are refused, since without the header they may be segments or sources (another
scope's two-channel CSV, R&S RTP ``time,CH1,CH2``, would otherwise read as two segments).
TSV uses tabs.  In segmented mode the header has ``Segments`` instead of ``Count`` and
every segment adds a column (``time,seg1,seg2,…``; ``time,volt`` pairs per segment are
accepted too).  The samples are volts already; they are kept as float32.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import (
    header_dt,
    header_float,
    header_int,
    header_time,
    read_head,
    single_record,
)
from randlidar_cli.units import unit_name, unit_symbol
from randlidar_cli.waveform import WAVEFORM_TYPES, Capture, Instrument, Waveform

NAME = "keysight-csv"
EXTENSIONS = (".csv", ".tsv")
#: Values the Infiniium CSV has no field for (a segmented file has no Count either).
NOT_STORED = ("label", "count")
_MAX_HEADER = 64
_NUMBER = re.compile(r"^\s*[+-]?(\d+\.?\d*|\.\d+)([eE][+-]?\d+)?\s*$|^\s*[+-]?(nan|inf)\s*$",
                     re.IGNORECASE)


def probe(path: Path) -> bool:
    """True for text starting with ``Revision:`` or with a row of two or more numbers."""
    head = read_head(path, 4096)
    if not head or b"\x00" in head:
        return False
    try:
        text = head.decode("latin-1")
    except UnicodeDecodeError:  # pragma: no cover - latin-1 decodes every byte
        return False
    if any(ord(c) < 32 and c not in "\t\r\n" for c in text):
        return False
    if text.startswith("Revision:"):
        return True
    first = text.splitlines()[0] if text.splitlines() else ""
    fields = re.split(r"[,\t]", first)
    return len(fields) >= 2 and all(_NUMBER.match(f) for f in fields)


def read(path: Path, **options) -> Capture:
    """Read the one waveform of an Infiniium CSV/TSV file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher's uniform call and ignored.

    Returns
    -------
    Capture
        One record labelled ``"Channel 1"`` (the format stores no label), float32 volts,
        shape ``(points,)`` or ``(segments, points)``.

    Raises
    ------
    FormatError
        Bad header values, a row that is not numbers (line number given), a row count that
        disagrees with ``Points``, or a non-uniform time column without a header.
    """
    path = Path(path)
    with path.open("r", encoding="latin-1", newline=None) as fh:
        header: dict[str, str] = {}
        skipped = 0
        first = fh.readline()
        if first.startswith("Revision:"):
            line = first
            while not line.startswith("Data:"):
                key, sep, value = line.partition(":")
                if not sep or skipped >= _MAX_HEADER:
                    raise FormatError(path, f"line {skipped + 1}: expected 'Key: value' "
                                            "or 'Data:' in the header")
                header[key.strip()] = value.strip()
                skipped += 1
                line = fh.readline()
                if not line:
                    raise FormatError(path, "header has no 'Data:' line (truncated file?)")
            skipped += 1
            rows_start = fh.tell()
            sample = fh.readline()
            fh.seek(rows_start)
        else:
            sample = first
            fh.seek(0)
        delimiter = "\t" if "\t" in sample else ","
        try:
            data = np.loadtxt(fh, delimiter=delimiter, dtype=np.float64, ndmin=2,
                              comments=None)
        except ValueError:
            fh.seek(0)
            _raise_bad_row(path, fh, skipped, delimiter)
    if data.shape[0] == 0:
        raise FormatError(path, "holds no data rows")
    return Capture(path=path, format=NAME,
                   waveforms=(_waveform(path, header, data),))


def _waveform(path: Path, header: dict[str, str], data: np.ndarray) -> Waveform:
    rows, columns = data.shape
    if not header and columns > 2:  # Infiniium writes segments and sources as columns
        raise FormatError(path, f"{columns - 1} value columns and no header: segments and "
                                "sources cannot be told apart (save the CSV with its header)")
    segmented = "Segments" in header
    segments = (header_int(path, header["Segments"], "header Segments", low=1,
                           high=max(1, columns)) if "Segments" in header else columns - 1)
    if segmented and columns == 1 + segments:
        raw = data[:, 1:].T
    elif segmented and segments > 1 and columns == 2 * segments:
        raw = data[:, 1::2].T
    elif not segmented and columns == 2:
        raw = data[:, 1]
    else:
        raise FormatError(path, f"rows have {columns} columns, expected "
                                f"{1 + segments if segmented else 2}")
    raw = np.ascontiguousarray(raw, dtype=np.float32)
    if header:
        points = header_int(path, header.get("Points", rows), "header Points",
                            high=2**63 - 1)
        if points != rows:
            raise FormatError(path, f"header says {points} points but the file has {rows} "
                                    "rows (truncated file?)")
        dt = header_dt(path, _value(path, header, "XInc"), "header XInc")
        t0 = header_time(path, _value(path, header, "XOrg"), "header XOrg")
    else:
        dt, t0 = _uniform_time(path, data[:, 0])
    model, _, serial = header.get("Frame", "").partition(":")
    bandwidth = header_float(path, header.get("Max Bandwidth", 0.0), "header Max Bandwidth",
                             low=0.0)
    instrument = Instrument(model=model.strip(), serial=serial.strip(),
                            date=header.get("Date", ""), time=header.get("Time", ""),
                            bandwidth_hz=bandwidth if bandwidth > 0 else None)
    kind = header.get("Type", "normal").strip().lower().replace(" ", "_")
    kind = "normal" if kind in ("raw", "interpolation") else kind
    if kind in ("logic", "digital"):  # line states (written by us): whole numbers 0..255
        whole = (raw >= 0) & (raw <= 255) & (raw == np.floor(raw))
        if not whole.all():
            bad = np.unravel_index(int(np.argmin(whole)), raw.shape)
            raise FormatError(path, f"{kind} record: value {float(raw[bad])!r} is not a "
                                    "whole number 0..255")
        raw = raw.astype(np.uint8)
        kind = "normal" if kind == "digital" else kind
    units = header.get("YUnits", "Volt")
    count = 0 if segmented else header_int(path, header.get("Count", 0), "header Count",
                                           high=2**63 - 1)
    return Waveform(raw=raw, dt=dt, t0=t0, y_units=unit_symbol(units),
                    waveform_type=kind if kind in WAVEFORM_TYPES else "unknown",
                    instrument=instrument, count=count)


def _value(path: Path, header: dict[str, str], key: str) -> str:
    if key not in header:
        raise FormatError(path, f"header has no {key} line")
    return header[key]


def _uniform_time(path: Path, t: np.ndarray) -> tuple[float, float]:
    """``(dt, t0)`` from a time column, which must be uniform to print precision (s)."""
    if t.size < 2:
        raise FormatError(path, "needs at least two rows to know the sample interval "
                                "(the file has no header)")
    dt = (t[-1] - t[0]) / (t.size - 1)
    if not (np.isfinite(dt) and dt > 0):
        raise FormatError(path, "time column does not increase: no sample interval")
    residual = np.abs(t - (t[0] + dt * np.arange(t.size)))
    tolerance = 0.05 * dt + 1e-6 * float(np.max(np.abs(t)))
    worst = int(np.argmax(residual))
    if not residual[worst] <= tolerance:
        raise FormatError(path, f"line {worst + 1}: time column is not uniform (off by "
                                f"{residual[worst] / dt:.3g} samples)")
    return (header_dt(path, float(dt), "sample interval of the time column"),
            header_time(path, float(t[0]), "first time of the time column"))


def _raise_bad_row(path: Path, fh, skipped: int, delimiter: str) -> None:
    """Find the first row that is not numbers (slow path, only after a parse error)."""
    columns = None
    for number, line in enumerate(fh, start=1):
        if number <= skipped or not line.strip():
            continue
        fields = line.rstrip("\r\n").split(delimiter)
        if not all(_NUMBER.match(f) for f in fields):
            raise FormatError(path, f"line {number}: not a row of numbers: {line.strip()[:40]!r}")
        if columns is not None and len(fields) != columns:
            raise FormatError(path, f"line {number}: {len(fields)} columns, expected {columns}")
        columns = len(fields)
    raise FormatError(path, "data rows cannot be parsed")


def write(waveforms: Sequence[Waveform], path: Path) -> None:
    """Write one record as an Infiniium CSV (TSV for ``.tsv``) with the 22-line header.

    Samples are written with ``%.9E`` (ten significant digits: every float32 reads back
    exactly); ``XInc`` / ``XOrg`` are written with ``repr`` precision so that ``dt`` and
    ``t0`` read back exactly (the time column cannot carry them).  Segmented records write
    ``Segments`` and one column per segment; time tags are not stored.

    Raises
    ------
    FormatError
        More than one record (choose one with ``--channel``), or a peak-detect record.
    """
    path = Path(path)
    w = single_record(waveforms, path, "CSV")
    delimiter = "\t" if path.suffix.lower() == ".tsv" else ","
    frame = f"{w.instrument.model}:{w.instrument.serial}" if w.instrument.serial \
        else w.instrument.model
    count = ("Segments", w.segments) if w.is_segmented else ("Count", w.count)
    # a digital (uint8) record of a normal acquisition, e.g. a DSO-X EXT channel, is typed
    # "digital" so that it reads back as line states, not as volts
    digital = w.waveform_type == "normal" and not w.is_scaled and w.raw.dtype == np.uint8
    kind = "digital" if digital else w.waveform_type.replace("_", " ")
    header = [("Revision", 0), ("Type", kind), ("Start", 0),
              ("Points", w.points), count, ("XDispRange", f"{w.points * w.dt:.5E}"),
              ("XDispOrg", f"{w.t0:.8E}"), ("XInc", _exact(w.dt)), ("XOrg", _exact(w.t0)),
              ("XUnits", "Second"), ("YDispRange", "0.0E+00"), ("YDispOrg", "0.0E+00"),
              ("YInc", _exact(w.y_increment)), ("YOrg", _exact(w.y_origin)),
              ("YUnits", unit_name(w.y_units)), ("YReference", 0),
              ("Frame", frame), ("Date", w.instrument.date), ("Time", w.instrument.time),
              ("Max Bandwidth", _exact(w.instrument.bandwidth_hz or 0)),
              ("Min Bandwidth", 0)]
    step = 1 << 16
    with path.open("w", encoding="latin-1", newline="") as fh:
        fh.writelines(f"{key + ':':<20}{value}\r\n" for key, value in header)
        fh.write("Data: \r\n")
        for start in range(0, w.points, step):
            stop = min(start + step, w.points)
            time = w.t0 + w.dt * np.arange(start, stop, dtype=np.float64)
            if w.is_segmented:
                values = [w.block(start, stop, s) for s in range(w.segments)]
            else:
                values = [w.block(start, stop)]
            block = np.column_stack([time] + [np.asarray(v, np.float64) for v in values])
            row = delimiter.join(["%.9E"] * block.shape[1]) + "\r\n"
            fh.write((row * block.shape[0]) % tuple(block.ravel().tolist()))
            for s in range(w.segments):
                w.release(start, stop, s if w.is_segmented else None)


def _exact(value: float) -> str:
    """``repr`` precision in Keysight's upper-case exponent style (reads back exactly)."""
    return repr(float(value)).upper()
