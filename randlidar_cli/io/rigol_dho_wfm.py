"""Rigol DHO1000 proprietary ``.wfm`` files (magic ``02 00 00 00``): four channels read.

Rigol documents the DHO ``.bin`` export (``rigol-bin``), not this container.  The layout
below is RigolWFM 1.6.0's (``rigol_dho800_1000_wfm.ksy``, reverse-engineered) where it
holds, corrected where it does not, and every value was checked sample for sample on
the one real file here, ``DHO1074.wfm``, against ``DHO1074.bin``, the same acquisition
saved by the scope as ``.bin`` (``tests/test_rigol_dho_wfm.py``).  Little-endian:

* a 24-byte file header (magic, the rest unknown), then metadata blocks, each a 12-byte
  header of six u16 (id, type, full size, packed size, stored length, reserved) and
  ``stored length`` bytes, zlib-compressed when they inflate to ``full size``; a block
  of zeros ends the chain; then zero padding and the sample section;
* blocks id 1..4, type 9: channel n (its name ``CHn`` as u32 length + text after a
  ``$`` at byte 51); int64 at byte 1, the volts/div in nV; int64 at byte 38, the
  vertical centre in 10 nV.  A code step is ``volts/div / 750``; the centre is applied
  as a whole number of codes, truncated toward zero (``C (int)``), so that
  ``volts = float32(code - 32768 - trunc(centre / step)) * float32(step)``: this gives
  the ``.bin``'s float32 volts bit for bit on CH1, CH2 and CH4, and within one float32
  step of the scale (<= 4.8e-7 V, 0.2 % of a code) on CH3.  RigolWFM subtracts the
  centre in volts and is one code off on CH1 and CH4, whose stored centres are not
  whole codes (153.99998 V at 1/150 V a code);
* block id 10, type 5: int64 at byte 22, the time base in fs/div (5 ms/div here), and
  int64 at byte 30, 0 here (taken to be the horizontal offset); block id 282: u32 at
  byte 12, 50 here (taken to be the trigger position in percent);
* the sample section: u64 total codes (4 x points + 64), 8 opaque bytes, u32 at +16
  (500 here: RigolWFM reads it as ticks of 10 ns), u32 points at +24 and again at +28,
  8 bytes, then ``total`` u16 codes to the end of the file, the channels interleaved
  code by code (CH1, CH2, CH3, CH4); the 64 codes after the 4 x points are not in the
  ``.bin`` and are not read.

What one file cannot show is refused in one line (save ``.bin`` instead): the sample
interval is read only when the time base (10 divisions over the points) and the u32
field agree exactly (both 5 us here); the first sample is at ``-points / 2 * dt`` (the
``.bin`` says so) only with the horizontal offset 0 and the trigger position 50 %;
records of other than four channels (which channels they are is not known), DHO800
files (other scale and centre fields) and any section whose sizes disagree with each
other or with the file are refused.  The file names no model or serial number.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import header_dt, header_int, read_head
from randlidar_cli.waveform import Capture, Instrument, Waveform

NAME = "rigol-dho-wfm"
EXTENSIONS: tuple[str, ...] = ()  # not written
MAGIC = b"\x02\x00\x00\x00"
_FILE_HEADER = 24
_BLOCK_HEADER = 12
_SCAN = 1 << 16  # the block region of the known capture is 2.5 kB; padding 12 bytes
_SECTION = 40
_CHANNELS = 4
_EXTRA_CODES = 64
_CODES_PER_DIV = 750
_MID = 32768
_HINT = "save the waveform as .bin on the scope (read as rigol-bin)"


def _chain(head: bytes) -> tuple[dict[tuple[int, int], bytes], int, bool] | None:
    """The blocks ``{(id, type): content}``, the offset after the terminator and whether
    any block was zlib-compressed; ``None`` when the chain is not well formed in ``head``."""
    at, blocks, inflated = _FILE_HEADER, {}, False
    while at + _BLOCK_HEADER <= len(head):
        block_id, kind, full, packed, length, _ = struct.unpack_from("<6H", head, at)
        at += _BLOCK_HEADER
        if length == 0 and packed == 0:
            return blocks, at, inflated
        if packed > length or at + length > len(head):
            return None
        stored = head[at:at + packed]
        content = _inflate(stored, full)
        if content is None:
            if packed != full:
                return None
            content = stored
        inflated |= packed < full
        blocks.setdefault((block_id, kind), content)
        at += length
    return None


def _inflate(data: bytes, full: int) -> bytes | None:
    """``data`` inflated, when it is one zlib stream of exactly ``full`` bytes."""
    try:  # bounded: a mutant cannot inflate to more than its declared size + 1
        z = zlib.decompressobj()
        out = z.decompress(data, full + 1)
    except zlib.error:
        return None
    return out if len(out) == full and z.eof else None


def probe(path: Path) -> bool:
    """True for the DHO magic followed by a well-formed block chain with at least one
    zlib block."""
    try:
        head = read_head(Path(path), _SCAN)
    except OSError:
        return False
    if head[:4] != MAGIC:
        return False
    found = _chain(head)
    return found is not None and found[2]


def _block(path: Path, blocks: dict, key: tuple[int, int], size: int, what: str) -> bytes:
    content = blocks.get(key)
    if content is None or len(content) < size:
        got = "missing" if content is None else f"{len(content)} bytes"
        raise FormatError(path, f"Rigol DHO .wfm: {what} block (id {key[0]}, type {key[1]}) "
                                f"is {got}, expected at least {size} bytes; {_HINT}")
    return content


def _channel(path: Path, content: bytes, n: int) -> tuple[float, int]:
    """``(volts a code, centre in codes)`` of channel ``n`` from its type-9 block."""
    nv_div, centre = struct.unpack_from("<q", content, 1)[0], struct.unpack_from(
        "<q", content, 38)[0]
    length = struct.unpack_from("<I", content, 52)[0]
    name = content[56:56 + length].decode("latin-1") if content[51] == 0x24 else ""
    if name != f"CH{n}":
        raise FormatError(path, f"Rigol DHO .wfm: channel block {n} is named {name[:16]!r}, "
                                f"expected 'CH{n}'; {_HINT}")
    nv_div = header_int(path, nv_div, f"CH{n} volts/div (nV)", low=1, high=10**15)
    # centre / step in exact integers: centre (10 nV) * 750 codes/div / (nV/div / 10)
    codes = abs(centre) * _CODES_PER_DIV * 10 // nv_div
    codes = header_int(path, codes if centre >= 0 else -codes, f"CH{n} vertical centre "
                       "(codes)", low=-2**30, high=2**30)
    return nv_div * 1e-9 / _CODES_PER_DIV, codes


def _section(path: Path, after: int) -> int:
    """The offset of the sample section: the first non-zero byte after the padding
    whose total count fills the file to its end."""
    with path.open("rb") as fh:
        fh.seek(after)
        pad = fh.read(_SCAN)
    start = next((i for i, b in enumerate(pad) if b), None)
    if start is None:
        raise FormatError(path, f"Rigol DHO .wfm: no sample section within {_SCAN} bytes "
                                f"after the metadata; {_HINT}")
    return after + start


def read(path: Path, **options) -> Capture:
    """Read the four channels of a DHO1000 ``.wfm`` (layout and limits: module docstring).

    Parameters
    ----------
    path : Path
        The file.
    **options
        Accepted for the dispatcher and ignored.

    Returns
    -------
    Capture
        ``CH1`` … ``CH4``: float32 volts, ``dt`` in seconds, the trigger at ``t = 0``.

    Raises
    ------
    FormatError
        Anything outside what the verified file shows, or sizes that disagree.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        head = read_head(path, _SCAN)
    except OSError as exc:
        raise FormatError(path, f"cannot be read ({exc.strerror})") from exc
    found = _chain(head) if head[:4] == MAGIC else None
    if found is None:
        raise FormatError(path, "not a Rigol DHO .wfm file (no well-formed block chain)")
    blocks, end, _ = found
    if any((n, 5) in blocks for n in range(1, 5)):
        raise FormatError(path, "Rigol DHO800 .wfm: its scale and centre fields differ from "
                                f"the DHO1000's and no DHO800 file was verified; {_HINT}")
    channels = [_channel(path, _block(path, blocks, (n, 9), 59, f"CH{n}"), n)
                for n in range(1, _CHANNELS + 1)]
    timebase = _block(path, blocks, (10, 5), 38, "time base")
    fs_div, offset_fs = struct.unpack_from("<2q", timebase, 22)
    trigger = _block(path, blocks, (282, 241), 16, "trigger")
    position = struct.unpack_from("<I", trigger, 12)[0]
    if offset_fs != 0 or position != 50:
        raise FormatError(path, f"Rigol DHO .wfm: horizontal offset {offset_fs} fs, trigger "
                                f"position {position} %: only 0 fs at 50 % was verified, so "
                                f"the time of the first sample is not known; {_HINT}")

    at = _section(path, end)
    with path.open("rb") as fh:
        fh.seek(at)
        section = fh.read(_SECTION)
    if len(section) < _SECTION:
        raise FormatError(path, f"Rigol DHO .wfm: sample section header truncated at byte "
                                f"{at}; {_HINT}")
    total = struct.unpack_from("<Q", section, 0)[0]
    ticks, _, points, again = struct.unpack_from("<4I", section, 16)
    if points != again or points == 0 or total != _CHANNELS * points + _EXTRA_CODES:
        raise FormatError(path, f"Rigol DHO .wfm: {total} codes for {points} (and {again}) "
                                f"points a channel: only four channels ({_CHANNELS} x points "
                                f"+ {_EXTRA_CODES} codes) were verified; {_HINT}")
    if at + _SECTION + 2 * total != size:
        raise FormatError(path, f"Rigol DHO .wfm: {total} codes need bytes {at + _SECTION}.."
                                f"{at + _SECTION + 2 * total} but the file has {size}")
    if fs_div <= 0 or ticks * 10**7 * points != fs_div * 10:
        raise FormatError(path, f"Rigol DHO .wfm: time base {fs_div} fs/div over {points} "
                                f"points disagrees with the interval field ({ticks} x 10 ns): "
                                f"the sample interval is not known; {_HINT}")
    dt = header_dt(path, ticks * 10 / 1e9)
    codes = np.memmap(path, dtype="<u2", mode="r", offset=at + _SECTION,
                      shape=(points, _CHANNELS))
    waveforms = []
    for n, (step, centre) in enumerate(channels, start=1):
        shifted = codes[:, n - 1].astype(np.int32) - np.int32(_MID + centre)
        volts = shifted.astype(np.float32) * np.float32(step)  # the scope's own float32
        waveforms.append(Waveform(raw=volts, dt=dt, t0=-(points / 2) * dt, label=f"CH{n}",
                                  y_units="V", instrument=Instrument()))
    del codes
    return Capture(path=path, format=NAME, waveforms=tuple(waveforms))
