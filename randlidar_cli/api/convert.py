"""``rl.convert``: a capture's records written in another format, read back and compared."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from randlidar_cli.waveform import Capture


def check_target(target: str | Path, *, force: bool = False) -> None:
    """Refuse, before anything is read, a target no format writes or that exists.

    Raises
    ------
    randlidar_cli.errors.FormatError
        An extension no writer knows, or an existing file without ``force``.
    """
    from randlidar_cli import io
    from randlidar_cli.errors import FormatError

    io.writer_for(target)
    if Path(target).exists() and not force:
        raise FormatError(target, "exists already (use force=True to replace it)")


def convert(capture: Capture, target: str | Path, *, channels: Sequence[str] = (),
            force: bool = False) -> tuple[list, list[str]]:
    """Write the capture's records (``channels``, default all) to ``target`` in the format
    its extension names (:func:`randlidar_cli.io.write`: atomically, read back and
    compared first).

    Returns
    -------
    tuple
        ``(the records written, notes)``: a note for each value the format has no field
        for (the CSV's label, the ``.bin`` bandwidth).
    """
    from randlidar_cli import io

    check_target(target, force=force)
    waveforms = [capture.get(c) for c in channels] if channels else list(capture.waveforms)
    notes: list[str] = []
    io.write(waveforms, target, force=force, notes=notes)
    return waveforms, notes
