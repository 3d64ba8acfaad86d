"""Run one per-capture function over many inputs: in this process, or on a Dask cluster.

A campaign is a list of *items* (usually a capture path, or a tuple of paths) and a
function ``func(item, progress)`` that reads its inputs by path, analyses them and returns
a small result (summaries and curves, never the samples).  :func:`run` calls it on every
item and yields one :class:`Outcome` per item **in input order**:

* serially (the default): in this process, one item after the other; nothing of Dask is
  imported;
* ``workers=N``: on a local ``dask.distributed`` cluster of ``N`` worker processes (one
  thread each), started for the run and stopped after it;
* ``scheduler="tcp://host:8786"``: on an existing cluster (``dask scheduler`` and
  ``dask worker``, or ``dask-jobqueue``), which must see the same files.

Workers read the files themselves; only what ``func`` returns travels back.  An item that
fails becomes an outcome carrying its one-line error (the others go on).  Interrupting the
iteration (Ctrl-C) cancels the tasks not yet done.  Relative paths mean relative to the
client's working directory on every worker (see :func:`local_path`).

Example (a notebook)::

    from randlidar_cli import campaign

    def peak(path, progress):
        ...  # read the capture at path, return a small result

    for outcome in campaign.run(peak, paths, workers=4):
        print(outcome.item, outcome.error or outcome.value)
"""

from __future__ import annotations

import contextvars
import functools
import logging
import os
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from randlidar_cli.errors import RandlidarError, one_line, record_warnings

#: What to ``pip install`` for the cluster options.
EXTRA = "pip install 'randlidar[cluster]'"

#: The working directory relative paths mean, while a task runs (unset: the process's own).
_BASE: contextvars.ContextVar[str | None] = contextvars.ContextVar("campaign_base",
                                                                 default=None)


class ClusterError(RandlidarError):
    """The cluster cannot be used (the scheduler cannot be reached): exit status 1."""

    exit_code = 1


class ClusterUsageError(ClusterError):
    """The cluster options cannot be used as given (Dask not installed, both given): exit 2."""

    exit_code = 2


class MissingExtra(ClusterUsageError):
    """``dask.distributed`` is not installed (the ``cluster`` extra)."""


@dataclass(frozen=True)
class Outcome:
    """What one item gave: its value, or the one-line message of its error.

    Attributes
    ----------
    item : object
        The input item, as given to :func:`run`.
    value : object
        What the function returned (``None`` when it failed).
    error : str or None
        One-line error message (file and channel named by the function's own errors).
    exit_code : int
        The exit status the error asks for (1 for data, 2 for a wrong path; 0 when ok).
    warnings : tuple of str
        The :class:`~randlidar_cli.errors.RecordWarning` messages the item gave (an option
        beyond what its record holds, and what was used instead), wherever it ran.
    """

    item: Any
    value: Any = None
    error: str | None = None
    exit_code: int = 0
    warnings: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """True when the item was analysed."""
        return self.error is None


def local_path(path: str | Path) -> Path:
    """``path`` as the running task should open it (relative to the client's directory)."""
    base = _BASE.get()
    path = Path(path)
    return path if base is None or path.is_absolute() else Path(base) / path


def on_worker() -> bool:
    """True while a task runs on a Dask worker (as opposed to the client's own process)."""
    return _BASE.get() is not None


def dask_available() -> bool:
    """True when ``dask.distributed`` can be imported (checked without importing it)."""
    import importlib.util

    return importlib.util.find_spec("distributed") is not None


