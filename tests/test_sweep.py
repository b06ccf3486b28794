"""Tests of sweeps (analysis.sweep_grid, sweep_runner, sweep_summary): grid, streaming, resuming,
Dask retries.

Most tests use a fast fake task with the same contract as ``run_point``: it
validates the shipped scenario data in the worker and decides each
contralateral condition's arm from the dots' distance by a fixed rule, so the
expected summary is known. Each call leaves a marker file, so the tests count
how often each point ran.
"""

from __future__ import annotations

import functools
import json
import os
import shutil
import uuid
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from reliability import LEDGER

from drake_imit.analysis import sweep_grid, sweep_runner
from drake_imit.io.scenario import default_scenario_path
from drake_imit.io.scenario_files import scenario_from_dict
from drake_imit.reproduction.candidates import mirror_arm
from drake_imit.util.errors import InputError

# The fake robot switches hands (substitution) when the dots are farther than this.
SWITCH_AT_M = {"no_preference": 0.08, "goal_directed": 0.05}


def fake_task(
    point_id: str,
    scenario_data: dict[str, Any],
    options: dict[str, Any],
    *,
    marker_dir: str,
    mode: str = "ok",
) -> dict[str, Any]:
    """A fast stand-in for ``run_point``; ``mode`` selects a failure to inject."""
    Path(marker_dir, f"{point_id}.{uuid.uuid4().hex}").touch()
    if mode == "kill_once":
        try:
            os.close(os.open(Path(marker_dir, "killed"), os.O_CREAT | os.O_EXCL))
        except FileExistsError:
            pass
        else:
            os._exit(1)  # the worker process dies mid-task
    if mode == "interrupt_third" and len(list(Path(marker_dir).glob("*.*"))) == 3:
        raise KeyboardInterrupt
    if mode == "fail_all":
        raise ValueError("injected failure")
    if mode.startswith("fail:") and scenario_data["seed"] == int(mode[5:]):
        raise ValueError("injected failure")
    scenario = scenario_from_dict(scenario_data)
    y = sweep_grid._dot_y_m(scenario_data)
    names = options["preferences"] or [name for name, _ in scenario.preferences]
    conditions = []
    for condition in scenario.conditions:
        mirror = mirror_arm(condition.arm)
        preferences = {}
        for name in names:
            switch = condition.gesture == "contralateral" and y > SWITCH_AT_M[name]
            arm = condition.arm if switch else mirror
            preferences[name] = {
                "chosen_arm": arm,
                "chosen_gesture": "ipsilateral" if switch else condition.gesture,
                "substitution": arm != mirror,
                "candidates": [{"arm": a, "gesture": "-", "J_tot": float(a != arm)} for a in "lr"],
                "simulation": None,
            }
        conditions.append(
            {
                "id": condition.id,
                "demonstrated_arm": condition.arm,
                "gesture": condition.gesture,
                "dots": condition.dots,
                "mirror_arm": mirror,
                "preferences": preferences,
            }
        )
    return {"point_id": point_id, "conditions": conditions, "worker": {"pid": os.getpid()}}


def make_task(marker_dir: Path, mode: str = "ok") -> sweep_runner.Task:
    return functools.partial(fake_task, marker_dir=str(marker_dir), mode=mode)


def invocations(marker_dir: Path) -> dict[str, int]:
    counts: dict[str, int] = {}
    for path in marker_dir.glob("*.*"):
        counts[path.name.split(".")[0]] = counts.get(path.name.split(".")[0], 0) + 1
    return counts


def write_sweep(folder: Path, text: str, name: str = "sweep.toml") -> Path:
    path = folder / name
    path.write_text(text, encoding="utf-8")
    return path


FOUR_POINTS = """
base = "bekkering"
preferences = ["no_preference", "goal_directed"]
simulate = false
retries = 1
[grid]
"dots.y_m" = [0.03, 0.06, 0.09, 0.11]
"""


@pytest.fixture
def markers(tmp_path: Path) -> Path:
    folder = tmp_path / "markers"
    folder.mkdir()
    return folder


