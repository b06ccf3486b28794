"""Tests of drake_imit.checks.simulation: a good reach passes every check, bad ones are flagged."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.checks.simulation import (
    TABLE_PENETRATION_TOLERANCE_M,
    SimulationCheck,
    SimulationRecord,
    simulate_reproduction,
)
from drake_imit.io.scenario import Scenario
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.robot_model import ARMS, ArmKinematics
from drake_imit.util.errors import InputError

TRACKING_BOUND_RAD = 0.03
TOUCH_HEIGHT_M = 0.003
"""Stated bound on the joint tracking error of a reach that touches the table (1.7 deg)."""

FREE_TRACKING_BOUND_RAD = 0.005
"""Bound on the tracking error of a reach that touches nothing."""

DURATION_S = 2.0


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario()


@pytest.fixture(scope="module")
def kin(scenario: Scenario) -> ArmKinematics:
    return ArmKinematics(
        scenario.robot.model,
        base_position_m=scenario.robot.base_position_m,
        base_yaw_rad=scenario.robot.base_yaw,
    )


def cosine_reach(
    scenario: Scenario, q_end: np.ndarray, n: int = 50
) -> tuple[np.ndarray, np.ndarray]:
    """Times (n,) s and anatomical angles (n, 4) rad: rest -> q_end, cosine profile."""
    t = np.linspace(0.0, DURATION_S, n)
    s = 0.5 - 0.5 * np.cos(np.pi * t / DURATION_S)
    rest = np.asarray(scenario.robot.rest_posture)
    return t, rest + s[:, None] * (np.asarray(q_end) - rest)


def ipsilateral_dot(scenario: Scenario, arm: str) -> np.ndarray:
    """The dot on the robot arm's own side (left arm: y > 0)."""
    side = 1.0 if arm == "left" else -1.0
    return np.array(next(d.position_m for d in scenario.dots if d.position_m[1] * side > 0))


@pytest.fixture(scope="module", params=ARMS)
def good_reach(
    request: pytest.FixtureRequest, scenario: Scenario, kin: ArmKinematics
) -> tuple[str, np.ndarray, SimulationCheck, SimulationRecord]:
    arm = request.param
    dot = ipsilateral_dot(scenario, arm)
    # Aim the fingertip 3 mm above the dot: its 5 mm sphere then rests on the table
    # (a reproduction touches the dot; it does not push the hand through it).
    q_touch, distance = kin.closest_reach(arm, dot + np.array([0.0, 0.0, TOUCH_HEIGHT_M]))
    assert distance < 1e-4  # the dot is reachable: the test's premise
    t, Q = cosine_reach(scenario, q_touch)
    check, record = simulate_reproduction(
        scenario.robot, scenario.scene, arm, t, Q, target_dot_m=dot
    )
    print(f"{arm}: {check}")
    return arm, dot, check, record


def test_reach_into_ipsilateral_dot_ends_at_the_dot_and_touches_the_table(good_reach):
    _, _, check, _ = good_reach
    assert check.final_hand_dot_distance_m is not None
    assert check.final_hand_dot_distance_m < 0.015
    assert check.touched_table_near_dot is True
    assert check.table_contact_distance_m is not None
    assert check.table_contact_distance_m < 0.02
    assert check.max_table_force_n > 0.0


def test_reach_into_dot_tracks_within_bound_and_passes_checks(good_reach):
    _, _, check, _ = good_reach
    assert check.max_tracking_error_rad < TRACKING_BOUND_RAD
    assert check.joint_limits_respected
    assert check.collision_free
    assert not check.torso_contact and not check.arm_arm_contact
    assert check.max_table_penetration_m < TABLE_PENETRATION_TOLERANCE_M