def run(func: Callable[[Any, Callable[[int, int], None]], Any], items: Iterable, *,
        workers: int | None = None, scheduler: str | None = None,
        progress: Callable[[float, int], None] | None = None,
        debug: bool = False) -> Iterator[Outcome]:
    """Call ``func(item, progress)`` on every item; yield the outcomes in input order.

    Parameters
    ----------
    func : callable
        ``func(item, progress) -> value``: a pure per-item function (it may raise
        :class:`~randlidar_cli.errors.RandlidarError` for bad input).  It is pickled to
        the workers (cloudpickle): a module-level function or a ``functools.partial`` of
        one.  ``progress(done, total)`` reports progress within the item (serial runs).
    items : iterable
        The inputs, picklable (paths, tuples of paths, small parameters).
    workers : int, optional
        Run on a local Dask cluster of this many processes.
    scheduler : str, optional
        Run on the Dask cluster of this scheduler (``tcp://host:port``).
    progress : callable, optional
        ``progress(done, total)`` over the whole campaign, ``done`` in items (fractional
        while a serial item reports its own progress).
    debug : bool
        Serial: let exceptions through (with their traceback).  On a cluster: the
        error message carries the worker's traceback.

    Yields
    ------
    Outcome
        One per item, in the order of ``items``.

    Raises
    ------
    MissingExtra
        ``workers`` or ``scheduler`` given without ``dask.distributed`` installed.
    ClusterError
        The scheduler cannot be reached (timeout: Dask's ``distributed.comm.timeouts.connect``,
        e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``).
    """
    items = list(items)
    report = progress or (lambda done, total: None)
    if workers is None and scheduler is None:
        yield from _serial(func, items, report, debug)
        return
    with client_for(workers, scheduler) as client:
        yield from _distributed(client, func, items, report, debug)


def _serial(func, items: Sequence, report, debug: bool) -> Iterator[Outcome]:
    total = len(items)
    report(0, total)
    for i, item in enumerate(items):
        def within(done: int, of: int, i: int = i) -> None:
            report(i + (done / of if of else 0.0), total)

        said: list[str] = []
        try:
            with record_warnings(said):
                value = func(item, within)
        except Exception as exc:
            if debug:
                raise
            yield Outcome(item, error=one_line(exc), exit_code=exit_code(exc),
                          warnings=tuple(said))
        else:
            yield Outcome(item, value, warnings=tuple(said))
        report(i + 1, total)


@contextmanager
def client_for(workers: int | None, scheduler: str | None):
    """A ``dask.distributed.Client``: of a new local cluster, or of ``scheduler``.

    Raises
    ------
    MissingExtra, ClusterError
        See :func:`run`.
    """
    if workers is not None and scheduler is not None:
        raise ClusterUsageError("give workers= or scheduler=, not both")
    if workers is not None and workers < 1:
        raise ClusterUsageError(f"workers={workers}: give at least 1")
    try:
        from distributed import Client, LocalCluster
    except ImportError:
        raise MissingExtra(f"workers= and scheduler= need Dask: {EXTRA}") from None
    logging.getLogger("distributed").setLevel(logging.ERROR)
    if scheduler is not None:
        try:
            client = Client(scheduler, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"scheduler={scheduler}: cannot reach the Dask scheduler "
                               f"({_short(exc)})") from None
        with client:
            yield client
        return
    interrupted = []
    with _deferred_interrupt(interrupted):  # a half-started cluster cannot be stopped
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                               dashboard_address=":0", silence_logs=logging.ERROR)
    with cluster, Client(cluster, set_as_default=False) as client:
        if interrupted:
            raise KeyboardInterrupt
        yield client


