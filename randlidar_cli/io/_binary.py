"""Helpers shared by the format modules: bounded reads, checked sizes and the
single-record writers' check."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from randlidar_cli.errors import FormatError
from randlidar_cli.waveform import Waveform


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


def single_record(waveforms: Sequence[Waveform], path: Path, kind: str) -> Waveform:
    """The one record a single-waveform format (CSV, ``.npy``) can store.

    Parameters
    ----------
    waveforms : sequence of Waveform
        The records to be written.
    path : Path
        The output file, for messages.
    kind : str
        The format's name in messages (``"CSV"``, ``".npy"``).

    Raises
    ------
    FormatError
        More than one record (choose one with ``--channel``), or a peak-detect record.
    """
    if len(waveforms) != 1:
        raise FormatError(path, f"a {kind} file holds one waveform, got {len(waveforms)}: "
                                "choose one with --channel")
    w = waveforms[0]
    if w.minimum is not None:
        raise FormatError(path, f"peak-detect (min/max) records cannot be stored in {kind}")
    return w
