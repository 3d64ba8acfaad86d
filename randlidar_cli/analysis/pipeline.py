"""Batches on several cores: ``fn`` over items in a few threads, results in order.

The batched ranging of many channels (:func:`~randlidar_cli.analysis.image.range_pairs`)
is, per batch of channels, reading and FFTs (NumPy and pocketfft release the GIL there)
and then each channel's peak analysis (much of it Python, holding the GIL).  Two
batches in two threads overlap one's FFTs with the other's analysis, so a 2-core machine
is kept busy without a second process.  :func:`ordered_map` gives exactly the results
of ``map(fn, items)``, in the same order; only their timing changes.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


def ordered_map(fn: Callable[[T], R], items: Iterable[T], threads: int = 1) -> Iterator[R]:
    """``map(fn, items)`` with up to ``threads`` items in work at once.

    Items are taken from ``items`` (in this thread) only as a thread becomes free, so at
    most ``threads`` of them are held at a time.  An exception of ``fn`` is raised where
    its result would have come (the results before it are yielded first); the items
    after it that were already started finish and are dropped, the others never start.

    Parameters
    ----------
    fn : callable
        One item's work (thread-safe: it must not change shared state).
    items : iterable
    threads : int
        Items in work at once; 1: the plain ``map``, in this thread.

    Yields
    ------
    ``fn(item)`` for each item, in order.
    """
    if threads <= 1:
        yield from map(fn, items)
        return
    pending: deque[Future] = deque()
    with ThreadPoolExecutor(max_workers=threads, thread_name_prefix="randlidar") as pool:
        try:
            for item in items:
                pending.append(pool.submit(fn, item))
                if len(pending) >= threads:
                    yield pending.popleft().result()
            while pending:
                yield pending.popleft().result()
        finally:
            for future in pending:
                future.cancel()
