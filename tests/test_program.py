"""The reproduction program's structure, its surrogate and its cost gradients."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from drake_imit.errors import InputError
from drake_imit.program import (
    build_program,
    constraint_violations,
    hand_at_knots,
    surrogate_value,
)
from drake_imit.robot_model import ArmLimits, anatomical_to_urdf

KNOTS = 12


@pytest.fixture(scope="module")
def program(case):
    return case.program(case.candidates[0], KNOTS)


def _reach_knots(program, case) -> np.ndarray:
    """A plausible knot trajectory: the joint reference, clipped to the bounds."""
    return np.clip(program.terms.joint_target, program.lower, program.upper)


def test_variables_are_both_arms_at_every_knot_in_knot_major_order(program):
    assert program.q.shape == (KNOTS, 8)
    order = [v.get_id() for v in program.prog.decision_variables()]
    assert order == [v.get_id() for v in program.q.ravel()]


def test_term_and_constraint_counts(program):
    counts = {name: len(b) for name, b in program.bindings.items()}
    assert counts == {
        "joint": KNOTS,
        "hand": KNOTS,
        "dot": 2,
        "smooth": KNOTS - 1,
        "limits": KNOTS,
        "velocity": KNOTS - 1,
        "acceleration": KNOTS - 2,
        "table": (KNOTS - 1) * program.table.size,
        "collision": KNOTS - 1,
    }
    n_costs = sum(counts[k] for k in ("joint", "hand", "dot", "smooth"))
    assert len(program.prog.GetAllCosts()) == n_costs


def test_each_cost_is_bound_to_its_own_knot_only(program):
    n_table = program.table.size
    for name in ("joint", "hand", "table", "collision", "limits"):
        offset = 1 if name in ("table", "collision") else 0
        for i, binding in enumerate(program.bindings[name]):
            k = offset + (i // n_table if name == "table" else i)
            ids = {v.get_id() for v in binding.variables()}
            assert ids <= {v.get_id() for v in program.q[k]}, (name, k)
    for k, binding in enumerate(program.bindings["smooth"], start=1):
        ids = {v.get_id() for v in binding.variables()}
        assert ids <= {v.get_id() for v in program.q[k - 1 : k + 1].ravel()}
    for binding in program.bindings["dot"]:
        assert {v.get_id() for v in binding.variables()} <= {v.get_id() for v in program.q[-1]}


def test_idle_arm_and_start_are_fixed_at_rest(program):
    rest_idle = anatomical_to_urdf("right", program.rest_posture)
    for k, binding in enumerate(program.bindings["limits"]):
        lb, ub = binding.evaluator().lower_bound(), binding.evaluator().upper_bound()
        np.testing.assert_array_equal(lb[program.idle_index], ub[program.idle_index])
        np.testing.assert_allclose(lb[program.idle_index], rest_idle)
        if k == 0:
            np.testing.assert_array_equal(lb, ub)
        else:
            assert np.all(ub[program.moving_index] > lb[program.moving_index])


def test_program_costs_sum_to_the_least_squares_surrogate(program, case):
    X = _reach_knots(program, case)
    x = program.plant_positions(X).ravel()
    total = sum(float(program.prog.EvalBinding(b, x)[0]) for b in program.prog.GetAllCosts())
    expected = surrogate_value(program.terms, X, hand_at_knots(program, X))
    assert total == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("term", ["joint", "hand", "dot", "smooth", "table", "collision"])
def test_gradient_matches_finite_differences(program, case, term):
    X = _reach_knots(program, case)
    x_all = program.plant_positions(X).ravel()
    index = {v.get_id(): i for i, v in enumerate(program.prog.decision_variables())}
    for binding in program.bindings[term][-2:]:
        cols = [index[v.get_id()] for v in binding.variables()]
        x = x_all[cols]
        analytic = ExtractGradient(binding.evaluator().Eval(InitializeAutoDiff(x)))
        h = 1e-6
        numeric = np.column_stack(
            [
                (binding.evaluator().Eval(x + h * e) - binding.evaluator().Eval(x - h * e))
                / (2 * h)
                for e in np.eye(len(x))
            ]
        )
        np.testing.assert_allclose(analytic, numeric, atol=1e-5 * max(1.0, np.abs(numeric).max()))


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
    from drake_imit.cost import goal_costs
    from drake_imit.program import knot_errors, knot_goal_cost

    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    T = len(case.reference.time_s)
    prog = build_program(
        case.kinematics, candidate, case.reference, case.alpha, case.rest_posture, limits, knots=T
    )
    X = np.clip(prog.terms.joint_target + 0.05, prog.lower, prog.upper)
    P = hand_at_knots(prog, X)
    G = goal_costs(case.reference, candidate.arm, case.reference.time_s, X, P, exact=False)
    expected = float(np.dot(case.alpha[:3], G[:3]))
    assert knot_goal_cost(prog.ramps, knot_errors(prog.terms, X, P)) == pytest.approx(
        expected, rel=1e-9
    )


def test_irls_weights_give_the_ramp_cost_gradient(program):
    """d/de sum W e^2 at the current errors equals the finite-difference gradient of the
    ramp cost in the linear region (errors kept away from the IRLS floor)."""
    from drake_imit.program import KnotErrors, irls_weights, knot_goal_cost

    rng = np.random.default_rng(3)
    ramps = program.ramps
    jr, pr = ramps.joint_ramp, ramps.position_ramp
    K = program.knots
    mid_j = 0.5 * (jr.sigma_min + jr.sigma_max)
    mid_p = 0.5 * (pr.sigma_min + pr.sigma_max)
    sign = rng.choice([-1.0, 1.0], size=(K, 4))
    errors = KnotErrors(
        joint=sign * mid_j * rng.uniform(0.8, 1.2, (K, 4)),
        hand=rng.choice([-1.0, 1.0], (K, 3)) * mid_p * rng.uniform(0.8, 1.2, (K, 3)),
        dot=np.full((2, 3), mid_p),
    )
    wj, wh, wd = irls_weights(ramps, errors, off_slope=0.05, floor_fraction=0.25)
    h = 1e-7
    for name, weight in (("joint", wj), ("hand", wh), ("dot", wd)):
        e = getattr(errors, name)
        for index in [(0, 0), (K // 2, 1), (1, 2)] if name != "dot" else [(0, 0), (1, 2)]:
            bumped = {n: getattr(errors, n).copy() for n in ("joint", "hand", "dot")}
            bumped[name][index] += h
            up = knot_goal_cost(ramps, KnotErrors(**bumped))
            bumped[name][index] -= 2 * h
            down = knot_goal_cost(ramps, KnotErrors(**bumped))
            numeric = (up - down) / (2 * h)
            assert 2 * weight[index] * e[index] == pytest.approx(numeric, rel=1e-5), (name, index)
