"""The one progress display of the command line: a rich bar on stderr, never on stdout.

Analyses report ``progress(done, total)`` (:mod:`randlidar_cli.analysis.progress`);
:func:`progress_bar` turns that into a bar that appears only when a task runs longer
than half a second, on stderr (a pipe on stdout receives clean JSON), and disappears
when the task ends.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager


@contextmanager
def progress_bar(description: str, delay: float = 0.5) -> Iterator[Callable[[int, int], None]]:
    """A ``progress(done, total)`` callback drawing a rich bar on stderr.

    Parameters
    ----------
    description : str
        Text shown left of the bar (e.g. the file and channel).
    delay : float, s
        The bar appears only once the task has run this long (quick runs print nothing).

    Yields
    ------
    callable
        ``progress(done, total)``, for an analysis's ``progress`` argument.
    """
    start = time.monotonic()
    state: dict = {} if could_draw() else {"bar": None}

    def update(done: int, total: int) -> None:
        if "bar" not in state:
            if time.monotonic() - start < delay or done >= total:
                return
            from rich.progress import Progress

            from randlidar_cli.cli.options import stderr_console

            console = stderr_console()  # not a terminal: no bar (rich would end a line)
            state["bar"] = Progress(console=console, transient=True,
                                    disable=not console.is_terminal)
            state["bar"].start()
            state["task"] = state["bar"].add_task(description, total=total)
        if state["bar"] is not None:
            state["bar"].update(state["task"], completed=done, total=total)

    try:
        yield update
    finally:
        if state.get("bar") is not None:
            state["bar"].stop()


def could_draw() -> bool:
    """Whether rich may draw on stderr: a terminal, or one declared by ``FORCE_COLOR``
    or ``TTY_COMPATIBLE=1`` (rich's own rules).  Otherwise rich is not imported at all:
    importing it took 0.13 s of CPU, in the middle of ``image``'s work on both cores."""
    import os
    import sys

    if os.environ.get("TTY_COMPATIBLE") == "0":
        return False
    if os.environ.get("TTY_COMPATIBLE") == "1" or os.environ.get("FORCE_COLOR"):
        return True
    try:
        return sys.stderr is not None and sys.stderr.isatty()
    except (AttributeError, ValueError):   # a closed or replaced stderr
        return False