@contextmanager
def _deferred_interrupt(received: list):
    """Hold Ctrl-C (SIGINT) back while the block runs; ``received`` tells if one came."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, lambda signum, frame: received.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _short(exc: BaseException) -> str:
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 160 else text[:157] + "..."


def _distributed(client, func, items: Sequence, report, debug: bool) -> Iterator[Outcome]:
    from distributed import as_completed

    total = len(items)
    report(0, total)
    task = functools.partial(_attempt, func, base=os.getcwd(), debug=debug)
    futures = client.map(task, items, pure=False)
    position = {f.key: i for i, f in enumerate(futures)}
    ready: dict[int, tuple[bool, Any, int]] = {}
    following, done = 0, 0
    try:
        for future in as_completed(futures, loop=client.loop):
            i = position[future.key]
            try:
                ready[i] = future.result()
            except Exception as exc:  # the worker died (memory) or the task was lost
                ready[i] = (False, f"worker failed on it: {type(exc).__name__}: "
                                   f"{_short(exc)}", 1, ())
            future.release()
            done += 1
            report(done, total)
            while following in ready:
                ok, value, code, said = ready.pop(following)
                yield Outcome(items[following], value if ok else None,
                              None if ok else value, code, said)
                following += 1
    finally:
        if following < total:  # interrupted: nothing more will be asked for
            client.cancel(futures)


_WORKER_PREPARED = False

#: glibc ``mallopt`` parameters (``<malloc.h>``) and the values a worker runs with: the
#: steady state glibc's own dynamic thresholds reach in a serial run (the largest mmap
#: threshold, 32 MiB on 64-bit; trim at twice that).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
WORKER_MMAP_THRESHOLD = 32 << 20
WORKER_TRIM_THRESHOLD = 64 << 20


def prepare_worker() -> None:
    """Make a worker process run our tasks as fast as the serial process does (once).

    * One BLAS/OpenMP thread per worker thread (threadpoolctl): the workers share the
      machine's cores, more threads only oversubscribe them.
    * glibc's malloc thresholds back to a serial run's: Dask's nanny starts every worker
      with ``MALLOC_TRIM_THRESHOLD_=65536`` (``distributed.nanny.pre-spawn-environ``),
      which also freezes the mmap threshold at 128 KiB, so every temporary array of a
      window (a few hundred KiB) is a fresh ``mmap`` whose pages fault in one by one:
      measured on a 4-channel 20 us capture, 124,000 page faults and +45 % CPU a task
      (0.37 s against 0.25 s).  A worker started by ``dask worker`` gets the same.
      Nothing is done where ``mallopt`` does not exist (not glibc).
    """
    global _WORKER_PREPARED
    if _WORKER_PREPARED:
        return
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)
    steady_malloc()
    _WORKER_PREPARED = True


def steady_malloc() -> None:
    """glibc's malloc thresholds at a long serial run's (:data:`WORKER_MMAP_THRESHOLD`,
    :data:`WORKER_TRIM_THRESHOLD`): large temporaries reuse the heap's pages instead of
    coming as fresh ones, faulted in page by page.  Nothing where ``mallopt`` does not
    exist (not glibc)."""
    try:
        import ctypes

        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):
        return
    mallopt(_M_MMAP_THRESHOLD, WORKER_MMAP_THRESHOLD)
    mallopt(_M_TRIM_THRESHOLD, WORKER_TRIM_THRESHOLD)


def _attempt(func, item, *, base: str, debug: bool) -> tuple[bool, Any, int, tuple]:
    """Run one item on a worker: ``(True, value, 0, warnings)`` or ``(False, one-line
    error, exit status, warnings)``.

    Errors travel as text (exceptions with custom constructors do not always unpickle),
    and so do the item's record warnings (the client prints them).
    """
    prepare_worker()
    token = _BASE.set(base)
    said: list[str] = []
    try:
        with record_warnings(said):
            value = func(item, _silent)
        return True, value, 0, tuple(said)
    except Exception as exc:
        message = one_line(exc)
        if debug:
            message += "\n" + "".join(traceback.format_exception(exc))
        return False, message, exit_code(exc), tuple(said)
    finally:
        _BASE.reset(token)


def exit_code(exc: BaseException) -> int:
    """The exit status an error asks for: its ``exit_code`` for ours, else 1."""
    return int(getattr(exc, "exit_code", 1)) if isinstance(exc, RandlidarError) else 1


def _silent(done: int, total: int) -> None:
    """Progress within a task on a worker is not shown."""
