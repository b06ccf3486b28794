"""Hostile or unusual inputs and faults of issue 18, each recorded in the reliability ledger.

Every test here failed on main at ``3ad4155``: a silent misreading, a write
outside ``--out``, a hang, a blow-up, an inconsistent folder or a crash. Each
now ends in a clean rejection (exit 2, one line naming file, field and value)
or in the documented behaviour; the ledger counts them (``attacks tried``).
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import io
import json
import os
import re
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from reliability import LEDGER, bounded, classify_exit, hostile
from typed_results import typed

from drake_imit import cli, experiment
from drake_imit.analysis import report, sweep_grid, sweep_runner
from drake_imit.analysis.preference_learning import learn_preference, load_feedback
from drake_imit.analysis.preference_plots import plot_preference_map
from drake_imit.checks.setup_checks import check_demonstrations, result_warnings
from drake_imit.encoding.demonstrations import synthesise_demonstrations
from drake_imit.encoding.recordings import load_demonstrations
from drake_imit.encoding.recordings_write import write_demonstrations
from drake_imit.io.scenario import default_scenario_path
from drake_imit.io.scenario_files import load_scenario, scenario_from_dict
from drake_imit.util import output_folder
from drake_imit.util.errors import InputError

DEFAULT = tomllib.loads(default_scenario_path().read_text())
SMALL_SCENARIO = """extends = "bekkering.toml"
[demonstrations]
arms = ["right"]
gestures = ["contralateral"]
dots = [true]
per_condition = 2
duration_s = 0.6
hold_s = 0.1
[ramp]
calibration_duration_s = 5.0
[solver]
knots = 10
solvers = ["gauss_newton"]
"""


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exit_:
            status = int(exit_.code or 0)
    return status, out.getvalue(), err.getvalue()


def cli_attack(kind: str, argv: list[str], *, seconds: float = 60, expect: int = 2) -> tuple:
    """Run the command line in-process within ``seconds``; record and return the outcome."""
    try:
        with bounded(seconds):
            status, _out, err = run_cli(argv)
    except Exception as exc:  # a Hang, or an escape from the CLI's last line of defence
        LEDGER.attack(kind, "hang" if type(exc).__name__ == "Hang" else "crash")
        raise
    outcome = classify_exit(status, err, expect=expect)
    LEDGER.attack(kind, outcome)
    return outcome, status, err


def edited(**tables: dict[str, Any]) -> dict[str, Any]:
    data = copy.deepcopy(DEFAULT)
    for name, values in tables.items():
        if isinstance(values, dict) and isinstance(data.get(name), dict):
            data[name].update(values)
        else:
            data[name] = values
    return data


def rejected(kind: str, data: dict[str, Any], match: str) -> None:
    """Loading ``data`` is a one-line InputError matching ``match``."""
    error: list[InputError] = []

    def load() -> None:
        try:
            scenario_from_dict(data, source=default_scenario_path())
        except InputError as exc:
            error.append(exc)
            raise

    assert hostile(kind, load, seconds=10) == "rejected"
    assert "\n" not in str(error[0])
    assert match in str(error[0]), str(error[0])


@pytest.fixture(scope="module")
def demo_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("hostile") / "small.toml"
    folder.write_text(SMALL_SCENARIO)
    scenario = load_scenario(folder)
    demos = synthesise_demonstrations(scenario)
    return write_demonstrations(demos, folder.parent / "demos", scenario=scenario)


@pytest.fixture
def small(tmp_path: Path) -> Path:
    path = tmp_path / "small.toml"
    path.write_text(SMALL_SCENARIO)
    return path


# ---------------------------------------------------------------- 2. silent wrong answers


@pytest.mark.parametrize("n_dots", [1, 3])
def test_demonstrations_with_other_dots_than_the_scenario_exit_2(
    demo_folder: Path, small: Path, tmp_path: Path, n_dots: int
) -> None:
    demos = load_demonstrations(demo_folder)
    names = ("red", "green", "blue")[:n_dots]
    changed = []
    for demo in demos:
        m = demo.dot_positions.shape[0]
        extra = np.zeros((m, 3, 3))
        extra[:, : demo.dot_positions.shape[1]] = demo.dot_positions
        changed.append(dataclasses.replace(demo, dot_positions=extra[:, :n_dots], dot_names=names))
    folder = write_demonstrations(changed, tmp_path / f"dots{n_dots}")
    outcome, _status, err = cli_attack(
        "demonstrations: dots unlike the scenario's",
        ["experiment", str(small), "--demos", str(folder), "--out", str(tmp_path / "out")],
    )
    assert outcome == "rejected", err
    assert "manifest.toml: dot_names" in err and "red" in err
    assert not (tmp_path / "out").exists()


def test_demonstrations_without_a_gesture_are_refused_naming_the_field(
    demo_folder: Path,
) -> None:
    scenario = load_scenario(demo_folder.parent / "small.toml")
    demos = [dataclasses.replace(d, gesture=None) for d in load_demonstrations(demo_folder)]
    with pytest.raises(InputError, match=r"manifest.toml: demonstrations\[0\].gesture = None"):
        check_demonstrations(
            scenario.dots, demos, demo_folder / "manifest.toml", scenario_source=scenario.source
        )
    LEDGER.attack("demonstrations: gesture omitted", "rejected")


def test_the_demonstrators_arms_as_the_robot_are_refused_before_any_work(
    small: Path, tmp_path: Path
) -> None:
    human = small.with_name("human_robot.toml")
    human.write_text(SMALL_SCENARIO + '[robot]\nmodel = "human_arms.urdf"\n')
    outcome, _status, err = cli_attack(
        "robot set-up that cannot work",
        ["experiment", str(human), "--out", str(tmp_path / "out")],
        seconds=30,
    )
    assert outcome == "rejected", err
    assert "human_robot.toml: robot.model = 'human_arms.urdf'" in err
    assert "under" in err and not (tmp_path / "out").exists()


def test_a_rest_posture_outside_the_joint_limits_is_refused() -> None:
    data = edited(robot={"rest_posture_deg": [-20.0, 10.0, 0.0, 179.0]})
    scenario = scenario_from_dict(data, source=default_scenario_path())
    kind = "robot rest posture outside the limits"
    assert hostile(kind, lambda: experiment.run_experiment(scenario), seconds=30) == "rejected"
    with pytest.raises(InputError, match=r"robot.rest_posture_deg = .*inside the (left|right)"):
        experiment.run_experiment(scenario, simulate=False)


def _results(**overrides: Any) -> dict[str, Any]:
    """A results dict with one dots condition whose two candidates end at their dot."""
    program = {"success": True, **overrides.get("program", {})}
    candidate = {"final_hand_m": [0.0, 0.07, 0.0], "target_m": [0.0, 0.07, 0.0], "program": program,
                 "arm": "left", "gesture": "contralateral"}  # fmt: skip
    sim = {"collision_free": True, "torso_contact": False, "arm_arm_contact": False,
           "max_table_force_n": 10.0, **overrides.get("simulation", {})}  # fmt: skip
    return {
        "conditions": [
            {
                "id": "right-contralateral-dots",
                "dots": True,
                "preferences": {
                    "p": {
                        "candidates": [candidate, candidate],
                        "chosen": {"arm": "left", "gesture": "contralateral"},
                        "simulation": sim,
                    }
                },
            }
        ]
    }


def test_result_level_problems_become_warning_records_and_a_sound_run_has_none() -> None:
    assert result_warnings(typed(_results())) == ()
    failing = result_warnings(typed(_results(program={"success": False})))
    assert [(w.kind, w.condition, w.numbers) for w in failing] == [
        ("solver_failed", None, {"failed": 2, "total": 2})
    ]
    assert failing[0].message == "every solver failed on all 2 reproductions"
    pressed = result_warnings(typed(_results(simulation={"max_table_force_n": 40_000.0})))
    assert len(pressed) == 1 and "40000 N" in pressed[0].message
    assert pressed[0].kind == "table_force" and pressed[0].setting == "p"
    assert pressed[0].numbers["max_table_force_n"] == 40_000.0
    collided = result_warnings(typed(_results(simulation={"collision_free": False})))
    assert len(collided) == 1 and "collision" in collided[0].message
    assert collided[0].kind == "collision"
    assert collided[0].condition == "right-contralateral-dots"
    assert (
        result_warnings(typed(_results(program={"status": "stopped at its iteration cap"}))) == ()
    )
    capped = result_warnings(typed(_results(program={"time_capped": True, "status": "time limit"})))
    assert [w.kind for w in capped] == ["time_cap", "time_cap"]  # both candidates
    assert all("safety net" in w.message for w in capped)
    assert capped[0].numbers["status"] == "time limit"
    missed = _results()
    missed["conditions"][0]["preferences"]["p"]["candidates"][0] = {
        "final_hand_m": [0.0, 0.4, 0.0], "target_m": [0.0, 0.07, 0.0], "program": {"success": True},
        "arm": "left", "gesture": "contralateral",
    }  # fmt: skip
    missed["conditions"][0]["preferences"]["p"]["candidates"][1] = missed["conditions"][0][
        "preferences"
    ]["p"]["candidates"][0]
    missed_dot = result_warnings(typed(missed))[0]
    assert "no reproduction ends within 10 cm" in missed_dot.message
    assert missed_dot.kind == "dot_missed" and missed_dot.numbers["closest_m"] > 0.3
    LEDGER.attack("result-level problems kept as warnings", "handled")


@pytest.mark.parametrize(
    ("kind", "tables", "match"),
    [
        ("robot base under the table", {"robot": {"base_position_m": [-0.106, 0.0, -0.3]}},
         "robot.base_position_m = [-0.106, 0.0, -0.3]: expected a base above the table"),
        ("knots = 2000", {"solver": {"knots": 2000}}, "solver.knots = 2000"),
        ("calibration 3600 s at 10 kHz",
         {"sensors": {"joint_rate_hz": 10_000.0}, "ramp": {"calibration_duration_s": 3600.0}},
         "ramp.calibration_duration_s = 3600.0"),
        ("zero sensor noise without a ramp sigma_min",
         {"sensors": {"joint_noise_deg": 0.0}, "ramp": {"joint_sigma_min_deg": 0.0}},
         "ramp.joint_sigma_min_deg = 0.0"),
        ("a million demonstrations' samples",
         {"demonstrations": {"per_condition": 1000, "duration_s": 60.0},
          "sensors": {"joint_rate_hz": 1000.0}},
         "demonstrations.per_condition = 1000"),
    ],
)  # fmt: skip
def test_values_nothing_downstream_handles_are_refused_at_load(
    kind: str, tables: dict[str, Any], match: str
) -> None:
    rejected(kind, edited(**tables), match)


def test_zero_sensor_noise_loads_for_synthesis_but_is_refused_for_a_run() -> None:
    data = edited(sensors={"joint_noise_deg": 0.0, "vision_noise_m": 0.0})
    scenario = scenario_from_dict(data, source=default_scenario_path())  # bekkering sets sigma_min
    assert scenario.sensors.joint_noise == 0.0 and scenario.ramp.joint_sigma_min > 0.0
    run = lambda: experiment.run_experiment(scenario, simulate=False)  # noqa: E731
    assert hostile("zero sensor noise in a run", run, seconds=30) == "rejected"
    with pytest.raises(InputError, match=r"bekkering.toml: sensors.joint_noise_deg = 0.0"):
        run()


def test_a_laterality_only_preference_draws_its_preference_map(tmp_path: Path) -> None:
    costs = np.array([[0.1, 0.2, 0.3, 0.0], [0.2, 0.1, 0.1, 1.0]])

    def draw() -> None:
        plot_preference_map(
            costs, ["left", "right"], settings={"laterality": [0, 0, 0, 1]},
            out=tmp_path / "map.png",
        )  # fmt: skip

    assert hostile("preference [0, 0, 0, 1]", draw, seconds=30) == "handled"
    assert (tmp_path / "map.png").stat().st_size > 0


def _edit_csv(folder: Path, name: str, row: int, column: int, cell: str) -> None:
    lines = (folder / name).read_text().splitlines()
    cells = lines[row].split(",")
    cells[column] = cell
    lines[row] = ",".join(cells)
    (folder / name).write_text("\n".join(lines) + "\n")


@pytest.mark.parametrize("rate", ["1e-7", "0.001", "5e-324"])
def test_absurd_demonstration_rates_are_refused(
    demo_folder: Path, tmp_path: Path, rate: str
) -> None:
    folder = tmp_path / "set"
    import shutil

    shutil.copytree(demo_folder, folder)
    manifest = (folder / "manifest.toml").read_text()
    (folder / "manifest.toml").write_text(
        manifest.replace("joints_hz = 100.0", f"joints_hz = {rate}", 1)
    )
    assert hostile("recording rate", lambda: load_demonstrations(folder), seconds=10) == "rejected"
    with pytest.raises(InputError, match=r"manifest.toml: rates.joints_hz = .*from 1 to 10000"):
        load_demonstrations(folder)


@pytest.mark.parametrize(
    ("name", "row", "column", "cell", "match"),
    [
        ("000_joints.csv", 3, 2, "1e300", "within +-360 deg"),
        ("000_joints.csv", 3, 2, "1e6", "within +-360 deg"),
        ("000_vision.csv", 1, 0, "1000000.0", "a first frame from 0 to 1 s"),
    ],
)
def test_absurd_angles_and_a_far_off_vision_clock_are_refused(
    demo_folder: Path, tmp_path: Path, name: str, row: int, column: int, cell: str, match: str
) -> None:
    import shutil

    folder = tmp_path / "set"
    shutil.copytree(demo_folder, folder)
    if name.endswith("vision.csv"):  # shift the whole camera clock by 1e6 s
        lines = (folder / name).read_text().splitlines()
        shifted = [lines[0]]
        for line in lines[1:]:
            cells = line.split(",")
            cells[0] = repr(float(cells[0]) + 1e6)
            shifted.append(",".join(cells))
        (folder / name).write_text("\n".join(shifted) + "\n")
    else:
        _edit_csv(folder, name, row, column, cell)
    assert hostile("recording values", lambda: load_demonstrations(folder), seconds=10) == (
        "rejected"
    )
    with pytest.raises(InputError, match=re.escape(match)):
        load_demonstrations(folder)


# ---------------------------------------------------------------- 3. writes outside --out


def crafted_results(condition_id: str) -> dict[str, Any]:
    candidate = {"arm": "left", "gesture": "contralateral", "goal_costs": [0.1, 0.2, 0.3, 0.0]}
    other = {"arm": "right", "gesture": "ipsilateral", "goal_costs": [0.2, 0.1, 0.1, 1.0]}
    pref = {"alpha": [0.25] * 4, "candidates": [candidate, other], "chosen": {"arm": "left"}}
    return {"conditions": [{"id": condition_id, "preferences": {"no_preference": pref}}]}


def test_a_condition_id_with_dot_dot_cannot_write_outside_the_output_folder(
    tmp_path: Path,
) -> None:
    results = tmp_path / "results.json"
    results.write_text(json.dumps(crafted_results("../../escaped")))
    out = tmp_path / "a" / "b" / "out"
    _outcome, status, err = cli_attack(
        "path traversal via a condition id",
        ["preference-map", "--results", str(results), "--out", str(out)],
        expect=0,
    )
    assert status == 0, err
    written = {p.relative_to(tmp_path) for p in tmp_path.rglob("*.png")}
    assert written == {Path("a/b/out/preference_map_escaped.png")}


def test_an_output_file_that_is_a_fifo_or_a_symlink_is_never_replaced(tmp_path: Path) -> None:
    feedback = tmp_path / "feedback.toml"
    feedback.write_text(
        '[[label]]\nchosen = 0\n[[label.candidates]]\ngoal_costs = [0.1, 0.1, 0.1, 0]\n'
        '[[label.candidates]]\ngoal_costs = [0.2, 0.2, 0.2, 1]\n'
    )  # fmt: skip
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    kept = tmp_path / "precious.txt"
    kept.write_text("keep me\n")
    link = tmp_path / "link.json"
    link.symlink_to(kept)
    for target in (fifo, link):
        outcome, _status, err = cli_attack(
            "replacing a non-regular file",
            ["learn-preference", str(feedback), "--out", str(target)],
        )
        assert outcome == "rejected", err
        assert "refusing to replace" in err
    assert fifo.is_fifo() and link.is_symlink() and kept.read_text() == "keep me\n"


def test_an_output_file_that_is_a_device_node_is_never_replaced(tmp_path: Path) -> None:
    """``--out /dev/null`` as root replaced /dev/null; here a private copy of that node."""
    import stat

    node = tmp_path / "null"
    try:
        os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    except PermissionError:
        pytest.skip("creating a device node needs CAP_MKNOD")
    feedback = tmp_path / "feedback.toml"
    feedback.write_text(
        "[[label]]\nchosen = 0\n[[label.candidates]]\ngoal_costs = [0.1, 0.1, 0.1, 0]\n"
        "[[label.candidates]]\ngoal_costs = [0.2, 0.2, 0.2, 1]\n"
    )
    outcome, _, err = cli_attack(
        "replacing a device node", ["learn-preference", str(feedback), "--out", str(node)]
    )
    assert outcome == "rejected", err
    assert stat.S_ISCHR(node.lstat().st_mode)


# ---------------------------------------------------------------- 4. unbounded or hanging


@pytest.fixture
def fifo(tmp_path: Path) -> Path:
    path = tmp_path / "pipe"
    os.mkfifo(path)
    return path


def test_fifos_in_place_of_any_input_are_refused_without_blocking(
    fifo: Path, tmp_path: Path, demo_folder: Path
) -> None:
    import shutil

    loaders = {
        "scenario": lambda: load_scenario(fifo),
        "extends target": lambda: load_scenario(_extends(tmp_path, fifo)),
        "feedback": lambda: load_feedback(fifo),
        "results.json": lambda: _results_input(fifo),
        "results.jsonl": lambda: sweep_runner.read_lines(fifo),
    }
    for name in ("manifest.toml", "000_joints.csv"):
        folder = tmp_path / f"set-{name}"
        shutil.copytree(demo_folder, folder)
        (folder / name).unlink()
        os.mkfifo(folder / name)
        loaders[name] = lambda folder=folder: load_demonstrations(folder)
    for name, load in loaders.items():
        assert hostile(f"FIFO as input ({name})", load, seconds=10) == "rejected", name
        with pytest.raises(InputError, match="not a regular file"):
            load()


def _extends(folder: Path, target: Path) -> Path:
    path = folder / "child.toml"
    path.write_text(f'extends = "{target.name}"\n')
    return path


def _results_input(path: Path) -> Any:
    from drake_imit.util.results_input import load_results

    return load_results(path)


def test_an_endless_device_as_an_input_is_refused_at_once(
    tmp_path: Path, demo_folder: Path
) -> None:
    import shutil

    zero = tmp_path / "zero.csv"
    zero.symlink_to("/dev/zero")
    csv_set = tmp_path / "set"
    shutil.copytree(demo_folder, csv_set)
    (csv_set / "000_vision.csv").unlink()
    (csv_set / "000_vision.csv").symlink_to("/dev/zero")
    for name, load in {
        "results.json": lambda: _results_input(zero),
        "results.jsonl": lambda: sweep_runner.read_lines(zero),
        "scenario": lambda: load_scenario(zero),
        "demonstration CSV": lambda: load_demonstrations(csv_set),
    }.items():
        assert hostile(f"/dev/zero as input ({name})", load, seconds=10, hang="blow-up") == (
            "rejected"
        )


def test_an_oversized_results_file_is_refused_by_its_size(tmp_path: Path) -> None:
    from drake_imit.util.input_limits import MAX_RESULTS_BYTES

    big = tmp_path / "results.json"
    with big.open("wb") as handle:  # sparse: no disk used
        handle.truncate(MAX_RESULTS_BYTES + 1)
    assert hostile("oversized results.json", lambda: _results_input(big), seconds=10) == (
        "rejected"
    )


def test_a_grid_of_a_million_points_is_refused_before_expanding(tmp_path: Path) -> None:
    values = ", ".join(str(1 + i) for i in range(100))
    path = tmp_path / "huge.toml"
    path.write_text(
        f'base = "bekkering"\n[grid]\nseed = [{values}]\n'
        f'"demonstrations.per_condition" = [{values}]\n"solver.knots" = [{values}]\n'
    )
    load = lambda: sweep_grid.load_sweep(path)  # noqa: E731
    outcome = hostile("1M-point sweep grid", load, seconds=10, hang="blow-up")
    assert outcome == "rejected"
    with pytest.raises(InputError, match=r"grid = '1000000 points .*at most 10000"):
        sweep_grid.load_sweep(path)


def test_thousands_of_conflicting_labels_are_capped_and_a_thousand_solve_fast(
    tmp_path: Path,
) -> None:
    rng = np.random.default_rng(0)
    lines = []
    for _ in range(6700):
        lines.append(f"[[label]]\nchosen = {int(rng.integers(2))}")
        for _ in range(2):
            costs = ", ".join(f"{v:.3f}" for v in rng.uniform(0, 1, 4))
            lines.append(f"[[label.candidates]]\ngoal_costs = [{costs}]")
    path = tmp_path / "feedback.toml"
    path.write_text("\n".join(lines) + "\n")
    assert hostile("6700 feedback labels", lambda: load_feedback(path), seconds=30) == "rejected"
    labels = [(rng.uniform(0, 1, (2, 4)), int(rng.integers(2))) for _ in range(1000)]
    outcome = hostile(
        "1000 conflicting labels", lambda: learn_preference(labels), seconds=30, hang="blow-up"
    )
    assert outcome == "handled"
    learned = learn_preference(labels)
    assert not learned.feasible and 1 <= len(learned.conflicting) <= 6
    rest = [labels[i] for i in learned.conflicting]
    assert not learn_preference(rest).feasible  # the set conflicts; minimality: test_preference


# ---------------------------------------------------------------- 5. folders that stay consistent


class _FakeExperiment:
    def __init__(self) -> None:
        self.results = typed({"conditions": []})


def _fake_outputs(monkeypatch: pytest.MonkeyPatch, figure: str, *, interrupt: bool) -> None:
    monkeypatch.setattr(experiment, "run_experiment", lambda *a, **k: _FakeExperiment())
    monkeypatch.setattr(report, "summary_text", lambda results: "summary")

    def write(exp: Any, out: Path) -> list[Path]:
        (out / "figures").mkdir()
        (out / "figures" / figure).write_text(figure)
        if interrupt:
            raise KeyboardInterrupt
        (out / "results.json").write_text(json.dumps({"run": figure}))
        return []

    monkeypatch.setattr(report, "write_outputs", write)


def test_an_interrupted_rerun_leaves_the_previous_folder_whole_and_user_files_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    _fake_outputs(monkeypatch, "first.png", interrupt=False)
    assert run_cli(["experiment", "--out", str(out), "--quiet"])[0] == 0
    (out / "notes.txt").write_text("mine\n")  # a user's own file
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    _fake_outputs(monkeypatch, "second.png", interrupt=True)
    status, _, err = run_cli(["experiment", "--out", str(out), "--quiet"])
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    behaved = status == 130 and after == before
    LEDGER.attack("interrupted rerun into an existing --out", "handled" if behaved else "data lost")
    assert status == 130 and "no partial result was written" in err
    assert after == before
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    assert leftovers == []  # no staging folder left, nor the lock file

    _fake_outputs(monkeypatch, "third.png", interrupt=False)
    assert run_cli(["experiment", "--out", str(out), "--quiet"])[0] == 0
    assert sorted(p.name for p in (out / "figures").iterdir()) == ["third.png"]  # no mix
    assert (out / "notes.txt").read_text() == "mine\n"


def test_a_second_run_into_a_locked_output_folder_exits_2_at_once(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    out = tmp_path / "out"
    _fake_outputs(monkeypatch, "x.png", interrupt=False)
    with output_folder.locked(tmp_path / ".out.lock", out):
        outcome, _status, err = cli_attack(
            "two runs into one --out", ["experiment", "--out", str(out), "--quiet"], seconds=10
        )
    assert outcome == "rejected" and "another drake-imit run" in err
    assert not out.exists()


def test_a_run_leaves_no_lock_file_and_a_lock_taken_on_a_removed_file_is_retaken(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The lock file goes with the run that held it; a run whose open came just before the
    holder removed it (its flock then lands on the removed file) locks the new file instead,
    so two runs never both hold the folder."""
    import fcntl

    lock, out = tmp_path / ".out.lock", tmp_path / "out"
    with output_folder.locked(lock, out):
        assert lock.exists()
    assert not lock.exists()
    real_flock, removed = fcntl.flock, []

    def flock_after_the_holder_let_go(fd: int, operation: int) -> None:
        if not removed:  # the holder removes the file between our open and our flock
            removed.append(True)
            lock.unlink()
        real_flock(fd, operation)

    monkeypatch.setattr(output_folder.fcntl, "flock", flock_after_the_holder_let_go)
    with output_folder.locked(lock, out):
        monkeypatch.setattr(output_folder.fcntl, "flock", real_flock)
        assert lock.exists()  # the lock is held on the file at the path
        with (
            pytest.raises(InputError, match="another drake-imit run"),
            output_folder.locked(lock, out),
        ):
            pass
    assert not lock.exists()