def stable(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Records by id without what differs from run to run (worker, timings)."""
    return {
        r["id"]: {k: v for k, v in r.items() if k not in ("worker", "timings_s")} for r in records
    }


# ---------------------------------------------------------------- grid expansion


def test_grid_is_the_product_in_file_order_with_symmetric_dots(tmp_path: Path) -> None:
    path = write_sweep(
        tmp_path,
        """
base = "bekkering"
[grid]
"dots.y_m" = [0.04, 0.1]
seed = [7, 8, 9]
"sensors.joint_noise_deg" = [1.0]
"robot.base_position_m" = [[-0.11, 0.0, 0.03]]
"dots[0].name" = ["blue"]
""",
    )
    sweep = sweep_grid.load_sweep(path)
    assert len(sweep.points) == 6
    assert [(p.values["dots.y_m"], p.values["seed"]) for p in sweep.points] == [
        (0.04, 7), (0.04, 8), (0.04, 9), (0.1, 7), (0.1, 8), (0.1, 9)
    ]  # fmt: skip
    point = sweep.points[3]
    dots = point.scenario_data["dots"]
    assert dots[0]["position_m"] == [0.0, 0.1, 0.0]  # red stays on +y
    assert dots[1]["position_m"] == [0.0, -0.1, 0.0]  # green stays on -y
    assert dots[0]["name"] == "blue"
    assert point.scenario_data["sensors"]["joint_noise_deg"] == 1.0
    assert point.scenario_data["robot"]["base_position_m"] == [-0.11, 0.0, 0.03]
    assert point.scenario_data["seed"] == 7
    assert point.dot_y_m == pytest.approx(0.1)
    assert len({p.id for p in sweep.points}) == 6
    assert all(len(p.id) == 16 and int(p.id, 16) >= 0 for p in sweep.points)


def test_point_ids_are_stable_and_depend_on_the_options(tmp_path: Path) -> None:
    first = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    again = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS, "again.toml"))
    assert [p.id for p in first.points] == [p.id for p in again.points]
    simulated = sweep_grid.load_sweep(
        write_sweep(tmp_path, FOUR_POINTS.replace("simulate = false", "simulate = true"), "s.toml")
    )
    assert not {p.id for p in first.points} & {p.id for p in simulated.points}


def test_base_path_is_relative_to_the_sweep_file(tmp_path: Path) -> None:
    (tmp_path / "sub").mkdir()
    shutil.copy(default_scenario_path(), tmp_path / "sub" / "mine.toml")
    path = write_sweep(tmp_path / "sub", 'base = "mine.toml"\n[grid]\nseed = [1, 2]\n')
    sweep = sweep_grid.load_sweep(path)
    assert sweep.base == tmp_path / "sub" / "mine.toml"
    assert [p.scenario_data["seed"] for p in sweep.points] == [1, 2]
    # same scenario data from another file location: the same points (results are reused)
    shipped = sweep_grid.load_sweep(
        write_sweep(tmp_path, 'base = "bekkering"\n[grid]\nseed = [1, 2]\n')
    )
    assert [p.id for p in sweep.points] == [p.id for p in shipped.points]


def test_shipped_dot_distance_sweep_covers_3_to_12_cm_with_both_preferences() -> None:
    sweep = sweep_grid.load_sweep()
    ys = sorted(p.dot_y_m for p in sweep.points)
    assert 5 <= len(ys) <= 7
    assert ys[0] == pytest.approx(0.03) and ys[-1] == pytest.approx(0.12)
    assert sweep.options["preferences"] == ["no_preference", "goal_directed"]
    assert sweep.options["simulate"] is False


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ('base = "bekkering"\nretry = 2\n[grid]\nseed = [1]\n', "retry = 2"),
        ('base = "bekkering"\n[grid]\nseed = []\n', "grid.seed = []"),
        ('base = "bekkering"\n[grid]\nseed = [1, 1]\n', "without repeats"),
        ('base = "bekkering"\n[grid]\n"dots.y_m" = [-0.05]\n', "grid.dots.y_m = -0.05"),
        ('base = "bekkering"\n[grid]\n"sensors..x" = [1]\n', "dotted path"),
        ('base = "bekkering"\n[grid]\n"dots[5].name" = ["x"]\n', "index [5]"),
        ('base = "bekkering"\n[grid]\n"sensors.joint_noize_deg" = [1.0]\n', "joint_noize_deg"),
        ('base = "bekkering"\n[grid]\n"dots.y_m" = [0.05, 0.6]\n', '{"dots.y_m":0.6}'),
        ('base = "nowhere"\n[grid]\nseed = [1]\n', "base = 'nowhere'"),
        ('base = "bekkering"\nretries = -1\n[grid]\nseed = [1]\n', "retries = -1"),
        ('base = "bekkering"\npreferences = ["fast"]\n[grid]\nseed = [1]\n', "fast"),
        ('base = "bekkering"\n', "grid = None"),
        ('base = "bekkering"\n[grid\n', "TOML syntax error"),
    ],
)
def test_bad_sweep_files_fail_with_one_line_naming_file_field_value(
    tmp_path: Path, text: str, needle: str
) -> None:
    path = write_sweep(tmp_path, text)
    with pytest.raises(InputError) as info:
        sweep_grid.load_sweep(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert needle in message


# ---------------------------------------------------------------- streaming and resuming


def test_serial_run_writes_results_summary_table_and_plot(tmp_path: Path, markers: Path) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    out = tmp_path / "out"
    report = sweep_runner.run_sweep(sweep, out, task=make_task(markers), serial=True)
    assert report.exit_status == 0 and report.n_computed == 4 and report.n_skipped == 0
    records = sweep_runner.read_lines(out / "results.jsonl")
    assert sorted(r["id"] for r in records) == sorted(p.id for p in sweep.points)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["complete"] and summary["n_done"] == 4 and summary["n_failed"] == 0
    # the fake rule: substitution iff |y| > SWITCH_AT_M[preference], for every
    # contralateral condition (2 arms x dots present / absent)
    for row in summary["substitution"]:
        expected = float(row["dot_y_m"] > SWITCH_AT_M[row["preference"]])
        assert row["rate"] == expected and row["n_contralateral"] == 2
    assert len(summary["substitution"]) == 4 * 2 * 2
    table = (out / "substitution.md").read_text()
    assert "| 0.090 | 1.00 (2/2)" in table
    assert (out / "substitution.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_interrupted_run_resumes_without_recomputing(tmp_path: Path, markers: Path) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        sweep_runner.run_sweep(sweep, out, task=make_task(markers, "interrupt_third"), serial=True)
    first = [r["id"] for r in sweep_runner.read_lines(out / "results.jsonl")]
    assert first == [p.id for p in sweep.points[:2]]
    assert json.loads((out / "summary.json").read_text())["n_done"] == 2

    shutil.rmtree(markers)
    markers.mkdir()
    report = sweep_runner.run_sweep(sweep, out, task=make_task(markers), serial=True)
    assert report.n_skipped == 2 and report.n_computed == 2 and report.complete
    assert invocations(markers) == {p.id: 1 for p in sweep.points[2:]}


def test_truncated_last_line_is_ignored_and_recomputed(tmp_path: Path, markers: Path) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    out = tmp_path / "out"
    sweep_runner.run_sweep(sweep, out, task=make_task(markers), serial=True)
    results = out / "results.jsonl"
    blob = results.read_bytes()
    results.write_bytes(blob[:-25])  # a crash in the middle of the last append
    lost = json.loads(blob.splitlines()[-1])["id"]

    shutil.rmtree(markers)
    markers.mkdir()
    report = sweep_runner.run_sweep(sweep, out, task=make_task(markers), serial=True)
    assert report.computed_ids == (lost,)
    assert invocations(markers) == {lost: 1}
    lines = results.read_bytes().splitlines()
    assert len(lines) == 4 and all(json.loads(line)["id"] for line in lines)


def test_failed_points_are_recorded_reported_and_retried_on_rerun(
    tmp_path: Path, markers: Path
) -> None:
    text = 'base = "bekkering"\nretries = 2\n[grid]\nseed = [1, 2, 3]\n'
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, text))
    out = tmp_path / "out"
    report = sweep_runner.run_sweep(sweep, out, task=make_task(markers, "fail:2"), serial=True)
    bad = sweep.points[1].id
    assert report.exit_status == 1 and report.n_computed == 2
    assert [f["id"] for f in report.failures] == [bad]
    assert invocations(markers)[bad] == 3  # first try + 2 retries
    assert "ValueError: injected failure" in (out / "failures.jsonl").read_text()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["n_failed"] == 1 and summary["failures"][0]["values"] == {"seed": 2}

    report = sweep_runner.run_sweep(sweep, out, task=make_task(markers), serial=True)
    assert report.computed_ids == (bad,) and report.exit_status == 0
    assert report.summary["n_failed"] == 0 and report.summary["failures"] == []


def test_a_foreign_line_in_results_is_an_input_error(tmp_path: Path) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    out = tmp_path / "out"
    out.mkdir()
    (out / "results.jsonl").write_text("not json\n")
    with pytest.raises(InputError, match="line 1"):
        sweep_runner.run_sweep(sweep, out, task=make_task(tmp_path), serial=True)


def test_sweep_command_exit_status_and_table(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    markers = tmp_path / "m"
    markers.mkdir()
    real = sweep_runner.run_sweep
    monkeypatch.setattr(
        sweep_runner,
        "run_sweep",
        lambda *a, **k: real(*a, **{**k, "task": make_task(markers, "fail:3"), "serial": True}),
    )
    path = write_sweep(tmp_path, 'base = "bekkering"\nretries = 0\n[grid]\nseed = [1, 3]\n')
    assert sweep_runner.sweep_command(path, tmp_path / "out", None, 2) == 1
    captured = capsys.readouterr()
    assert "| dot abs(y) (m)" in captured.out
    assert '{"seed":3} failed: ValueError: injected failure' in captured.err


# ---------------------------------------------------------------- on Dask


@pytest.mark.slow
def test_two_worker_local_cluster_matches_the_serial_run(tmp_path: Path, markers: Path) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    serial = sweep_runner.run_sweep(
        sweep, tmp_path / "serial", task=make_task(markers), serial=True
    )
    dask = sweep_runner.run_sweep(sweep, tmp_path / "dask", n_workers=2, task=make_task(markers))
    assert dask.exit_status == 0 and dask.n_computed == 4
    a = sweep_runner.read_lines(tmp_path / "serial" / "results.jsonl")
    b = sweep_runner.read_lines(tmp_path / "dask" / "results.jsonl")
    assert stable(a) == stable(b)
    assert serial.summary["substitution"] == dask.summary["substitution"]
    pids = {r["worker"]["pid"] for r in b}
    assert os.getpid() not in pids  # the tasks ran in worker processes


@pytest.mark.slow
def test_a_worker_killed_mid_run_is_retried_and_the_sweep_completes(
    tmp_path: Path, markers: Path
) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    report = sweep_runner.run_sweep(
        sweep, tmp_path / "out", n_workers=2, task=make_task(markers, "kill_once")
    )
    assert (markers / "killed").exists()
    assert report.exit_status == 0 and report.n_computed == 4 and not report.failures
    counts = invocations(markers)
    assert sorted(counts.values()) == [1, 1, 1, 2]  # the killed task ran again
    assert len(sweep_runner.read_lines(tmp_path / "out" / "results.jsonl")) == 4


@pytest.mark.slow
def test_dask_run_stopped_early_resumes_only_the_missing_points(
    tmp_path: Path, markers: Path
) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    out = tmp_path / "out"
    first = sweep_runner.run_sweep(sweep, out, n_workers=2, task=make_task(markers), limit=2)
    assert first.n_computed == 2 and not first.complete and first.exit_status == 1
    shutil.rmtree(markers)
    markers.mkdir()
    second = sweep_runner.run_sweep(sweep, out, n_workers=2, task=make_task(markers))
    missing = {p.id for p in sweep.points} - set(first.computed_ids)
    assert set(second.computed_ids) == missing and second.n_skipped == 2
    assert invocations(markers) == dict.fromkeys(missing, 1)
    assert second.complete


@pytest.mark.slow
def test_dask_failures_after_retries_are_reported_not_dropped(
    tmp_path: Path, markers: Path
) -> None:
    text = 'base = "bekkering"\nretries = 1\n[grid]\nseed = [1, 2, 3]\n'
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, text))
    report = sweep_runner.run_sweep(
        sweep, tmp_path / "out", n_workers=2, task=make_task(markers, "fail:2")
    )
    bad = sweep.points[1].id
    assert [f["id"] for f in report.failures] == [bad] and report.exit_status == 1
    assert "injected failure" in report.failures[0]["error"]
    assert invocations(markers)[bad] == 2  # first try + 1 retry
    assert report.n_computed == 2


# ---------------------------------------------------------------- the real pipeline

TINY = """
base = "bekkering"
preferences = ["goal_directed"]
simulate = false
retries = 0
[grid]
"dots.y_m" = [0.05, 0.09]
"demonstrations.arms" = [["right"]]
"demonstrations.gestures" = [["contralateral"]]
"demonstrations.dots" = [[true]]
"demonstrations.per_condition" = [3]
"ramp.calibration_duration_s" = [10.0]
"solver.knots" = [20]
"""


@pytest.mark.slow
def test_run_point_on_the_real_pipeline_reports_consistent_choices(tmp_path: Path) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, TINY))
    report = sweep_runner.run_sweep(sweep, tmp_path / "out", serial=True)
    assert report.exit_status == 0, report.failures
    for record in sweep_runner.read_lines(tmp_path / "out" / "results.jsonl"):
        (condition,) = record["conditions"]
        assert condition["id"] == "right-contralateral-dots"
        assert condition["mirror_arm"] == "left"
        pref = condition["preferences"]["goal_directed"]
        best = min(pref["candidates"], key=lambda c: c["J_tot"])
        assert pref["chosen_arm"] == best["arm"]
        assert pref["substitution"] == (pref["chosen_arm"] == "right")
        assert record["timings_s"]["total"] > 0
    # the paper's geometry (|y| = 9 cm): the crossing arm cannot reach the far dot,
    # so the goal-directed robot substitutes the ipsilateral arm
    rates = {r["dot_y_m"]: r["rate"] for r in report.summary["substitution"]}
    assert rates[0.09] == 1.0


@pytest.mark.slow
def test_real_pipeline_points_finish_on_a_two_worker_local_cluster(tmp_path: Path) -> None:
    """Issue 18: every point failed with "daemonic processes are not allowed to have
    children" (fork_map inside a Dask worker); the points now run, in the workers,
    with the serial run's choices."""
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, TINY))
    serial = sweep_runner.run_sweep(sweep, tmp_path / "serial", serial=True)
    dask = sweep_runner.run_sweep(sweep, tmp_path / "dask", n_workers=2)
    LEDGER.attack("real sweep points on a 2-worker Dask cluster",
                  "handled" if dask.exit_status == 0 else "crash")  # fmt: skip
    assert dask.exit_status == 0 and not dask.failures, dask.failures
    assert dask.n_computed == 2
    records = sweep_runner.read_lines(tmp_path / "dask" / "results.jsonl")
    assert os.getpid() not in {r["worker"]["pid"] for r in records}
    assert serial.summary["substitution"] == dask.summary["substitution"]
    chosen = {
        r["id"]: [c["preferences"]["goal_directed"]["chosen_arm"] for c in r["conditions"]]
        for r in records
    }
    assert chosen == {
        r["id"]: [c["preferences"]["goal_directed"]["chosen_arm"] for c in r["conditions"]]
        for r in sweep_runner.read_lines(tmp_path / "serial" / "results.jsonl")
    }


