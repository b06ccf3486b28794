"""Issue 37's command-line defects, each a test recorded in the reliability ledger.

Every test here failed at ``ac711b5``: a traceback, a silent result, or a check that
``experiment`` makes and another command did not.
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
from pathlib import Path

import pytest
from reliability import LEDGER, bounded, classify_exit

from drake_imit import cli
from drake_imit.util.errors import DrakeImitError, InputError

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
ENTRY = Path(sys.executable).with_name("drake-imit")


def run_cli(argv: list[str], seconds: float = 120) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with bounded(seconds), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exit_:
            status = int(exit_.code or 0)
    return status, out.getvalue(), err.getvalue()


def rejected(kind: str, argv: list[str], *names: str) -> str:
    """``argv`` is exit 2 with one line naming each of ``names``; the line."""
    status, _out, err = run_cli(argv)
    outcome = classify_exit(status, err)
    LEDGER.attack(kind, outcome)
    assert outcome == "rejected", err
    line = err.strip().splitlines()[-1]
    assert all(name in line for name in names), line
    return line


def test_kinematics_into_a_closed_pipe_ends_quietly() -> None:
    process = subprocess.Popen(
        [str(ENTRY), "kinematics"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    process.stdout.close()  # the reader is gone before the first line, as `| true` does
    err = process.stderr.read().decode()
    process.stderr.close()
    status = process.wait(timeout=300)
    behaved = status == 0 and err == ""
    LEDGER.attack("kinematics | head (closed pipe)", "handled" if behaved else "crash")
    assert behaved, (status, err)


REST = "rest_posture_deg = [-25.0, 10.0, 0.0, 115.0]"
ELBOW = '"left_elbow_joint", drive = "elbow_flexion"'
FLEXION = '{ joint = "left_shoulder_pitch_joint", drive = "shoulder_flexion", sign = -1 }'
_G1 = (PROBLEMS / "g1.toml").read_text()
LEFT = _G1[_G1.index("left = [") : _G1.index("]\nright = [")]
LEFT_REVERSED = "left = [\n" + "\n".join(reversed(LEFT.splitlines()[1:])) + "\n"


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        (REST, REST.replace("115.0]", "170.0]"), "robot.rest_posture_deg"),
        ("base_position_m = [-0.30, 0.0, -0.032]", "base_position_m = [-1.5, 0.0, -0.032]", "dots"),
        (FLEXION, FLEXION.replace("sign = -1", "sign = 1"), "shoulder_flexion"),
        (ELBOW, ELBOW.replace("left_elbow", "right_elbow"), "robot."),  # refused, either way
        (LEFT, LEFT_REVERSED, "robot.arms.left"),
    ],
    ids=["rest past a limit", "no dot reached", "flipped sign", "other arm's joint",
         "hand to shoulder"],
)  # fmt: skip
def test_kinematics_refuses_what_the_experiment_refuses(
    tmp_path: Path, old: str, new: str, field: str
) -> None:
    text = (PROBLEMS / "g1.toml").read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace(old, new).replace(
            'extends = "bekkering.toml"', f'extends = "{PROBLEMS / "bekkering.toml"}"'
        )
    )
    rejected("kinematics of a set-up experiment refuses", ["kinematics", str(bad)], str(bad), field)


# ---------------------------------------------------------------- Dask faults


def test_a_sweep_on_a_scheduler_without_workers_says_so_and_exits_1(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from distributed import LocalCluster
    from test_sweep import FOUR_POINTS, make_task, write_sweep

    from drake_imit.analysis import sweep_grid, sweep_runner

    monkeypatch.setattr(sweep_runner, "WORKER_WAIT_S", 3.0)
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    with (
        sweep_runner._dask_quietly(),
        LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cluster,
        bounded(60),
        pytest.raises(DrakeImitError, match="no worker for 3 s; 4 point") as error,
    ):
        sweep_runner.run_sweep(sweep, tmp_path / "out", scheduler=cluster.scheduler_address,
                     task=make_task(tmp_path))  # fmt: skip
    LEDGER.attack("sweep on a scheduler with no worker", "handled")
    assert cluster.scheduler_address in str(error.value)
    # exit 1 from the command line: a DrakeImitError that is not bad input
    assert not isinstance(error.value, InputError)


class _LostFuture:
    """What distributed gives for a point whose scheduler died: no exception, status lost."""

    status = "lost"

    def exception(self, timeout: float | None = None) -> None:
        return None


class _CancelledFuture:
    status = "cancelled"

    def exception(self, timeout: float | None = None) -> None:
        from concurrent.futures import CancelledError

        raise CancelledError


@pytest.mark.parametrize("future", [_LostFuture(), _CancelledFuture()], ids=["lost", "cancelled"])
def test_a_point_a_dead_scheduler_lost_is_recorded_with_a_real_error(future: object) -> None:
    from drake_imit.analysis import sweep_runner

    text = sweep_runner._error_text(sweep_runner._failure_of(future))
    behaved = "NoneType" not in text and "scheduler died" in text and future.status in text
    LEDGER.attack("dead scheduler's point error", "handled" if behaved else "crash")
    assert behaved, text


# ---------------------------------------------------------------- memory in proportion


@pytest.mark.parametrize("seconds", [6.0])  # 60 s: the experiment, docs/performance.md
def test_smoothing_a_long_dense_signal_takes_memory_in_proportion_to_it(seconds: float) -> None:
    import tracemalloc

    import numpy as np
    from scipy.signal import savgol_filter

    from drake_imit.encoding import keypoints

    keypoints._savgol_operator.cache_clear()
    t = np.arange(0.0, seconds, 0.001)  # 1000 Hz
    x = np.column_stack([np.sin(t * k) for k in (1.0, 2.0, 3.0, 4.0)])
    tracemalloc.start()
    smoothed = keypoints.smooth(t, x)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    keypoints._savgol_operator.cache_clear()
    window = round(keypoints.SMOOTHING_S / 0.001) | 1
    assert np.allclose(smoothed, savgol_filter(x, window, 2, axis=0, mode="interp"), atol=1e-12)
    # a dense (n, n) operator: 288 MB at 6 s (28.8 GB at 60 s); the input: 192 kB
    budget = 40 * x.nbytes + 20_000_000
    LEDGER.attack(f"smoothing {seconds:g} s at 1000 Hz", "handled" if peak < budget else "blow-up")
    assert peak < budget, peak


# ---------------------------------------------------------------- arguments and labels


@pytest.mark.parametrize("points", ["0", "-3"])
def test_bench_sweep_points_out_of_range_exit_2(tmp_path: Path, points: str) -> None:
    argv = ["bench", "--sweep", "--sweep-points", points, "--out", str(tmp_path / "b")]
    rejected(f"bench --sweep-points {points}", argv, "--sweep-points", points)
    assert not (tmp_path / "b").exists()


@pytest.mark.parametrize(
    ("line", "field"),
    [("hold_s = 1e308", "cut.hold_s"), ("move_speed_m_s = 1e300", "cut.move_speed_m_s")],
)
def test_labels_cut_values_past_any_arm_motion_are_refused(
    tmp_path: Path, line: str, field: str
) -> None:
    from drake_imit.capture.mocap_trials import load_labels

    path = tmp_path / "labels.toml"
    path.write_text(f'[[trial]]\ntrial = "a"\narm = "left"\ndots = true\n[cut]\n{line}\n')
    with pytest.raises(InputError) as error:
        load_labels(path)
    LEDGER.attack(f"labels {line}", "rejected")
    assert str(path) in str(error.value) and field in str(error.value)


# ---------------------------------------------------------------- the preference map


def _results_with(candidates: list[dict]) -> dict:
    pref = {"alpha": [0.25] * 4, "candidates": candidates, "chosen": {"arm": "left"}}
    return {"conditions": [{"id": "c", "preferences": {"no_preference": pref}}]}


@pytest.mark.parametrize(
    ("costs", "n"),
    [([1e300, -1e300, 0.1, 0.2], 2), ([1.5, 0.1, 0.1, 0.0], 2), ([0.1, 0.2, 0.3, 0.4], 2000)],
    ids=["huge", "above 1", "2000 candidates"],
)
def test_preference_map_results_outside_what_eq_4_gives_exit_2(
    tmp_path: Path, costs: list[float], n: int
) -> None:
    import json

    candidates = [{"arm": "left", "gesture": "contralateral", "goal_costs": costs}]
    candidates += [{"arm": "right", "gesture": "ipsilateral", "goal_costs": [0.2, 0.1, 0.1, 1.0]}]
    candidates += candidates[-1:] * (n - 2)
    path = tmp_path / "results.json"
    path.write_text(json.dumps(_results_with(candidates)))
    argv = ["preference-map", "--results", str(path), "--out", str(tmp_path / "o")]
    rejected(
        f"preference-map goal costs {costs[0]:g}, {n} candidates", argv, str(path), "candidates"
    )


@pytest.mark.parametrize("n", [9, 20, 50])
def test_many_candidates_regions_found_at_once_equal_the_exact_enumeration(n: int) -> None:
    import numpy as np

    from drake_imit.analysis import preference_geometry

    rng = np.random.default_rng(n)
    g = rng.uniform(size=(n, 4))
    g[1] = g[0]  # a tie: two regions equal
    g[2] = g[3] * 0.5 + g[4] * 0.5  # a candidate on the others' boundary
    with bounded(30):
        fast = preference_geometry.preference_regions(g)
    exact = []
    for c in range(n):
        a, b = preference_geometry._region_halfspaces(g, c)
        exact.append(preference_geometry._polytope_vertices(a, b, np.ones((1, 4)), np.ones(1)))
    for region, vertices in zip(fast, exact, strict=True):
        assert region.vertices.shape == vertices.shape, region.candidate
        for v in vertices:
            assert np.linalg.norm(region.vertices - v, axis=1).min() < 1e-7


@pytest.mark.parametrize("ids", [["a/b", "a_b"], ["x", "x"], ["Right-dots", "right-dots"]])
def test_condition_ids_whose_file_names_collide_exit_2(tmp_path: Path, ids: list[str]) -> None:
    import json

    candidates = [
        {"arm": "left", "gesture": "contralateral", "goal_costs": [0.1, 0.2, 0.3, 0.0]},
        {"arm": "right", "gesture": "ipsilateral", "goal_costs": [0.2, 0.1, 0.1, 1.0]},
    ]
    results = _results_with(candidates)
    results["conditions"] = [{**results["conditions"][0], "id": i} for i in ids]
    path = tmp_path / "results.json"
    path.write_text(json.dumps(results))
    argv = ["preference-map", "--results", str(path), "--out", str(tmp_path / "o")]
    rejected(f"condition ids {ids} sharing a file name", argv, str(path), "conditions[1].id")
    assert not (tmp_path / "o").exists()


# ---------------------------------------------------------------- resumes and caches


def test_a_resumed_sweep_notices_a_changed_model_file(tmp_path: Path) -> None:
    from drake_imit.analysis import sweep_grid
    from drake_imit.io.scenario import packaged_models_folder

    model = tmp_path / "robot.urdf"
    model.write_text((packaged_models_folder() / "hoap2_arms.urdf").read_text())
    base = tmp_path / "base.toml"
    base.write_text(f'extends = "{PROBLEMS / "bekkering.toml"}"\n[robot]\nmodel = "{model}"\n')
    sweep_file = tmp_path / "sweep.toml"
    sweep_file.write_text(f'base = "{base}"\nsimulate = false\n[grid]\nseed = [1, 2]\n')
    before = [p.id for p in sweep_grid.load_sweep(sweep_file).points]
    assert before == [p.id for p in sweep_grid.load_sweep(sweep_file).points]  # stable
    model.write_text(model.read_text().replace("</robot>", "<!-- edited -->\n</robot>"))
    after = [p.id for p in sweep_grid.load_sweep(sweep_file).points]
    behaved = not set(before) & set(after)
    LEDGER.attack("resumed sweep with a changed model file", "handled" if behaved else "crash")
    assert behaved


def test_the_model_digest_covers_every_mesh_a_urdf_names(tmp_path: Path) -> None:
    from drake_imit.robot.model_source import model_files_digest

    mesh = tmp_path / "part.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    urdf = tmp_path / "r.urdf"
    urdf.write_text(
        '<robot name="r"><link name="a"><visual><geometry><mesh filename="part.obj"/>'
        "</geometry></visual></link></robot>"
    )
    first = model_files_digest((str(urdf),))
    mesh.write_text("v 0 0 0\nv 2 0 0\nv 0 1 0\nf 1 2 3\n")
    assert model_files_digest((str(urdf),)) != first
    mesh.unlink()
    with pytest.raises(InputError, match=r"part\.obj"):
        model_files_digest((str(urdf),))


def test_a_sweep_result_line_that_is_not_its_points_is_redone(tmp_path: Path) -> None:
    import json
    import shutil

    from test_sweep import FOUR_POINTS, invocations, make_task, write_sweep

    from drake_imit.analysis import sweep_grid, sweep_runner

    markers = tmp_path / "m"
    markers.mkdir()
    sweep = sweep_grid.load_sweep(write_sweep(tmp_path, FOUR_POINTS))
    out = tmp_path / "out"
    sweep_runner.run_sweep(sweep, out, task=make_task(markers), serial=True)
    results = out / "results.jsonl"
    lines = [json.loads(line) for line in results.read_text().splitlines()]
    lines[1]["values"] = lines[2]["values"]  # an entry claiming a point it is not the result of
    results.write_text("".join(json.dumps(line) + "\n" for line in lines))
    shutil.rmtree(markers)
    markers.mkdir()
    report = sweep_runner.run_sweep(sweep, out, task=make_task(markers), serial=True)
    behaved = report.computed_ids == (lines[1]["id"],) and invocations(markers) == {
        lines[1]["id"]: 1
    }
    LEDGER.attack("sweep result line not what it claims", "handled" if behaved else "crash")
    assert behaved, report.computed_ids
    assert report.summary["n_done"] == 4