def test_a_second_sweep_into_a_locked_folder_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "bekkering"\n[grid]\nseed = [1]\n')
    sweep = sweep_grid.load_sweep(path)
    out = tmp_path / "out"
    out.mkdir()
    with output_folder.locked(out / sweep_runner.LOCK_FILE, out):
        outcome = hostile(
            "two sweeps into one folder",
            lambda: sweep_runner.run_sweep(sweep, out, serial=True),
            seconds=10,
        )
    assert outcome == "rejected"
    assert not (out / sweep_runner.RESULTS_FILE).exists()


# ---------------------------------------------------------------- 6. crashes that must be exit 2


@pytest.mark.parametrize(
    "text",
    [
        "{}",
        "[]",
        "[" * 100_000 + "]" * 100_000,
        '{"conditions": [{"id": 1}]}',
        '{"format": 3, "conditions": []}',  # an integer format is a version 1-2 file's
        '{"format": "drake-imit-results", "format_version": 4, "conditions": []}',  # later
        '{"format": 2, "warnings": ["free text"], "conditions": []}',  # format 2: records
    ],
)
def test_results_files_that_are_not_results_exit_2(tmp_path: Path, text: str) -> None:
    path = tmp_path / "results.json"
    path.write_text(text)
    outcome, _, err = cli_attack(
        "malformed --results",
        ["preference-map", "--results", str(path), "--out", str(tmp_path / "o")],
    )
    assert outcome == "rejected", err
    assert str(path) in err
    if '"format"' in text:
        assert any(s in err for s in ("format = 3", "format_version = 4", "warnings[0]")), err


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("label = [1, 2]\n", "label[0]"),
        ("lable = 1\n[[label]]\nchosen = 0\n", "lable"),
        ("[[label]]\nchosen = 0\ncolour = 1\n", "label[0].colour"),
    ],
)
def test_feedback_files_with_bad_labels_or_unknown_keys_exit_2(
    tmp_path: Path, text: str, field: str
) -> None:
    path = tmp_path / "feedback.toml"
    path.write_text(text)
    outcome, _, err = cli_attack("malformed feedback file", ["learn-preference", str(path)])
    assert outcome == "rejected", err
    assert f"{path}: {field}" in err


