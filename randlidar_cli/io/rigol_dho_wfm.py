"""Rigol DHO800 / DHO1000 proprietary ``.wfm`` files: recognised, not read.

Rigol documents the DHO ``.bin`` export (read as ``rigol-bin``), not this container.
The only public description, RigolWFM 1.6.0's ``rigol_dho800_1000_wfm.ksy`` and
``dho.py``, is reverse-engineered from four captures (DHO1074, DHO824): a 24-byte file
header (magic ``02 00 00 00``, the rest unknown), then metadata blocks (a 12-byte header
of six u16: id, type, decompressed size, compressed size, content length, reserved; the
content zlib-compressed when the compressed size is smaller), a terminator block, zero
padding, and the samples, whose start "cannot be determined statically": it is found by
scanning for the first non-zero byte.  The sample interval is a tick count times a
per-family clock period chosen from the model name (0.8 ns DHO800, 10 ns DHO1000), the
volts scale an integer divided by 7.5e11, and the time origin is not stored (a centred
trigger is assumed).  A reader built on that would give wrong numbers without saying so
for any file those four captures do not cover (a sample whose first byte is zero, another
trigger position, another model), so :func:`read` refuses in one line and names the
format that is documented and verified here instead: the scope's ``.bin`` export.

:func:`probe` needs the magic and a chain of well-formed block headers, ending in the
terminator, with at least one block that inflates to its declared size.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

from randlidar_cli.errors import FormatError
from randlidar_cli.io._binary import read_head
from randlidar_cli.waveform import Capture

NAME = "rigol-dho-wfm"
FORMAT_NAMES: tuple[str, ...] = ()  # never read: no capture has this format
EXTENSIONS: tuple[str, ...] = ()
MAGIC = b"\x02\x00\x00\x00"
_FILE_HEADER = 24
_BLOCK_HEADER = 12
_SCAN = 1 << 16  # the block region of the known captures is a few kilobytes


def probe(path: Path) -> bool:
    """True for the DHO magic followed by the metadata-block chain RigolWFM describes."""
    try:
        head = read_head(Path(path), _SCAN)
    except OSError:
        return False
    if head[:4] != MAGIC:
        return False
    at, inflated = _FILE_HEADER, False
    while at + _BLOCK_HEADER <= len(head):
        _, _, full, packed, length, _ = struct.unpack_from("<6H", head, at)
        at += _BLOCK_HEADER
        if length == 0 and packed == 0:
            return inflated
        if packed > length or at + length > len(head):
            return False
        if 0 < packed < full:
            try:  # bounded: a mutant cannot inflate to more than its declared size + 1
                out = zlib.decompressobj().decompress(head[at:at + packed], full + 1)
            except zlib.error:
                return False
            inflated |= len(out) == full
        at += length
    return False


def read(path: Path, **options) -> Capture:
    """Refuse: the layout is known only from four captures (see the module docstring)."""
    raise FormatError(Path(path), "Rigol DHO .wfm: its layout is only partly known "
                                  "(reverse-engineered from four captures; the sample start "
                                  "and interval are guessed), so it is not read: save the "
                                  "waveform as .bin on the scope (read as rigol-bin)")
