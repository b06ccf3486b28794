"""Injected faults (issue 9): each one must end in the documented behaviour.

* a solver that throws, returns NaN or runs out of time: the next solver is
  tried, then the warm start (the baseline) is kept; ``attempts`` in
  ``results.json`` records every try and its status;
* a dot that is never detected: its weights w3 are exactly 0 and nothing in the
  results is NaN; a sensor dropout (NaN camera frames): the run completes;
* an unreachable dot: the run completes and reports the best reach;
* a crash or a failure mid-write: the old file stays, no temporary file is left;
* the output folder becoming unwritable mid-run: one line, status 2, no results.json.

Every fault is counted in the reliability ledger (``tests/reliability.py``).
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import time
import tomllib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reliability import LEDGER

from drake_imit import experiment
from drake_imit.cli import main
from drake_imit.encoding.condition import encode_condition
from drake_imit.encoding.demonstration import Demonstration
from drake_imit.encoding.demonstrations import synthesise_demonstrations
from drake_imit.experiment import calibrated_ramps, encoding_inputs, robot_setup
from drake_imit.io.scenario import ARMS, Scenario, default_scenario_path
from drake_imit.io.scenario_files import scenario_from_dict
from drake_imit.reproduction import solvers
from drake_imit.reproduction.baseline import Rollouts, reproduce_baseline
from drake_imit.reproduction.condition_model import robot_reference
from drake_imit.reproduction.cost import goal_costs, total_cost
from drake_imit.reproduction.program import RawSolution
from drake_imit.util import atomic_io
from drake_imit.util.errors import InputError

DEFAULT = tomllib.loads(default_scenario_path().read_text())


def small_scenario(dots: list[list[float]] | None = None, **solver: Any) -> Scenario:
    """One condition (right arm, contralateral, dots), 3 demonstrations, fast calibration."""
    data = copy.deepcopy(DEFAULT)
    data["demonstrations"].update(
        arms=["right"], gestures=["contralateral"], dots=[True], per_condition=3
    )
    data["ramp"]["calibration_duration_s"] = 20.0
    data["solver"].update(knots=20, **solver)
    for dot, position in zip(data["dots"], dots or [], strict=False):
        dot["position_m"] = position
    return scenario_from_dict(data, source=default_scenario_path())


# -- injected solvers ------------------------------------------------------------------
# (``**options``: the further starts solve_program hands the Gauss-Newton solvers)


def throws(
    program: Any, X0: np.ndarray, *, tolerance: float, max_time_s: float, **options: Any
) -> RawSolution:
    raise RuntimeError("injected solver failure\nsecond line")


def returns_nan(
    program: Any, X0: np.ndarray, *, tolerance: float, max_time_s: float, **options: Any
) -> RawSolution:
    return RawSolution(np.full_like(X0, np.nan), True, "injected NaN", 1)


def times_out(
    program: Any, X0: np.ndarray, *, tolerance: float, max_time_s: float, **options: Any
) -> RawSolution:
    time.sleep(min(max_time_s, 0.05))
    return RawSolution(X0 + 0.01, False, "time limit (injected)", None)


def returns_start(
    program: Any, X0: np.ndarray, *, tolerance: float, max_time_s: float, **options: Any
) -> RawSolution:
    return RawSolution(X0.copy(), True, "injected success", 0)


FAULTY = {"gauss_newton": throws, "snopt": returns_nan, "ipopt": times_out}
ORDER = ["gauss_newton", "snopt", "ipopt"]


@pytest.fixture
def faulty_solvers(monkeypatch: pytest.MonkeyPatch) -> None:
    """gauss_newton throws, snopt returns NaN, ipopt times out, scipy returns its start."""
    for name, function in {**FAULTY, "scipy": returns_start, "nlopt": returns_start}.items():
        monkeypatch.setitem(solvers.SOLVER_FUNCTIONS, name, function)


@pytest.fixture(scope="module")
def stages() -> dict[str, Any]:
    """The experiment's stages up to the baseline, for one candidate (built once)."""
    scenario = small_scenario()
    setup = robot_setup(scenario.robot)
    kin, rest, limits, rest_hand = (
        setup.kinematics,
        setup.rest_posture,
        setup.limits,
        setup.rest_hand_m,
    )
    demos = synthesise_demonstrations(scenario)
    ramps = calibrated_ramps(scenario)
    encoded = encode_condition(scenario.conditions[0], demos, ramps, **encoding_inputs(scenario))
    reference, candidates = robot_reference(encoded, rest_hand, rest, ramps)
    candidate = candidates[0]
    alpha = np.asarray(scenario.preference("goal_directed"))
    rollouts = Rollouts(kin, candidate, reference, rest, limits[candidate.arm])
    base = reproduce_baseline(rollouts, alpha)
    return dict(scenario=scenario, kin=kin, rest=rest, limits=limits[candidate.arm],
                reference=reference, candidate=candidate, alpha=alpha, baseline=base)  # fmt: skip


