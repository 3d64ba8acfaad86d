"""Helpers shared by the readers: bounded reads and checked sizes."""

from __future__ import annotations

from pathlib import Path

from randlidar_cli.errors import FormatError


def read_head(path: Path, n: int) -> bytes:
    """The first ``n`` bytes of ``path`` (fewer if the file is shorter)."""
    with Path(path).open("rb") as fh:
        return fh.read(n)


def check_span(path: Path, file_size: int, offset: int, length: int, what: str) -> None:
    """Raise :class:`FormatError` unless ``offset + length`` lies inside the file.

    Called before anything is allocated, so a header claiming gigabytes costs nothing.
    """
    if length < 0:
        raise FormatError(path, f"{what} has a negative size ({length} bytes)")
    if offset + length > file_size:
        raise FormatError(path, f"{what} needs bytes {offset}..{offset + length} "
                                f"but the file has {file_size}")
