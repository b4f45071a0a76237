"""Tests of epiopt.parallel: check_jobs, SerialExecutor, get_executor and parallel_map.

The reference for every sweep is the plain list comprehension ``[fn(x) for x in items]``.
"""

from __future__ import annotations

import concurrent.futures as cf
import os
import sys
import time

import pytest

from epiopt.errors import EpioptError
from epiopt.parallel import (
    SerialExecutor,
    check_jobs,
    get_executor,
    parallel_map,
    require_dask,
)


def _square(x):
    return x * x


def _fail_on_three(x):
    if x == 3:
        raise ValueError("three")
    return x


def test_serial_executor_behaves_like_a_future_executor():
    ex = SerialExecutor()
    assert ex.submit(_square, 4).result() == 16
    future = ex.submit(_fail_on_three, 3)
    assert isinstance(future.exception(), ValueError)
    assert list(ex.map(_square, [1, 2, 3])) == [1, 4, 9]
    ex.shutdown()
    with pytest.raises(RuntimeError):
        ex.submit(_square, 1)


def test_process_pool_gives_the_serial_results_in_order():
    items = list(range(12))
    with get_executor(jobs=1) as ex:
        assert isinstance(ex, SerialExecutor)
        serial = parallel_map(_square, items, executor=ex)
    with get_executor(jobs=2) as ex:
        pooled = parallel_map(_square, items, executor=ex)
    assert serial == pooled == [x * x for x in items]
    with get_executor(jobs=2) as ex, pytest.raises(ValueError, match="three"):
        parallel_map(_fail_on_three, items, executor=ex)


def test_check_jobs():
    assert check_jobs(3) == 3
    assert check_jobs(0) == check_jobs(-1) == max(1, os.cpu_count() or 1)
    for bad in (-2, 1.5, "two", True, None):
        with pytest.raises(EpioptError):
            check_jobs(bad)


def test_missing_dask_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "dask.distributed", None)
    with pytest.raises(EpioptError, match=r"pip install 'epiopt\[dask\]'"):
        require_dask()
    with pytest.raises(EpioptError, match="dask"), get_executor(scheduler="tcp://x:1"):
        pass


def test_dask_local_cluster_runs_a_sweep():
    distributed = pytest.importorskip(
        "distributed", reason="dask.distributed is not installed (pip install epiopt[dask])"
    )
    with distributed.LocalCluster(n_workers=1, processes=False, dashboard_address=None) \
            as cluster:
        with get_executor(scheduler=cluster.scheduler_address) as ex:
            assert parallel_map(_square, range(6), executor=ex) == [0, 1, 4, 9, 16, 25]
            with pytest.raises(ValueError, match="three"):
                parallel_map(_fail_on_three, range(5), executor=ex)



def _late_first(x):
    """x, returned later the smaller x is: a pool finishes the items out of order."""
    time.sleep(0.1 * (4 - x))
    return (x, os.getpid())


def test_parallel_map_keeps_input_order_when_results_arrive_out_of_order():
    items = [0, 1, 2, 3]
    with get_executor(jobs=2) as ex:
        assert isinstance(ex, cf.ProcessPoolExecutor)
        parallel_map(_square, range(4), executor=ex)  # both workers started
        finished = []
        futures = [ex.submit(_late_first, x) for x in items]
        for future in cf.as_completed(futures):
            finished.append(future.result()[0])
        pooled = parallel_map(_late_first, items, executor=ex)
    assert finished != items, "the pool finished in input order: the test shows nothing"
    assert [x for x, _ in pooled] == items
    assert all(pid != os.getpid() for _, pid in pooled), "the pool ran in this process"


def test_jobs_1_and_no_executor_run_serially_in_this_process_in_order():
    calls = []

    def record(x):  # a closure: not picklable, so it must not leave this process
        calls.append(x)
        return (x, os.getpid())

    items = [5, 3, 9, 1]
    with get_executor(jobs=1) as ex:
        assert isinstance(ex, SerialExecutor)
        assert parallel_map(record, items, executor=ex) == [(x, os.getpid()) for x in items]
    assert calls == items
    assert parallel_map(record, items) == [(x, os.getpid()) for x in items]
    assert calls == items + items
    assert parallel_map(record, []) == []


def test_parallel_map_raises_the_error_of_a_call():
    with pytest.raises(ValueError, match="three"):
        parallel_map(_fail_on_three, range(6))
    with get_executor(jobs=1) as ex, pytest.raises(ValueError, match="three"):
        parallel_map(_fail_on_three, range(6), executor=ex)
    assert parallel_map(_fail_on_three, [1, 2, 4]) == [1, 2, 4]


def test_serial_executor_lets_keyboard_interrupt_through():
    def interrupt():
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        SerialExecutor().submit(interrupt)
    future = SerialExecutor().submit(_square, 3)
    assert future.done() and future.result() == 9  # finished at submit


def test_get_executor_checks_jobs_and_shuts_down():
    with pytest.raises(EpioptError, match="jobs must be"):
        with get_executor(jobs=-5):
            pass
    with get_executor(jobs=2, scheduler="") as ex:  # an empty address: local processes
        assert isinstance(ex, cf.ProcessPoolExecutor)
    with pytest.raises(RuntimeError):
        ex.submit(_square, 2)  # shut down when the block ended
    with pytest.raises(ZeroDivisionError), get_executor(jobs=1) as ex:
        raise ZeroDivisionError  # an error in the block propagates after the shutdown
    with pytest.raises(RuntimeError):
        ex.submit(_square, 2)


def test_a_serial_sweep_moves_its_progress_bar_between_the_calls(monkeypatch):
    """With the serial executor (``--jobs 1``, or one core left to a script beside
    another) each call is followed by its bar update: the bar moves while the sweep runs,
    it does not wait for the last call (a whole study with a bar at 0 %)."""
    import tqdm.auto

    events = []

    class Bar:
        def __init__(self, *args, **kwargs):
            events.append("bar")

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def update(self, n):
            events.append("update")

    def call(x):
        events.append(f"call {x}")
        return x * x

    monkeypatch.setattr(tqdm.auto, "tqdm", Bar)
    assert parallel_map(call, range(3), executor=SerialExecutor(), progress=True) == [0, 1, 4]
    assert events == ["bar", "call 0", "update", "call 1", "update", "call 2", "update"]
    events.clear()
    with pytest.raises(ValueError, match="three"):  # the first failure ends the sweep
        parallel_map(_fail_on_three, range(6), executor=SerialExecutor())
