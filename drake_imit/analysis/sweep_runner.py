"""Sweeps run: many scenarios through the full pipeline, on Dask distributed.

Each point of a sweep file (:mod:`~drake_imit.analysis.sweep_grid`) is one complete
scenario, run by :func:`run_point` in a worker process.

Execution (:func:`run_sweep`) ships plain scenario data to the workers and gets
plain dicts back (no Drake object crosses a process). Each finished point is
appended as one JSON line to ``results.jsonl`` (flushed and fsynced: a line is
complete or absent) and ``summary.json`` is rewritten atomically, so a crash
loses nothing already computed, and a rerun skips the points already done.
A point that still fails after ``retries`` re-runs (or kills its worker more
often than Dask's ``distributed.scheduler.allowed-failures``) goes to
``failures.jsonl`` and into the summary, and makes the exit status 1.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import sys
import time
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from drake_imit.analysis.sweep_grid import Sweep, SweepPoint, canonical_json, load_sweep
from drake_imit.analysis.sweep_summary import (
    PLOT_FILE,
    SUMMARY_FILE,
    TABLE_FILE,
    substitution_plot,
    substitution_table,
    sweep_summary,
)
from drake_imit.io.results import Results
from drake_imit.io.scenario_files import scenario_from_dict
from drake_imit.reproduction.candidates import mirror_arm
from drake_imit.util import atomic_io
from drake_imit.util.errors import DrakeImitError, InputError
from drake_imit.util.input_limits import MAX_JSONL_BYTES, read_regular
from drake_imit.util.output_folder import check_output_folder, locked
from drake_imit.util.progress import bar
from drake_imit.util.progress import write as write_line

LOCK_FILE = ".sweep.lock"
RECORD_KEYS = ("values", "dot_y_m", "conditions")
FAILURE_KEYS = ("values", "error")
RESULTS_FILE = "results.jsonl"
FAILURES_FILE = "failures.jsonl"

Task = Callable[[str, dict[str, Any], dict[str, Any]], dict[str, Any]]
Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


# ---------------------------------------------------------------- the task


def compact_results(results: Results) -> list[dict[str, Any]]:
    """Per condition and preference, the choice and each candidate's J_tot.

    Parameters
    ----------
    results : io.results.Results
        The results of :func:`drake_imit.experiment.run_experiment`.

    Returns
    -------
    list of dict
        One per condition: ``id``, ``demonstrated_arm``, ``gesture``, ``dots``,
        ``mirror_arm`` and ``preferences`` = {name: {``chosen_arm``,
        ``chosen_gesture``, ``substitution`` (chosen arm != mirror arm),
        ``candidates`` [{``arm``, ``gesture``, ``J_tot``}], ``simulation``}}.
    """
    conditions = []
    for condition in results.conditions:
        mirror = mirror_arm(condition.demonstrated_arm)
        preferences = {}
        for name, pref in condition.preferences.items():
            chosen = pref.chosen
            preferences[name] = {
                "chosen_arm": chosen["arm"],
                "chosen_gesture": chosen["gesture"],
                "substitution": chosen["arm"] != mirror,
                "candidates": [
                    {"arm": c.arm, "gesture": c.gesture, "J_tot": float(c.J_tot)}
                    for c in pref.candidates
                ],
                "simulation": pref.simulation,
            }
        conditions.append(
            {
                "id": condition.id,
                "demonstrated_arm": condition.demonstrated_arm,
                "gesture": condition.gesture,
                "dots": condition.dots,
                "mirror_arm": mirror,
                "preferences": preferences,
            }
        )
    return conditions


def run_point(point_id: str, scenario_data: dict[str, Any], options: dict[str, Any]) -> dict:
    """Run one sweep point through the whole pipeline (in a worker process).

    Parameters
    ----------
    point_id : str
        The point's id (returned, so that a result names its point).
    scenario_data : dict
        A complete scenario table (plain TOML data).
    options : dict
        ``simulate`` (bool), ``preferences`` (list of names or None), ``source``
        (the base scenario's path, for relative model paths and messages).

    Returns
    -------
    dict
        Plain data: ``point_id``, ``conditions`` (see :func:`compact_results`),
        ``timings_s`` (the experiment's stage times, seconds) and ``worker``
        (host and process id).
    """
    from threadpoolctl import threadpool_limits

    from drake_imit.checks.setup_checks import naming_the_scenario
    from drake_imit.experiment import run_experiment

    source = Path(options["source"]) if options.get("source") else None
    scenario = scenario_from_dict(scenario_data, source=source)
    # One point per worker fills the cores: the point's own stages run serially
    # (parallel.fork_map in a worker) and BLAS on one thread.
    with threadpool_limits(limits=1), naming_the_scenario(scenario.source):
        experiment = run_experiment(
            scenario, preferences=options.get("preferences"), simulate=bool(options["simulate"])
        )
    return {
        "point_id": point_id,
        "conditions": compact_results(experiment.results),
        "timings_s": experiment.results.timings_s,
        "warnings": experiment.results.to_dict()["warnings"],
        "worker": {"host": os.uname().nodename, "pid": os.getpid()},
    }


# ---------------------------------------------------------------- streaming to disk


def append_line(path: Path, record: Mapping[str, Any]) -> None:
    """Append one JSON line, flushed and fsynced: the line is complete or absent."""
    line = (canonical_json(atomic_io.finite_or_none(record)) + "\n").encode("utf-8")
    with open(path, "ab") as handle:
        handle.write(line)
        handle.flush()
        os.fsync(handle.fileno())


def read_lines(path: Path, required: Sequence[str] = ()) -> list[dict[str, Any]]:
    """The complete JSON lines of a ``.jsonl`` file; a truncated last line is cut off.

    A crash mid-append can leave a last line without its newline; it is removed
    from the file (so the next append starts a fresh line) and not returned.

    ``required``: keys every record must have (besides ``id``).

    Raises
    ------
    InputError
        If a complete line is not a JSON object with an id and the required
        keys (the file is not ours, or damaged), or the file is not a regular
        file or over :data:`~drake_imit.util.input_limits.MAX_JSONL_BYTES`.
    """
    if not path.exists() and not path.is_symlink():
        return []
    blob = read_regular(path, kind="sweep record file", limit=MAX_JSONL_BYTES)
    end = blob.rfind(b"\n") + 1
    if end < len(blob):
        os.truncate(path, end)
    records = []
    for number, line in enumerate(blob[:end].splitlines(), start=1):
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            record = None
        if not isinstance(record, dict) or not isinstance(record.get("id"), str):
            raise InputError.at(path, f"line {number}", line[:60], "a JSON record with an id")
        missing = [key for key in required if key not in record]
        if missing:
            raise InputError.at(
                path, f"line {number}", line[:60], f"a record with {', '.join(required)}"
            )
        records.append(record)
    return records


# ---------------------------------------------------------------- execution


@dataclass(frozen=True)
class SweepReport:
    """What one :func:`run_sweep` call did, and the sweep's state on disk after it.

    ``n_skipped`` points were already in ``results.jsonl``; ``n_computed`` ran
    and succeeded now; ``failures`` failed now after their retries.
    """

    out_dir: Path
    n_points: int
    n_skipped: int
    n_computed: int
    failures: tuple[dict[str, Any], ...]
    summary: dict[str, Any]
    elapsed_s: float
    computed_ids: tuple[str, ...] = field(default=())

    @property
    def complete(self) -> bool:
        """Whether every point of the sweep has a result on disk."""
        return bool(self.summary["complete"])

    @property
    def exit_status(self) -> int:
        """0 when every point is done, 1 otherwise (failures or an early stop)."""
        return 0 if self.complete else 1


@contextlib.contextmanager
def _dask_quietly() -> Iterator[None]:
    """Silence distributed's start-up, shutdown and worker-restart chatter, here only."""
    with warnings.catch_warnings():
        for module in ("distributed", "dask", "tornado", "bokeh"):
            warnings.filterwarnings("ignore", module=module)
        warnings.filterwarnings("ignore", category=ResourceWarning)
        yield


def _error_text(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return text.splitlines()[0] if text else type(exc).__name__


def _run_serial(
    todo: Sequence[SweepPoint],
    sweep: Sweep,
    task: Task,
    on_result: Callable[[SweepPoint, dict], bool],
    on_failure: Callable[[SweepPoint, BaseException], bool],
) -> None:
    """In-process, one point after the other, with the same retry rule as Dask."""
    for point in todo:
        error: Exception | None = None
        for _ in range(sweep.retries + 1):
            try:
                result = task(point.id, point.scenario_data, dict(sweep.options))
            except Exception as exc:
                error = exc
            else:
                error = None
                break
        stop = on_failure(point, error) if error is not None else on_result(point, result)
        if stop:
            return


def _run_dask(
    todo: Sequence[SweepPoint],
    sweep: Sweep,
    task: Task,
    on_result: Callable[[SweepPoint, dict], bool],
    on_failure: Callable[[SweepPoint, BaseException], bool],
    *,
    scheduler: str | None,
    n_workers: int,
) -> None:
    """On a Dask cluster: a new local one, or the scheduler at ``scheduler``."""
    from distributed import Client, LocalCluster

    with _dask_quietly(), contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=n_workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,  # each failure: one line, ours
                )
            )
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout="10s"))
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError.at(
                    None, "--scheduler", scheduler, f"a reachable Dask scheduler ({exc})"
                ) from None
        run = uuid.uuid4().hex[:8]
        futures = {
            client.submit(
                task,
                point.id,
                point.scenario_data,
                dict(sweep.options),
                key=f"sweep-point-{point.id}-{run}",
                retries=sweep.retries,
                pure=False,
            ): point
            for point in todo
        }
        try:
            for future in _as_completed(client, futures, scheduler or "local"):
                point = futures[future]
                if future.status == "finished":
                    stop = on_result(point, future.result())
                else:
                    stop = on_failure(point, _failure_of(future))
                future.release()
                if stop:
                    break
        finally:
            client.cancel(list(futures))


