"""The least-squares terms every solver uses: value, gradient, residuals and model."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.reproduction.terms import JointAngles

KNOTS = 10


@pytest.fixture(scope="module")
def program(case):
    return case.program(case.candidates[0], KNOTS, with_collision=False)


@pytest.fixture(scope="module")
def knots(program):
    rng = np.random.default_rng(5)
    X = program.terms.goal(JointAngles).target + rng.normal(scale=0.05, size=(KNOTS, 4))
    X[0] = program.rest_posture
    return np.clip(X, program.lower, program.upper)


def _kinematics(program, X):
    P, J, _, _ = program.table.evaluate(program.kinematics, program.arm, X)
    return P, J


def _value(program, X):
    return program.terms.value(X, _kinematics(program, X)[0])


def test_value_is_the_sum_of_squared_residuals(program, knots):
    P, _ = _kinematics(program, knots)
    r = program.terms.residuals(knots, P)
    assert float(r @ r) == pytest.approx(program.terms.value(knots, P), rel=1e-12)


def test_gradient_matches_finite_differences(program, knots):
    P, J = _kinematics(program, knots)
    analytic = program.terms.gradient(knots, P, J)
    h = 1e-6
    numeric = np.zeros_like(knots)
    for k in range(KNOTS):
        for i in range(4):
            up, down = knots.copy(), knots.copy()
            up[k, i] += h
            down[k, i] -= h
            numeric[k, i] = (_value(program, up) - _value(program, down)) / (2 * h)
    np.testing.assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-9)


def test_residual_jacobian_matches_finite_differences(program, knots):
    _, J = _kinematics(program, knots)
    analytic = program.terms.residual_jacobian(knots, J).toarray()
    h = 1e-6
    columns = []
    for c in range(4 * (KNOTS - 1)):
        up, down = knots.copy(), knots.copy()
        up[1 + c // 4, c % 4] += h
        down[1 + c // 4, c % 4] -= h
        r_up = program.terms.residuals(up, _kinematics(program, up)[0])
        r_down = program.terms.residuals(down, _kinematics(program, down)[0])
        columns.append((r_up - r_down) / (2 * h))
    np.testing.assert_allclose(analytic, np.column_stack(columns), atol=1e-7)


def test_gauss_newton_blocks_are_the_residual_jacobians_knot_blocks(program, knots):
    """H_k = (dr/dx_k)' (dr/dx_k) of the goal residuals (smoothness rows left out)."""
    P, J = _kinematics(program, knots)
    H, g = program.terms.gauss_newton(knots, P, J)
    Jr = program.terms.residual_jacobian(knots, J).toarray()
    n_goal = sum(goal.residuals(knots, P).size for goal in program.terms.goals)
    goal = Jr[:n_goal]
    for k in (1, KNOTS // 2, KNOTS - 1):
        block = goal[:, 4 * (k - 1) : 4 * k]
        np.testing.assert_allclose(H[k], block.T @ block, rtol=1e-10, atol=1e-14)
    r = program.terms.residuals(knots, P)
    np.testing.assert_allclose(g[1:].ravel(), Jr.T @ r, rtol=1e-10, atol=1e-14)
