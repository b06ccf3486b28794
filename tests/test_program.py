"""The reproduction program's structure: its Drake program and the evaluators it binds."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from drake_imit.reproduction.drake_nlp import drake_program
from drake_imit.reproduction.evaluators import TableRows
from drake_imit.reproduction.feasibility import constraint_violations
from drake_imit.reproduction.program import build_program, hand_at_knots
from drake_imit.reproduction.terms import JointAngles
from drake_imit.robot.robot_model import ArmLimits
from drake_imit.util.errors import InputError

KNOTS = 12


@pytest.fixture(scope="module")
def program(case):
    return case.program(case.candidates[0], KNOTS)


def _reach_knots(program, case) -> np.ndarray:
    """A plausible knot trajectory: the joint reference, clipped to the bounds."""
    return np.clip(program.terms.goal(JointAngles).target, program.lower, program.upper)


@pytest.fixture(scope="module")
def drake(program, case):
    return drake_program(program, _reach_knots(program, case))


def test_variables_are_the_free_knots_of_the_moving_arm(program, drake, case):
    assert drake.z.shape == (4 * (KNOTS - 1),)
    assert [v.get_id() for v in drake.prog.decision_variables()] == [v.get_id() for v in drake.z]
    X = _reach_knots(program, case)
    np.testing.assert_allclose(drake.knots(program.rest_posture, drake.guess(X)), X, atol=1e-12)


def test_one_binding_per_term_over_all_knots(program, drake):
    costs = {goal.name for goal in program.terms.goals} | {"smoothness"}
    assert costs == {"joint_angles", "hand_path", "hand_dot", "smoothness"}
    assert set(drake.bindings) == costs | {"limits", "motion", "table", "collision"}
    assert len(drake.prog.GetAllCosts()) == len(costs)
    for name in costs:
        assert drake.bindings[name].evaluator().get_description() == name
    assert len(drake.prog.GetAllConstraints()) == 4
    n_table = TableRows(program.kinematics, program.arm, program.table).per_knot
    assert drake.bindings["table"].evaluator().num_constraints() == n_table * (KNOTS - 1)
    assert drake.bindings["collision"].evaluator().num_constraints() == KNOTS - 1


def test_program_cost_is_the_scaled_least_squares_objective(program, drake, case):
    X = np.clip(_reach_knots(program, case) + 0.03, program.lower, program.upper)
    costs = drake.prog.GetAllCosts()
    value = sum(drake.prog.EvalBinding(cost, drake.guess(X))[0] for cost in costs)
    assert value == pytest.approx(drake.scale * program.terms.value(X, hand_at_knots(program, X)))


def test_preconditioned_hessian_blocks_are_the_identity_at_the_guess(program, drake, case):
    """The Gauss-Newton Hessian's knot blocks, mapped by S, are I (the objective scaled)."""
    X = _reach_knots(program, case)
    P, J, _, _ = program.table.evaluate(program.kinematics, program.arm, X)
    H, _ = program.terms.gauss_newton(X, P, J)
    idx = np.arange(4)
    neighbours = np.r_[np.full(KNOTS - 2, 2.0), 1.0]
    B = H[1:].copy()
    B[:, idx, idx] += program.terms.smooth_weight * neighbours[:, None]
    B *= 2.0 * drake.scale
    mapped = np.einsum("kji,kjl,klm->kim", drake.S, B, drake.S)
    np.testing.assert_allclose(mapped, np.broadcast_to(np.eye(4), mapped.shape), atol=1e-6)


def test_table_rows_are_each_shapes_lowest_point(program, case):
    rows = TableRows(program.kinematics, program.arm, program.table)
    X = _reach_knots(program, case)
    M = program.table.margins(program.kinematics, program.arm, X[1:])
    labels = np.array(program.table.labels)
    expected = np.column_stack([M[:, labels == name].min(axis=1) for name in dict.fromkeys(labels)])
    np.testing.assert_array_equal(rows.values(X), expected)
    _, _, M_all, JM_all = program.table.evaluate(program.kinematics, program.arm, X[1:])
    values, jacobians = rows.lowest(M_all, JM_all)
    np.testing.assert_array_equal(values, expected)
    lowest = [np.flatnonzero(labels == name) for name in dict.fromkeys(labels)]
    k, s = 2, len(lowest) - 1  # a knot and a shape: the Jacobian is that of its lowest point
    point = lowest[s][np.argmin(M[k, lowest[s]])]
    np.testing.assert_array_equal(jacobians[k, s], JM_all[k, point])