WORKER_WAIT_S = 60.0
"""How long a sweep on Dask waits without a worker (none joined yet, or the last one left)
before it ends, exit 1, saying so; the points not run stay pending for a rerun."""
POLL_S = 1.0
"""How often a sweep waiting for its points looks at the scheduler's workers, seconds."""


def _as_completed(client: Any, futures: Iterable[Any], address: str) -> Iterator[Any]:
    """The futures as they finish; a DrakeImitError once the scheduler has had no worker
    for :data:`WORKER_WAIT_S` (a queue that would otherwise wait forever, saying nothing)."""
    from distributed import wait

    pending, idle_since = set(futures), None
    while pending:
        try:
            done, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:  # none finished in this poll
            done = set()
        yield from done
        if done or _n_workers(client):
            idle_since = None
            continue
        idle_since = idle_since if idle_since is not None else time.monotonic()
        if time.monotonic() - idle_since >= WORKER_WAIT_S:
            raise DrakeImitError(
                f"the Dask scheduler {address} has had no worker for {WORKER_WAIT_S:g} s; "
                f"{len(pending)} point(s) not run (start workers, e.g. `dask worker "
                f"{address}`; a rerun resumes)"
            )


def _n_workers(client: Any) -> int:
    """Workers the scheduler has now (0 if it cannot be asked: it died)."""
    try:
        return len(client.scheduler_info(n_workers=-1).get("workers", {}))
    except Exception:  # a scheduler gone: distributed raises several types
        return 0


