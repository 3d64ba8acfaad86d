"""``analysis.pipeline``: ``ordered_map`` (threads) and ``forked_map`` (processes) give
the results of ``map``, in order, errors in place."""

from __future__ import annotations

import threading
import time

import pytest

from randlidar_cli.analysis.pipeline import can_fork, forked_map, ordered_map


def test_results_in_input_order_whatever_finishes_first():
    def slow_first(x):
        time.sleep(0.05 if x == 0 else 0.0)
        return x * x, threading.current_thread().name

    out = list(ordered_map(slow_first, range(7), threads=2))
    assert [v for v, _ in out] == [x * x for x in range(7)]
    assert len({name for _, name in out}) == 2          # two threads did the work
    assert [v for v, _ in ordered_map(slow_first, range(7), threads=1)] == [
        x * x for x in range(7)]


def test_items_are_taken_only_as_threads_free_up():
    taken = []

    def items():
        for k in range(10):
            taken.append(k)
            yield k

    it = ordered_map(lambda x: x, items(), threads=3)
    assert next(it) == 0 and len(taken) <= 3
    assert list(it) == list(range(1, 10))


def test_an_error_comes_where_its_result_would_and_later_items_do_not_start():
    started = []

    def fn(x):
        started.append(x)
        if x == 2:
            raise ValueError("item 2")
        return x

    it = ordered_map(fn, range(50), threads=2)
    assert [next(it), next(it)] == [0, 1]
    with pytest.raises(ValueError, match="item 2"):
        next(it)
    assert max(started) <= 4                             # not the 50


# ---------------------------------------------------------------- forked_map: processes

needs_fork = pytest.mark.skipif(not can_fork(), reason="no fork start method here")


def _square_and_pid(x):
    import os

    time.sleep(0.05 if x == 0 else 0.0)
    return x * x, os.getpid()


@needs_fork
def test_forked_results_in_order_from_child_processes():
    import os

    out = list(forked_map(_square_and_pid, range(9), processes=2))
    assert [v for v, _ in out] == [x * x for x in range(9)]
    pids = {pid for _, pid in out}
    assert os.getpid() not in pids and len(pids) == 2   # two children did the work


@needs_fork
def test_forked_children_see_the_parents_memory_maps(tmp_path):
    # what image relies on: items that refer to np.memmap views are not copied or
    # pickled; the children read the same file pages
    import numpy as np

    data = np.arange(40_000, dtype=np.float32)
    data.tofile(tmp_path / "x.bin")
    mapped = np.memmap(tmp_path / "x.bin", dtype=np.float32, mode="r")
    views = [mapped[k * 10_000:(k + 1) * 10_000] for k in range(4)]
    sums = list(forked_map(lambda v: float(v.astype(np.float64).sum()), views, 2))
    assert sums == [float(data[k * 10_000:(k + 1) * 10_000].astype(np.float64).sum())
                    for k in range(4)]


@needs_fork
def test_forked_error_in_place_with_its_type_and_fields():
    from randlidar_cli.errors import DataError, FormatError

    def fn(x):
        if x == 3:
            raise FormatError("/data/cap.bin", "record 3 truncated")
        if x == 5:
            raise DataError("never reached")
        return x

    it = forked_map(fn, range(40), processes=2)
    assert [next(it) for _ in range(3)] == [0, 1, 2]
    with pytest.raises(FormatError, match=r"^cap\.bin: record 3 truncated$") as err:
        next(it)
    assert err.value.path.name == "cap.bin" and err.value.reason == "record 3 truncated"


@needs_fork
def test_forked_warnings_are_raised_again_in_the_parent_in_order():
    import warnings

    from randlidar_cli.errors import RecordWarning

    def fn(x):
        warnings.warn(f"item {x}", RecordWarning, stacklevel=1)
        return x

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert list(forked_map(fn, range(4), processes=2)) == [0, 1, 2, 3]
    assert [(str(w.message), w.category) for w in caught] == [
        (f"item {k}", RecordWarning) for k in range(4)]


@needs_fork
def test_a_child_that_dies_is_an_error_not_a_hang():
    import os

    def fn(x):
        if x == 1:
            os._exit(9)
        return x

    with pytest.raises(RuntimeError, match="worker process died"):
        list(forked_map(fn, range(4), processes=2))


@needs_fork
def test_children_ignore_ctrl_c():
    import signal

    def handler(_):
        return signal.getsignal(signal.SIGINT) is signal.SIG_IGN

    before = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a shell
    try:
        assert list(forked_map(handler, range(2), processes=2)) == [True, True]
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # the parent's
    finally:
        signal.signal(signal.SIGINT, before)


def test_without_fork_or_in_a_daemonic_process_it_is_ordered_map(monkeypatch):
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])
    assert not can_fork()
    out = list(forked_map(lambda x: (x, threading.current_thread().name), range(6), 2))
    assert [v for v, _ in out] == list(range(6))
    assert all(name.startswith("randlidar") for _, name in out)       # ordered_map's threads


def test_in_a_daemonic_process_it_is_ordered_map(monkeypatch):
    # a Dask worker's process may not have children: image's task falls back to threads
    import multiprocessing
    from types import SimpleNamespace

    monkeypatch.setattr(multiprocessing, "current_process",
                        lambda: SimpleNamespace(daemon=True))
    assert not can_fork()


@needs_fork
def test_forked_map_while_another_thread_runs():
    # `watch DIR image --threads 2`: the file watcher's thread is alive when the children
    # are forked; they run only fn and return
    import queue

    stop = queue.Queue()
    watcher = threading.Thread(target=stop.get, daemon=True, name="observer")
    watcher.start()
    try:
        out = list(forked_map(_square_and_pid, range(6), processes=2))
    finally:
        stop.put(None)
        watcher.join()
    assert [v for v, _ in out] == [x * x for x in range(6)]
