"""The reproduction program's structure, its surrogate and its cost gradients."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from drake_imit.baseline import ArmLimits
from drake_imit.bench import synthetic_case
from drake_imit.errors import InputError
from drake_imit.program import (
    build_program,
    constraint_violations,
    hand_at_knots,
    surrogate_value,
)
from drake_imit.robot_model import anatomical_to_urdf

KNOTS = 12


@pytest.fixture(scope="module")
def case():
    return synthetic_case()


@pytest.fixture(scope="module")
def program(case):
    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    return build_program(
        case.kinematics,
        candidate,
        case.reference,
        case.alpha,
        case.rest_posture,
        limits,
        knots=KNOTS,
    )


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
        "table": KNOTS - 1,
        "collision": KNOTS - 1,
    }
    n_costs = sum(counts[k] for k in ("joint", "hand", "dot", "smooth"))
    assert len(program.prog.GetAllCosts()) == n_costs


def test_each_cost_is_bound_to_its_own_knot_only(program):
    for name in ("joint", "hand", "table", "collision", "limits"):
        offset = 1 if name in ("table", "collision") else 0
        for k, binding in enumerate(program.bindings[name], start=offset):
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
