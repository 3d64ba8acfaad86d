"""What an Infiniium answers, checked: the waveform preamble and IEEE 488.2 blocks.

Pure parsing, no I/O: :func:`parse_preamble` reads the 24-field answer to
``:WAVeform:PREamble?`` (Infiniium programmer's guide, "Waveform Preamble Elements")::

    0 format  1 type  2 points  3 count  4 x increment  5 x origin  6 x reference
    7 y increment  8 y origin  9 y reference  10 coupling  11 x display range
    12 x display origin  13 y display range  14 y display origin  15 date  16 time
    17 frame model # (MODEL#:SERIAL#)  18 acquisition mode  19 completion  20 x units
    21 y units  22 max bandwidth limit  23 min bandwidth limit

with ``format`` 0 ASCii, 1 BYTE, 2 WORD, 3 LONG, 4 LONGLONG and the units 0 unknown,
1 volt, 2 second, 3 constant, 4 amp, 5 decibel.  Sample ``i`` of code ``c`` is at
``t = (i - x reference) * x increment + x origin`` with ``V = (c - y reference) *
y increment + y origin``.  :func:`block_length` reads the header of a definite-length
block (``#<n><n digits of length><length bytes>``) that ``:WAVeform:DATA?`` answers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from randlidar_cli.errors import RandlidarError

#: Number of fields of an Infiniium waveform preamble.
PREAMBLE_FIELDS = 24
#: ``format`` value of ``:WAVeform:FORMat WORD`` (signed 16-bit integers).
WORD = 2
#: The WORD code of a hole (a point not acquired, equivalent-time sampling).
HOLE = 31232
#: ``type`` values we read, and the waveform type each is stored as.
TYPES = {1: "normal", 2: "average", 6: "normal"}  # RAW, AVERage, INTerpolate
TYPE_NAMES = {3: "VHIStogram", 4: "HHIStogram", 9: "DIGITAL", 10: "PDETect"}
UNITS = {0: "", 1: "V", 2: "s", 3: "", 4: "A", 5: "dB"}


class InstrumentError(RandlidarError):
    """The instrument did not answer, answered wrongly, or reported an error: exit 1.

    The message names the resource first, then what was wrong.
    """

    def __init__(self, resource: str, message: str) -> None:
        self.resource, self.reason = resource, message
        super().__init__(f"{resource}: {message}")


class ReplyError(ValueError):
    """An answer that is not what the command documents (the caller names the resource)."""


@dataclass(frozen=True)
class Preamble:
    """The scaling and description of one channel's waveform, from its preamble (SI)."""

    format: int
    type: int
    points: int
    count: int
    x_increment: float
    x_origin: float
    x_reference: float
    y_increment: float
    y_origin: float
    y_reference: float
    coupling: int
    date: str
    time: str
    frame: str
    y_units: int
    max_bandwidth: float
    text: str  # the answer as received

    @property
    def t0(self) -> float:
        """Time of sample 0, seconds: ``(0 - x reference) * x increment + x origin``."""
        return (0.0 - self.x_reference) * self.x_increment + self.x_origin

    @property
    def waveform_type(self) -> str:
        """Our name of the acquisition type (``normal``, ``average``)."""
        return TYPES[self.type]


def _fields(text: str) -> list[str]:
    """Comma-separated fields; quoted strings keep their commas, lose their quotes."""
    fields, current, quoted = [], [], False
    for ch in text.strip():
        if ch == '"':
            quoted = not quoted
        elif ch == "," and not quoted:
            fields.append("".join(current).strip())
            current = []
        else:
            current.append(ch)
    if quoted:
        raise ReplyError("preamble has an unclosed quote")
    fields.append("".join(current).strip())
    return fields


def _number(fields: list[str], i: int, name: str) -> float:
    try:
        value = float(fields[i])
    except ValueError:
        raise ReplyError(f"preamble field {i + 1} ({name}) is {fields[i]!r}, not a number"
                         ) from None
    if not math.isfinite(value):
        raise ReplyError(f"preamble field {i + 1} ({name}) is {fields[i]}, not finite")
    return value


def _whole(fields: list[str], i: int, name: str, low: int = 0) -> int:
    value = _number(fields, i, name)
    if value != int(value) or value < low or value > 2**62:
        raise ReplyError(f"preamble field {i + 1} ({name}) is {fields[i]}, not a whole "
                         f"number >= {low}")
    return int(value)


