"""Batches on several cores: ``fn`` over items in a few threads or processes, in order.

The batched ranging of many channels (:func:`~randlidar_cli.analysis.image.range_pairs`)
is, per batch of channels, reading and FFTs (NumPy and pocketfft release the GIL there)
and then each channel's peak analysis (much of it Python, holding the GIL).

* :func:`ordered_map`: batches in threads.  Two threads overlap one's FFTs with the
  other's analysis, but the GIL passes back and forth at every NumPy call: 300 channels
  x 10 frames took 1.48x less time on 2 threads than on one.
* :func:`forked_map`: batches in forked worker processes (Linux), which share the
  parent's memory maps and imports copy-on-write and send back only their results:
  1.8x on 2 cores for the same work.  Elsewhere (no ``fork``) it is :func:`ordered_map`.

Both give exactly the results of ``map(fn, items)``, in the same order; only their
timing changes.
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



#: The work of each :func:`forked_map` call in progress, by call (what the forked
#: children find in their copy of this module).
_WORK: dict[int, tuple[Callable, list]] = {}


def can_fork() -> bool:
    """Whether :func:`forked_map` runs processes here: a ``fork`` start method, in a
    process that may have children (a Dask worker's process is daemonic: not)."""
    import multiprocessing

    return ("fork" in multiprocessing.get_all_start_methods()
            and not multiprocessing.current_process().daemon)


def forked_map(fn: Callable[[T], R], items: Iterable[T], processes: int = 1
               ) -> Iterator[R]:
    """``map(fn, items)`` on up to ``processes`` forked worker processes.

    The children are forked when the first item is sent, so they hold ``fn`` and the
    items (and every memory map they refer to) as the parent had them; an item's
    index goes to a child and its result comes back pickled.  Results are yielded in
    order; an exception of ``fn`` (pickled back) is raised where its result would have
    come, after the results before it, and the items not yet started are cancelled.
    Warnings raised in a child are raised again in the parent, in order, with their
    category.  The children ignore Ctrl-C (SIGINT): the parent handles it and stops
    them.  A child that dies (killed, out of memory) raises RuntimeError.

    Without ``fork`` (macOS's default is spawn, Windows has none), or for one process
    or one item: :func:`ordered_map`.

    Parameters
    ----------
    fn : callable
        One item's work; its result must be picklable.
    items : iterable
        Taken whole before the children start.
    processes : int
        Children at once.

    Yields
    ------
    ``fn(item)`` for each item, in order.
    """
    import multiprocessing
    import warnings
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures.process import BrokenProcessPool

    items = list(items)
    if processes <= 1 or len(items) < 2 or not can_fork():
        yield from ordered_map(fn, items, processes)
        return
    import gc

    token = id(items)
    _WORK[token] = (fn, items)
    # the children's garbage collector would otherwise walk (and so copy, page by page)
    # every object they inherit
    gc.freeze()
    pool = ProcessPoolExecutor(min(processes, len(items)), initializer=_child_start,
                               mp_context=multiprocessing.get_context("fork"))
    try:
        with warnings.catch_warnings():
            # Python >= 3.12 warns of fork() in a process with threads (a progress bar,
            # a file watcher): the children run only ``fn`` on inherited memory
            warnings.filterwarnings("ignore", category=DeprecationWarning,
                                    message=".*fork.*")
            pending = deque(pool.submit(_child_item, token, i) for i in range(len(items)))
        while pending:
            try:
                value, caught = pending.popleft().result()
            except BrokenProcessPool:
                raise RuntimeError("a worker process died (killed, or out of memory?) "
                                   "while ranging a batch") from None
            for message, category in caught:
                warnings.warn(message, category, stacklevel=2)
            yield value
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        del _WORK[token]
        gc.unfreeze()


def _child_start() -> None:
    """In each forked child: Ctrl-C is the parent's to handle, and glibc's malloc
    thresholds are a long serial run's (:func:`randlidar_cli.campaign.steady_malloc`: a
    fresh child's are the parent's first ones, so its large temporaries came as fresh
    pages, faulted in one by one, batch after batch)."""
    import signal

    from randlidar_cli.campaign import steady_malloc

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    steady_malloc()


def _child_item(token: int, index: int):
    """In a forked child: ``fn(items[index])`` and the warnings it raised."""
    import warnings

    fn, items = _WORK[token]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        value = fn(items[index])
    return value, [(str(w.message), w.category) for w in caught]