def reproduce_with(stages: dict[str, Any], order: list[str]) -> solvers.ProgramResult:
    settings = stages["scenario"].solver
    settings = type(settings)(
        knots=settings.knots, solvers=tuple(order), tolerance=1e-6, max_time_s=1.0
    )
    s = stages
    request = solvers.ReproductionRequest(
        s["kin"], s["candidate"], s["reference"], s["rest"], s["limits"], settings
    )
    return solvers.reproduce(request, s["alpha"], s["baseline"])


@pytest.mark.parametrize("fault", ORDER)
def test_a_faulty_solver_is_recorded_and_the_next_one_used(
    fault: str, stages: dict[str, Any], faulty_solvers: None
) -> None:
    result = reproduce_with(stages, [fault, "scipy"])
    names = [name for name, _ in result.attempts]
    status = dict(result.attempts)[fault]
    expected = {"gauss_newton": "error: injected solver failure", "snopt": "NaN in solution",
                "ipopt": "time limit"}[fault]  # fmt: skip
    behaved = (
        names == [fault, "scipy"]
        and expected in status
        and "\n" not in status
        and math.isfinite(result.J_tot)
        and result.J_tot <= stages["baseline"].J_tot + 1e-12
    )
    LEDGER.fault(f"solver {fault} fails ({expected})", behaved=behaved)
    assert names == [fault, "scipy"], result.attempts
    assert expected in status and "\n" not in status
    assert result.solver == "scipy"
    assert math.isfinite(result.J_tot) and result.J_tot <= stages["baseline"].J_tot + 1e-12


def test_when_every_solver_fails_the_baseline_is_kept(
    stages: dict[str, Any], faulty_solvers: None
) -> None:
    result = reproduce_with(stages, ORDER)
    base = stages["baseline"]
    behaved = (
        [name for name, _ in result.attempts] == ORDER
        and not result.success
        and result.used_warm_start
        and np.array_equal(result.joint_angles, base.joint_angles)
    )
    LEDGER.fault("every solver fails", behaved=behaved)
    assert [name for name, _ in result.attempts] == ORDER
    assert not result.success and result.used_warm_start
    np.testing.assert_array_equal(result.joint_angles, base.joint_angles)
    assert result.J_tot == pytest.approx(base.J_tot, rel=1e-9, abs=1e-12)


def test_a_solver_raising_a_linear_algebra_error_is_a_failed_attempt(
    stages: dict[str, Any], monkeypatch: pytest.MonkeyPatch
) -> None:
    def singular(program: Any, X0: np.ndarray, **_: Any) -> RawSolution:
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setitem(solvers.SOLVER_FUNCTIONS, "gauss_newton", singular)
    monkeypatch.setitem(solvers.SOLVER_FUNCTIONS, "scipy", returns_start)
    result = reproduce_with(stages, ["gauss_newton", "scipy"])
    assert [name for name, _ in result.attempts] == ["gauss_newton", "scipy"]
    assert "Singular matrix" in result.attempts[0][1]
    LEDGER.fault("solver raises LinAlgError", behaved=True)


# -- whole runs with injected faults (fast solvers injected; no simulation) -------------


def finite_everywhere(obj: Any) -> bool:
    """No NaN or infinity anywhere in a nested results dict."""
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(finite_everywhere(v) for v in obj.values())
    if isinstance(obj, list | tuple):
        return all(finite_everywhere(v) for v in obj)
    return True


def run(scenario: Scenario, demos: tuple[Demonstration, ...] | None = None) -> dict[str, Any]:
    run = experiment.run_experiment(scenario, demonstrations=demos, simulate=False)
    return run.results.to_dict()


