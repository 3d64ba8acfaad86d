"""Tektronix internal save format (``.isf``): a ``WFMPRE`` text preamble and a curve block.

Layout (``FORMATS.md``): ``:WFMP[RE]:KEY value;KEY value;…:CURV #<n><length><bytes>``.
Keys may be short (``BYT_N``, ``BN_F``, ``BYT_O``, ``XIN``, ``XZE``, ``PT_O``, ``YMU``,
``YOF``, ``YZE``) or long (``BYT_NR``, ``BN_FMT``, ``BYT_OR``, ``XINCR``, ``XZERO``, …) and
may carry a source prefix (``CH1:WFID``).  Volts are ``(code - YOFF) * YMULT + YZERO``,
times ``XZERO + (i - PT_OFF) * XINCR``.  Codes stay in a read-only memory map.

A file can hold a second preamble and curve (an envelope of the same channel, ``PT_F
ENV``): the first block is the record; the second is recognised and left unread (say so
in ``--debug``).  Anything else after the curve is damage.  Read only.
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
_MAGIC = (b":WFMP", b"WFMP")
_MAX_PREAMBLE = 8192
_LONG = {"BYT_NR": "BYT_N", "BIT_NR": "BIT_N", "ENCDG": "ENC", "BN_FMT": "BN_F",
         "BYT_OR": "BYT_O", "WFID": "WFI", "NR_PT": "NR_P", "PT_FMT": "PT_F", "XUNIT": "XUN",
         "XINCR": "XIN", "XZERO": "XZE", "PT_OFF": "PT_O", "YUNIT": "YUN", "YMULT": "YMU",
         "YOFF": "YOF", "YZERO": "YZE"}
_KEY = re.compile(r"^[A-Z][A-Z0-9_]*$")
_log = logging.getLogger(__name__)


def probe(path: Path) -> bool:
    """True when the file starts with a ``:WFMP``/``:WFMPRE`` preamble that has a curve."""
    try:
        head = read_head(Path(path), _MAX_PREAMBLE)
    except OSError:
        return False
    return head.startswith(_MAGIC) and b":CURV" in head


def _preamble(path: Path, text: str) -> dict[str, str]:
    """``KEY value`` items split at ``;``, keys upper-case, short, without prefixes."""
    fields: dict[str, str] = {}
    for item in text.split(";"):
        key, _, value = item.strip().partition(" ")
        if not key:
            continue
        key = key.upper().rsplit(":", 1)[-1]  # ":WFMPRE:BYT_NR", "CH1:WFID" -> last part
        if not _KEY.match(key):
            raise FormatError(path, f"preamble item {item.strip()[:40]!r} is not 'KEY value'")
        fields[_LONG.get(key, key)] = value.strip().strip('"')
    return fields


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
    curve = head.find(b":CURV")
    if not head.startswith(_MAGIC) or curve < 0:
        raise FormatError(path, "not a Tektronix .isf file (no :WFMPRE preamble and :CURVE)")
    block = head.find(b"#", curve)
    if block < 0 or block + 2 > len(head) or not head[block + 1:block + 2].isdigit() \
            or head[block + 1] == ord("0"):
        raise FormatError(path, "the curve has no '#<n><length>' block header")
    digits = head[block + 1] - ord("0")
    length_text = head[block + 2:block + 2 + digits]
    if len(length_text) != digits or not length_text.isdigit():
        raise FormatError(path, f"curve block length {length_text!r} is not {digits} digits")
    nbytes = int(length_text)
    start = block + 2 + digits
    fields = _preamble(path, head[:curve].decode("latin-1"))

    def need(key: str) -> str:
        if key not in fields:
            raise FormatError(path, f"preamble has no {key}")
        return fields[key]

    if need("ENC").upper() not in ("BIN", "BINARY"):
        raise FormatError(path, f"encoding {fields['ENC']!r} is not supported (only BIN)")
    if fields.get("PT_F", "Y").upper() not in ("Y",):
        raise FormatError(path, f"point format {fields['PT_F']!r} is not supported (only Y)")
    width = header_int(path, need("BYT_N"), "BYT_N", low=1, high=2)
    signed = {"RI": True, "RP": False}.get(need("BN_F").upper())
    order = {"MSB": ">", "LSB": "<"}.get(need("BYT_O").upper())
    if signed is None or order is None:
        raise FormatError(path, f"binary format {fields['BN_F']!r} / byte order "
                                f"{fields['BYT_O']!r} not understood (RI/RP, MSB/LSB)")
    points = header_int(path, fields.get("NR_P", nbytes // width), "NR_P", low=1,
                        high=2**40)
    if nbytes != points * width:
        raise FormatError(path, f"curve block is {nbytes} bytes but {points} points x "
                                f"{width} bytes = {points * width}")
    check_span(path, size, start, nbytes, f"curve ({points} points)")
    _check_after(path, start + nbytes, size)
    ymult = header_float(path, need("YMU"), "YMULT", **VOLT_BOUNDS)
    if ymult == 0:
        raise FormatError(path, "YMULT is 0")
    yoff = header_float(path, need("YOF"), "YOFF", **VOLT_BOUNDS)
    yzero = header_float(path, fields.get("YZE", "0"), "YZERO", **VOLT_BOUNDS)
    dt = header_dt(path, need("XIN"), "XINCR")
    pt_off = header_float(path, fields.get("PT_O", "0"), "PT_OFF", low=-2**40, high=2**40)
    t0 = header_time(path, header_float(path, need("XZE"), "XZERO") - pt_off * dt,
                     "time of the first sample")
    origin = header_float(path, yzero - yoff * ymult, "YZERO - YOFF * YMULT", **VOLT_BOUNDS)
    dtype = np.dtype(f"{order}{'i' if signed else 'u'}{width}")
    raw = np.memmap(path, dtype=dtype, mode="r", offset=start, shape=(points,))
    wfid = header_text(path, fields.get("WFI", ""), "WFID", max_length=1024)
    label = wfid.split(",", 1)[0].strip() or "Waveform 1"
    try:
        return Capture(path=path, format=NAME, waveforms=(Waveform(
            raw=raw, dt=dt, t0=t0, label=label,
            y_units=header_text(path, fields.get("YUN", "V"), "YUNIT"),
            y_increment=ymult, y_origin=origin),))
    except ValueError as exc:
        raise FormatError(path, str(exc)) from exc


def _check_after(path: Path, end: int, size: int) -> None:
    """What follows the curve: nothing, a line end, or a second preamble (an envelope)."""
    with path.open("rb") as fh:
        fh.seek(end)
        rest = fh.read(16)
    if not rest.strip(b"\r\n"):
        return
    if rest.startswith(_MAGIC):
        _log.debug("%s: a second preamble and curve follow the first (%d bytes, an "
                   "envelope): only the first record is read", path.name, size - end)
        return
    raise FormatError(path, f"{size - end} unexpected bytes after the curve "
                            f"(starting {rest[:8]!r})")
