"""Tektronix internal save format (``.isf``): a waveform preamble and a curve block.

Layout (``FORMATS.md``): ``:WFMPre:KEY value;KEY value;…;:CURVe #<n><length><bytes>``, the
response of a ``WFMPre?;CURVe?`` (older TDS) or ``WFMOutpre?;CURVe?`` (DPO/MSO/MDO)
query.  The keywords are those of the programmer manuals' ``WFMOutpre?`` / ``WFMPre?``
descriptions (:data:`KEYWORDS`); as in all SCPI, each may be sent in its short form (the
upper-case part: ``BYT_N``, ``XIN``) or its long form (``BYT_NR``, ``XINCR``), in any
case, and nothing in between.  An item may carry its header path (``:WFMOUTPRE:BYT_NR``,
``WFMP:CH1:WFID``) or not, the items may come in any order, and keywords the reader does
not use (``VSCALE``, ``HDELAY``, ``PT_ORDER``, ...) are skipped; a keyword given twice
with different values is refused.  Volts are ``(code - YOFf) * YMUlt + YZEro``, times
``XZEro + (i - PT_Off) * XINcr``.  Codes stay in a read-only memory map.

A file can hold a second preamble and curve (an envelope of the same channel, ``PT_F
ENV``): the first block is the record; the second is recognised and left unread (say so
in ``--debug``).  Anything else after the curve is damage.  A preamble of values without
keywords (``HEADer OFF``) is not recognised: its order differs between families.
Read only.
"""

from __future__ import annotations

import logging
import re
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

NAME = "tek-isf"
EXTENSIONS: tuple[str, ...] = ()  # not written
_MAX_PREAMBLE = 8192
#: The ``WFMOutpre?`` / ``WFMPre?`` preamble keywords of the Tektronix programmer
#: manuals, written as there: the upper-case part is the SCPI short form.
KEYWORDS = ("BYT_Nr", "BIT_Nr", "ENCdg", "BN_Fmt", "BYT_Or", "WFId", "NR_Pt", "PT_Fmt",
            "PT_ORder", "XUNit", "XINcr", "XZEro", "PT_Off", "YUNit", "YMUlt", "YOFf",
            "YZEro", "NR_FR")
#: Root headers of the preamble and the curve (short and long forms).
_ROOTS = {"WFMP", "WFMPRE", "WFMO", "WFMOUTPRE"}
_CURVE = {"CURV", "CURVE"}


def _short(keyword: str) -> str:
    return "".join(c for c in keyword if not c.islower())


#: Every accepted spelling (upper-cased) -> the manual's keyword.
_ALIASES = {form: k for k in KEYWORDS for form in (_short(k), k.upper())}
_HEADER = re.compile(rb"\s*(:?[A-Za-z][A-Za-z0-9_]*(?::[A-Za-z][A-Za-z0-9_]*)*)")
_VALUE = re.compile(rb'\s+("(?:[^"]|"")*"|[^;\s"]+)')
_SOURCE = re.compile(r"^[A-Z]+[0-9]+$")  # CH1, MATH2, REF3, D15: the record's source
_START = re.compile(rb"\s*:?([A-Za-z][A-Za-z0-9_]*)")
_log = logging.getLogger(__name__)


def _starts_preamble(head: bytes) -> bool:
    """A preamble's first header: a root (``:WFMOUTPRE:``) or a preamble keyword."""
    found = _START.match(head)
    return found is not None and (found.group(1).upper().decode() in _ROOTS
                                  or found.group(1).upper().decode() in _ALIASES)


def probe(path: Path) -> bool:
    """True when the file starts with a ``WFMPre``/``WFMOutpre`` preamble (or one of its
    keywords) and a ``CURVe`` header follows."""
    try:
        head = read_head(Path(path), _MAX_PREAMBLE)
    except OSError:
        return False
    return _starts_preamble(head) and re.search(rb"(?i)(?:^|[;:\s])CURVE?\s+#", head) is not None


def _preamble(path: Path, head: bytes) -> tuple[dict[str, str], int]:
    """The preamble items ``{manual keyword: value}`` (unknown keywords skipped) and the
    offset of the curve's ``#``."""
    fields: dict[str, str] = {}
    at = 0
    while True:
        found = _HEADER.match(head, at)
        if found is None:
            shown = head[at:at + 24].decode("latin-1").strip()
            raise FormatError(path, f"preamble item at byte {at} ({shown!r}) is not "
                                    "'KEY value'")
        parts = found.group(1).decode("latin-1").upper().lstrip(":").split(":")
        key, path_parts = parts[-1], parts[:-1]
        if any(p not in _ROOTS and not _SOURCE.match(p) for p in path_parts):
            raise FormatError(path, f"preamble header {found.group(1).decode('latin-1')!r} "
                                    "is not WFMPre/WFMOutpre[:source]:KEY")
        at = found.end()
        if key in _CURVE:
            hash_at = at + len(head[at:]) - len(head[at:].lstrip())
            if hash_at == at or head[hash_at:hash_at + 1] != b"#":
                raise FormatError(path, "the curve has no '#<n><length>' block header")
            return fields, hash_at
        value = _VALUE.match(head, at)
        if value is None:
            raise FormatError(path, f"preamble item {key!r} has no value")
        at = value.end()
        text = value.group(1).decode("latin-1")
        if text.startswith('"'):
            text = text[1:-1].replace('""', '"')
        keyword = _ALIASES.get(key)
        if keyword is not None:
            if keyword in fields and fields[keyword] != text:
                raise FormatError(path, f"preamble gives {keyword} twice ({fields[keyword]!r}"
                                        f", {text[:40]!r})")
            fields[keyword] = text
        rest = head[at:at + 64].lstrip()
        if rest.startswith(b";"):
            at = head.index(b";", at) + 1
        elif not rest.startswith(b":"):
            if at >= len(head) - 1:
                raise FormatError(path, f"no curve within the first {_MAX_PREAMBLE} bytes")
            raise FormatError(path, f"preamble item {key!r} is not followed by ';'")


