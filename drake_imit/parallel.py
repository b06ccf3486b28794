"""Independent jobs on the machine's cores, by fork: nothing but an index crosses over.

Figures and simulation checks are independent per chosen reproduction and each
is single-threaded. :func:`fork_map` runs ``len(jobs)`` zero-argument callables
on up to two forked worker processes: the workers inherit the jobs (and the
experiment they close over) in memory, so only job indices and the jobs'
plain results (paths, frozen dataclasses of numbers) cross the process
boundary; no Drake object is pickled. Where fork is unavailable, or there is a
single core or job, the jobs run in this process. Each worker keeps BLAS to one
thread: the workers already fill the cores, and OpenBLAS threads of their own
oversubscribe them (on the 2-core machine the reproduction stage took 1.40-1.45 s
with one BLAS thread per worker against 1.55 s without the limit).
"""

from __future__ import annotations

import multiprocessing
import os
import signal
from collections.abc import Callable, Sequence
from typing import Any

from threadpoolctl import threadpool_limits

from drake_imit import interrupts

MAX_WORKERS = 2

_JOBS: list[Callable[[], Any]] = []
"""The jobs of the :func:`fork_map` call under way (read by its forked workers)."""


def _run(index: int) -> Any:
    return _JOBS[index]()


def _worker_init() -> None:
    """Workers leave interrupts to the parent (it stops them: SIGTERM, default action) and
    run BLAS on one thread."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    threadpool_limits(limits=1)


def _done(result: Any, on_done: Callable[[], None] | None) -> Any:
    if on_done is not None:
        on_done()
    return result


def fork_map(
    jobs: Sequence[Callable[[], Any]], *, on_done: Callable[[], None] | None = None
) -> list[Any]:
    """The results of ``job()`` for every job, in order; in parallel where possible.

    The first jobs should be the slowest: they are handed out in order, one at a
    time, so the workers then finish together. An exception in a job is raised
    here, as it would be in a plain loop. ``on_done()`` is called in this
    process each time a result comes back in order (e.g. to advance a
    progress bar).
    """
    workers = min(MAX_WORKERS, os.cpu_count() or 1, len(jobs))
    if workers < 2 or "fork" not in multiprocessing.get_all_start_methods():
        return [_done(job(), on_done) for job in jobs]
    _JOBS[:] = jobs
    try:
        with multiprocessing.get_context("fork").Pool(workers, _worker_init) as pool:
            interrupts.check()  # one that arrived in an at-fork hook was swallowed there
            results = [_done(r, on_done) for r in pool.imap(_run, range(len(jobs)), 1)]
        interrupts.check()
        return results
    finally:
        _JOBS.clear()
