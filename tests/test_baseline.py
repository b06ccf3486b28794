"""The paper's baseline: the pseudo-inverse step and the gamma descent."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drake_imit.io.scenario_files import load_scenario
from drake_imit.reproduction.baseline import (
    BaselineSettings,
    descend_gamma,
    pseudo_inverse_velocity,
)
from drake_imit.robot.robot_model import ArmKinematics


@pytest.fixture(scope="module")
def kinematics() -> ArmKinematics:
    robot = load_scenario().robot
    return ArmKinematics(robot.model, base_position_m=robot.base_position_m)


@pytest.mark.parametrize("seed", range(5))
def test_pseudo_inverse_step_produces_the_requested_hand_velocity(
    kinematics: ArmKinematics, seed: int
) -> None:
    rng = np.random.default_rng(seed)
    lower, upper = kinematics.joint_limits("left")
    q = rng.uniform(lower + 0.3 * (upper - lower), upper - 0.3 * (upper - lower))
    J = kinematics.hand_jacobian("left", q)
    assert np.linalg.svd(J, compute_uv=False)[-1] > 1e-2  # not singular here
    xdot = rng.normal(size=3) * 0.1
    qdot = pseudo_inverse_velocity(
        J, xdot, q, 0.5 * (lower + upper), null_space_gain=2.0, damping_m=1e-7
    )
    # The null-space pull changes the joints but not the hand.
    np.testing.assert_allclose(J @ qdot, xdot, atol=1e-8)
    qdot_no_null = pseudo_inverse_velocity(
        J, xdot, q, 0.5 * (lower + upper), null_space_gain=0.0, damping_m=1e-7
    )
    assert np.linalg.norm(qdot - qdot_no_null) > 1e-6


@pytest.mark.parametrize(
    "cost",
    [
        lambda g: (g - 0.63) ** 2,  # interior optimum
        lambda g: 1.0 + g,  # gamma = 0 is best
        lambda g: 1.0 - g,  # gamma = 1 is best
        lambda g: np.cos(9 * g) + 0.1 * g,  # several local optima
    ],
)
def test_gamma_descent_stays_in_range_and_never_ends_worse_than_gamma_zero(cost) -> None:
    gamma, best, evaluations = descend_gamma(cost, BaselineSettings())
    assert 0.0 <= gamma <= 1.0
    assert best <= cost(0.0)
    assert best == pytest.approx(cost(gamma))
    assert evaluations <= BaselineSettings().max_evaluations


def test_gamma_descent_finds_an_interior_optimum() -> None:
    gamma, _, _ = descend_gamma(lambda g: (g - 0.63) ** 2, BaselineSettings())
    assert gamma == pytest.approx(0.63, abs=0.02)


@pytest.mark.parametrize("gamma", [0.0, 0.3, 1.0])
def test_baseline_roll_outs_respect_the_joint_limits(gamma: float) -> None:
    from drake_imit.analysis.bench import synthetic_case
    from drake_imit.reproduction.baseline import roll_out
    from drake_imit.robot.robot_model import ArmLimits

    case = synthetic_case()
    for candidate in case.candidates:
        limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
        # A reference that asks for far more than the limits allow, to make the bound bite.
        wild = case.reference.joint_reference * 3.0
        reference = dataclasses.replace(case.reference, joint_reference=wild)
        Q, H = roll_out(case.kinematics, candidate, reference, case.rest_posture, limits, gamma)
        assert np.all((limits.lower <= Q) & (limits.upper >= Q))
        np.testing.assert_allclose(H, case.kinematics.hand_positions(candidate.arm, Q), atol=1e-12)
