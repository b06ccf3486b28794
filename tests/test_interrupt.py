"""Interrupted runs (issue 9): SIGINT or SIGTERM during ``drake-imit experiment``.

An interrupted run exits with status 130 and leaves the output folder as it
was -- no ``results.json`` or the previous complete one, no temporary file --
and a rerun writes results identical (apart from wall times) to an
uninterrupted run.
"""

from __future__ import annotations

import copy
import json
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest
from load import without_timings
from reliability import LEDGER
from test_fuzz_inputs import toml_text

from drake_imit import cli
from drake_imit.io.scenario import default_scenario_path
from drake_imit.util import atomic_io, interrupts, parallel

ENTRY = Path(sys.executable).with_name("drake-imit")


def small_scenario_file(folder: Path) -> Path:
    """One condition, one preference, Gauss-Newton only (deterministic, a few seconds)."""
    data = tomllib.loads(default_scenario_path().read_text())
    data = copy.deepcopy(data)
    data["demonstrations"].update(
        arms=["right"], gestures=["contralateral"], dots=[True], per_condition=3
    )
    data["ramp"]["calibration_duration_s"] = 20.0
    data["preferences"] = {"goal_directed": data["preferences"]["goal_directed"]}
    data["solver"].update(knots=20, solvers=["gauss_newton"], max_time_s=600.0)
    path = folder / "small.toml"
    path.write_text(toml_text(data))
    return path


def _catches(pid: int, sig: int) -> bool:
    """Whether process ``pid`` has a handler installed for ``sig`` (``/proc``'s SigCgt)."""
    status = Path(f"/proc/{pid}/status").read_text()
    caught = int(
        next(line for line in status.splitlines() if line.startswith("SigCgt:")).split()[1], 16
    )
    return bool(caught >> (sig - 1) & 1)


def run(scenario: Path, out: Path, *, interrupt_at: str | None = None,
        sig: int = signal.SIGTERM) -> subprocess.CompletedProcess:  # fmt: skip
    """``drake-imit experiment``, signalled at a point of its run rather than after a
    time (the run's own pace does not move where the signal lands): ``"start-up"`` as soon
    as its own handlers are installed (then it loads its libraries), or after the progress
    line that contains ``interrupt_at`` (mid-pipeline)."""
    argv = [str(ENTRY), "experiment", str(scenario), "--out", str(out)]
    if interrupt_at is None:
        argv.append("--quiet")
    process = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    early = ""
    if interrupt_at == "start-up":  # (Python catches SIGINT from its start; SIGTERM: ours)
        deadline = time.monotonic() + 300.0  # a safety net: the run handles it within ~1 s
        while not _catches(process.pid, signal.SIGTERM) and time.monotonic() < deadline:
            time.sleep(0.002)
        process.send_signal(sig)
    elif interrupt_at is not None:
        for line in process.stderr:
            early += line
            if interrupt_at in line:
                process.send_signal(sig)
                break
    stdout, stderr = process.communicate(timeout=600)
    return subprocess.CompletedProcess(argv, process.returncode, stdout, early + stderr)


def leftovers(out: Path) -> list[Path]:
    return [p for p in out.rglob("*") if p.name.endswith(".tmp")] if out.exists() else []


@pytest.mark.slow
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupted_first_run_leaves_no_results(tmp_path: Path, sig: int) -> None:
    scenario = small_scenario_file(tmp_path)
    out = tmp_path / "out"
    done = run(scenario, out, interrupt_at=": encoding", sig=sig)
    behaved = done.returncode == 130 and not (out / "results.json").exists() and not leftovers(out)
    LEDGER.fault(f"{signal.Signals(sig).name} during a first run", behaved=behaved)
    assert done.returncode == 130, done.stderr
    assert done.stderr.strip().splitlines()[-1].startswith("drake-imit: interrupted")
    assert "Traceback" not in done.stderr
    assert not (out / "results.json").exists()
    assert not leftovers(out)


