"""The reading of eq. 4 under which a goal the robot cannot reach still pulls (issue 17).

One ramp f, calibrated on the demonstrator's random motion around the set-up, scores
the robot's reproductions too (``condition_model``). These tests pin down what that
reading decides, on the default scenario's right-contralateral demonstration with dots.
"""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.reproduction.cost import goal_costs


@pytest.fixture(scope="module")
def contralateral():
    """(reference, mirror candidate, ramps, encoded) of right-contralateral-dots."""
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.experiment import calibrated_ramps, encoding_inputs, robot_setup
    from drake_imit.io.scenario import load_scenario
    from drake_imit.reproduction.condition_model import encode_condition, robot_reference

    scenario = load_scenario()
    setup = robot_setup(scenario.robot)
    ramps = calibrated_ramps(scenario)
    condition = next(c for c in scenario.conditions if c.id == "right-contralateral-dots")
    demos = tuple(d for d in synthesise_demonstrations(scenario) if d.condition_id == condition.id)
    encoded = encode_condition(condition, demos, ramps, **encoding_inputs(scenario))
    reference, candidates = robot_reference(encoded, setup.rest_hand_m, setup.rest_posture, ramps)
    return reference, candidates[0], ramps, encoded


def _hand_dot_cost(reference, arm: str, end: np.ndarray) -> float:
    hand = reference.hand_reference.copy()
    hand[-1] = end
    G = goal_costs(reference, arm, reference.time_s, reference.joint_reference, hand, exact=False)
    return float(G[2])


def test_the_costs_use_the_ramp_the_weights_use(contralateral):
    reference, _, ramps, _ = contralateral
    assert reference.position_ramp == ramps.position
    assert reference.joint_ramp == ramps.joint


def test_stopping_short_of_the_far_dot_costs_clearly_less_than_the_other_dot(contralateral):
    """5.4 cm short of the far dot (the HOAP-2's best reach) against ending on the other
    dot, 14 cm away: the hand-dot term G3 must tell them apart (it did not when the
    ramp saturated at the robot's own 5.5 cm: 0.27 against 0.33)."""
    reference, mirror, _, _ = contralateral
    target = mirror.target_m
    dots = reference.dot_positions
    other = dots[np.argmax(np.linalg.norm(dots - target, axis=1))]
    toward = (other - target) / np.linalg.norm(other - target)
    short = _hand_dot_cost(reference, mirror.arm, target + 0.054 * toward)
    wrong = _hand_dot_cost(reference, mirror.arm, other)
    on = _hand_dot_cost(reference, mirror.arm, target)
    assert on < short < 0.5 * wrong


def test_the_hand_dot_cost_falls_all_the_way_to_the_far_dot(contralateral):
    """Monotone along the line from the other dot to the target: every centimetre closer
    costs less (no plateau past a saturation point within the set-up)."""
    reference, mirror, _, _ = contralateral
    target = mirror.target_m
    dots = reference.dot_positions
    other = dots[np.argmax(np.linalg.norm(dots - target, axis=1))]
    costs = [
        _hand_dot_cost(reference, mirror.arm, other + s * (target - other))
        for s in np.linspace(0.0, 0.9, 10)
    ]
    assert np.all(np.diff(costs) < 0.0)
