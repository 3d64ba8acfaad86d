"""Rigol DS1000Z-series waveform files (``.wfm``, magic ``01 FF FF FF``).

Layout (Rigol's "DS1000Z Waveform Storage Structure", as RigolWFM's ``wfm1000z.ksy``
transcribes it; little-endian): a 64-byte file header (model, firmware), then the
waveform header at byte 64 (time base in ps/div, time offset in ps, the enabled-channel
mask at 88, memory depth at 116, sample rate in GS/s at 120, four 28-byte channel blocks
at 124 with volts/div at +8 and offset at +12, the horizontal block's size and offset at
256 and 260), then the horizontal block, then the samples: one byte a point, the
enabled channels interleaved (stride 1, 2 or 4; with 4, byte ``4 - n`` of each group is
channel n; with 2, the lower-numbered enabled channel holds the odd bytes).

Volts follow RigolWFM's DS1000Z conversion, which its author matched against the
scope's own CSV exports: ``volts = (code - 127) * vdiv / 20 + bias - offset``, with the
bias one division, except firmware ``00.04.04.SP3`` with two channels (0.2 division for
a negative offset, none otherwise).  Codes are kept as uint8 (a strided view of a memory
map) with that linear scale.  The first sample is at ``time offset - points * dt / 2``.

DS1000E/D files are :mod:`randlidar_cli.io.rigol_wfm_1000e`; DHO ``.wfm`` files are
recognised and refused by :mod:`randlidar_cli.io.rigol_dho_wfm`.  Read only.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import (
    check_span,
    header_dt,
    header_float,
    header_int,
    header_text,
    header_time,
    read_head,
)
from randlidar_cli.waveform import Capture, Instrument, Waveform

NAME = "rigol-wfm"
EXTENSIONS: tuple[str, ...] = ()  # not written
MAGIC = b"\x01\xff\xff\xff"
_HEAD = 272
_CHANNEL = 28
#: Probe ratio codes (multiplier of the stored volts/div is already applied by the scope).
_UNITS = {0: "W", 1: "A", 2: "V", 3: "U"}


def probe(path: Path) -> bool:
    """True when the file starts with the DS1000Z magic and a 0xD8-byte waveform header."""
    try:
        head = read_head(Path(path), 88)
    except OSError:
        return False
    return head[:4] == MAGIC and head[84:86] == b"\xd8\x00"


def read(path: Path, **options) -> Capture:
    """Read every enabled channel of a DS1000Z ``.wfm`` file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher and ignored.

    Returns
    -------
    Capture
        ``CH1`` … ``CH4`` (the enabled ones): uint8 codes with the linear scale above.

    Raises
    ------
    FormatError
        A header that disagrees with itself or with the file, no channel enabled, an
        inverted channel, non-finite or zero scales.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        head = read_head(path, _HEAD)
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror})") from exc
    if head[:4] != MAGIC or head[84:86] != b"\xd8\x00":
        raise FormatError(path, "not a Rigol DS1000Z .wfm file")
    if len(head) < _HEAD:
        raise FormatError(path, f"header truncated ({len(head)} of {_HEAD} bytes)")

    def field(fmt: str, offset: int):
        return struct.unpack_from("<" + fmt, head, offset)[0]

    model = header_text(path, head[8:28], "model")
    firmware = header_text(path, head[28:48], "firmware version")
    mask = head[88] & 0x0F
    enabled = [n for n in (1, 2, 3, 4) if mask & (1 << (n - 1))]
    if not enabled:
        raise FormatError(path, "no channel is enabled")
    stride = {1: 1, 2: 2, 3: 4, 4: 4}[len(enabled)]
    depth = header_int(path, field("I", 116), "memory depth", low=1)
    if depth % stride:
        raise FormatError(path, f"memory depth {depth} is not a multiple of {stride} "
                                "interleaved channels")
    points = depth // stride
    rate = header_float(path, field("f", 120), "sample rate (GS/s)", low=1e-12, high=1e3)
    dt = header_dt(path, 1.0 / (rate * 1e9), "sample interval")
    offset_s = header_time(path, field("q", 72) * 1e-12, "time offset")
    horizontal = (header_int(path, field("I", 256), "horizontal block size"),
                  header_int(path, field("I", 260), "horizontal block offset"))
    data = horizontal[0] + horizontal[1]
    if data < _HEAD:
        raise FormatError(path, f"samples would start at byte {data}, inside the header")
    check_span(path, size, data, depth, f"samples ({len(enabled)} channel(s) x {points})")
    mm = np.memmap(path, dtype=np.uint8, mode="r", offset=data, shape=(depth,))
    t0 = offset_s - points * dt / 2
    instrument = Instrument(model=model)
    waveforms = []
    for n in enabled:
        block = 124 + (n - 1) * _CHANNEL
        vdiv = header_float(path, field("f", block + 8), f"CH{n} volts/div")
        shift = header_float(path, field("f", block + 12), f"CH{n} offset")
        if vdiv <= 0:
            raise FormatError(path, f"CH{n} volts/div is {vdiv!r}")
        if head[block + 16]:
            raise FormatError(path, f"CH{n} is inverted: its sign convention is not known")
        if firmware == "00.04.04.SP3" and len(enabled) == 2:
            bias = vdiv / 5.0 if shift < 0 else 0.0
        else:
            bias = vdiv
        if stride == 4:
            lane = 4 - n
        elif stride == 2:
            lane = 1 if n == enabled[0] else 0
        else:
            lane = 0
        waveforms.append(Waveform(
            raw=mm[lane::stride], dt=dt, t0=t0, label=f"CH{n}",
            y_units=_UNITS.get(head[block + 17], "V"), y_increment=vdiv / 20.0,
            y_origin=bias - shift - 127.0 * vdiv / 20.0, instrument=instrument))
    return Capture(path=path, format=NAME, waveforms=tuple(waveforms))