def parse_preamble(text: str) -> Preamble:
    """The preamble of one channel from the answer to ``:WAVeform:PREamble?``.

    Raises
    ------
    ReplyError
        Not 24 fields, a field that is not a number where one is documented, a format
        other than WORD, a type we do not read (histograms, digital, peak detect), a
        non-positive x or y increment, or no points.
    """
    fields = _fields(text)
    if len(fields) != PREAMBLE_FIELDS:
        raise ReplyError(f"preamble has {len(fields)} fields, expected {PREAMBLE_FIELDS}")
    fmt = _whole(fields, 0, "format")
    if fmt != WORD:
        raise ReplyError(f"preamble format is {fmt}, expected {WORD} (WORD, as set by "
                         ":WAVeform:FORMat WORD)")
    kind = _whole(fields, 1, "type")
    if kind not in TYPES:
        raise ReplyError(f"waveform type {kind} ({TYPE_NAMES.get(kind, 'unknown')}) is not "
                         "read: acquire in RAW, AVERage or INTerpolate mode")
    pre = Preamble(
        format=fmt, type=kind, points=_whole(fields, 2, "points", 1),
        count=_whole(fields, 3, "count"), x_increment=_number(fields, 4, "x increment"),
        x_origin=_number(fields, 5, "x origin"), x_reference=_number(fields, 6, "x reference"),
        y_increment=_number(fields, 7, "y increment"), y_origin=_number(fields, 8, "y origin"),
        y_reference=_number(fields, 9, "y reference"), coupling=_whole(fields, 10, "coupling"),
        date=fields[15], time=fields[16], frame=fields[17],
        y_units=_whole(fields, 21, "y units"),
        max_bandwidth=_number(fields, 22, "max bandwidth limit"), text=text.strip())
    for value, name in ((pre.x_increment, "x increment"), (pre.y_increment, "y increment")):
        if value <= 0:
            raise ReplyError(f"preamble {name} is {value:g}, must be positive")
    if pre.y_units not in UNITS:
        raise ReplyError(f"preamble y units is {pre.y_units}, not one of 0-5")
    return pre


def block_length(header: bytes, digits: bytes) -> int:
    """Bytes of data of a definite-length block, from its ``#<n>`` and ``n`` digits.

    Raises
    ------
    ReplyError
        No ``#``, an indefinite-length block (``#0``), or length digits that are not
        digits.
    """
    if len(header) != 2 or header[:1] != b"#":
        raise ReplyError(f"answer starts with {header[:16]!r}, not an IEEE 488.2 block ('#')")
    if not header[1:2].isdigit() or header[1:2] == b"0":
        raise ReplyError(f"block header {header!r}: expected a definite-length block "
                         "(#1 to #9)")
    if len(digits) != int(header[1:2]) or not digits.isdigit():
        raise ReplyError(f"block header {header + digits!r}: length is not "
                         f"{int(header[1:2])} digits")
    return int(digits)


def check_block(preamble: Preamble, data: bytes, source: str) -> None:
    """A WORD block must hold exactly the points its preamble announces.

    Raises
    ------
    ReplyError
        An odd number of bytes, or not ``2 * points`` of them.
    """
    if len(data) % 2:
        raise ReplyError(f"{source} block has {len(data)} bytes, odd for WORD (2 bytes a "
                         "point)")
    if len(data) != 2 * preamble.points:
        raise ReplyError(f"{source} block holds {len(data) // 2} points, its preamble "
                         f"announces {preamble.points}")


def parse_error(text: str) -> tuple[int, str]:
    """``(number, message)`` of an answer to ``:SYSTem:ERRor?`` (``0`` or ``0,"No error"``).

    Raises
    ------
    ReplyError
        The answer does not start with an error number.
    """
    number, _, message = text.strip().partition(",")
    try:
        code = int(number.strip().lstrip("+"))
    except ValueError:
        raise ReplyError(f":SYSTem:ERRor? answered {text.strip()[:60]!r}, not an error "
                         "number") from None
    return code, message.strip().strip('"')


def parse_identity(text: str) -> tuple[str, str, str, str]:
    """``(manufacturer, model, serial, firmware)`` from the answer to ``*IDN?``.

    Raises
    ------
    ReplyError
        Not four comma-separated fields.
    """
    fields = [f.strip() for f in text.strip().split(",")]
    if len(fields) != 4 or not fields[1]:
        raise ReplyError(f"*IDN? answered {text.strip()[:80]!r}, not 'maker,model,serial,"
                         "firmware'")
    return fields[0], fields[1], fields[2], fields[3]
