"""The set-up's geometry reproduces the paper's facts, checked with Drake IK.

Every reach below is computed by ``ArmKinematics.closest_reach`` (a Drake
``MathematicalProgram`` within the anatomical joint limits), never assumed.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from drake_imit.encoding.demonstrations import body_kinematics, target_dot
from drake_imit.io.scenario import ARMS, Scenario
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.robot_model import ArmKinematics

TOUCH_M = 1e-3
"""A reach closer than this touches the dot."""
CROSSING_SHORTFALL_M = 0.02
"""The crossing robot arm must stay at least this far from the far dot."""


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario("bekkering")


@pytest.fixture(scope="module")
def close_scenario() -> Scenario:
    return load_scenario("dots_close")


def reaches(scenario: Scenario, body: str) -> dict[tuple[str, str], float]:
    """Closest fingertip-to-dot distance (m) per (arm, gesture) of one body."""
    kin = body_kinematics(getattr(scenario, body), body)
    out = {}
    for arm in ARMS:
        for gesture in ("ipsilateral", "contralateral"):
            dot = target_dot(scenario.dots, scenario.robot, kin, arm, gesture)
            _, distance = kin.closest_reach(arm, dot.position_m, seeds=8)
            out[arm, gesture] = distance
    return out


def test_ipsilateral_dot_is_on_the_arms_own_side(scenario: Scenario) -> None:
    for body in ("demonstrator", "robot"):
        kin = body_kinematics(getattr(scenario, body), body)
        for arm in ARMS:
            shoulder_y = kin.shoulder_position(arm)[1]
            ipsi = target_dot(scenario.dots, scenario.robot, kin, arm, "ipsilateral")
            contra = target_dot(scenario.dots, scenario.robot, kin, arm, "contralateral")
            assert np.sign(ipsi.position_m[1]) == np.sign(shoulder_y) != 0
            assert np.sign(contra.position_m[1]) == -np.sign(shoulder_y)
    # The demonstrator faces the robot: its right arm is at +y, the robot's left arm too.
    human = body_kinematics(scenario.demonstrator, "demonstrator")
    robot = body_kinematics(scenario.robot)
    assert human.shoulder_position("right")[1] > 0 and robot.shoulder_position("left")[1] > 0


def test_human_demonstrator_reaches_both_dots_with_either_arm(scenario: Scenario) -> None:
    distances = reaches(scenario, "demonstrator")
    assert max(distances.values()) < TOUCH_M, distances


def test_robot_touches_each_dot_with_the_arm_on_its_side(scenario: Scenario) -> None:
    distances = reaches(scenario, "robot")
    assert distances["left", "ipsilateral"] < TOUCH_M
    assert distances["right", "ipsilateral"] < TOUCH_M


def test_robot_crossing_arm_stays_short_of_the_far_dot(scenario: Scenario) -> None:
    distances = reaches(scenario, "robot")
    for arm in ARMS:
        assert distances[arm, "contralateral"] >= CROSSING_SHORTFALL_M, distances


def test_crossing_reach_is_limited_by_the_joint_limits_not_by_the_search(
    scenario: Scenario,
) -> None:
    # An independent check of the shortfall: no posture sampled densely within
    # the limits gets closer to the far dot than closest_reach reported.
    kin = body_kinematics(scenario.robot)
    far = np.asarray(
        target_dot(scenario.dots, scenario.robot, kin, "left", "contralateral").position_m
    )
    _, best = kin.closest_reach("left", far)
    lower, upper = kin.joint_limits("left")
    samples = np.random.default_rng(3).uniform(lower, upper, size=(4000, 4))
    sampled = np.linalg.norm(kin.hand_positions("left", samples) - far, axis=1).min()
    assert sampled >= best - 1e-6


def test_close_dots_variant_lets_the_crossing_arm_touch_the_far_dot(
    close_scenario: Scenario,
) -> None:
    distances = reaches(close_scenario, "robot")
    assert max(distances.values()) < TOUCH_M, distances
    assert max(reaches(close_scenario, "demonstrator").values()) < TOUCH_M


def test_close_dots_variant_differs_from_the_default_only_in_the_dots(
    scenario: Scenario, close_scenario: Scenario
) -> None:
    ignore = {"dots", "name", "description", "source", "raw"}
    for field in dataclasses.fields(Scenario):
        if field.name not in ignore:
            assert getattr(scenario, field.name) == getattr(close_scenario, field.name), field.name
    assert [d.name for d in scenario.dots] == [d.name for d in close_scenario.dots]
    assert all(abs(d.position_m[1]) < 0.03 for d in close_scenario.dots)


def test_rest_postures_start_above_the_table_in_front_of_each_body(scenario: Scenario) -> None:
    for body in ("demonstrator", "robot"):
        spec = getattr(scenario, body)
        kin = body_kinematics(spec, body)
        forward = np.array([np.cos(spec.base_yaw), np.sin(spec.base_yaw), 0.0])
        for arm in ARMS:
            hand = kin.hand_position(arm, spec.rest_posture)
            assert hand[2] > 0.01  # above the table top
            assert (hand - kin.shoulder_position(arm)) @ forward > 0.05
            # ... and not past the dots: the reach goes towards them.
            assert (np.asarray(scenario.dots[0].position_m) - hand) @ forward > 0.0


def test_closest_reach_agrees_with_the_straight_arm_bound(scenario: Scenario) -> None:
    # No posture reaches farther than the straight arm: distance >= |p - shoulder| - reach.
    kin: ArmKinematics
    kin = body_kinematics(scenario.robot)
    for arm in ARMS:
        for dot in scenario.dots:
            bound = np.linalg.norm(np.asarray(dot.position_m) - kin.shoulder_position(arm))
            _, distance = kin.closest_reach(arm, dot.position_m)
            assert distance >= bound - kin.reach(arm) - 1e-9