def test_bench_sweep_fails_loudly_when_no_point_finishes(tmp_path: Path, markers: Path) -> None:
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))

    def serial_run(*args: Any, **kwargs: Any) -> sweep_runner.SweepReport:
        return real_run(*args, **{**kwargs, "serial": True})

    real_run = sweep_runner.run_sweep
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sweep_runner, "run_sweep", serial_run)
        with pytest.raises(sweep_runner.SweepBenchError, match="4 of 4 points did not finish"):
            sweep_runner.bench_sweep(sweep, (1,), task=make_task(markers, "fail_all"))


@pytest.mark.slow
def test_a_failing_point_is_reported_once_without_dask_tracebacks(
    tmp_path: Path, markers: Path, capfd: pytest.CaptureFixture[str]
) -> None:
    text = 'base = "bekkering"\nretries = 2\n[grid]\nseed = [1, 2]\n'
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, text))
    report = sweep_runner.run_sweep(
        sweep, tmp_path / "out", n_workers=2, task=make_task(markers, "fail:2")
    )
    assert len(report.failures) == 1
    err = capfd.readouterr().err
    assert "Compute Failed" not in err and "Traceback" not in err, err


@pytest.mark.slow
def test_real_pipeline_points_finish_on_an_external_scheduler(tmp_path: Path) -> None:
    """``--scheduler ADDRESS``: a cluster the sweep did not start (nanny workers, daemonic)."""
    from distributed import LocalCluster

    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, TINY))
    with (
        sweep_runner._dask_quietly(),
        LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=None) as cluster,
    ):
        report = sweep_runner.run_sweep(
            sweep, tmp_path / "out", scheduler=cluster.scheduler_address
        )
    LEDGER.attack("real sweep points on an external Dask scheduler",
                  "handled" if report.exit_status == 0 else "crash")  # fmt: skip
    assert report.exit_status == 0 and report.n_computed == 2, report.failures


