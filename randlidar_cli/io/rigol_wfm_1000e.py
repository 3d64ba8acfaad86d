"""Rigol DS1000E / DS1000D waveform files (``.wfm``, magic ``A5 A5 00 00``).

Layout (little-endian; the same byte offsets in two descriptions made apart: mabl's
pyRigolWFM ``wfm.py``, from a DS1052E and the ``wfm_view`` notes, and RigolWFM's
``wfm1000e.ksy``, from Rigol's "DS1000E/D WFM structure instruction"):

====== ======================================================================
byte   field
====== ======================================================================
0      magic ``A5 A5 00 00``; bytes 6-15, 17-19 and 24-27 are zero
16     acquisition-mode byte (0 or 1)
20     u32 roll-mode stop index (0 outside roll mode)
28     u32 points of CH1 (of the first channel written: see below)
36     CH1 block, 24 bytes; CH2 block at 60.  In each: +8 f32 probe ratio, +13 u8
       "written" (channel saved), +14 u8 inverted, +16 s32 volts/div in uV,
       +20 s16 vertical position in 1/25 division
84     time block 1 (36 bytes): +16 f32 sample rate (Sa/s), +28 s64 delay (ps)
120    logic-analyser block; bit 0 of byte 120: logic data saved
142    u8 trigger mode (4 = alternate: CH2 then has its own time block 2)
232    u32 points of CH2 (0: as CH1)
236    time block 2, as time block 1
272    f32 logic-analyser sample rate
276    samples: one byte a point, CH1's then CH2's (then logic words, when saved)
====== ======================================================================

Volts (both sources): ``(125 - code) * s / 25 - position * s / 25`` with
``s = volts/div * probe``; kept as uint8 codes with that linear scale.  Time (both
sources): ``t = delay + (i - n / 2) / rate`` for a channel of ``n`` points.

Checked beyond those two: a DS1052E file's CSV made by a third converter that starts
reading at byte 272 shows the four bytes of the f32 logic-analyser rate 1e8 as CH1's
first four samples and CH1's last four codes as CH2's first four (tests/test_rigol_wfm_1000e.py).

Refused in one line, each where the sources disagree or are silent: roll mode (which
samples are valid), inverted channels (the sign), alternate trigger with two different
sample rates, logic-analyser data, CH2 alone with a CH2 point count unlike CH1's, a file
272 or 256 bytes + samples long (the data would start there: a DS1000C by RigolWFM's
detection; at 272, an older DS1000E firmware by pyRigolWFM).

The file does not name its model, so DS1000D files are read as DS1000E files.  With a
probe ratio of 1 that is what every source does.  With another ratio the sources differ:
the E reading (times the probe; both E sources and the DS1052E CSV, a 10x channel) is
used, while both D sources (RigolWFM's "D" model, which divides the probe out, and the
MATLAB DS1102D script, which ignores it) give volts without it, so a DS1000D file saved
with a 10x probe setting and its logic analyser off would, if they are right, read 10
times too large.  Reading such a file logs a warning (``randlidar: warning:`` on the
command line) naming the channel and its ratio.
Read only.
"""

from __future__ import annotations

import logging
import struct
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import (
    VOLT_BOUNDS,
    header_dt,
    header_float,
    header_int,
    header_time,
    read_head,
)
from randlidar_cli.waveform import Capture, Waveform

_log = logging.getLogger(__name__)
NAME = "rigol-wfm-1000e"
EXTENSIONS: tuple[str, ...] = ()  # not written
MAGIC = b"\xa5\xa5\x00\x00"
DATA = 276
_CHANNEL = (36, 60)  # CH1, CH2 blocks
_TIME = (84, 236)  # time blocks 1 and 2
_ALTERNATE = 4


def probe(path: Path) -> bool:
    """True for the DS1000E/D magic with the zero bytes both descriptions expect."""
    try:
        head = read_head(Path(path), 28)
    except OSError:
        return False
    return _looks_right(head)


def _looks_right(head: bytes) -> bool:
    return (len(head) >= 28 and head[:4] == MAGIC and not any(head[6:16])
            and not any(head[17:20]) and not any(head[24:28]))


