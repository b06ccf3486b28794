"""The Gauss-Newton SQP: its objectives, step QP, restoration and starts."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.analysis.bench import baseline_of, warm_knots
from drake_imit.reproduction.feasibility import FEASIBILITY_TOLERANCE, constraint_violations
from drake_imit.reproduction.program import hand_at_knots
from drake_imit.reproduction.solvers import solve_program
from drake_imit.reproduction.terms import HandPath, JointAngles


def test_gauss_newton_lowers_the_exact_cost_well_below_the_baseline(left):
    """The exact-cost Gauss-Newton run beats the baseline by a margin (not only the guard)."""
    program, warm, baseline = left
    result = solve_program(
        program,
        "gauss_newton",
        warm,
        fallback=(baseline.joint_angles, baseline.hand_path),
        fallback_goal_costs=baseline.goal_costs,
    )
    assert result.success, result.status
    assert not result.used_warm_start
    assert result.J_tot < 0.8 * baseline.J_tot


def test_an_infeasible_warm_start_is_made_feasible(left):
    """Knots pushed 2 cm below the table: the run restores feasibility first."""
    program, warm, _ = left
    low = warm.copy()
    P = hand_at_knots(program, low)
    k = int(np.argmin(P[1:, 2])) + 1
    # lower the hand at one knot (within the joint limits) until it is 5 mm below the table
    for joint, direction in [(j, d) for j in range(4) for d in (1.0, -1.0)]:
        trial = low.copy()
        while hand_at_knots(program, trial)[k, 2] >= -0.005:
            trial[k, joint] += 0.01 * direction
            if not program.lower[k, joint] <= trial[k, joint] <= program.upper[k, joint]:
                break
        else:
            low = trial
            break
    bad = constraint_violations(program, low)
    result = solve_program(program, "gauss_newton", low)
    assert bad["table"] > FEASIBILITY_TOLERANCE["table"]
    assert result.success, result.status
    for key, value in result.violations.items():
        assert value <= FEASIBILITY_TOLERANCE[key], key


def test_gauss_newton_satisfies_every_constraint_and_beats_the_baseline(left, case):
    program, warm, baseline = left
    result = solve_program(
        program, "gauss_newton", warm, fallback=(baseline.joint_angles, baseline.hand_path)
    )
    assert result.success, result.status
    for key, value in result.violations.items():
        assert value <= FEASIBILITY_TOLERANCE[key], key
    assert result.J_tot <= baseline.J_tot
    assert not result.used_warm_start
    dot = case.reference.dot_positions[0]
    assert np.linalg.norm(result.hand_path[-1] - dot) < 0.01


def test_a_knot_that_moves_away_from_the_torso_leaves_the_collision_rows(left):
    """A knot linearised near contact is dropped once its arm is far: the constraint's
    value never falls to 0 (Drake's smooth maximum has a floor), so "value > 0" would
    keep it, and re-linearise it at every iteration, for good."""
    from drake_imit.reproduction.step_qp import NEAR_CONTACT_M, GaussNewtonQP

    program, warm, _ = left
    rng = np.random.default_rng(5)
    postures = rng.uniform(program.lower[1], program.upper[1], size=(400, 4))
    Q = program.plant_positions(postures)
    distance = np.array([program.collision.clearance(q, 0.1) for q in Q])
    near = postures[(distance > 0.007) & (distance < NEAR_CONTACT_M - 0.001)][0]
    far = postures[np.argmax(distance)]
    qp = GaussNewtonQP(program)
    X = warm.copy()
    X[5] = near
    assert 5 in [row[0] for row in qp.collision_rows(X)]
    X[5] = far
    assert 5 not in [row[0] for row in qp.collision_rows(X)]


def test_step_is_the_step_qps_optimum_by_three_solvers(left):
    """A Gauss-Newton step solved by DAQP (the default) meets every linear row exactly and
    the linearised rows to 1e-9, some of them active; Clarabel and OSQP on the same step
    QP as a Drake program find the same step (to their tolerances) and no lower cost."""
    from drake_imit.reproduction.gauss_newton import _evaluate
    from drake_imit.reproduction.objective import Objective
    from drake_imit.reproduction.program import motion_rows
    from drake_imit.reproduction.step_qp import GaussNewtonQP, step_qp_solver

    program, warm, _ = left
    qp, drake = GaussNewtonQP(program), GaussNewtonQP(program, "clarabel")
    assert qp.solver == "daqp"
    X = warm.copy()
    X[1:] += 0.05  # away from the optimum, so that some constraints bind
    X = np.clip(X, program.lower, program.upper)
    E = _evaluate(program, X)
    W = Objective(program, "exact").weights(X, E[0])
    Y, status = qp.step(X, E, W, 1e-2, qp.collision_rows(X))
    assert Y is not None and status == "Optimal", status
    assert np.all(program.lower - 1e-12 <= Y) and np.all(program.upper + 1e-12 >= Y)
    D, bound = motion_rows(program)
    assert np.max(np.abs(D @ Y.ravel()) - bound) <= 1e-10
    rows = np.einsum("kri,ki->kr", qp.A, Y)
    assert np.all(rows >= qp.lb - 1e-9) and np.all(rows <= qp.ub + 1e-9)
    slack = np.minimum(rows - qp.lb, qp.ub - rows)[np.isfinite(qp.lb) | np.isfinite(qp.ub)]
    assert np.any(slack < 1e-9), "no linearised row is active: the test would not test the QP"

    Y_clarabel, status = drake.step(X, E, W, 1e-2, drake.collision_rows(X))
    assert Y_clarabel is not None, status

    def objective(y):
        return sum(drake.qp.prog.EvalBinding(c, y)[0] for c in drake.qp.prog.GetAllCosts())

    solver, options = step_qp_solver("osqp")
    osqp = solver.Solve(drake.qp.prog, X.ravel(), options)
    assert osqp.is_success()
    y_osqp = np.asarray(osqp.get_x_val())
    for other, atol in ((Y_clarabel.ravel(), 1e-5), (y_osqp, 2e-3)):
        assert objective(Y.ravel()) <= objective(other) + 1e-9 * abs(objective(other))
        np.testing.assert_allclose(Y.ravel(), other, atol=atol)


def test_default_path_solves_its_steps_with_daqp_and_a_drake_solver_agrees(left, monkeypatch):
    """Every step of the default solver is a DAQP solve; the same run with its step QPs
    solved by Drake's Clarabel ends at the same cost (to 1e-3, relative: Clarabel meets
    the rows to 1e-8, and the runs part there)."""
    from drake_imit.reproduction.dense_qp import DenseQP
    from drake_imit.reproduction.step_qp import GaussNewtonQP

    program, warm, _ = left
    original, calls = DenseQP.solve, []

    def counting(qp):
        calls.append(1)
        return original(qp)

    monkeypatch.setattr(DenseQP, "solve", counting)
    result = solve_program(program, "gauss_newton", warm, max_time_s=30.0)
    assert result.success
    assert len(calls) >= result.iterations > 0
    program.cache["gauss_newton"] = GaussNewtonQP(program, "clarabel")
    try:
        drake = solve_program(program, "gauss_newton", warm, max_time_s=30.0)
    finally:
        del program.cache["gauss_newton"]
    assert drake.success
    assert drake.solution_J_tot == pytest.approx(result.solution_J_tot, rel=1e-3)


def test_exact_objective_is_the_scored_cost_and_its_targets_are_the_aligned_reference(
    scenario_reach,
):
    """The "exact" merit equals eq. 4 as ``solve_program`` scores it (without the
    constant laterality term) plus the smoothness; its targets are the reference at
    the model times of the Viterbi alignment of the same knots."""
    from drake_imit.reproduction.objective import Objective
    from drake_imit.reproduction.program import densify, exact_cost
    from drake_imit.robot.clearance import hand_positions

    program, warm = scenario_reach
    X = warm.copy()
    P = hand_at_knots(program, X)
    model = Objective(program, "exact")
    _, _, G, _ = exact_cost(program, X)
    smooth = program.terms.smooth_weight * np.sum(np.diff(X, axis=0) ** 2)
    varies = [i for i, goal in enumerate(program.goals) if goal.varies]
    assert model.value(X, P) == pytest.approx(
        np.dot(program.alpha[varies], G[varies]) + smooth, rel=1e-12
    )
    reference, t = program.reference, program.reference.time_s
    Q = densify(program.knot_times, X, t)
    H = hand_positions(program.kinematics, program.arm, Q)
    joint_times, hand_times = reference.align(t, Q, H)
    W = model.weights(X, P)
    joint_target = next(m for m in W if isinstance(m, JointAngles)).target
    hand_target = next(m for m in W if isinstance(m, HandPath)).target
    for k in (3, len(X) // 2, len(X) - 1):
        expected = reference.reference_at(
            np.array([[np.interp(program.knot_times[k], t, joint_times[:, i]) for i in range(4)]]),
            np.array([np.interp(program.knot_times[k], t, hand_times)]),
        )
        np.testing.assert_allclose(joint_target[k], expected[0][0], atol=1e-12)
        np.testing.assert_allclose(hand_target[k], expected[1][0], atol=1e-12)
    assert np.max(np.abs(hand_target - program.terms.goal(HandPath).target)) > 1e-4  # it re-aligned


def test_the_fixed_time_objective_is_a_close_stand_in_for_the_exact_one(scenario_reach):
    """From the same start, minimising the aligned cost and minimising the fixed-time one
    end within 5 % of each other on the exact cost: the whole-reproduction alignment
    (final-state constrained) of a reach that keeps the reference's time course is near
    the identity."""
    from drake_imit.reproduction.gauss_newton import gauss_newton
    from drake_imit.reproduction.program import exact_cost

    program, warm = scenario_reach
    costs = {}
    for objective in ("fixed_time", "exact"):
        raw = gauss_newton(program, warm, tolerance=1e-6, max_time_s=10.0, objective=objective)
        assert raw.success, raw.status
        costs[objective] = exact_cost(program, raw.knots)[3]
    assert costs["exact"] == pytest.approx(costs["fixed_time"], rel=0.05)


def test_the_correction_projects_onto_the_linearised_constraints(left):
    """``GaussNewtonQP.project``: knots below the table come back onto the constraints
    linearised at them; knots that already satisfy them stay where they are."""
    from drake_imit.reproduction.gauss_newton import _evaluate
    from drake_imit.reproduction.step_qp import GaussNewtonQP

    program, warm, _ = left
    qp = GaussNewtonQP(program)
    warm = qp.onto_motion_limits(warm)  # the baseline does not end at rest
    E = _evaluate(program, warm)
    assert np.min(E[2][1:]) >= 0.0, "the warm start should clear the table"
    Y, status = qp.project(warm, E, qp.collision_rows(warm))
    assert status == "Optimal"
    np.testing.assert_allclose(Y, warm, atol=1e-9)
    low = warm.copy()
    k = int(np.argmin(E[2][1:, 0])) + 1  # the knot whose fingertip is lowest
    low[k, 3] -= 0.2  # straighten the elbow there: the hand goes down
    E_low = _evaluate(program, low)
    assert np.min(E_low[2][k]) < -1e-3
    Y, _ = qp.project(low, E_low, qp.collision_rows(low))
    rows = np.einsum("kri,ki->kr", qp.A, Y)
    assert np.all(rows >= qp.lb - 1e-9) and np.all(rows <= qp.ub + 1e-9)
    assert np.max(np.abs(Y - low)) > 1e-4  # it moved
    moved = np.abs(Y - low).sum(axis=1)  # most at the lowered knot (its neighbours follow
    assert int(np.argmax(moved)) == k  # only as far as the acceleration rows make them)
    far = np.abs(np.arange(len(Y)) - k) > 4
    np.testing.assert_allclose(Y[far], low[far], atol=1e-9)


def test_restoration_alone_stops_at_the_first_feasible_knots(scenario_reach):
    """The baseline goes through the table here; restore_only returns feasible knots
    (for the knot constraints) as soon as it has them, in few iterations."""
    from drake_imit.reproduction.gauss_newton import gauss_newton

    program, warm = scenario_reach
    before = constraint_violations(program, warm)
    raw = gauss_newton(program, warm, tolerance=1e-6, max_time_s=10.0, restore_only=True)
    after = constraint_violations(program, raw.knots)
    assert before["table"] > FEASIBILITY_TOLERANCE["table"]
    assert raw.success and raw.status == "restored"
    for key in ("limits", "start", "velocity", "table", "collision"):
        assert after[key] <= FEASIBILITY_TOLERANCE[key], key
    full = gauss_newton(program, warm, tolerance=1e-6, max_time_s=10.0)
    assert raw.iterations < full.iterations


def test_several_starts_go_on_from_the_one_with_the_lowest_merit(scenario_reach):
    """Given the baseline and a better feasible start (a finished run), the run goes on
    from the better one, whatever their order, and ends no higher than it."""
    from drake_imit.reproduction.gauss_newton import gauss_newton
    from drake_imit.reproduction.objective import Objective

    program, warm = scenario_reach
    good = gauss_newton(program, warm, tolerance=1e-6, max_time_s=10.0).knots

    def merit(X):
        return Objective(program, "exact").value(X, hand_at_knots(program, X))

    ends = [
        gauss_newton(program, first, tolerance=1e-6, max_time_s=10.0, starts=(second,))
        for first, second in ((warm, good), (good, warm))
    ]
    for raw in ends:
        assert raw.success, raw.status
        assert merit(raw.knots) <= merit(good) + 1e-12
    np.testing.assert_array_equal(ends[0].knots, ends[1].knots)


def test_a_feasible_start_no_step_improves_on_is_its_own_answer(default_cases):
    """Solving again from a solution is a success, no worse on the merit (here the
    crossing candidate of a goal-directed reach, where no second step is kept: it
    used to count as a failure and cost a SNOPT fallback)."""
    from drake_imit.reproduction.gauss_newton import gauss_newton
    from drake_imit.reproduction.objective import Objective

    case = default_cases["left-ipsilateral-dots/goal_directed"]
    candidate = case.candidates[1]
    program = case.program(candidate, 25)
    first = gauss_newton(
        program, warm_knots(program, baseline_of(case, candidate)), tolerance=1e-6,
        max_time_s=10.0,
    )  # fmt: skip
    again = gauss_newton(program, first.knots, tolerance=1e-6, max_time_s=10.0)
    model = Objective(program, "exact")
    assert first.success and again.success, again.status
    assert model.value(again.knots, hand_at_knots(program, again.knots)) <= model.value(
        first.knots, hand_at_knots(program, first.knots)
    )


def test_steps_from_osqp_meet_the_motion_limits_exactly(case):
    """A cold start at K = 200 binds more rows than the active set takes, so OSQP solves
    steps; its 1e-5 tolerance broke the velocity limit by 1e-3 rad/s there before the
    step was moved onto the joint, velocity and acceleration limits (and a clamped step
    that still broke the acceleration rows, by up to 220 rad/s^2, was kept)."""
    candidate = case.candidates[0]
    program = case.program(candidate, 200)
    cold = np.tile(case.rest_posture, (200, 1))
    result = solve_program(program, "gauss_newton_surrogate", cold, max_time_s=10.0)
    assert result.success, result.status
    assert result.violations["velocity"] <= 1e-9
    assert result.violations["acceleration"] <= 1e-9
    assert result.violations["limits"] == 0.0


def test_a_failed_step_qp_is_retried_with_more_damping(left, monkeypatch):
    """The step QP fails once (as OSQP did on a cold start at K = 400); the run retries the
    step with more damping instead of stopping where it is."""
    from drake_imit.reproduction.step_qp import GaussNewtonQP

    program, warm, baseline = left
    original, calls = GaussNewtonQP._solve, []

    def fails_first(self, *args, **kwargs):
        calls.append(1)
        return (None, "injected") if len(calls) == 1 else original(self, *args, **kwargs)

    monkeypatch.setattr(GaussNewtonQP, "_solve", fails_first)
    result = solve_program(
        program, "gauss_newton", warm, fallback=(baseline.joint_angles, baseline.hand_path)
    )
    assert len(calls) > 2 and result.success, result.status
    assert "step QP failed" not in result.status
    assert result.solution_J_tot < 0.8 * baseline.J_tot


def test_starts_that_never_become_feasible_share_one_time_cap(scenario_reach, monkeypatch):
    """With a table no posture clears (every point 1 m higher) no start is restored: the
    run reports the infeasibility, and the runs from the starts share one time cap, each
    getting what the ones before it left (they used to get a cap each)."""
    import dataclasses
    import itertools

    from drake_imit.reproduction import gauss_newton as gn

    program, warm = scenario_reach
    table = dataclasses.replace(program.table, lower=program.table.lower + 1.0)
    impossible = dataclasses.replace(program, table=table, cache={})
    budgets, run = [], gn._gauss_newton

    def spy(program, X0, tolerance, max_time_s, *args, **kwargs):
        budgets.append(max_time_s)
        return run(program, X0, tolerance, max_time_s, *args, **kwargs)

    monkeypatch.setattr(gn, "_gauss_newton", spy)
    cap = 10.0
    raw = gn.gauss_newton(impossible, warm, tolerance=1e-6, max_time_s=cap, starts=(warm, warm))
    assert not raw.success and raw.status.endswith("(infeasible)"), raw.status
    assert len(budgets) == 3  # one run per start, nothing run again
    assert budgets[0] <= cap and all(b < a for a, b in itertools.pairwise(budgets))
    budgets.clear()
    restored = gn.gauss_newton(
        impossible, warm, tolerance=1e-6, max_time_s=cap, restore_only=True, starts=(warm,)
    )
    assert not restored.success and restored.iterations > 0
    assert len(budgets) == 2  # the restorations alone: nothing is run again


def test_a_reproduction_ends_at_rest_within_the_acceleration_limit(left):
    """The held last interval and the second-difference rows hold on the default path's
    answer: the last two knots are equal (zero velocity at the end) and the arm starts
    and moves within the acceleration limit."""
    from drake_imit.reproduction.program import ACCELERATION_LIMIT
    from drake_imit.reproduction.solvers import solve_program

    program, warm, _ = left
    result = solve_program(program, "gauss_newton", warm)
    assert result.success, result.status
    X = result.knot_angles
    np.testing.assert_allclose(X[-1], X[-2], atol=1e-9)
    h = float(np.mean(np.diff(program.knot_times)))
    assert np.max(np.abs(np.diff(X, n=2, axis=0))) <= ACCELERATION_LIMIT * h**2 + 1e-9
    assert np.max(np.abs(X[1] - X[0])) <= ACCELERATION_LIMIT * h**2 + 1e-9  # from rest


def test_the_end_reach_constraint_moves_the_final_hand(case, left):
    """With an end reach 3 cm from where the free answer ends, the answer ends within its
    radius (and the free answer did not)."""
    from drake_imit.reproduction.program import build_program
    from drake_imit.reproduction.solvers import solve_program
    from drake_imit.robot.robot_model import ArmLimits

    program, warm, _ = left
    free = solve_program(program, "gauss_newton", warm)
    target = free.hand_path[-1] + np.array([0.0, 0.03, 0.01])
    limits = ArmLimits(program.lower[1], program.upper[1])
    reach = build_program(
        program.kinematics, program.candidate, program.reference, program.alpha,
        program.rest_posture, limits, knots=program.knots, end_reach=(target, 0.01),
    )  # fmt: skip
    result = solve_program(reach, "gauss_newton", warm, starts=(free.knot_angles,))
    assert result.success, result.status
    assert np.linalg.norm(result.hand_path[-1] - target) <= 0.01 + 1e-4
    assert np.linalg.norm(free.hand_path[-1] - target) > 0.02


@pytest.mark.parametrize(
    "label, arm",
    [
        ("right-contralateral-dots/goal_directed", "left"),
        ("right-ipsilateral-dots/goal_directed", "right"),
    ],
)
def test_the_surrogate_run_does_not_stop_short_along_a_curved_constraint(default_cases, label, arm):
    """Where the optimum slides along the curved torso constraint, steps that the second-order
    correction pulls back are rejected; such a rejection, or a small gain under heavy damping,
    is no convergence. The surrogate run ends no higher than SNOPT's and IPOPT's optima from the
    same start (it stopped 0.6 % and 4e-5 above them, judging the corrected step's gain)."""
    case = default_cases[label]
    candidate = next(c for c in case.candidates if c.arm == arm)
    program = case.program(candidate, 25)
    warm = warm_knots(program, baseline_of(case, candidate))
    gn = solve_program(program, "gauss_newton_surrogate", warm, tolerance=1e-6, max_time_s=10.0)
    assert gn.success, gn.status
    for solver in ("snopt", "ipopt"):
        other = solve_program(program, solver, warm, tolerance=1e-6, max_time_s=10.0)
        if other.success:
            assert gn.solution_surrogate <= other.solution_surrogate * (1 + 1e-5), solver
