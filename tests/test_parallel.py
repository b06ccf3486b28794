"""Tests of drake_imit.util.parallel.fork_map: order, serial fallbacks, dead workers (issue 18)."""

from __future__ import annotations

import multiprocessing
import os
import signal
import sys
import time
from functools import partial
from pathlib import Path

import pytest
from reliability import LEDGER, bounded

from drake_imit import cli
from drake_imit.util import parallel


def _pid_and(value: int) -> tuple[int, int]:
    return os.getpid(), value


def _kill_me_in_a_worker(parent: int, value: int) -> int:
    if os.getpid() != parent:
        os.kill(os.getpid(), signal.SIGKILL)
    return value


@pytest.fixture
def two_cores(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(parallel.os, "cpu_count", lambda: 2)  # take the forking path


def test_results_come_back_in_order_from_worker_processes(two_cores: None) -> None:
    results = parallel.fork_map([partial(_pid_and, i) for i in range(5)])
    assert [value for _, value in results] == list(range(5))
    assert os.getpid() not in {pid for pid, _ in results}


def test_a_job_error_is_raised_as_in_a_plain_loop(two_cores: None) -> None:
    with pytest.raises(ZeroDivisionError):
        parallel.fork_map([partial(divmod, 1, 0), partial(divmod, 1, 1)])


ORPHAN_SCRIPT = """
import os, sys, time
from functools import partial
from drake_imit.util import parallel
parallel.os.cpu_count = lambda: 2

def job(seconds):
    print(os.getpid(), flush=True)
    time.sleep(seconds)

parallel.fork_map([partial(job, 60.0) for _ in range(2)])
"""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    status = Path(f"/proc/{pid}/status")  # a zombie is gone too: it only waits to be reaped
    return not (status.exists() and "State:\tZ" in status.read_text())


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="prctl is Linux's")
def test_workers_end_when_their_parent_is_killed() -> None:
    """A parent killed by SIGKILL cannot stop its workers; they end with it instead of
    waiting on their job queue for ever."""
    import subprocess

    with subprocess.Popen(
        [sys.executable, "-c", ORPHAN_SCRIPT], stdout=subprocess.PIPE, text=True
    ) as parent:
        workers = [int(parent.stdout.readline()) for _ in range(2)]
        parent.kill()
        parent.wait(10)
    deadline = time.monotonic() + 10.0
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in workers)


def _fork_map_in_a_daemon(queue: multiprocessing.Queue) -> None:
    try:
        queue.put([v for _, v in parallel.fork_map([partial(_pid_and, i) for i in range(3)])])
    except BaseException as exc:  # reported to the test, not lost in the child
        queue.put(repr(exc))


def test_a_daemonic_worker_runs_the_jobs_itself(two_cores: None) -> None:
    """Issue 18: a Dask worker is a daemonic process, which may not have children."""
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_fork_map_in_a_daemon, args=(queue,), daemon=True)
    child.start()
    child.join(60)
    assert queue.get(timeout=5) == [0, 1, 2]


def test_a_worker_killed_mid_map_fails_naming_the_stage_instead_of_hanging(
    two_cores: None,
) -> None:
    jobs = [partial(_kill_me_in_a_worker, os.getpid(), i) for i in range(4)]
    behaved = False
    try:
        with bounded(30), pytest.raises(parallel.WorkerDiedError, match=r"^reproduction: "):
            parallel.fork_map(jobs, stage="reproduction")
        behaved = True
    finally:
        LEDGER.fault("parallel worker killed (kill -9) mid-map", behaved=behaved)
        LEDGER.attack("parallel worker killed (kill -9)", "handled" if behaved else "hang")
    assert parallel.fork_map([partial(_pid_and, 1)])[0][1] == 1  # the next map works


def _stubborn(pid_file: Path) -> int:
    """A job whose worker goes on when told to stop (SIGTERM ignored), as a worker does
    that is signalled before its initializer has run (it has the parent's handlers)."""
    signal.signal(signal.SIGTERM, signal.SIG_IGN)
    pid_file.write_text(str(os.getpid()))
    time.sleep(120.0)
    return 0


def _fails_once_running(pid_file: Path) -> int:
    while not pid_file.exists():  # the stubborn job is under way
        time.sleep(0.01)
    raise ZeroDivisionError


def test_a_worker_that_does_not_stop_when_told_is_killed_instead_of_hanging(
    two_cores: None, tmp_path: Path
) -> None:
    """The stop after an error or an interrupt kills a worker SIGTERM did not end (a CI
    run hung on one, blocked on the result queue's lock for ever)."""
    pid_file = tmp_path / "stubborn.pid"
    jobs = [partial(_fails_once_running, pid_file), partial(_stubborn, pid_file)]
    behaved = False
    try:
        with bounded(60), pytest.raises(ZeroDivisionError):
            parallel.fork_map(jobs)
        with pytest.raises(ProcessLookupError):  # killed, and reaped
            os.kill(int(pid_file.read_text()), 0)
        behaved = True
    finally:
        LEDGER.fault("parallel worker ignoring SIGTERM when the map stops", behaved=behaved)
    assert parallel.fork_map([partial(_pid_and, 1)])[0][1] == 1  # the next map works


def test_the_command_line_exits_1_naming_the_stage_of_a_dead_worker(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def dies(*args: object, **kwargs: object) -> int:
        raise parallel.WorkerDiedError("reproduction: a worker process died")

    monkeypatch.setattr(cli, "run_experiment_command", dies)
    assert cli.main(["experiment"]) == cli.EXIT_INTERNAL
    assert "reproduction: a worker process died" in capsys.readouterr().err


def test_a_reproduction_worker_killed_in_a_real_run_is_exit_1_naming_the_stage(
    two_cores: None,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    from drake_imit import experiment

    parent = os.getpid()
    real = experiment.reproduce_candidate

    def killed_in_the_worker(*args: object, **kwargs: object) -> object:
        if os.getpid() != parent:
            os.kill(os.getpid(), signal.SIGKILL)
        return real(*args, **kwargs)

    monkeypatch.setattr(experiment, "reproduce_candidate", killed_in_the_worker)
    scenario = tmp_path / "small.toml"
    scenario.write_text(
        'extends = "bekkering.toml"\n[demonstrations]\narms = ["right"]\n'
        'gestures = ["contralateral"]\ndots = [true]\nper_condition = 2\n'
        "[ramp]\ncalibration_duration_s = 5.0\n"
        '[solver]\nknots = 10\nsolvers = ["gauss_newton"]\n'
    )  # fmt: skip
    out = tmp_path / "out"
    with bounded(60):
        status = cli.main(["experiment", str(scenario), "--out", str(out), "--quiet"])
    err = capsys.readouterr().err
    behaved = status == 1 and "reproduction: a worker process died" in err
    LEDGER.attack("reproduction worker killed (kill -9)", "handled" if behaved else "hang")
    assert status == cli.EXIT_INTERNAL, err
    assert "reproduction: a worker process died" in err
    assert not out.exists()  # nothing of the failed run was swapped in