@pytest.mark.slow
def test_an_interrupted_rerun_keeps_the_previous_results_and_a_rerun_matches(
    tmp_path: Path,
) -> None:
    scenario = small_scenario_file(tmp_path)
    out = tmp_path / "out"
    first = run(scenario, out)
    assert first.returncode == 0, first.stderr
    complete = (out / "results.json").read_bytes()

    interrupted = run(scenario, out, interrupt_at=": encoding")
    kept = (out / "results.json").read_bytes() == complete
    behaved = interrupted.returncode == 130 and kept and not leftovers(out)
    LEDGER.fault("SIGTERM during a rerun over complete results", behaved=behaved)
    assert interrupted.returncode == 130, interrupted.stderr
    assert "Traceback" not in interrupted.stderr
    assert kept and not leftovers(out)

    again = run(scenario, out)
    assert again.returncode == 0, again.stderr
    rerun = json.loads((out / "results.json").read_text())
    assert without_timings(rerun) == without_timings(json.loads(complete))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_an_interrupt_while_the_libraries_load_is_still_an_interrupt(
    tmp_path: Path, sig: int
) -> None:
    # A signal that lands inside a C extension's import surfaces as ImportError; it is
    # still an interrupt (exit 130), not an internal error. It is sent as soon as the
    # run handles it, before the stage modules (pydrake, hmmlearn) are imported.
    scenario = small_scenario_file(tmp_path)
    out = tmp_path / "out"
    done = run(scenario, out, interrupt_at="start-up", sig=sig)
    behaved = done.returncode == 130 and not (out / "results.json").exists()
    LEDGER.fault(f"{signal.Signals(sig).name} at start-up", behaved=behaved)
    assert done.returncode == 130, done.stderr
    assert "Traceback" not in done.stderr
    assert not (out / "results.json").exists()


# An interrupt whose KeyboardInterrupt Python swallows: it is raised inside an
# at-fork hook, a __del__ or a weakref callback, and printed as "Exception ignored
# in ...". In CI a SIGTERM landed in logging's after-fork hook while the figure
# workers were forked; the run went on and replaced the complete results (exit 0).


class _SignalsWhenCollected:
    def __del__(self) -> None:
        signal.raise_signal(signal.SIGTERM)  # the handler runs here, inside __del__


def _swallowed_interrupt() -> None:
    _SignalsWhenCollected()  # collected at once: its KeyboardInterrupt is swallowed


def test_a_swallowed_interrupt_still_stops_every_later_write(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    target = atomic_io.write_text(tmp_path / "results.json", "complete\n")
    with interrupts.handled():
        _swallowed_interrupt()  # returns normally: Python swallowed the exception
        assert interrupts.received()
        with pytest.raises(KeyboardInterrupt):
            atomic_io.write_text(target, "written after the interrupt\n")
    assert target.read_text() == "complete\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["results.json"]
    assert "Exception ignored" not in capsys.readouterr().err


def test_an_interrupt_swallowed_in_an_at_fork_hook_stops_the_parallel_map(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    armed: list[bool] = []
    os_module = parallel.os
    os_module.register_at_fork(
        after_in_parent=lambda: armed and signal.raise_signal(signal.SIGTERM)
    )
    monkeypatch.setattr(os_module, "cpu_count", lambda: 2)  # take the forking path
    with interrupts.handled(), pytest.raises(KeyboardInterrupt):
        armed.append(True)
        try:
            parallel.fork_map([int, int])
        finally:
            armed.clear()
    assert parallel.fork_map([int, int]) == [0, 0]  # outside: no interrupt pending


def test_the_command_line_exits_130_after_a_swallowed_interrupt(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "out"

    def swallows_then_writes(*args: object, **kwargs: object) -> int:
        _swallowed_interrupt()
        atomic_io.write_json(out / "results.json", {"written": "after the interrupt"})
        return cli.EXIT_OK

    monkeypatch.setattr(cli, "run_experiment_command", swallows_then_writes)
    status = cli.main(["experiment", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == cli.EXIT_INTERRUPTED, err
    assert err.strip().splitlines()[-1].startswith("drake-imit: interrupted")
    assert "Exception ignored" not in err and "Traceback" not in err
    assert not (out / "results.json").exists() and not leftovers(out)
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL  # handlers restored


def test_an_interrupt_held_during_the_swap_says_the_outputs_are_whole(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """A signal that lands while the outputs are swapped in is held until the swap is done:
    the new outputs are whole in --out, and the command says so (exit 130), not that
    nothing was written."""
    from drake_imit.util import output_folder

    swap = output_folder._commit

    def signalled_swap(*args: object, **kwargs: object) -> None:
        signal.raise_signal(signal.SIGTERM)  # held: the swap goes on
        swap(*args, **kwargs)

    monkeypatch.setattr(output_folder, "_commit", signalled_swap)
    out = tmp_path / "out"

    def writes(*args: object, **kwargs: object) -> int:
        with output_folder.staged_output(out, kind="experiment results") as staging:
            atomic_io.write_json(staging / "results.json", {"complete": True})
        return cli.EXIT_OK

    monkeypatch.setattr(cli, "run_experiment_command", writes)
    status = cli.main(["experiment", "--out", str(out)])
    err = capsys.readouterr().err
    assert status == cli.EXIT_INTERRUPTED, err
    assert err.strip().splitlines()[-1] == (
        "drake-imit: interrupted after the outputs were written (they are whole)"
    )
    assert json.loads((out / "results.json").read_text()) == {"complete": True}
    assert not leftovers(out)