def _failure_of(future: Any) -> BaseException:
    """The error of a future that did not finish: its exception, or, for one the scheduler
    lost or cancelled (it died), an error saying so (distributed gives None)."""
    try:
        error = future.exception(timeout=POLL_S)
    except Exception as exc:  # a cancelled or lost future raises instead
        error = exc
    if error is None or not str(error):
        return RuntimeError(
            f"the point was lost: its Dask future is {future.status!r} (the scheduler "
            f"died or cancelled it{f', {type(error).__name__}' if error is not None else ''})"
        )
    return error


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    n_workers: int = 2,
    task: Task = run_point,
    serial: bool = False,
    limit: int | None = None,
    progress: Progress = _quiet,
) -> SweepReport:
    """Run the points of a sweep not yet done, streaming results to ``out_dir``.

    Parameters
    ----------
    sweep : Sweep
    out_dir : str or Path
        Gets ``results.jsonl`` (one line per finished point), ``failures.jsonl``,
        ``summary.json``, ``substitution.md`` and ``substitution.png``.
    scheduler : str, optional
        Address of a running Dask scheduler; default: a new local cluster.
    n_workers : int
        Worker processes of the local cluster (one thread each).
    task : callable
        ``task(point_id, scenario_data, options) -> dict``, top-level and
        picklable; default :func:`run_point`. The dict must hold ``conditions``
        as :func:`compact_results` gives them.
    serial : bool
        Run in this process instead (same results; for checks and debugging).
    limit : int, optional
        Stop after this many points have finished (succeeded or failed) in this
        call; the rest stays pending for the next run.
    progress : callable
        Receives one line per finished point.

    Returns
    -------
    SweepReport
    """
    begin = time.perf_counter()
    if n_workers < 1:
        raise InputError.at(None, "--workers", n_workers, "at least 1 worker")
    out = _sweep_folder(out_dir)
    with locked(out / LOCK_FILE, out):  # a second sweep into this folder fails at once
        state = _SweepState(sweep, out, limit, progress)
        state.records = _verified(state.records, sweep, progress)
        done = {r["id"] for r in state.records}
        todo = [p for p in sweep.points if p.id not in done]
        n_skipped = len(sweep.points) - len(todo)
        if n_skipped:
            progress(
                f"{n_skipped} of {len(sweep.points)} points already done in {state.results_path}"
            )
        state.finished()
        if todo:
            with bar(len(todo), "sweep points", unit="points") as advance:
                on_result, on_failure = state.callbacks(advance)
                if serial:
                    _run_serial(todo, sweep, task, on_result, on_failure)
                else:
                    _run_dask(
                        todo,
                        sweep,
                        task,
                        on_result,
                        on_failure,
                        scheduler=scheduler,
                        n_workers=n_workers,
                    )
        summary = sweep_summary(sweep, state.records, state.failures)
        atomic_io.write_json(out / SUMMARY_FILE, summary)
        atomic_io.write_text(out / TABLE_FILE, substitution_table(summary["substitution"]))
        atomic_io.write_bytes(out / PLOT_FILE, substitution_plot(summary["substitution"]))
        return SweepReport(
            out_dir=out,
            n_points=len(sweep.points),
            n_skipped=n_skipped,
            n_computed=len(state.computed),
            failures=tuple(state.failed_now),
            summary=summary,
            elapsed_s=time.perf_counter() - begin,
            computed_ids=tuple(state.computed),
        )


