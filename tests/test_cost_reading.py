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
    from drake_imit.encoding.condition import encode_condition
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.experiment import calibrated_ramps, encoding_inputs, robot_setup
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.reproduction.condition_model import robot_reference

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


# -- the exact cost scores whole reproductions (the final-state constraint) -------------
HALF_WAY_CONDITIONS = ("left-contralateral-dots", "left-contralateral-nodots",
                       "right-contralateral-nodots")  # fmt: skip
"""The conditions whose hand travels far (contralateral reaches), so that a stop half-way
costs clearly more than the sensors' accuracy; their hand models' end states are within
reach of a two-keypoint reproduction (right-contralateral-dots' is not, see the next test)."""


def _stopped(reference, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """The reference's own motion up to ``fraction`` of its duration, then held there:
    joint angles (T, 4) and hand path (T, 3) on the reference's time base."""
    t = reference.time_s
    held = np.minimum(t, fraction * t[-1])
    Q = np.column_stack([np.interp(held, t, q) for q in reference.joint_reference.T])
    H = np.column_stack([np.interp(held, t, h) for h in reference.hand_reference.T])
    return Q, H


@pytest.mark.parametrize("condition", HALF_WAY_CONDITIONS)
@pytest.mark.parametrize("fraction", [0.3, 0.5])
def test_a_reproduction_that_stops_half_way_is_scored_against_the_whole_reference(
    default_cases, condition: str, fraction: float
) -> None:
    """Its hand-path errors and G2 are those of the stopped motion against the whole
    reference, computed independently (sample by sample, on the reference's own time base:
    the motion follows it exactly up to the stop), not against the part it got through."""
    from drake_imit.reproduction.cost import goal_terms

    case = default_cases[f"{condition}/no_preference"]
    reference, arm = case.reference, case.candidates[0].arm
    Q, H = _stopped(reference, fraction)
    joint_times, hand_times = reference.model_times(reference.time_s, Q, H)
    _, hand_ref = reference.reference_at(joint_times, hand_times)
    exact_error = np.mean(np.abs(H - hand_ref), axis=0)
    whole_error = np.mean(np.abs(H - reference.hand_reference), axis=0)  # independent
    assert whole_error.max() > 0.02  # the stop costs clearly more than the sensors' 1 cm
    np.testing.assert_allclose(exact_error, whole_error, rtol=0.1, atol=1e-3)
    G = goal_terms(reference, arm, reference.time_s, Q, H).weighted(reference.weights)
    ramp = reference.position_ramp
    independent_G2 = float(np.mean(reference.weights.hand * ramp(whole_error)))
    assert G[1] == pytest.approx(independent_G2, rel=0.1)
    assert G[1] > 0.02


def test_too_few_keypoints_to_reach_the_end_state_end_in_the_latest_reachable_state(
    default_cases,
) -> None:
    """right-contralateral-dots' hand model has four states and its generalisation ends in
    the last; a reproduction with two keypoints (a start and one stop) can only get two
    states on (one skip at most): its end is aligned with the latest state it reaches."""
    case = default_cases["right-contralateral-dots/no_preference"]
    reference = case.reference
    Q, H = _stopped(reference, 0.3)
    _, hand_times = reference.model_times(reference.time_s, Q, H)
    assert hand_times[-1] < reference.time_s[-1] - 0.3  # short of the end state's time
    assert hand_times[-1] > 0.5 * reference.time_s[-1]  # but past the middle state's