def read(path: Path, **options) -> Capture:
    """Read the first record of a ``.isf`` file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher and ignored.

    Returns
    -------
    Capture
        One record of int8/int16 (or unsigned) codes with ``y_increment = YMULT`` and
        ``y_origin = YZERO - YOFF * YMULT``.

    Raises
    ------
    FormatError
        Missing or invalid preamble values, ASCII encoding, an envelope as the first
        block, a curve length that disagrees with the points, or a truncated curve.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        head = read_head(path, _MAX_PREAMBLE)
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror})") from exc
    if not _starts_preamble(head):
        raise FormatError(path, "not a Tektronix .isf file (no WFMPre/WFMOutpre preamble)")
    fields, block = _preamble(path, head)
    if block + 2 > len(head) or not head[block + 1:block + 2].isdigit() \
            or head[block + 1] == ord("0"):
        raise FormatError(path, "the curve has no '#<n><length>' block header")
    digits = head[block + 1] - ord("0")
    length_text = head[block + 2:block + 2 + digits]
    if len(length_text) != digits or not length_text.isdigit():
        raise FormatError(path, f"curve block length {length_text!r} is not {digits} digits")
    nbytes = int(length_text)
    start = block + 2 + digits

    def need(key: str) -> str:
        if key not in fields:
            raise FormatError(path, f"preamble has no {key}")
        return fields[key]

    if need("ENCdg").upper() not in ("BIN", "BINARY"):
        raise FormatError(path, f"encoding {fields['ENCdg']!r} is not supported (only BIN)")
    if fields.get("PT_Fmt", "Y").upper() not in ("Y",):
        raise FormatError(path, f"point format {fields['PT_Fmt']!r} is not supported (only Y)")
    width = header_int(path, need("BYT_Nr"), "BYT_Nr", low=1, high=2)
    signed = {"RI": True, "RP": False}.get(need("BN_Fmt").upper())
    order = {"MSB": ">", "LSB": "<"}.get(need("BYT_Or").upper())
    if signed is None or order is None:
        raise FormatError(path, f"binary format {fields['BN_Fmt']!r} / byte order "
                                f"{fields['BYT_Or']!r} not understood (RI/RP, MSB/LSB)")
    if fields.get("XUNit", "s") != "s":
        raise FormatError(path, f"x unit {fields['XUNit']!r} is not seconds (only time "
                                "records are read)")
    points = header_int(path, fields.get("NR_Pt", nbytes // width), "NR_Pt", low=1,
                        high=2**40)
    if nbytes != points * width:
        raise FormatError(path, f"curve block is {nbytes} bytes but {points} points x "
                                f"{width} bytes = {points * width}")
    check_span(path, size, start, nbytes, f"curve ({points} points)")
    _check_after(path, start + nbytes, size)
    ymult = header_float(path, need("YMUlt"), "YMUlt", **VOLT_BOUNDS)
    if ymult == 0:
        raise FormatError(path, "YMUlt is 0")
    yoff = header_float(path, need("YOFf"), "YOFf", **VOLT_BOUNDS)
    yzero = header_float(path, fields.get("YZEro", "0"), "YZEro", **VOLT_BOUNDS)
    dt = header_dt(path, need("XINcr"), "XINcr")
    pt_off = header_float(path, fields.get("PT_Off", "0"), "PT_Off", low=-2**40, high=2**40)
    t0 = header_time(path, header_float(path, need("XZEro"), "XZEro") - pt_off * dt,
                     "time of the first sample")
    origin = header_float(path, yzero - yoff * ymult, "YZEro - YOFf * YMUlt", **VOLT_BOUNDS)
    dtype = np.dtype(f"{order}{'i' if signed else 'u'}{width}")
    raw = np.memmap(path, dtype=dtype, mode="r", offset=start, shape=(points,))
    wfid = header_text(path, fields.get("WFId", ""), "WFId", max_length=1024)
    label = wfid.split(",", 1)[0].strip() or "Waveform 1"
    try:
        return Capture(path=path, format=NAME, waveforms=(Waveform(
            raw=raw, dt=dt, t0=t0, label=label,
            y_units=header_text(path, fields.get("YUNit", "V"), "YUNit"),
            y_increment=ymult, y_origin=origin),))
    except ValueError as exc:
        raise FormatError(path, str(exc)) from exc


def _check_after(path: Path, end: int, size: int) -> None:
    """What follows the curve: nothing, a line end, or a second preamble (an envelope)."""
    with path.open("rb") as fh:
        fh.seek(end)
        rest = fh.read(64)
    if not rest.strip(b"\r\n"):
        return
    if _starts_preamble(rest):
        _log.debug("%s: a second preamble and curve follow the first (%d bytes, an "
                   "envelope): only the first record is read", path.name, size - end)
        return
    raise FormatError(path, f"{size - end} unexpected bytes after the curve "
                            f"(starting {rest[:8]!r})")