@pytest.mark.parametrize(
    ("grid", "needle"),
    [
        ('"dots.y_m" = [0.05, 0.5]', 'grid point {"dots.y_m":0.5}: '),
        ('"sensors.joint_noise_deg" = [1.5, 0.0]', "sensors.joint_noise_deg = 0.0: expected > 0"),
    ],
)
def test_points_the_experiment_would_refuse_are_refused_when_the_sweep_is_loaded(
    tmp_path: Path, grid: str, needle: str
) -> None:
    """The set-up checks a worker's experiment makes first (a dot no arm reaches, no sensor
    noise) run on every point at load: exit 2 naming the sweep file, not a failed task."""
    path = write_sweep(tmp_path, f'base = "bekkering"\n[grid]\n{grid}\n')
    with pytest.raises(InputError) as info:
        sweep_grid.load_sweep(path)
    message = str(info.value)
    assert "\n" not in message and message.startswith(f"{path}: grid point ")
    assert needle in message
    if "dots" in grid:
        assert "dots[0].position_m = [0.0, 0.5, 0.0]: expected a dot that one arm" in message


def test_point_checks_build_each_robot_once(tmp_path: Path) -> None:
    path = write_sweep(
        tmp_path, 'base = "bekkering"\n[grid]\n"dots.y_m" = [0.05, 0.07]\nseed = [1, 2]\n'
    )
    checks = sweep_grid.PointChecks()
    sweep = sweep_grid.load_sweep(path)
    for point in sweep.points:
        checks(scenario_from_dict(point.scenario_data, source=sweep.base))
    assert len(sweep.points) == 4 and len(checks.robots) == 1
    assert set(checks.models) == {("hoap2_arms.urdf", "human_arms.urdf")}  # with their digest


