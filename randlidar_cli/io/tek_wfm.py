"""Tektronix reference waveform files (``.wfm``, ``:WFM#001`` to ``:WFM#003``).

Layout (Tektronix manual 077-0220, ``FORMATS.md``): a byte-order mark (``0x0F0F``
little-endian, ``0xF0F0`` big-endian), the version string, the static file information,
the waveform header with one explicit dimension (the y scale) and one implicit dimension
(the time axis), the update and curve information of the first frame, those of frames
2..N for a FastFrame set, and the curve buffer.  Version 2 added a two-byte summary-frame
field after byte 154 and version 3 widened four view fields by 4 bytes each, which moves
the later fields (:func:`offsets`).

Each frame's buffer holds pre-charge points, the record and post-charge points: only the
points from data start to post-charge start are returned.  The first sample is at
``implicit offset + tt_offset * dt`` (the sub-sample trigger position; Tek's own CSV of
the same record includes it).  Analog records are ``raw * scale + offset``; digital
records (data type 6) are logic records whose byte holds line Dn in bit n.  A FastFrame
set becomes one ``(frames, points)`` record with each frame's time origin and its trigger
time since the first frame's; frames 2..N whose curve offsets are all zero have frame 1's
layout.  A digital record may be stored as uint8 or int8: the byte is the line states
either way.  Samples stay in a read-only memory map.  Read only.
"""

from __future__ import annotations

import struct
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
from randlidar_cli.waveform import Capture, Waveform

NAME = "tek-wfm"
EXTENSIONS: tuple[str, ...] = ()  # not written
VERSIONS = {b":WFM#001": 1, b":WFM#002": 2, b":WFM#003": 3}
_ORDERS = {b"\x0f\x0f": "<", b"\xf0\xf0": ">"}
#: Explicit-dimension storage formats (6 and 7 exist from version 3).
_FORMATS = {0: "i2", 1: "i4", 2: "u4", 3: "u8", 4: "f4", 5: "f8", 6: "u1", 7: "i1"}
_DATA_VECTOR, _DATA_DIGITAL = 2, 6
_UPDATE_SPEC, _CURVE_INFO = 24, 30  # bytes per frame of the FastFrame tables
_HEAD = 850


def offsets(version: int) -> dict[str, int]:
    """Byte offsets of the explicit dimension, implicit dimension, update spec and curve
    information of the first frame, and the header's end, for ``version``."""
    summary = 2 if version >= 2 else 0
    growth = 4 if version == 3 else 0
    curve = 790 + summary + 4 * growth
    return {"explicit": 166 + summary, "implicit": 478 + summary + 2 * growth,
            "base": curve - 40, "update": curve - 24, "curve": curve, "end": curve + 30}


def probe(path: Path) -> bool:
    """True when the file starts with a byte-order mark and ``:WFM#001``-``#003``."""
    try:
        head = read_head(Path(path), 10)
    except OSError:
        return False
    return head[:2] in _ORDERS and head[2:10] in VERSIONS


