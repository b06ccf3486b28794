"""Independent jobs on the machine's cores, by fork: nothing but an index crosses over.

Figures and simulation checks are independent per chosen reproduction and each
is single-threaded. :func:`fork_map` runs ``len(jobs)`` zero-argument callables
on up to two forked worker processes: the workers inherit the jobs (and the
experiment they close over) in memory, so only job indices and the jobs'
plain results (paths, frozen dataclasses of numbers) cross the process
boundary; no Drake object is pickled. Each worker keeps BLAS to one thread: the
workers already fill the cores, and OpenBLAS threads of their own oversubscribe
them (with one worker per core, the reproduction stage is 7-11 % slower without
the limit).

The jobs run in this process, one after the other (with BLAS on one thread),
when fork is unavailable, when there is a single core or job, and when this
process is itself a worker of a parallel run: a daemonic process (a Dask
nanny's worker, a :mod:`multiprocessing` pool worker), which may not have
children, or a Dask worker. A sweep already fills the cores with one point per
worker; a second level of processes would only oversubscribe them, and forking
a Dask worker (a process with threads) is unsafe.

A worker that dies (killed, out of memory) ends the map with a
:class:`WorkerDiedError` naming the stage, instead of a parent waiting forever
for a job that no longer runs.
"""

from __future__ import annotations

import contextlib
import contextvars
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from threadpoolctl import threadpool_limits

from drake_imit.util import interrupts
from drake_imit.util.errors import DrakeImitError

MAX_WORKERS = 2

_WORKERS: contextvars.ContextVar[int] = contextvars.ContextVar("workers", default=MAX_WORKERS)
"""The most worker processes :func:`fork_map` may use here (:func:`worker_limit`)."""


@contextlib.contextmanager
def worker_limit(workers: int) -> Iterator[None]:
    """Run :func:`fork_map` calls inside on at most ``workers`` processes (1: in this
    process). The results do not depend on it: every job runs with BLAS on one thread,
    alone in its process or here."""
    token = _WORKERS.set(max(1, min(MAX_WORKERS, int(workers))))
    try:
        yield
    finally:
        _WORKERS.reset(token)


_JOBS: list[Callable[[], Any]] = []
"""The jobs of the :func:`fork_map` call under way (read by its forked workers)."""


class WorkerDiedError(DrakeImitError):
    """A worker process of :func:`fork_map` ended without returning its job's result."""


def _run(index: int) -> Any:
    return _JOBS[index]()


def _worker_init() -> None:
    """Workers leave interrupts to the parent (it stops them: SIGTERM, default action), end
    with it, and run BLAS on one thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _end_with_the_parent()
    threadpool_limits(limits=1)


PR_SET_PDEATHSIG = 1
"""Linux's ``prctl`` option: the signal this process gets when its parent ends."""


def _end_with_the_parent() -> None:
    """On Linux, this worker is killed when the thread that forked it ends (the caller of
    :func:`fork_map`, which waits for its workers), so also when its process ends: a
    parent killed (``kill -9``) or aborted cannot stop its workers, which would otherwise
    wait on their job queue for ever."""
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    ctypes.CDLL(None).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    parent = multiprocessing.parent_process()
    if parent is not None and os.getppid() != parent.pid:  # it ended before the call
        os._exit(1)


def inside_parallel_worker() -> bool:
    """Whether this process is a worker of a parallel run (daemonic, or a Dask worker)."""
    if multiprocessing.current_process().daemon:
        return True
    distributed = sys.modules.get("distributed")
    if distributed is None:
        return False
    try:
        distributed.get_worker()
    except ValueError:  # "No worker found": not inside a Dask task
        return False
    return True


def _done(result: Any, on_done: Callable[[], None] | None) -> Any:
    if on_done is not None:
        on_done()
    return result


def _serial(jobs: Sequence[Callable[[], Any]], on_done: Callable[[], None] | None) -> list[Any]:
    with threadpool_limits(limits=1):
        return [_done(job(), on_done) for job in jobs]


STOP_GRACE_S = 5.0
"""How long (s) a worker told to stop (SIGTERM) may take to end before it is killed
(SIGKILL): a safety net of the shutdown, no result depends on it."""


def _stop_workers(executor: ProcessPoolExecutor) -> None:
    """Stop the executor's workers (after an interrupt or a dead worker): SIGTERM, then
    SIGKILL for any still alive after ``STOP_GRACE_S``.

    A worker signalled before its initializer has run still has this process's handlers
    (an interrupt it only records), so it goes on; finishing its job, it can then block
    for ever on the result queue's lock, held by a worker the signal did end, and the
    shutdown would wait for it for ever. A kill cannot be caught.
    """
    processes = list((getattr(executor, "_processes", None) or {}).values())
    for process in processes:
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes:
        with contextlib.suppress(Exception):
            process.join(STOP_GRACE_S)
            if process.is_alive():
                process.kill()
                process.join()
    executor.shutdown(wait=True, cancel_futures=True)


def fork_map(
    jobs: Sequence[Callable[[], Any]],
    *,
    stage: str = "parallel jobs",
    on_done: Callable[[], None] | None = None,
) -> list[Any]:
    """The results of ``job()`` for every job, in order; in parallel where possible.

    The first jobs should be the slowest: they are handed out in order, one at a
    time, so the workers then finish together. An exception in a job is raised
    here, as it would be in a plain loop. ``on_done()`` is called in this
    process each time a result comes back in order (e.g. to advance a progress bar).

    Parameters
    ----------
    jobs : sequence of callables
    stage : str
        The pipeline stage the jobs belong to, for the message of a dead worker.
    on_done : callable, optional
        Called with no argument after each result, in order.

    Raises
    ------
    WorkerDiedError
        A worker process died (e.g. ``kill -9``) before returning its job.
    """
    workers = min(_WORKERS.get(), os.cpu_count() or 1, len(jobs))
    if (
        workers < 2
        or "fork" not in multiprocessing.get_all_start_methods()
        or inside_parallel_worker()
    ):
        return _serial(jobs, on_done)
    _JOBS[:] = jobs
    executor = ProcessPoolExecutor(
        workers, mp_context=multiprocessing.get_context("fork"), initializer=_worker_init
    )
    try:
        futures = [executor.submit(_run, index) for index in range(len(jobs))]
        interrupts.check()  # one that arrived in an at-fork hook was swallowed there
        results = [_done(future.result(), on_done) for future in futures]
        interrupts.check()
    except BrokenProcessPool:
        _stop_workers(executor)
        raise WorkerDiedError(
            f"{stage}: a worker process died before finishing its job (killed, or out of memory)"
        ) from None
    except BaseException:
        _stop_workers(executor)
        raise
    else:
        executor.shutdown(wait=True)
        return results
    finally:
        _JOBS.clear()