def test_a_sweep_preference_the_base_lacks_names_the_sweep_field(tmp_path: Path) -> None:
    """The sweep's own ``preferences`` are checked against its base once, naming the sweep
    file and field (not a grid point and the base scenario)."""
    path = write_sweep(
        tmp_path, 'base = "bekkering"\npreferences = ["goal_direct"]\n[grid]\nseed = [1, 2]\n'
    )
    with pytest.raises(InputError) as info:
        sweep_grid.load_sweep(path)
    message = str(info.value)
    assert message.startswith(f"{path}: preferences = 'goal_direct': expected one of the settings")
    assert "goal_directed" in message and "grid point" not in message
    good = write_sweep(
        tmp_path,
        'base = "bekkering"\npreferences = ["goal_directed"]\n[grid]\nseed = [1]\n',
        "g.toml",
    )
    assert len(sweep_grid.load_sweep(good).points) == 1


def test_the_substitution_plot_shows_every_series_apart_with_its_uncertainty() -> None:
    """Equal rates (all zero) are drawn side by side, not on top of each other; each mark
    has its Wilson interval (2 of 2 is 0.34-1.0, not certainty); no line joins the
    measured distances; the layout is clean."""
    from layout import layout_problems
    from matplotlib.collections import LineCollection

    from drake_imit.analysis.sweep_summary import substitution_figure, wilson_interval

    low, high = wilson_interval(2, 2)
    assert low == pytest.approx(0.342, abs=1e-3) and high == 1.0
    rates = [
        {"dot_y_m": y, "preference": p, "dots": d, "n_contralateral": 2,
         "n_substitutions": k, "rate": k / 2}
        for y in (0.03, 0.06) for p in ("goal_directed", "no_preference") for d in (True, False)
        for k in [2 if (p == "goal_directed" and d and y > 0.04) else 0]
    ]  # fmt: skip
    figure = substitution_figure(rates)
    assert layout_problems(figure) == []
    ax = figure.axes[0]
    marks = [line for line in ax.lines if line.get_marker() in ("o", "s")]
    assert len(marks) == 4 and all(line.get_linestyle() == "None" for line in marks)
    at_3cm = sorted(float(line.get_xdata()[0]) for line in marks)
    assert min(np.diff(at_3cm)) > 0.1  # apart, in cm
    bars = [c for c in ax.collections if isinstance(c, LineCollection)]
    assert len(bars) == 4  # one interval per series
