"""Byte layout of the Keysight/Agilent ``.bin`` ("AG" family) waveform file.

Pure parsing and packing of the three headers, with the code tables; no file access.
See ``FORMATS.md`` (Keysight / Agilent binary waveform file) for the field list.
Everything is little-endian and packed.

Layout::

    file header      cookie "AG"/"RG", version "01"/"10"/"03", file size, record count
    per record:      waveform header (header_size bytes, the first 140 are parsed)
      per buffer:    buffer header (header_size bytes) then buffer_size bytes of samples
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from randlidar_cli.waveform import WAVEFORM_TYPES

COOKIES = (b"AG", b"RG")
VERSIONS = (b"01", b"10", b"03")
#: Version whose file size and buffer sizes are 64-bit (and buffer header 16 bytes).
WIDE_VERSION = b"03"

WAVEFORM_HEADER = struct.Struct("<5if3d2i16s16s24s16sdI")
WAVEFORM_HEADER_SIZE = WAVEFORM_HEADER.size  # 140
#: Largest waveform or buffer header accepted (real files: 140/144 and 12/16 bytes).
MAX_HEADER_SIZE = 4096

_FILE_HEADER = {False: struct.Struct("<2s2sii"), True: struct.Struct("<2s2sqi")}
_BUFFER_HEADER = {False: struct.Struct("<ihhi"), True: struct.Struct("<ihhq")}

#: Unit codes of the x and y units fields.
UNIT_NAMES = {0: "", 1: "V", 2: "s", 3: "", 4: "A", 5: "dB", 6: "Hz"}
UNIT_CODES = {"": 0, "V": 1, "s": 2, "A": 4, "dB": 5, "Hz": 6}

# buffer_type codes
BUFFER_NORMAL, BUFFER_MAXIMUM, BUFFER_MINIMUM, BUFFER_TIME = 1, 2, 3, 4
BUFFER_COUNTS, BUFFER_DIGITAL = 5, 6

#: Sample dtype by (buffer_type, bytes per point).  Keysight's C example and its MATLAB
#: importer disagree on codes 4 and 5; both readings of a counts buffer are accepted.
SAMPLE_DTYPES: dict[tuple[int, int], np.dtype] = {
    (0, 4): np.dtype("<f4"),
    (BUFFER_NORMAL, 4): np.dtype("<f4"),
    (BUFFER_MAXIMUM, 4): np.dtype("<f4"),
    (BUFFER_MINIMUM, 4): np.dtype("<f4"),
    (BUFFER_TIME, 4): np.dtype("<f4"),
    (BUFFER_COUNTS, 4): np.dtype("<i4"),
    (BUFFER_COUNTS, 1): np.dtype("u1"),
    (BUFFER_DIGITAL, 1): np.dtype("u1"),
}


def sample_dtype(buffer_type: int, bytes_per_point: int, rigol: bool) -> np.dtype | None:
    """The dtype of a buffer, or ``None`` when the pair is not supported.

    Rigol (``RG``) files store a counts buffer of 4 bytes a point as float32 whole
    numbers (the logic pod's line states); Keysight's as int32.
    """
    if rigol and (buffer_type, bytes_per_point) == (BUFFER_COUNTS, 4):
        return np.dtype("<f4")
    return SAMPLE_DTYPES.get((buffer_type, bytes_per_point))


def file_header_size(version: bytes) -> int:
    """Size in bytes of the file header of ``version`` (12, or 16 for ``03``)."""
    return _FILE_HEADER[version == WIDE_VERSION].size


def buffer_header_size(version: bytes) -> int:
    """Minimum size in bytes of a buffer header of ``version`` (12, or 16 for ``03``)."""
    return _BUFFER_HEADER[version == WIDE_VERSION].size


def is_magic(head: bytes) -> bool:
    """True when ``head`` starts with a known cookie and version."""
    return len(head) >= 4 and head[:2] in COOKIES and head[2:4] in VERSIONS


def unpack_file_header(head: bytes) -> tuple[bytes, bytes, int, int]:
    """``(cookie, version, declared_file_size, n_records)`` from the file's first bytes.

    ``head`` must start with a valid magic and hold :func:`file_header_size` bytes.
    """
    version = head[2:4]
    return _FILE_HEADER[version == WIDE_VERSION].unpack_from(head)


@dataclass(frozen=True)
class RecordHeader:
    """The 140 parsed bytes of a waveform header (times in seconds)."""

    header_size: int
    waveform_type: int
    n_buffers: int
    points: int
    count: int
    x_display_range: float
    x_display_origin: float
    x_increment: float
    x_origin: float
    x_units: int
    y_units: int
    date: str
    time: str
    frame: str
    label: str
    time_tag: float
    segment_index: int


def _text(raw: bytes) -> str:
    return raw.split(b"\0", 1)[0].decode("latin-1").strip()


def unpack_record_header(raw: bytes) -> RecordHeader:
    """Parse the first 140 bytes of a waveform header."""
    fields = list(WAVEFORM_HEADER.unpack_from(raw))
    for i in (11, 12, 13, 14):
        fields[i] = _text(fields[i])
    return RecordHeader(*fields)


def pack_record_header(h: RecordHeader) -> bytes:
    """The 140-byte waveform header for ``h`` (``h.header_size`` is written as given)."""
    return WAVEFORM_HEADER.pack(
        h.header_size, h.waveform_type, h.n_buffers, h.points, h.count,
        h.x_display_range, h.x_display_origin, h.x_increment, h.x_origin,
        h.x_units, h.y_units, h.date.encode("latin-1"), h.time.encode("latin-1"),
        h.frame.encode("latin-1"), h.label.encode("latin-1"), h.time_tag, h.segment_index)


def unpack_buffer_header(raw: bytes, version: bytes) -> tuple[int, int, int, int]:
    """``(header_size, buffer_type, bytes_per_point, buffer_size)`` of a buffer header."""
    return _BUFFER_HEADER[version == WIDE_VERSION].unpack_from(raw)


def pack_file_header(cookie: bytes, version: bytes, file_size: int, n_records: int) -> bytes:
    """The file header; raises :class:`struct.error` when a size does not fit."""
    return _FILE_HEADER[version == WIDE_VERSION].pack(cookie, version, file_size, n_records)


def pack_buffer_header(version: bytes, buffer_type: int, bytes_per_point: int,
                       buffer_size: int) -> bytes:
    """A minimum-size buffer header; raises :class:`struct.error` when a size does not fit."""
    layout = _BUFFER_HEADER[version == WIDE_VERSION]
    return layout.pack(layout.size, buffer_type, bytes_per_point, buffer_size)


def waveform_type_name(code: int) -> str | None:
    """The :data:`~randlidar_cli.waveform.WAVEFORM_TYPES` string of ``code``, or ``None``."""
    return WAVEFORM_TYPES[code] if 0 <= code < len(WAVEFORM_TYPES) else None


def waveform_type_code(name: str) -> int:
    """The waveform_type code of a :data:`~randlidar_cli.waveform.WAVEFORM_TYPES` string."""
    return WAVEFORM_TYPES.index(name)