@pytest.mark.parametrize("value", ["nan", "inf", "-inf"])
def test_sweep_grid_values_nan_or_inf_exit_2(tmp_path: Path, value: str) -> None:
    path = tmp_path / "s.toml"
    path.write_text(f'base = "bekkering"\n[grid]\n"sensors.joint_noise_deg" = [{value}]\n')
    outcome, _, err = cli_attack(
        "sweep grid nan/inf", ["sweep", str(path), "--out", str(tmp_path / "o")]
    )
    assert outcome == "rejected", err
    assert "grid.sensors.joint_noise_deg" in err


def test_an_unknown_scheduler_scheme_exits_2(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "bekkering"\n[grid]\nseed = [1]\n')
    outcome, _, err = cli_attack(
        "--scheduler foo://x",
        ["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", "foo://x"],
    )
    assert outcome == "rejected", err
    assert "--scheduler = 'foo://x'" in err


def test_a_results_jsonl_line_with_only_an_id_exits_2(tmp_path: Path) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "bekkering"\n[grid]\nseed = [1]\n')
    out = tmp_path / "o"
    out.mkdir()
    (out / "results.jsonl").write_text('{"id": "abc"}\n')
    outcome, _, err = cli_attack(
        "results.jsonl line with only an id", ["sweep", str(path), "--out", str(out)]
    )
    assert outcome == "rejected", err
    assert "results.jsonl: line 1" in err


def test_an_extends_symlink_loop_exits_2(tmp_path: Path) -> None:
    loop = tmp_path / "loop.toml"
    loop.symlink_to(loop)
    child = tmp_path / "child.toml"
    child.write_text('extends = "loop.toml"\n')
    outcome, _, err = cli_attack("extends symlink loop", ["kinematics", str(child)])
    assert outcome == "rejected", err
    assert "child.toml: extends = 'loop.toml'" in err


def test_a_sweep_point_with_a_missing_robot_model_is_refused_before_submission(
    tmp_path: Path,
) -> None:
    path = tmp_path / "s.toml"
    path.write_text(
        'base = "bekkering"\n[grid]\n"robot.model" = ["hoap2_arms.urdf", "no_such_robot.urdf"]\n'
    )
    outcome, _, err = cli_attack(
        "sweep with a missing robot model", ["sweep", str(path), "--out", str(tmp_path / "o")]
    )
    assert outcome == "rejected", err
    assert "robot.model = 'no_such_robot.urdf'" in err
    assert not (tmp_path / "o").exists()  # nothing started


def test_a_late_input_error_names_the_scenario_file() -> None:
    from drake_imit.checks.setup_checks import naming_the_scenario

    scenario = load_scenario()
    pattern = r"^\S*bekkering.toml: fixed_value = 1.0: expected"
    with pytest.raises(InputError, match=pattern), naming_the_scenario(scenario.source):
        raise InputError.at(None, "fixed_value", 1.0, "a weight in [0, 1)")
    LEDGER.attack("late error naming <input>", "rejected")


@pytest.mark.slow
def test_a_laterality_only_preference_runs_end_to_end_and_writes_results(
    small: Path, tmp_path: Path
) -> None:
    """Issue 18: the figure failed after all the work and results.json was lost."""
    scenario = small.with_name("laterality.toml")
    scenario.write_text(SMALL_SCENARIO + "[preferences]\nlaterality = [0.0, 0.0, 0.0, 1.0]\n")
    out = tmp_path / "out"
    _outcome, status, err = cli_attack(
        "preference [0, 0, 0, 1] end to end",
        ["experiment", str(scenario), "--out", str(out), "--quiet"],
        seconds=300,
        expect=0,
    )
    assert status == 0, err
    results = json.loads((out / "results.json").read_text())
    assert "laterality" in results["conditions"][0]["preferences"]  # extends merges tables
    assert (out / "figures" / "preference_map_right-contralateral-dots.png").stat().st_size > 0


def test_an_interrupted_sweep_says_its_finished_points_are_kept(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "s.toml"
    path.write_text('base = "bekkering"\n[grid]\nseed = [1]\n')

    def interrupted(*args: Any, **kwargs: Any) -> int:
        raise KeyboardInterrupt

    monkeypatch.setattr(sweep_runner, "sweep_command", interrupted)
    status, _, err = run_cli(["sweep", str(path), "--out", str(tmp_path / "o")])
    assert status == cli.EXIT_INTERRUPTED
    assert "finished points are kept" in err and "no partial result" not in err


# ---------------------------------------------------------------- 7. errors that blame the input


LABELS_OF_S01 = '[[trial]]\ntrial = "s01"\narm = "right"\ngesture = "contralateral"\ndots = true\n'


@pytest.mark.parametrize("kind", ["c3d", "bvh"])
def test_import_names_a_missing_capture_file_not_the_labels(tmp_path: Path, kind: str) -> None:
    labels = tmp_path / "labels.toml"
    labels.write_text(LABELS_OF_S01)
    missing = tmp_path / f"nope.{kind}"
    outcome, _status, err = cli_attack(
        "import: a capture file that does not exist",
        ["import", kind, str(missing), "--labels", str(labels), "--out", str(tmp_path / "o")],
        seconds=30,
    )
    assert outcome == "rejected", err
    assert f"{missing}: {kind.upper()} file not found" in err and "labels.toml" not in err
    assert not (tmp_path / "o").exists()


def test_a_sweep_point_no_arm_reaches_exits_2_naming_the_sweep_file_before_any_worker(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = tmp_path / "sweep.toml"
    path.write_text('base = "bekkering"\nsimulate = false\n[grid]\n"dots.y_m" = [0.05, 0.5]\n')

    def no_worker(*args: Any, **kwargs: Any) -> None:
        raise AssertionError("a worker was started")

    monkeypatch.setattr(sweep_runner, "_run_dask", no_worker)
    monkeypatch.setattr(sweep_runner, "_run_serial", no_worker)
    outcome, _status, err = cli_attack(
        "sweep point that no arm reaches", ["sweep", str(path), "--out", str(tmp_path / "o")]
    )
    assert outcome == "rejected", err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"drake-imit: error: {path}: grid point ")
    assert '{"dots.y_m":0.5}' in line and "dots[0].position_m" in line and "reaches" in line
    assert not (tmp_path / "o").exists()


def test_too_few_demonstrations_of_a_condition_name_the_manifest_not_the_scenario(
    demo_folder: Path, small: Path, tmp_path: Path
) -> None:
    demos = load_demonstrations(demo_folder)
    folder = write_demonstrations(demos[:1], tmp_path / "one")
    outcome, _status, err = cli_attack(
        "demonstrations: one of a condition",
        ["experiment", str(small), "--demos", str(folder), "--out", str(tmp_path / "out")],
    )
    assert outcome == "rejected", err
    assert f"{folder / 'manifest.toml'}: demonstrations[right-contralateral-dots] = 1" in err
    assert "expected at least 2" in err and f"{small}:" not in err
    assert not (tmp_path / "out").exists()


def test_an_unknown_preference_option_names_the_option_not_the_scenario(tmp_path: Path) -> None:
    outcome, _status, err = cli_attack(
        "--preference typo",
        ["experiment", "--preference", "goal_direct", "--out", str(tmp_path / "out")],
        seconds=30,
    )
    assert outcome == "rejected", err
    assert "error: --preference = 'goal_direct': expected one of" in err
    assert "goal_directed" in err and "bekkering.toml: preferences" not in err


def test_a_missing_robot_model_names_the_scenario_file_and_field(small: Path) -> None:
    scenario = small.with_name("nope_robot.toml")
    scenario.write_text(SMALL_SCENARIO + '[robot]\nmodel = "nope.urdf"\n')
    outcome, _status, err = cli_attack(
        "robot model that does not exist", ["kinematics", str(scenario)], seconds=30
    )
    assert outcome == "rejected", err
    assert f"{scenario}: robot.model = 'nope.urdf': expected an existing model file" in err
    with pytest.raises(InputError, match=r"robot.model = 'sub/nope.urdf'.*no such file"):
        scenario_from_dict(edited(robot={"model": "sub/nope.urdf"}), source=scenario)
    uri = "package://drake_imit_models/nope.urdf"  # resolved with Drake's package map
    scenario.write_text(SMALL_SCENARIO + f'[robot]\nmodel = "{uri}"\n')
    outcome, _status, err = cli_attack(
        "robot model that does not exist", ["kinematics", str(scenario)], seconds=30
    )
    assert outcome == "rejected", err
    assert f"{scenario}: robot.model = '{uri}': no such file in its package" in err


@pytest.fixture
def a_file(tmp_path: Path) -> Path:
    path = tmp_path / "afile"
    path.write_text("not a folder\n")
    return path


@pytest.mark.parametrize("command", ["experiment", "preference-map", "demonstrate"])
def test_an_output_folder_under_a_file_says_so(
    a_file: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    _fake_outputs(monkeypatch, "x.png", interrupt=False)
    results = tmp_path / "results.json"
    results.write_text(json.dumps(crafted_results("c")))
    extra = ["--results", str(results)] if command == "preference-map" else []
    for out, said in (
        (a_file / "sub", f"{a_file / 'sub'}: output folder's parent {a_file} is a file"),
        (a_file / "sub" / "deeper", f"{a_file}, on the output folder's path, is a file"),
    ):
        outcome, _status, err = cli_attack(
            "--out under a file", [command, *extra, "--out", str(out)], seconds=30
        )
        assert outcome == "rejected", err
        assert said in err, err


def test_an_output_folder_on_a_file_system_without_files_says_so() -> None:
    if not Path("/proc/self").is_dir():
        pytest.skip("no /proc")
    with pytest.raises(
        InputError, match=r"^/proc/nu_out: cannot create the output folder in /proc"
    ):
        output_folder.check_output_folder("/proc/nu_out")
    LEDGER.attack("--out in /proc", "rejected")


def test_an_empty_output_folder_is_refused(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    _fake_outputs(monkeypatch, "x.png", interrupt=False)
    monkeypatch.chdir(tmp_path)
    for argv in (["experiment", "--out", ""], ["preference-map", "--out", ""]):
        outcome, _status, err = cli_attack("--out ''", argv, seconds=10)
        assert outcome == "rejected", err
        assert "argument --out: '': expected a path" in err
    assert list(tmp_path.iterdir()) == []


def test_an_experiment_into_the_working_folder_or_around_it_is_refused(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    _fake_outputs(monkeypatch, "x.png", interrupt=False)
    here = tmp_path / "work" / "here"
    here.mkdir(parents=True)
    (here / "mine.txt").write_text("mine\n")
    monkeypatch.chdir(here)
    for out, said in ((".", "is the current folder"), (str(tmp_path), "contains the current")):
        outcome, _status, err = cli_attack(
            "--out is or contains the working folder", ["experiment", "--out", out], seconds=10
        )
        assert outcome == "rejected", err
        assert f"{out}: output folder {said}" in err and "replaced as a whole" in err
    assert Path.cwd() == here and (here / "mine.txt").read_text() == "mine\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["work"]  # no lock, no staging
    assert sorted(p.name for p in (tmp_path / "work").iterdir()) == ["here"]


def test_demonstrate_writes_its_set_whole_and_never_over_one_it_did_not_write(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``demonstrate`` replaced a set file by file: interrupted, it left old and new files mixed
    under the old manifest (and said nothing had been written), and it overwrote a
    hand-recorded set without a word. Now the set is staged and swapped in whole, a rerun
    replaces its own set, and a folder holding files no run wrote is refused."""
    from drake_imit.encoding import recordings_write as recordings

    out = tmp_path / "demos"
    assert run_cli(["demonstrate", "--out", str(out)])[0] == 0
    first = {p.name: p.read_bytes() for p in out.iterdir()}
    real_write = recordings.write_demonstrations

    def write_then_interrupt(demos, folder, **kwargs):
        real_write(demos[: len(demos) // 2], folder, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(recordings, "write_demonstrations", write_then_interrupt)
    status, _, err = run_cli(["demonstrate", "dots_close", "--out", str(out)])
    assert status == 130 and "no partial result was written" in err
    assert {p.name: p.read_bytes() for p in out.iterdir()} == first
    monkeypatch.setattr(recordings, "write_demonstrations", real_write)

    assert run_cli(["demonstrate", "dots_close", "--out", str(out)])[0] == 0  # its own set
    assert 'scenario = "dots_close"' in (out / "manifest.toml").read_text()

    recorded = tmp_path / "recorded"  # a set written by hand: no file list of a run
    write_demonstrations(synthesise_demonstrations(load_scenario())[:4], recorded)
    before = {p.name: p.read_bytes() for p in recorded.iterdir()}
    outcome, status, err = cli_attack(
        "demonstrate over a recorded set", ["demonstrate", "--out", str(recorded)]
    )
    assert outcome == "rejected" and "not written by a drake-imit run" in err
    assert {p.name: p.read_bytes() for p in recorded.iterdir()} == before


def test_a_scenario_whose_synthetic_demonstrator_misses_its_gestures_names_the_scenario(
    tmp_path: Path,
) -> None:
    """A demonstrator placed 3 m from the table (a value the loader accepts) made gestures
    that failed the label check, blamed on a ``<demonstrations>`` file the user never wrote;
    now the scenario file and the settings that shape the demonstrator are named."""
    text = default_scenario_path().read_text()
    near = "base_position_m = [0.55, 0.0, 0.35]"
    assert near in text
    path = tmp_path / "far.toml"
    path.write_text(text.replace(near, "base_position_m = [3.0, 0.0, 0.35]"))
    outcome, _status, err = cli_attack(
        "a demonstrator too far to make its gestures",
        ["experiment", str(path), "--out", str(tmp_path / "out")],
    )
    assert outcome == "rejected"
    assert f"drake-imit: error: {path}: the demonstrator this scenario sets up" in err
    assert "[demonstrator] base_position_m" in err and "<demonstrations>" not in err
