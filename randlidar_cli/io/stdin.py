"""``-`` as a capture: standard input spooled to a temporary file, read by content.

Readers memory-map or seek, which a pipe cannot do, so the bytes of standard input are
copied (block by block) to an unnamed-once-read temporary file, whose format is chosen
by content like any other file.  The temporary file is removed as soon as the capture
is read (its memory maps stay valid on POSIX); nothing is left behind.  Standard input
can be read once: the capture and its SHA-256 are kept for the rest of the process, so
a command that reads ``-`` twice (``--pair`` from one file) gets the same records.
"""

from __future__ import annotations

import hashlib
import os
import sys
import tempfile
from dataclasses import replace
from pathlib import Path

from randlidar_cli.errors import FormatError, PathError
from randlidar_cli.waveform import Capture

#: The name standard input goes by in messages and results.
NAME = "-"
_cache: dict[str, object] = {}


def is_stdin(path: str | Path) -> bool:
    """True for ``-``, and for ``/dev/stdin`` when standard input is a pipe (a pipe has no
    size and cannot be mapped: ``cat f | randlidar info /dev/stdin`` said "file is empty")."""
    import stat

    text = str(path)
    if text == NAME:
        return True
    if text in ("/dev/stdin", "/dev/fd/0", "/proc/self/fd/0"):
        try:
            return not stat.S_ISREG(os.fstat(0).st_mode)
        except OSError:
            return False
    return False


def read(probe, **options) -> Capture:
    """The capture on standard input (``probe(path)`` picks the format module)."""
    if "capture" in _cache:
        return _cache["capture"]
    stream = sys.stdin.buffer
    if stream.isatty():
        raise PathError(NAME, "standard input is a terminal, not a capture (pipe a file in)")
    digest = hashlib.sha256()
    fd, name = tempfile.mkstemp(prefix="randlidar-stdin-")
    tmp = Path(name)
    try:
        with os.fdopen(fd, "wb") as fh:
            while chunk := stream.read(1 << 22):
                digest.update(chunk)
                fh.write(chunk)
        try:
            module = probe(tmp)
            if options.get("dt") is not None and module.NAME != "npy":
                raise FormatError(NAME, f"dt= applies only to .npy files; this "
                                        f"{module.NAME} capture states its own sample interval")
            capture = module.read(tmp, **options)
        except FormatError as exc:  # name standard input, not the temporary file
            raise FormatError("standard input", exc.reason) from None
    finally:
        tmp.unlink(missing_ok=True)
    capture = replace(capture, path=Path(NAME), waveforms=tuple(
        replace(w, source=Path(NAME)) for w in capture.waveforms))
    _cache.update(capture=capture, sha256=digest.hexdigest())
    return capture


def sha256() -> str | None:
    """SHA-256 of what was read from standard input, ``None`` before it is read."""
    return _cache.get("sha256")