def read(path: Path, **options) -> Capture:
    """Read the record (or FastFrame set) of a Tektronix ``.wfm`` file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher and ignored.

    Returns
    -------
    Capture
        One record: stored codes with ``y_increment``/``y_origin`` (analog), or uint8
        line states (digital, waveform type ``"logic"``); ``(frames, points)`` for
        FastFrame.

    Raises
    ------
    FormatError
        Unknown version or byte order, a record type other than a vector or digital
        waveform, envelope storage, curve offsets out of order or past the file.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        head = read_head(path, _HEAD)
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror})") from exc
    if head[:2] not in _ORDERS or head[2:10] not in VERSIONS:
        raise FormatError(path, f"not a Tektronix .wfm file (starts with {head[:10]!r})")
    e, version = _ORDERS[head[:2]], VERSIONS[head[2:10]]
    at = offsets(version)
    if len(head) < at["end"]:
        raise FormatError(path, f"header truncated ({len(head)} of {at['end']} bytes)")

    def field(fmt: str, offset: int):
        return struct.unpack_from(e + fmt, head, offset)[0]

    frames = header_int(path, field("I", 72), "number of FastFrames minus one") + 1
    fastframe = field("i", 78)
    if fastframe not in (0, 1):
        raise FormatError(path, f"set type {fastframe} (expected 0 single or 1 FastFrame)")
    dims = (field("I", 114), field("I", 118))
    if dims != (1, 1):
        raise FormatError(path, f"{dims[1]} explicit and {dims[0]} implicit dimensions "
                                "(only y-versus-time records are supported)")
    data_type = field("i", 122)
    if data_type not in (_DATA_VECTOR, _DATA_DIGITAL):
        raise FormatError(path, f"data type {data_type} is not a waveform vector (2) or "
                                "digital (6) record")
    x, t = at["explicit"], at["implicit"]
    code = field("i", x + 72)
    if code not in _FORMATS or (code >= 6 and version < 3):
        raise FormatError(path, f"sample format code {code} is not supported")
    if field("i", x + 76) != 0:
        raise FormatError(path, "envelope (min/max) storage is not supported")
    dtype = np.dtype(e + _FORMATS[code])
    if head[15] != dtype.itemsize:
        raise FormatError(path, f"{head[15]} bytes a point disagrees with sample format "
                                f"{dtype.name}")
    if field("i", at["base"]) != 0:
        raise FormatError(path, "the horizontal base is not time (spectral records are "
                                "not supported)")
    scale = header_float(path, field("d", x), "vertical scale", **VOLT_BOUNDS)
    offset = header_float(path, field("d", x + 8), "vertical offset", **VOLT_BOUNDS)
    if data_type == _DATA_VECTOR and scale == 0:
        raise FormatError(path, "vertical scale is 0")
    dt = header_dt(path, field("d", t), "horizontal scale (sample interval)")
    t_offset = header_time(path, field("d", t + 8), "horizontal offset")
    buffer = header_int(path, field("i", 16), "curve buffer offset")
    pre, start, post_start, post_stop, end = struct.unpack_from(e + "5I", head,
                                                                at["curve"] + 10)
    if not pre <= start < post_start <= post_stop <= end:
        raise FormatError(path, f"curve offsets out of order (pre-charge {pre}, data "
                                f"{start}, post-charge {post_start}..{post_stop}, end {end})")
    if any(v % dtype.itemsize for v in (start, post_start, post_stop)):
        raise FormatError(path, f"curve offsets are not multiples of {dtype.itemsize} bytes")
    tables = at["end"] + (frames - 1) * (_UPDATE_SPEC + _CURVE_INFO)
    if buffer < at["end"] or (frames > 1 and buffer < tables):
        raise FormatError(path, f"curve buffer at byte {buffer} overlaps the header")
    check_span(path, size, buffer, frames * post_stop,
               f"curve buffer ({frames} frame(s) of {post_stop} bytes)")
    updates = [(field("d", at["update"] + 4), field("d", at["update"] + 12),
                field("i", at["update"] + 20))]
    if frames > 1:
        updates += _frame_tables(path, e, at["end"], frames, (pre, start, post_start,
                                                              post_stop, end))
    tt = np.array([u[0] for u in updates])
    if not (np.isfinite(tt).all() and (np.abs(tt) <= 1).all()):
        raise FormatError(path, "trigger position (tt_offset) is not a fraction of a sample")
    rows = np.memmap(path, dtype=dtype, mode="r", offset=buffer,
                     shape=(frames, post_stop // dtype.itemsize))
    raw = rows[:, start // dtype.itemsize:post_start // dtype.itemsize]
    segment_t0 = t_offset + tt * dt
    time_tags = None
    if frames > 1:
        stamps = np.array([(u[2] - updates[0][2]) + (u[1] - updates[0][1]) for u in updates])
        time_tags = stamps if np.isfinite(stamps).all() else None
    else:
        raw = raw[0]
    label = header_text(path, head[40:72], "waveform label") or "Waveform 1"
    fields: dict = dict(raw=raw, dt=dt, t0=float(segment_t0[0]), label=label,
                        y_units=header_text(path, head[x + 20:x + 40], "vertical units"))
    if frames > 1:
        fields.update(segment_t0=segment_t0, time_tags=time_tags)
    if data_type == _DATA_DIGITAL:
        if dtype.itemsize != 1 or dtype.kind not in "iu":
            raise FormatError(path, f"digital record stored as {dtype.name} (expected one "
                                    "byte a point)")
        # int8 or uint8, the byte is the same: line Dn is bit n (-1 = 0xFF, all high)
        fields.update(raw=raw.view(np.uint8), waveform_type="logic", y_units="")
    else:
        fields.update(y_increment=scale, y_origin=offset)
    try:
        return Capture(path=path, format=NAME, waveforms=(Waveform(**fields),))
    except ValueError as exc:
        raise FormatError(path, str(exc)) from exc


def _frame_tables(path: Path, e: str, table: int, frames: int,
                  first: tuple[int, ...]) -> list[tuple[float, float, int]]:
    """Update specs of frames 2..N.  Their curve information must equal the first's, or
    be all zeros: some scopes fill in only frame 1's, and every frame has its layout
    (Tektronix's own ``tm_data_types`` reads such files so)."""
    n = frames - 1
    with path.open("rb") as fh:
        fh.seek(table)
        blob = fh.read(n * (_UPDATE_SPEC + _CURVE_INFO))
    if len(blob) < n * (_UPDATE_SPEC + _CURVE_INFO):
        raise FormatError(path, f"FastFrame tables of {frames} frames are truncated")
    specs = [struct.unpack_from(e + "Iddi", blob, k * _UPDATE_SPEC) for k in range(n)]
    base = n * _UPDATE_SPEC
    for k in range(n):
        curve = struct.unpack_from(e + "5I", blob, base + k * _CURVE_INFO + 10)
        if curve != first and any(curve):  # all zero: the scope filled in frame 1's only
            raise FormatError(path, f"frame {k + 2} has curve offsets {curve}, frame 1 "
                                    f"{first} (frames of different sizes)")
    return [(s[1], s[2], s[3]) for s in specs]
