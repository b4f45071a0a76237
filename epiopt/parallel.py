"""Executors for independent work: serial, local processes, or a Dask cluster.

Sweeps in epiopt (basin maps, Monte Carlo runs, figure batches) take an
``executor`` argument: any object with the :class:`concurrent.futures.Executor`
interface (``submit`` and ``map``). :func:`get_executor` makes the right one from
the two options every sweep command and figure script offers, ``--jobs N`` and
``--scheduler ADDRESS``:

========================  ============================================================
``jobs=1``                :class:`SerialExecutor` (runs each call at ``submit``, in
                          this process; easiest to debug and the default)
``jobs=N > 1``            :class:`concurrent.futures.ProcessPoolExecutor` with N workers
``scheduler=ADDRESS``     the ``get_executor()`` of a :class:`dask.distributed.Client`
                          connected to ``ADDRESS`` (the optional ``dask`` extra:
                          ``pip install epiopt[dask]``)
========================  ============================================================

Work sent to processes or to a cluster must be picklable: a module-level function
and plain arguments (numbers, arrays, dataclasses). CasADi ``Function`` objects
are rebuilt in each worker process the first time they are needed (they are
cached per process by the modules that build them), never sent along.

Example
-------
>>> from epiopt.parallel import get_executor, parallel_map
>>> with get_executor(jobs=1) as ex:
...     parallel_map(abs, [-1, 2, -3], executor=ex)
[1, 2, 3]
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import os
from collections.abc import Callable, Iterable, Iterator
from typing import Any

from .errors import EpioptError

__all__ = [
    "DASK_INSTALL_HINT",
    "SerialExecutor",
    "check_jobs",
    "get_executor",
    "parallel_map",
    "require_dask",
]

#: What to tell a user who asks for a Dask scheduler without Dask installed.
DASK_INSTALL_HINT = "pip install 'epiopt[dask]'"

#: Seconds to wait for a Dask scheduler to answer before giving up.
DASK_CONNECT_TIMEOUT_S = 10.0


class SerialExecutor(cf.Executor):
    """A :class:`concurrent.futures.Executor` that runs every call at once, in order.

    ``submit`` calls the function immediately and returns a finished future
    (holding the result, or the exception the call raised), so code written for
    a process pool runs unchanged, serially, in the calling process.
    ``KeyboardInterrupt`` and ``SystemExit`` are not captured: they propagate.
    """

    def __init__(self) -> None:
        self._shutdown = False

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> cf.Future:
        """Call ``fn(*args, **kwargs)`` now; a finished future holds its result or error."""
        if self._shutdown:
            raise RuntimeError("cannot submit to a SerialExecutor after shutdown")
        future: cf.Future = cf.Future()
        try:
            result = fn(*args, **kwargs)
        except Exception as exc:  # handed to the caller through the future
            future.set_exception(exc)
        else:
            future.set_result(result)
        return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        self._shutdown = True


def check_jobs(jobs: Any) -> int:
    """Validate a ``--jobs`` value: a positive integer, or 0 / -1 for "all cores".

    Returns
    -------
    int
        The number of worker processes to use (at least 1).

    Raises
    ------
    EpioptError
        for anything else (a negative number other than -1, a fraction, text).
    """
    if isinstance(jobs, bool):
        raise EpioptError(f"jobs must be a whole number, got {jobs!r}")
    try:
        n = int(jobs)
    except (TypeError, ValueError) as exc:
        raise EpioptError(f"jobs must be a whole number, got {jobs!r}") from exc
    if n != jobs:
        raise EpioptError(f"jobs must be a whole number, got {jobs!r}")
    if n in (0, -1):
        return max(1, os.cpu_count() or 1)
    if n < 1:
        raise EpioptError(f"jobs must be at least 1 (or 0 / -1 for all cores), got {n}")
    return n


def require_dask():
    """Import and return :mod:`dask.distributed`, or raise a clear :class:`EpioptError`.

    Raises
    ------
    EpioptError
        when Dask's distributed scheduler is not installed, naming the install command.
    """
    try:
        import dask.distributed as distributed
    except ImportError as exc:
        raise EpioptError(
            "running on a Dask cluster (--scheduler) needs the optional dask extra: "
            f"{DASK_INSTALL_HINT}"
        ) from exc
    return distributed


@contextlib.contextmanager
def get_executor(jobs: int = 1, scheduler: Any = None) -> Iterator[cf.Executor]:
    """A context manager yielding a concurrent.futures-compatible executor.

    Parameters
    ----------
    jobs : int
        Number of local worker processes; 1 (default) runs serially in this
        process, 0 or -1 uses every core. Ignored when ``scheduler`` is given.
    scheduler : str or dask.distributed cluster, optional
        Address of a running Dask scheduler (``"tcp://host:8786"``), or a cluster
        object such as ``distributed.LocalCluster``; the work then runs on the
        cluster's workers.

    Yields
    ------
    concurrent.futures.Executor
        Shut down (and the Dask client closed) when the ``with`` block ends.

    Raises
    ------
    EpioptError
        for a bad ``jobs`` value, when Dask is needed but not installed, or when the
        scheduler cannot be reached.
    """
    if scheduler is not None and scheduler != "":
        distributed = require_dask()
        try:
            client = distributed.Client(scheduler, timeout=DASK_CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError) as exc:
            raise EpioptError(
                f"cannot connect to the Dask scheduler at {scheduler!r}: {exc}"
            ) from exc
        try:
            yield client.get_executor()
        finally:
            client.close()
        return
    n = check_jobs(jobs)
    if n == 1:
        executor: cf.Executor = SerialExecutor()
    else:
        executor = cf.ProcessPoolExecutor(max_workers=n)
    try:
        yield executor
    except BaseException:
        executor.shutdown(wait=True, cancel_futures=True)
        raise
    else:
        executor.shutdown(wait=True)


def parallel_map(
    fn: Callable,
    items: Iterable,
    *,
    executor: cf.Executor | None = None,
    progress: bool = False,
    desc: str | None = None,
) -> list:
    """``[fn(item) for item in items]`` on an executor, results in input order.

    Parameters
    ----------
    fn : callable
        A picklable (module-level) function of one argument when the executor
        uses other processes.
    items : iterable
        The arguments.
    executor : concurrent.futures.Executor, optional
        From :func:`get_executor`; ``None`` runs serially in this process.
    progress : bool
        Show a tqdm progress bar (on stderr) as results arrive.
    desc : str, optional
        Label of the progress bar.

    Returns
    -------
    list
        The results, in the order of ``items``. The first exception raised by a
        call is re-raised here (after the remaining calls are cancelled).
    """
    items = list(items)
    if executor is None:
        executor = SerialExecutor()
    from tqdm.auto import tqdm

    results: list = [None] * len(items)
    with tqdm(total=len(items), desc=desc, disable=not progress, leave=False) as bar:
        if isinstance(executor, SerialExecutor):
            # its submit runs the call at once: one at a time, so that the bar moves
            # while they run (submitting them all first ran every call before the bar)
            for i, item in enumerate(items):
                results[i] = executor.submit(fn, item).result()
                bar.update(1)
            return results
        futures = [executor.submit(fn, item) for item in items]
        index = {f: i for i, f in enumerate(futures)}
        try:
            for future in cf.as_completed(futures):
                results[index[future]] = future.result()
                bar.update(1)
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return results