def with_vision(demo: Demonstration, hands: np.ndarray, dots: np.ndarray) -> Demonstration:
    return Demonstration(arm=demo.arm, gesture=demo.gesture, dots_present=demo.dots_present,
                         joint_time_s=demo.joint_time_s, joint_angles=demo.joint_angles,
                         vision_time_s=demo.vision_time_s, hand_positions=hands,
                         dot_positions=dots, dot_names=demo.dot_names)  # fmt: skip


@pytest.mark.slow
def test_solver_faults_are_recorded_in_results_json(faulty_solvers: None) -> None:
    results = run(small_scenario(solvers=ORDER))
    attempts = [
        cand["program"]["attempts"]
        for cond in results["conditions"]
        for pref in cond["preferences"].values()
        for cand in pref["candidates"]
    ]
    statuses = [[a["status"] for a in each] for each in attempts]
    behaved = all(
        [a["solver"] for a in each] == ORDER
        and "error: injected" in s[0] and "NaN" in s[1] and "time limit" in s[2]
        for each, s in zip(attempts, statuses, strict=True)
    ) and finite_everywhere(results)  # fmt: skip
    LEDGER.fault("solver faults in a whole run", behaved=behaved)
    assert attempts and behaved, statuses
    for pref in (p for c in results["conditions"] for p in c["preferences"].values()):
        for cand in pref["candidates"]:
            assert cand["program"]["used_warm_start"] is True
            assert cand["J_tot"] == pytest.approx(cand["baseline"]["J_tot"], rel=1e-9, abs=1e-12)


@pytest.mark.slow
def test_a_dot_never_detected_weighs_zero_and_leaves_no_nan(faulty_solvers: None) -> None:
    scenario = small_scenario(solvers=["scipy"])
    demos = tuple(
        with_vision(d, d.hand_positions, np.full_like(d.dot_positions, np.nan))
        for d in synthesise_demonstrations(scenario)
    )
    results = run(scenario, demos)
    dot_weights = np.asarray(results["conditions"][0]["weights"]["dot"], dtype=float)
    behaved = bool(np.all(dot_weights == 0.0)) and finite_everywhere(results)
    LEDGER.fault("dot never detected", behaved=behaved)
    assert np.all(dot_weights == 0.0), dot_weights
    assert finite_everywhere(results)
    json.dumps(results, allow_nan=False)