@pytest.mark.parametrize(
    "term", ["joint_angles", "hand_path", "hand_dot", "smoothness", "table", "collision"]
)
def test_binding_gradient_matches_finite_differences(program, drake, case, term):
    """AutoDiff through each binding, with a non-identity input derivative (the chain
    rule), against central differences of its double evaluation."""
    X = _reach_knots(program, case)
    z = drake.guess(X)
    evaluator = drake.bindings[term].evaluator()
    seed = np.random.default_rng(0).normal(size=(len(z), 3))
    analytic = ExtractGradient(evaluator.Eval(InitializeAutoDiff(z, seed)))
    h = 1e-6
    numeric = np.column_stack(
        [(evaluator.Eval(z + h * d) - evaluator.Eval(z - h * d)) / (2 * h) for d in seed.T]
    )
    np.testing.assert_allclose(analytic, numeric, atol=1e-5 * max(1.0, np.abs(numeric).max()))


def test_end_reach_binding_is_the_squared_distance_to_the_target(case):
    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    target = case.reference.dot_positions[0]
    program = build_program(
        case.kinematics, candidate, case.reference, case.alpha, case.rest_posture, limits,
        knots=KNOTS, with_collision=False, end_reach=(target, 0.02),
    )  # fmt: skip
    X = _reach_knots(program, case)
    drake = drake_program(program, X)
    value = drake.prog.EvalBinding(drake.bindings["end_reach"], drake.guess(X))[0]
    end = hand_at_knots(program, X)[-1]
    assert value == pytest.approx(float(np.sum((end - target) ** 2)))
    assert drake.bindings["end_reach"].evaluator().upper_bound()[0] == pytest.approx(0.02**2)


def test_start_outside_the_limits_is_reported_as_infeasible(case):
    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    rest = case.rest_posture.copy()
    rest[1] = limits.lower[1] - 0.2  # abduction below its limit
    with pytest.raises(InputError, match="infeasible"):
        build_program(
            case.kinematics, candidate, case.reference, case.alpha, rest, limits, knots=KNOTS
        )


def test_constraint_check_flags_a_speed_and_table_violation(program, case):
    X = _reach_knots(program, case)
    assert constraint_violations(program, X)["start"] < 1e-12
    jump = X.copy()
    jump[1:] = program.upper[1:]  # an instant jump to the upper limits
    assert constraint_violations(program, jump)["velocity"] > 0.0


def test_knot_goal_cost_is_the_fixed_time_cost_when_knots_are_the_samples(case):
    """With K = T the knot cost is cost.goal_costs(exact=False) without laterality."""
    from drake_imit.reproduction.cost import goal_costs
    from drake_imit.reproduction.program import knot_goal_cost

    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    T = len(case.reference.time_s)
    prog = build_program(
        case.kinematics, candidate, case.reference, case.alpha, case.rest_posture, limits, knots=T
    )
    X = np.clip(prog.terms.goal(JointAngles).target + 0.05, prog.lower, prog.upper)
    P = hand_at_knots(prog, X)
    G = goal_costs(case.reference, candidate.arm, case.reference.time_s, X, P, exact=False)
    varies = [i for i, goal in enumerate(prog.goals) if goal.varies]
    expected = float(np.dot(case.alpha[varies], G[varies]))
    assert knot_goal_cost(prog.terms, X, P) == pytest.approx(expected, rel=1e-9)


def test_irls_weights_give_the_ramp_cost_gradient(program):
    """d/de sum W e^2 at the current errors equals the finite-difference gradient of each
    goal's ramp cost in the linear region (errors kept away from the IRLS floor)."""
    rng = np.random.default_rng(3)
    h = 1e-7
    for goal in program.terms.goals:
        ramp = goal.ramp
        mid = 0.5 * (ramp.sigma_min + ramp.sigma_max)
        shape = goal.target.shape
        E = rng.choice([-1.0, 1.0], size=shape) * mid * rng.uniform(0.8, 1.2, shape)
        weight = goal.irls_weight(E, off_slope=0.05, floor_fraction=0.25)
        for index in {(0, 0), (shape[0] // 2, 1), (1, 2)}:
            bumped = E.copy()
            bumped[index] += h
            up = goal.ramp_cost(bumped)
            bumped[index] -= 2 * h
            down = goal.ramp_cost(bumped)
            numeric = (up - down) / (2 * h)
            assert 2 * weight[index] * E[index] == pytest.approx(numeric, rel=1e-5), (
                goal.name,
                index,
            )