def _verified(records: list[dict], sweep: Sweep, progress: Progress) -> list[dict]:
    """The records that are what they claim: the result of a point of ``sweep`` with that
    point's values. Any other (edited, or left by a sweep of other points) is not reused."""
    points = {point.id: canonical_json(point.values) for point in sweep.points}
    kept = [r for r in records if points.get(r["id"]) == canonical_json(r["values"])]
    if len(kept) < len(records):
        progress(f"{len(records) - len(kept)} result line(s) not of this sweep's points: redone")
    return kept


def _sweep_folder(out_dir: str | Path) -> Path:
    """The sweep folder, created; an InputError saying why when it cannot be."""
    check_output_folder(out_dir)
    return atomic_io.ensure_writable_dir(out_dir)


class _SweepState:
    """What a running sweep has on disk and has done in this call.

    Each finished point is appended to ``results.jsonl`` (or ``failures.jsonl``)
    at once and the summary rewritten, so a crash loses nothing already computed.
    """

    def __init__(self, sweep: Sweep, out: Path, limit: int | None, progress: Progress) -> None:
        self.sweep, self.out, self.limit, self.progress = sweep, out, limit, progress
        self.results_path, self.failures_path = out / RESULTS_FILE, out / FAILURES_FILE
        self.records = read_lines(self.results_path, RECORD_KEYS)
        self.failures = read_lines(self.failures_path, FAILURE_KEYS)
        self.computed: list[str] = []
        self.failed_now: list[dict[str, Any]] = []

    def finished(self) -> bool:
        """Rewrite the summary; whether this call has reached its ``limit`` of points."""
        summary = sweep_summary(self.sweep, self.records, self.failures)
        atomic_io.write_json(self.out / SUMMARY_FILE, summary)
        return self.limit is not None and len(self.computed) + len(self.failed_now) >= self.limit

    def on_result(self, point: SweepPoint, result: dict[str, Any]) -> bool:
        record = {**result, "id": point.id, "values": point.values, "dot_y_m": point.dot_y_m}
        append_line(self.results_path, record)
        self.records.append(json.loads(canonical_json(atomic_io.finite_or_none(record))))
        self.computed.append(point.id)
        n = len(self.sweep.points)
        self.progress(f"[{len(self.records)}/{n}] {canonical_json(point.values)} done")
        return self.finished()

    def on_failure(self, point: SweepPoint, exc: BaseException) -> bool:
        failure = {"id": point.id, "values": point.values, "error": _error_text(exc)}
        append_line(self.failures_path, failure)
        self.failures.append(failure)
        self.failed_now.append(failure)
        self.progress(f"FAILED {canonical_json(point.values)}: {failure['error']}")
        return self.finished()

    def callbacks(
        self, advance: Callable[[], None]
    ) -> tuple[
        Callable[[SweepPoint, dict[str, Any]], bool], Callable[[SweepPoint, BaseException], bool]
    ]:
        """``on_result`` and ``on_failure`` that also advance a progress bar."""

        def result_shown(point: SweepPoint, result: dict[str, Any]) -> bool:
            advance()
            return self.on_result(point, result)

        def failure_shown(point: SweepPoint, exc: BaseException) -> bool:
            advance()
            return self.on_failure(point, exc)

        return result_shown, failure_shown

    # ---------------------------------------------------------------- command and benchmark


