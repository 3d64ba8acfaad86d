"""Progress reporting for long analyses, without knowing how it is shown.

An analysis that streams over a capture accepts an optional ``progress`` callable and
calls it as ``progress(done, total)`` (same unit for both, e.g. samples) after each block.
The command line turns it into a rich progress bar on stderr; tests and library users
pass nothing.  Example::

    def report(done: int, total: int) -> None:
        print(f"{done / total:.0%}")

    averaged_spectrum(waveform, rbw=1e6, progress=report)
"""

from __future__ import annotations

from typing import Protocol


class Progress(Protocol):
    """Anything callable as ``progress(done, total)``."""

    def __call__(self, done: int, total: int) -> None:  # pragma: no cover - protocol
        ...


def report(progress: Progress | None, done: int, total: int) -> None:
    """Call ``progress(done, total)`` when a callback was given."""
    if progress is not None:
        progress(done, total)