def read(path: Path, **options) -> Capture:
    """Read CH1 and CH2 (those saved) of a DS1000E/D ``.wfm`` file.

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher and ignored.

    Returns
    -------
    Capture
        ``CH1`` and/or ``CH2``: uint8 codes (memory-mapped) with the linear volts scale.

    Raises
    ------
    FormatError
        A header value out of range, a file size the header does not explain, or one of
        the cases listed in the module docstring.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        head = read_head(path, DATA)
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror})") from exc
    if not _looks_right(head):
        raise FormatError(path, "not a Rigol DS1000E/D .wfm file")
    if len(head) < DATA:
        raise FormatError(path, f"header truncated ({len(head)} of {DATA} bytes)")

    def field(fmt: str, offset: int):
        return struct.unpack_from("<" + fmt, head, offset)[0]

    def flag(offset: int, what: str) -> int:
        return header_int(path, head[offset], what, low=0, high=1)

    header_int(path, head[16], "acquisition-mode byte", low=0, high=1)
    written = [n for n in (1, 2) if flag(_CHANNEL[n - 1] + 13, f"CH{n} saved flag")]
    if not written:
        raise FormatError(path, "no channel is saved")
    roll = header_int(path, field("I", 20), "roll-mode stop index", high=2**32 - 1)
    if roll:
        raise FormatError(path, f"saved in roll mode (stop index {roll}): which samples are "
                                "valid is not documented; save it in normal (YT) mode")
    if flag(120, "logic-analyser flag"):
        raise FormatError(path, "holds logic-analyser data (DS1000D): not read")
    alternate = head[142] == _ALTERNATE  # any byte is a trigger mode; only 4 matters
    points = [header_int(path, field("I", 28), "CH1 point count"),
              header_int(path, field("I", 232), "CH2 point count")]
    if points[1] == 0:
        points[1] = points[0]
    if written == [2] and points[1] != points[0]:
        raise FormatError(path, f"CH2 alone with {points[1]} points but {points[0]} for CH1: "
                                "which count applies is not documented")
    lengths = [points[n - 1] for n in written]
    if 0 in lengths:
        raise FormatError(path, "a saved channel has 0 points")
    expected = DATA + sum(lengths)
    if size in (expected - 4, expected - 20):  # where RigolWFM's detection finds a DS1000C
        raise FormatError(path, f"{size} bytes: samples would start at byte {size - sum(lengths)}"
                                " (a DS1000C file, or an older DS1000E firmware), not read")
    if size != expected:
        raise FormatError(path, f"file has {size} bytes, its header describes {expected} "
                                f"({DATA}-byte header + {' + '.join(map(str, lengths))} samples)")

    rate = header_float(path, field("f", _TIME[0] + 16), "sample rate (Sa/s)", low=0.0)
    dt = header_dt(path, 1.0 / rate if rate > 0 else 0.0, "sample interval")
    if alternate and 2 in written:
        rate2 = header_float(path, field("f", _TIME[1] + 16), "CH2 sample rate", low=0.0)
        if rate2 != rate:
            raise FormatError(path, f"alternate trigger with CH2 at {rate2:g} Sa/s and CH1 at "
                                    f"{rate:g} Sa/s: CH2's sample rate is not documented")
    waveforms = []
    offset = DATA
    for n, count in zip(written, lengths, strict=True):
        block = _CHANNEL[n - 1]
        if flag(block + 14, f"CH{n} inverted flag"):
            raise FormatError(path, f"CH{n} is inverted: its sign convention is not documented")
        ratio = header_float(path, field("f", block + 8), f"CH{n} probe ratio",
                             low=1e-6, high=1e4)
        uv_div = header_int(path, field("i", block + 16), f"CH{n} volts/div (uV)", low=1)
        position = header_int(path, field("h", block + 20), f"CH{n} position",
                              low=-2**15, high=2**15 - 1)
        if ratio != 1.0:
            _log.warning("%s: CH%d volts include its %gx probe ratio, as a DS1000E stores "
                         "them; a DS1000D file may not (the file does not name its model): "
                         "check a level against the scope", path.name, n, ratio)
        step = header_float(path, uv_div * 1e-6 * ratio / 25.0, f"CH{n} volts a code",
                            **VOLT_BOUNDS)
        timing = _TIME[1] if alternate and n == 2 else _TIME[0]
        delay = header_time(path, field("q", timing + 28) * 1e-12, f"CH{n} delay")
        raw = np.memmap(path, dtype=np.uint8, mode="r", offset=offset, shape=(count,))
        offset += count
        waveforms.append(Waveform(
            raw=raw, dt=dt, t0=delay - count * dt / 2, label=f"CH{n}", y_units="V",
            y_increment=-step, y_origin=(125 - position) * step))
    return Capture(path=path, format=NAME, waveforms=tuple(waveforms))