def check_scheduler_address(address: str) -> None:
    """Refuse a ``--scheduler`` address Dask cannot connect to (a scheme it does not know)."""
    from distributed.comm import parse_address
    from distributed.comm.registry import get_backend

    try:
        scheme, location = parse_address(address)
        get_backend(scheme)
    except ValueError as exc:
        raise InputError.at(None, "--scheduler", address, f"a Dask address ({exc})") from None
    if not location:
        raise InputError.at(None, "--scheduler", address, "a Dask address, e.g. tcp://host:8786")


def sweep_command(
    sweep_path: str | Path | None, out: str | Path, scheduler: str | None, workers: int
) -> int:
    """``drake-imit sweep SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N]``.

    Prints the substitution table; returns 0 when every point is done, 1 when
    some failed (they are listed on stderr and in ``summary.json``).
    """
    if scheduler is not None:
        check_scheduler_address(scheduler)
    if workers < 1:  # before anything is announced
        raise InputError.at(None, "--workers", workers, "at least 1 worker")
    sweep = load_sweep(sweep_path)
    todo = len(sweep.points)
    where = scheduler or f"a local Dask cluster of {workers} workers"
    print(f"sweep {sweep.name}: {todo} points on {where}", file=sys.stderr, flush=True)

    def progress(line: str) -> None:
        write_line(f"  {line}")  # above the bar, if one is drawn

    report = run_sweep(sweep, out, scheduler=scheduler, n_workers=workers, progress=progress)
    print(substitution_table(report.summary["substitution"]), end="")
    print(
        f"\n{report.n_computed} computed, {report.n_skipped} skipped (done before), "
        f"{len(report.failures)} failed in {report.elapsed_s:.1f} s; wrote {report.out_dir}/"
    )
    for failure in report.summary["failures"]:
        print(
            f"drake-imit: point {canonical_json(failure['values'])} failed: {failure['error']}",
            file=sys.stderr,
        )
    return report.exit_status


class SweepBenchError(DrakeImitError):
    """A sweep benchmark in which points failed: it has no throughput to report."""


def bench_sweep(
    sweep: Sweep,
    n_workers_list: Sequence[int] = (1, 2),
    *,
    task: Task = run_point,
    max_points: int | None = None,
) -> dict[str, Any]:
    """Throughput of a sweep on local clusters of 1, 2, ... workers.

    Each run starts from an empty folder (nothing skipped) and includes the
    cluster's start-up. Reports numbers; it does not judge them. A run in which
    a point failed measures nothing (the throughput of failures), so it ends the
    benchmark with a :class:`SweepBenchError` naming the first failure.

    Parameters
    ----------
    sweep : Sweep
    n_workers_list : sequence of int
    task : callable
        The task (default :func:`run_point`, the full pipeline).
    max_points : int, optional
        Only the first points of the grid (a shorter benchmark).

    Returns
    -------
    dict
        ``{"sweep", "n_points", "cpu_count", "runs": [{"n_workers", "elapsed_s",
        "scenarios_per_minute", "n_failed"}], "speed_up", "substitution"}``;
        ``speed_up`` is the last run's throughput over the first's,
        ``substitution`` the last run's substitution rates (as in ``summary.json``).

    Raises
    ------
    SweepBenchError
        If a point of any run failed.
    """
    import tempfile

    if max_points is not None and max_points < 1:
        raise InputError.at(None, "max_points", max_points, "at least 1 point (or None: all)")
    points = sweep.points[:max_points] if max_points is not None else sweep.points
    bench = replace(sweep, points=points)
    runs = []
    for n_workers in n_workers_list:
        with tempfile.TemporaryDirectory(prefix="drake-imit-bench-") as folder:
            report = run_sweep(bench, folder, n_workers=n_workers, task=task)
        if report.failures or report.n_computed != len(points):
            errors = [f["error"] for f in report.failures] or ["stopped early"]
            raise SweepBenchError(
                f"sweep bench on {n_workers} worker(s): {len(points) - report.n_computed} of "
                f"{len(points)} points did not finish; first error: {errors[0]}"
            )
        runs.append(
            {
                "n_workers": n_workers,
                "elapsed_s": report.elapsed_s,
                "scenarios_per_minute": 60.0 * report.n_computed / report.elapsed_s,
                "n_failed": len(report.failures),
            }
        )
    first, last = runs[0]["scenarios_per_minute"], runs[-1]["scenarios_per_minute"]
    return {
        "sweep": sweep.name,
        "n_points": len(points),
        "cpu_count": os.cpu_count(),
        "runs": runs,
        "speed_up": last / first if first > 0 else math.nan,
        "substitution": report.summary["substitution"],
    }
