"""``analysis.pipeline.ordered_map``: the results of ``map``, in order, errors in place."""

from __future__ import annotations

import threading
import time

import pytest

from randlidar_cli.analysis.pipeline import ordered_map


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