def test_record_hand_positions_match_forward_kinematics(good_reach, kin):
    arm, _, _, record = good_reach
    n = len(record.time_s)
    assert record.joint_angles.shape == (n, 2, 4)
    assert record.commanded_angles.shape == (n, 2, 4)
    assert record.hand_positions.shape == (n, 2, 3)
    assert np.all(np.diff(record.time_s) > 0)
    assert record.time_s[-1] == pytest.approx(DURATION_S + 0.5, abs=2e-3)
    for k in (0, n // 2, n - 1):
        for i, side in enumerate(ARMS):
            expected = kin.hand_position(side, record.joint_angles[k, i])
            np.testing.assert_allclose(record.hand_positions[k, i], expected, atol=1e-9)
    # The idle arm holds the rest posture.
    idle = 1 - ARMS.index(arm)
    assert np.abs(record.joint_angles[:, idle] - record.commanded_angles[:, idle]).max() < 0.01


def test_as_dict_has_the_results_json_keys(good_reach):
    _, _, check, _ = good_reach
    entry = check.as_dict()
    for key in (
        "final_hand_dot_distance_m",
        "max_tracking_error_rad",
        "joint_limits_respected",
        "collision_free",
    ):
        assert key in entry
    assert entry["collision_free"] is True
    assert isinstance(entry["max_tracking_error_rad"], float)


def test_free_reach_without_dot_tracks_tightly(scenario):
    q_end = np.radians([60.0, 20.0, 0.0, 60.0])  # forward, in the air
    t, Q = cosine_reach(scenario, q_end)
    check, record = simulate_reproduction(scenario.robot, scenario.scene, "left", t, Q)
    assert check.final_hand_dot_distance_m is None
    assert check.touched_table_near_dot is None
    assert check.max_tracking_error_rad < FREE_TRACKING_BOUND_RAD
    assert check.max_free_tracking_error_rad == check.max_tracking_error_rad  # no contact
    assert check.collision_free and check.joint_limits_respected
    assert len(record.contacts.time_s) == 0


def test_free_tracking_error_leaves_out_the_steps_near_table_contact(good_reach):
    """The reach that touches the table: its error while in contact (the fingertip is
    commanded into the table top) is left out of the free error, which is the controller's
    own (as on a reach that touches nothing), recomputed here from the record."""
    from drake_imit.checks.simulation import CONTACT_RECOVERY_S

    _, _, check, record = good_reach
    touching = record.contacts.time_s[record.contacts.of_kind("table")]
    assert touching.size > 0
    assert check.max_free_tracking_error_rad < FREE_TRACKING_BOUND_RAD
    assert check.max_free_tracking_error_rad <= check.max_tracking_error_rad
    near = np.array([np.any((touching <= t) & (t - touching <= CONTACT_RECOVERY_S))
                     for t in record.time_s])  # fmt: skip
    assert near.any() and not near.all()
    # the record is thinned, so its free samples are a subset of the steps checked
    assert record.tracking_error_rad[~near].max() <= check.max_free_tracking_error_rad + 1e-12


def test_arm_swept_into_the_chest_is_flagged(scenario):
    # Internal humeral rotation with the elbow bent sweeps the forearm across the chest.
    q_end = np.radians([30.0, 0.0, -90.0, 110.0])
    t, Q = cosine_reach(scenario, q_end)
    check, record = simulate_reproduction(scenario.robot, scenario.scene, "left", t, Q)
    assert check.torso_contact
    assert not check.collision_free
    assert "torso" in record.contacts.kind  # the simulation itself met the chest


def test_hand_driven_far_into_the_table_is_flagged(scenario, kin):
    dot = ipsilateral_dot(scenario, "right")
    q_deep, _ = kin.closest_reach("right", dot - np.array([0.0, 0.0, 0.04]))
    t, Q = cosine_reach(scenario, q_deep)
    check, _ = simulate_reproduction(
        scenario.robot, scenario.scene, "right", t, Q, target_dot_m=dot
    )
    assert check.commanded_table_penetration_m > TABLE_PENETRATION_TOLERANCE_M
    assert not check.collision_free


def test_trajectory_outside_joint_limits_is_flagged(scenario, kin):
    _, upper = kin.joint_limits("left")
    q_end = np.radians([40.0, 20.0, 0.0, 0.0])
    q_end[3] = upper[3] + np.radians(15.0)  # elbow flexed past its limit
    t, Q = cosine_reach(scenario, q_end)
    check, _ = simulate_reproduction(scenario.robot, scenario.scene, "left", t, Q)
    assert not check.joint_limits_respected


def test_bad_inputs_raise_input_error(scenario):
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(InputError, match="joint_angles"):
        simulate_reproduction(scenario.robot, scenario.scene, "left", t, np.zeros((5, 3)))
    with pytest.raises(InputError, match="time_s"):
        simulate_reproduction(scenario.robot, scenario.scene, "left", t[::-1], np.zeros((5, 4)))
    with pytest.raises(InputError, match="arm"):
        simulate_reproduction(scenario.robot, scenario.scene, "middle", t, np.zeros((5, 4)))
    with pytest.raises(InputError, match="target_dot_m"):
        simulate_reproduction(
            scenario.robot, scenario.scene, "left", t, np.zeros((5, 4)), target_dot_m=[0.0, 1.0]
        )
