"""Teledyne LeCroy waveform files (``.trc``): templates ``LECROY_2_3`` and ``LECROY_1_0``.

Layout (LeCroy's template, ``FORMATS.md``): an optional SCPI block prefix ``#9`` + nine
digits, then the 346-byte ``WAVEDESC`` block, then the blocks whose lengths it states,
in this order: ``USERTEXT``, ``RES_DESC1``, ``TRIGTIME`` (16 bytes a segment: trigger
time since the first trigger and time of the first point after the trigger, float64
seconds), ``RIS_TIME``, ``RES_ARRAY1`` and ``WAVE_ARRAY_1`` (int8 or int16 codes, as
``COMM_TYPE`` says, in the byte order ``COMM_ORDER`` says).  ``LECROY_1_0`` has a
320-byte WAVEDESC with other offsets (no RIS or reserved blocks; :data:`LAYOUTS`):
reading it with the 2_3 offsets, as one public reader does, gives wrong values.

Volts are ``VERTICAL_GAIN * code - VERTICAL_OFFSET``; ``ACQ_VERT_OFFSET`` is a display
offset in divisions and is *not* subtracted (a public reader does, and is wrong by
exactly that amount on ``LECROY_1_0`` files).  ``t[i] = HORIZ_OFFSET + i * HORIZ_INTERVAL``.
A sequence capture (``SUBARRAY_COUNT`` segments with a ``TRIGTIME`` array) becomes one
``(segments, points)`` record with its trigger times and per-segment time origins.

Codes are kept as the instrument stored them, in a read-only memory map of the file;
:class:`~randlidar_cli.waveform.Waveform` scales them on use.  Read only: ``convert``
writes ``.h5``, ``.bin``, CSV or ``.npy``.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import (
    VOLT_BOUNDS,
    check_span,
    header_dt,
    header_float,
    header_int,
    header_text,
    header_time,
    read_head,
)
from randlidar_cli.waveform import Capture, Instrument, Waveform

NAME = "lecroy-trc"
EXTENSIONS: tuple[str, ...] = ()  # not written
TEMPLATES = (b"LECROY_2_3", b"LECROY_1_0")
WAVEDESC_SIZE = 346  # the larger of the two templates' WAVEDESC blocks


@dataclass(frozen=True)
class _Layout:
    """Byte offsets of the WAVEDESC fields read, per template (within the block)."""

    size: int
    blocks: tuple[str, ...]  # int32 block lengths from byte 36, in file order
    before_data: tuple[str, ...]  # the blocks between WAVEDESC and WAVE_ARRAY_1
    name: int
    number: int
    label: int
    count: int
    subarrays: int
    sweeps: int
    gain: int
    offset: int
    interval: int
    horiz_offset: int
    vert_unit: int
    stamp: int
    record_type: int
    source: int
    first_source: int  # WAVE_SOURCE of channel 1


#: LECROY_2_3 (LeCroy's template, 346 bytes) and the older LECROY_1_0 (320 bytes, other
#: offsets, no RIS or reserved blocks, WAVE_SOURCE counted from 1).
LAYOUTS = {
    b"LECROY_2_3": _Layout(
        346, ("WAVE_DESCRIPTOR", "USER_TEXT", "RES_DESC1", "TRIGTIME_ARRAY", "RIS_TIME_ARRAY",
              "RES_ARRAY1", "WAVE_ARRAY_1", "WAVE_ARRAY_2", "RES_ARRAY2", "RES_ARRAY3"),
        ("USER_TEXT", "RES_DESC1", "TRIGTIME_ARRAY", "RIS_TIME_ARRAY", "RES_ARRAY1"),
        name=76, number=92, label=96, count=116, subarrays=144, sweeps=148, gain=156,
        offset=160, interval=176, horiz_offset=180, vert_unit=196, stamp=296,
        record_type=316, source=344, first_source=0),
    b"LECROY_1_0": _Layout(
        320, ("WAVE_DESCRIPTOR", "USER_TEXT", "TRIGTIME_ARRAY", "WAVE_ARRAY_1",
              "WAVE_ARRAY_2"),
        ("USER_TEXT", "TRIGTIME_ARRAY"),
        name=56, number=72, label=76, count=92, subarrays=108, sweeps=116, gain=120,
        offset=124, interval=134, horiz_offset=138, vert_unit=154, stamp=250,
        record_type=270, source=296, first_source=1),
}
_PREFIX = re.compile(rb"#9(\d{9})")
#: WAVE_SOURCE codes (others: the trace label, or "Trace").
_SOURCES = {0: "C1", 1: "C2", 2: "C3", 3: "C4"}
#: RECORD_TYPE codes read as plain samples: single sweep, interleaved (RIS), sequence.
_PLAIN_RECORDS = {0: "single sweep", 1: "interleaved", 7: "sequence", 8: "centered RIS"}
_RECORD_NAMES = {2: "histogram", 3: "graph", 4: "filter coefficient", 5: "complex",
                 6: "extrema", 9: "peak detect"}


def _start(head: bytes) -> int | None:
    """Offset of ``WAVEDESC`` (0, or 11 after a ``#9`` prefix), or ``None``."""
    if head[:8] == b"WAVEDESC":
        return 0
    if _PREFIX.match(head[:11]) and head[11:19] == b"WAVEDESC":
        return 11
    return None


def probe(path: Path) -> bool:
    """True when the file starts with ``WAVEDESC`` (after an optional ``#9`` prefix) and a
    known template name."""
    try:
        head = read_head(Path(path), 64)
    except OSError:
        return False
    o = _start(head)
    return o is not None and head[o + 16:o + 26] in TEMPLATES


def read(path: Path, **options) -> Capture:
    """Read the one waveform record of a ``.trc`` file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher and ignored (the file states its own ``dt``).

    Returns
    -------
    Capture
        One record: int8/int16 codes (memory-mapped) with ``y_increment = VERTICAL_GAIN``
        and ``y_origin = -VERTICAL_OFFSET``; shape ``(segments, points)`` for a sequence.

    Raises
    ------
    FormatError
        Unknown template or byte order, block lengths that disagree with each other or
        with the file, a record that declares points and holds none, non-finite scale.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        head = read_head(path, 11 + WAVEDESC_SIZE)  # room for either template
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror})") from exc
    o = _start(head)
    if o is None or head[o + 16:o + 26] not in TEMPLATES:
        raise FormatError(path, "not a LeCroy .trc file (no WAVEDESC block with template "
                                "LECROY_2_3 or LECROY_1_0)")
    lay = LAYOUTS[head[o + 16:o + 26]]
    if len(head) < o + lay.size:
        raise FormatError(path, f"WAVEDESC block truncated ({len(head) - o} of "
                                f"{lay.size} bytes)")
    d = head[o:o + lay.size]
    order = struct.unpack_from("<h", d, 34)[0]
    if order not in (0, 1) and struct.unpack_from(">h", d, 34)[0] not in (0, 1):
        raise FormatError(path, f"COMM_ORDER {order} is neither HIFIRST (0) nor LOFIRST (1)")
    e = "<" if struct.unpack_from("<h", d, 34)[0] == 1 else ">"

    def field(fmt: str, offset: int):
        return struct.unpack_from(e + fmt, d, offset)[0]

    comm_type = field("h", 32)
    if comm_type not in (0, 1):
        raise FormatError(path, f"COMM_TYPE {comm_type} is neither byte (0) nor word (1)")
    width = 1 + comm_type
    blocks = {n: header_int(path, field("l", 36 + 4 * i), n) for i, n in enumerate(lay.blocks)}
    if blocks["WAVE_DESCRIPTOR"] < lay.size:
        raise FormatError(path, f"WAVE_DESCRIPTOR {blocks['WAVE_DESCRIPTOR']} bytes "
                                f"(at least {lay.size})")
    if blocks["WAVE_ARRAY_2"]:
        raise FormatError(path, f"a second data array ({blocks['WAVE_ARRAY_2']} bytes: "
                                "extrema or complex data) is not supported")
    record_type = field("h", lay.record_type)
    if record_type not in _PLAIN_RECORDS:
        name = _RECORD_NAMES.get(record_type, f"code {record_type}")
        raise FormatError(path, f"record type {name} is not supported")
    count = header_int(path, field("l", lay.count), "WAVE_ARRAY_COUNT")
    nbytes = blocks["WAVE_ARRAY_1"]
    if count and not nbytes:
        raise FormatError(path, f"declares {count} points and holds none (WAVE_ARRAY_1 is 0)")
    if count == 0:
        raise FormatError(path, "holds no points (WAVE_ARRAY_COUNT is 0)")
    if nbytes != count * width:
        raise FormatError(path, f"WAVE_ARRAY_1 is {nbytes} bytes but {count} points x "
                                f"{width} bytes = {count * width}")
    segments = header_int(path, field("l", lay.subarrays), "SUBARRAY_COUNT", low=0) or 1
    trigtime = blocks["TRIGTIME_ARRAY"]
    if segments > 1 or trigtime:
        if trigtime != 16 * segments:
            raise FormatError(path, f"TRIGTIME_ARRAY is {trigtime} bytes for {segments} "
                                    f"segments (16 bytes each = {16 * segments})")
        if count % segments:
            raise FormatError(path, f"{count} points do not divide into {segments} segments")
    data = o + blocks["WAVE_DESCRIPTOR"] + sum(blocks[n] for n in lay.before_data)
    check_span(path, size, data, nbytes, f"WAVE_ARRAY_1 ({count} points)")
    if o == 11:  # the SCPI prefix states the block length that follows it
        stated = int(head[2:11])
        if o + stated > size:
            raise FormatError(path, f"the #9 prefix states {stated} bytes, the file has "
                                    f"{size - o} after it")

    gain = header_float(path, field("f", lay.gain), "VERTICAL_GAIN", **VOLT_BOUNDS)
    offset = header_float(path, field("f", lay.offset), "VERTICAL_OFFSET", **VOLT_BOUNDS)
    if gain == 0:
        raise FormatError(path, "VERTICAL_GAIN is 0")
    dt = header_dt(path, field("f", lay.interval), "HORIZ_INTERVAL")
    t0 = header_time(path, field("d", lay.horiz_offset), "HORIZ_OFFSET")
    points = count // segments
    dtype = np.dtype(f"{e}i{width}")
    raw = np.memmap(path, dtype=dtype, mode="r", offset=data, shape=(count,))
    time_tags = segment_t0 = None
    if segments > 1:
        raw = raw.reshape(segments, points)
        ahead = lay.before_data[:lay.before_data.index("TRIGTIME_ARRAY")]
        start = o + blocks["WAVE_DESCRIPTOR"] + sum(blocks[n] for n in ahead)
        times = np.frombuffer(_read(path, start, trigtime), dtype=f"{e}f8").reshape(-1, 2)
        if not np.isfinite(times).all():
            raise FormatError(path, "TRIGTIME_ARRAY holds a non-finite time")
        time_tags = times[:, 0].astype(np.float64)
        segment_t0 = times[:, 1].astype(np.float64)
    label = header_text(path, d[lay.label:lay.label + 16], "TRACE_LABEL") or _SOURCES.get(
        field("h", lay.source) - lay.first_source, "Trace")
    try:
        return Capture(path=path, format=NAME, waveforms=(Waveform(
            raw=raw, dt=dt, t0=t0, label=label,
            y_units=header_text(path, d[lay.vert_unit:lay.vert_unit + 48], "VERTUNIT"),
            y_increment=gain, y_origin=-offset,
            count=header_int(path, field("l", lay.sweeps), "SWEEPS_PER_ACQ", low=0),
            instrument=Instrument(
                model=header_text(path, d[lay.name:lay.name + 16], "INSTRUMENT_NAME"),
                serial=str(field("l", lay.number)), **_trigger_time(d, e, lay.stamp)),
            time_tags=time_tags, segment_t0=segment_t0),))
    except ValueError as exc:
        raise FormatError(path, str(exc)) from exc


def _read(path: Path, offset: int, n: int) -> bytes:
    with path.open("rb") as fh:
        fh.seek(offset)
        return fh.read(n)


def _trigger_time(d: bytes, e: str, at: int) -> dict:
    """``date`` (YYYY-MM-DD) and ``time`` (hh:mm:ss.ssssss) of TRIGGER_TIME, if plausible."""
    seconds, minutes, hours, day, month, year = struct.unpack_from(e + "dbbbbh", d, at)
    if not (np.isfinite(seconds) and 0 <= seconds < 61 and 0 <= minutes < 60
            and 0 <= hours < 24 and 1 <= day <= 31 and 1 <= month <= 12 and year > 0):
        return {}
    # to the microsecond: the segments' trigger times keep the full float64 precision
    return {"date": f"{year:04d}-{month:02d}-{day:02d}",
            "time": f"{hours:02d}:{minutes:02d}:{seconds:09.6f}"}