@pytest.mark.slow
def test_a_camera_dropout_still_gives_a_complete_run(faulty_solvers: None) -> None:
    scenario = small_scenario(solvers=["scipy"])
    demos = []
    for d in synthesise_demonstrations(scenario):
        hands, dots = d.hand_positions.copy(), d.dot_positions.copy()
        m = len(d.vision_time_s)
        hands[m // 4 : m // 2] = np.nan  # a quarter of the reach unseen
        dots[m // 4 : m // 2] = np.nan
        demos.append(with_vision(d, hands, dots))
    results = run(scenario, tuple(demos))
    behaved = finite_everywhere(results) and bool(results["conditions"][0]["preferences"])
    LEDGER.fault("camera dropout", behaved=behaved)
    assert behaved
    w = results["conditions"][0]["weights"]
    flat = [v for key in ("joint", "hand", "dot") for v in np.ravel(w[key])] + [w["laterality"]]
    assert all(0.0 <= v <= 1.0 for v in flat)


def test_a_dot_neither_arm_reaches_is_refused_before_any_work() -> None:
    """Issue 18: a set-up that cannot work is refused at the start (no normal table)."""
    far = [0.55, -0.45, 0.0]  # on the table, at the demonstrator's end: out of HOAP-2's reach
    scenario = small_scenario(dots=[[0.0, 0.09, 0.0], far], solvers=["scipy"])
    with pytest.raises(InputError, match=r"bekkering.toml: dots\[1\].position_m = .*reaches"):
        run(scenario)


@pytest.mark.slow
def test_a_dot_the_crossing_arm_cannot_reach_is_reported_with_the_best_reach(
    faulty_solvers: None,
) -> None:
    far = [0.0, -0.12, 0.0]  # the ipsilateral arm reaches it; the crossing arm does not
    scenario = small_scenario(dots=[[0.0, 0.12, 0.0], far], solvers=["scipy"])
    results = run(scenario)
    candidates = [
        c for p in results["conditions"][0]["preferences"].values() for c in p["candidates"]
    ]
    to_far = [
        c
        for c in candidates
        if np.allclose(c["target_m"], far, atol=0.05) and c["arm"] == "left"  # crossing
    ]
    behaved = bool(to_far) and all(
        c["target"]["reachable"] is False and 0.05 < c["target"]["best_reach_distance_m"] < 10.0
        for c in to_far
    ) and finite_everywhere(results)  # fmt: skip
    LEDGER.fault("unreachable dot", behaved=behaved)
    assert to_far, [c["target_m"] for c in candidates]
    for c in to_far:
        target = c["target"]
        assert target["reachable"] is False
        hand = np.asarray(c["final_hand_m"])
        # the best reach is a lower bound on how close the reproduction's hand got
        assert target["best_reach_distance_m"] <= np.linalg.norm(hand - c["target_m"]) + 1e-6
        assert target["best_reach_distance_m"] > 0.05
    assert finite_everywhere(results)


# -- atomic writes -------------------------------------------------------------------------


def temp_files(folder: Path) -> list[Path]:
    return [p for p in folder.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("where", ["fsync", "replace", "write"])
@pytest.mark.parametrize("error", [OSError(28, "No space left on device"), KeyboardInterrupt()])
def test_a_writer_killed_mid_way_leaves_the_old_file(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, where: str, error: BaseException
) -> None:
    target = atomic_io.write_json(tmp_path / "results.json", {"complete": True})
    before = target.read_bytes()

    def fail(*args: Any, **kwargs: Any) -> None:
        raise error

    if where == "write":
        monkeypatch.setattr(atomic_io.os, "fdopen", lambda fd, mode: _FailingFile(fd, error))
    else:
        monkeypatch.setattr(atomic_io.os, where, fail)
    expected = InputError if isinstance(error, OSError) else KeyboardInterrupt
    with pytest.raises(expected):
        atomic_io.write_json(target, {"complete": False, "big": list(range(1000))})
    monkeypatch.undo()
    behaved = target.read_bytes() == before and not temp_files(tmp_path)
    LEDGER.fault(f"writer killed at {where} ({type(error).__name__})", behaved=behaved)
    assert target.read_bytes() == before
    assert not temp_files(tmp_path)


class _FailingFile(io.FileIO):
    """A file that writes half of the data, then fails."""

    def __init__(self, fd: int, error: BaseException) -> None:
        super().__init__(fd, "wb")
        self.error = error

    def write(self, data: Any) -> int:
        super().write(bytes(data)[: len(data) // 2])
        raise self.error


def test_a_write_failure_is_one_line_naming_the_file(tmp_path: Path) -> None:
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    with pytest.raises(InputError) as caught:
        atomic_io.write_text(blocker / "out" / "results.json", "{}")
    assert str(blocker / "out" / "results.json") in str(caught.value)
    assert "\n" not in str(caught.value)


@pytest.mark.slow
def test_an_output_folder_replaced_by_a_file_mid_run(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, faulty_solvers: None
) -> None:
    """The run writes into a staging folder beside --out (issue 18); when a file takes
    --out's place meanwhile, the swap refuses to replace it: exit 2, one line, nothing left."""
    out = tmp_path / "out"
    real = experiment.run_experiment
    scenario_file = tmp_path / "s.toml"
    scenario_file.write_text(default_scenario_path().read_text())

    def run_then_block(scenario: Scenario, **kwargs: Any) -> experiment.Experiment:
        done = real(small_scenario(solvers=["scipy"]), **{**kwargs, "simulate": False})
        out.write_text("in the way\n")  # a file takes the output folder's place mid-run
        return done

    monkeypatch.setattr(experiment, "run_experiment", run_then_block)
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(io.StringIO()):
        status = main(["experiment", str(scenario_file), "--out", str(out), "--quiet"])
    lines = stderr.getvalue().splitlines()
    behaved = status == 2 and len(lines) == 1 and "refusing to replace" in lines[0]
    LEDGER.fault("output folder replaced by a file mid-run", behaved=behaved)
    assert status == 2, stderr.getvalue()
    assert len(lines) == 1 and lines[0].startswith(f"drake-imit: error: {out}")
    assert "refusing to replace" in lines[0]
    assert out.read_text() == "in the way\n"
    assert not list(tmp_path.rglob("results.json"))
    assert not list(tmp_path.glob(".out.staging-*"))


# -- numerical invariants ------------------------------------------------------------------

simplex = st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4).filter(lambda v: sum(v) > 1e-3)


@settings(settings.get_profile("reliability"), max_examples=200)
@given(a=simplex, b=simplex, lam=st.floats(0.0, 1.0),
       G=st.lists(st.floats(0.0, 1.0), min_size=4, max_size=4))  # fmt: skip
def test_total_cost_is_linear_in_alpha_and_in_the_unit_interval(
    a: list[float], b: list[float], lam: float, G: list[float]
) -> None:
    a_, b_ = np.asarray(a) / sum(a), np.asarray(b) / sum(b)
    mixed = total_cost(lam * a_ + (1 - lam) * b_, np.asarray(G))
    assert mixed == pytest.approx(
        lam * total_cost(a_, np.asarray(G)) + (1 - lam) * total_cost(b_, np.asarray(G)), abs=1e-12
    )
    assert -1e-12 <= mixed <= 1.0 + 1e-12


@settings(settings.get_profile("reliability"), max_examples=60)
@given(seed=st.integers(0, 2**32 - 1), amplitude=st.floats(0.0, 3.0), shift=st.floats(-0.5, 0.5))
def test_goal_costs_stay_in_the_unit_interval_for_any_trajectory(
    stages: dict[str, Any], seed: int, amplitude: float, shift: float
) -> None:
    """Random perturbations of the baseline reproduction, up to wildly off: G in [0, 1]^4."""
    rng = np.random.default_rng(seed)
    base = stages["baseline"]
    reference = stages["reference"]
    T = len(reference.time_s)
    joints = base.joint_angles + amplitude * rng.standard_normal((T, 4)).cumsum(axis=0) / T
    hand = base.hand_path + shift + amplitude * 0.1 * rng.standard_normal((T, 3))
    for arm in ARMS:
        G = goal_costs(reference, arm, reference.time_s, joints, hand)
        assert G.shape == (4,) and np.all(np.isfinite(G))
        assert np.all(G >= 0.0) and np.all(G <= 1.0), G


def test_weights_are_in_the_unit_interval(stages: dict[str, Any]) -> None:
    w = stages["reference"].weights
    for value in (w.joint, w.hand, w.dot, np.atleast_1d(w.laterality)):
        assert np.all((np.asarray(value) >= 0.0) & (np.asarray(value) <= 1.0))


def test_a_fixed_seed_gives_identical_demonstrations_and_encodings() -> None:
    scenario = small_scenario()
    first, second = synthesise_demonstrations(scenario), synthesise_demonstrations(scenario)
    assert all(a.same_as(b) for a, b in zip(first, second, strict=True))
    other = synthesise_demonstrations(scenario, seed=scenario.seed + 1)
    assert not all(a.same_as(b) for a, b in zip(first, other, strict=True))
    ramps = calibrated_ramps(scenario)
    e1 = encode_condition(scenario.conditions[0], first, ramps, **encoding_inputs(scenario))
    e2 = encode_condition(scenario.conditions[0], second, ramps, **encoding_inputs(scenario))
    assert json.dumps(e1.weights.as_dict()) == json.dumps(e2.weights.as_dict())


def test_a_left_arm_demonstration_mirrors_the_right_arm_one() -> None:
    """No noise, no spread: the left-arm reach is the right-arm reach mirrored y -> -y.

    What holds: the dots exactly; the joint angles (arms swapped) within 0.5 deg
    and the hands within 5 mm -- the demonstrator's IK tracking is not exactly
    symmetric (measured: 0.32 deg, 3.0 mm).
    """
    data = copy.deepcopy(DEFAULT)
    data["demonstrations"].update(
        arms=["left", "right"], gestures=["ipsilateral"], dots=[True], per_condition=2,
        duration_spread=0.0, peak_time_spread=0.0, end_point_spread_m=0.0,
        posture_spread_deg=[0, 0, 0, 0], start_posture_spread_deg=[0, 0, 0, 0],
    )  # fmt: skip
    data["sensors"].update(joint_noise_deg=0.0, vision_noise_m=0.0)
    demos = synthesise_demonstrations(scenario_from_dict(data, source=default_scenario_path()))
    left = next(d for d in demos if d.arm == "left")
    right = next(d for d in demos if d.arm == "right")
    np.testing.assert_allclose(left.joint_angles, right.joint_angles[:, ::-1], atol=np.radians(0.5))
    mirror = np.array([1.0, -1.0, 1.0])
    np.testing.assert_allclose(
        left.hand_positions, right.hand_positions[:, ::-1] * mirror, atol=5e-3
    )
    np.testing.assert_array_equal(left.dot_positions, right.dot_positions[:, ::-1] * mirror)
