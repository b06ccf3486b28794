"""The synthetic demonstrator, random-motion recordings and the demonstration figure."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from drake_imit.encoding.demonstration import Demonstration
from drake_imit.encoding.demonstrations import (
    body_kinematics,
    minimum_jerk,
    synthesise_demonstrations,
    target_dot,
    time_warp,
)
from drake_imit.encoding.random_motion import random_motion
from drake_imit.io.scenario import Scenario
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.robot_model import ArmKinematics
from drake_imit.util.errors import InputError


def with_sensors(scenario: Scenario, **changes: float) -> Scenario:
    return dataclasses.replace(scenario, sensors=dataclasses.replace(scenario.sensors, **changes))


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario()


@pytest.fixture(scope="module")
def human(scenario: Scenario) -> ArmKinematics:
    return body_kinematics(scenario.demonstrator, "demonstrator")


@pytest.fixture(scope="module")
def demos(scenario: Scenario) -> tuple[Demonstration, ...]:
    return synthesise_demonstrations(scenario)


@pytest.fixture(scope="module")
def clean(scenario: Scenario) -> tuple[Demonstration, ...]:
    """The same demonstrations without sensor noise."""
    return synthesise_demonstrations(with_sensors(scenario, joint_noise=0.0, vision_noise_m=0.0))


def of_condition(demos: tuple[Demonstration, ...], condition_id: str) -> list[Demonstration]:
    return [d for d in demos if d.condition_id == condition_id]


def test_one_group_of_per_condition_demonstrations_per_condition_in_order(
    scenario: Scenario, demos: tuple[Demonstration, ...]
) -> None:
    per = scenario.demonstrations.per_condition
    assert len(demos) == per * len(scenario.conditions)
    for index, condition in enumerate(scenario.conditions):
        group = demos[index * per : (index + 1) * per]
        assert {d.condition_id for d in group} == {condition.id}
        assert all(d.arm == condition.arm and d.gesture == condition.gesture for d in group)


def test_sampling_follows_the_sensor_rates(
    scenario: Scenario, demos: tuple[Demonstration, ...]
) -> None:
    for demo in demos:
        n, m = len(demo.joint_time_s), len(demo.vision_time_s)
        np.testing.assert_array_equal(demo.joint_time_s, np.arange(n) / 100.0)
        np.testing.assert_array_equal(demo.vision_time_s, np.arange(m) / 15.0)
        assert demo.joint_angles.shape == (n, 2, 4)
        assert demo.hand_positions.shape == (m, 2, 3)
        assert abs(demo.vision_time_s[-1] - demo.joint_time_s[-1]) < 1 / 15
        if demo.dots_present:
            assert demo.dot_names == tuple(d.name for d in scenario.dots)
            assert demo.dot_positions.shape == (m, 2, 3)
        else:
            assert demo.dot_names == () and demo.dot_positions.shape == (m, 0, 3)


def test_same_seed_gives_identical_demonstrations_another_seed_different(
    scenario: Scenario, demos: tuple[Demonstration, ...]
) -> None:
    again = synthesise_demonstrations(scenario, seed=scenario.seed)
    assert all(a.same_as(b) for a, b in zip(demos, again, strict=True))
    other = synthesise_demonstrations(scenario, seed=scenario.seed + 1)
    assert not any(a.same_as(b) for a, b in zip(demos, other, strict=True))


def test_each_condition_has_its_own_stream(
    scenario: Scenario, demos: tuple[Demonstration, ...]
) -> None:
    last = scenario.conditions[-1]
    alone = synthesise_demonstrations(dataclasses.replace(scenario, conditions=(last,)))
    expected = of_condition(demos, last.id)
    assert all(a.same_as(b) for a, b in zip(alone, expected, strict=True))


def test_reach_starts_at_rest_and_ends_on_the_target_dot(
    scenario: Scenario, human: ArmKinematics, clean: tuple[Demonstration, ...]
) -> None:
    rest = np.asarray(scenario.demonstrator.rest_posture)
    tolerance = 4 * scenario.demonstrations.end_point_spread_m * np.sqrt(2) + 1e-3
    start_spread = np.asarray(scenario.demonstrations.start_posture_spread)
    for demo in clean:
        idle = 1 - demo.arm_index
        np.testing.assert_array_equal(demo.joint_angles[0, idle], rest)
        start = demo.joint_angles[0, demo.arm_index]
        assert np.all(np.abs(start - rest) <= 4 * start_spread + 1e-12), demo.condition_id
        dot = np.asarray(
            target_dot(scenario.dots, scenario.robot, human, demo.arm, demo.gesture).position_m
        )
        end = demo.hand_positions[-1, demo.arm_index]
        assert np.linalg.norm(end - dot) < tolerance, demo.condition_id
        # the held end point: the last 0.2 s of joint samples barely move
        tail = demo.joint_angles[-20:, demo.arm_index]
        assert np.ptp(tail, axis=0).max() < np.radians(0.5)


def test_contralateral_reach_crosses_the_mid_line(
    human: ArmKinematics, clean: tuple[Demonstration, ...]
) -> None:
    for demo in clean:
        side = np.sign(human.shoulder_position(demo.arm)[1])
        end_y = demo.hand_positions[-1, demo.arm_index, 1]
        assert np.sign(end_y) == (side if demo.gesture == "ipsilateral" else -side)


def test_idle_arm_stays_at_rest_up_to_sensor_noise(
    scenario: Scenario, demos: tuple[Demonstration, ...]
) -> None:
    rest = np.asarray(scenario.demonstrator.rest_posture)
    idle = np.concatenate([d.joint_angles[:, 1 - d.arm_index] - rest for d in demos])
    sigma = scenario.sensors.joint_noise
    assert np.abs(idle.mean(axis=0)).max() < 4 * sigma / np.sqrt(len(idle))
    np.testing.assert_allclose(idle.std(axis=0), sigma, rtol=0.1)
    idle_hands = np.concatenate([d.hand_positions[:, 1 - d.arm_index] for d in demos[:5]])
    np.testing.assert_allclose(idle_hands.std(axis=0), scenario.sensors.vision_noise_m, rtol=0.35)


def test_camera_hand_path_is_the_forward_kinematics_of_the_joint_angles(
    human: ArmKinematics, clean: tuple[Demonstration, ...]
) -> None:
    # Every 0.2 s the 100 Hz and 15 Hz clocks coincide: FK of the joint sample
    # there must be the camera's hand position exactly (no noise here).
    for demo in clean[::7]:
        for k in range(0, len(demo.vision_time_s), 3):
            j = round(demo.vision_time_s[k] * 100)
            assert demo.joint_time_s[j] == demo.vision_time_s[k]
            for a, arm in enumerate(("left", "right")):
                expected = human.hand_position(arm, demo.joint_angles[j, a])
                np.testing.assert_allclose(demo.hand_positions[k, a], expected, atol=1e-12)


def test_hand_arcs_above_the_table_and_joints_stay_within_limits(
    human: ArmKinematics, clean: tuple[Demonstration, ...]
) -> None:
    for demo in clean:
        arm = demo.arm_index
        q = demo.joint_angles[:, arm]
        lower, upper = human.joint_limits(demo.arm)
        assert np.all((q >= lower) & (q <= upper))
        path = human.hand_positions(demo.arm, q)
        assert path[:, 2].min() > -1e-3  # never through the table
        start, end = path[0], path[-1]
        s = np.linspace(0.0, 1.0, len(path))[:, None]
        # mid-reach, the hand is well above the straight start-to-end line
        middle = len(path) // 3
        assert path[middle, 2] - (start + s[middle] * (end - start))[2] > 0.01


def test_demonstrations_of_one_condition_vary(
    scenario: Scenario, clean: tuple[Demonstration, ...]
) -> None:
    group = of_condition(clean, "right-contralateral-dots")
    durations = [d.duration_s for d in group]
    assert np.std(durations) > 0.25 * scenario.demonstrations.duration_spread * 1.5
    ends = np.array([d.hand_positions[-1, 1] for d in group])
    assert ends[:, :2].std(axis=0).min() > 0.2 * scenario.demonstrations.end_point_spread_m
    end_posture = np.array([d.joint_angles[-1, 1] for d in group])
    assert np.degrees(end_posture.std(axis=0)).max() > 1.0  # elbow / humeral posture differs
    # the time of peak hand speed moves from one demonstration to the next
    peaks = []
    for demo in group:
        speed = np.linalg.norm(np.diff(demo.joint_angles[:, 1], axis=0), axis=1)
        peaks.append(np.argmax(speed) / len(speed))
    assert np.ptp(peaks) > 0.01


def test_missed_detections_are_whole_nan_points_at_the_configured_rate(
    scenario: Scenario,
) -> None:
    p = 0.3
    demos = synthesise_demonstrations(with_sensors(scenario, missed_detection_probability=p))
    hands = np.concatenate([d.hand_positions for d in demos])
    dots = np.concatenate([d.dot_positions for d in demos if d.dots_present])
    for points in (hands, dots):
        missing = np.isnan(points)
        assert np.array_equal(missing.any(axis=-1), missing.all(axis=-1))
        assert abs(missing[..., 0].mean() - p) < 0.05
    assert all(np.isfinite(d.joint_angles).all() for d in demos)
    # without missed detections nothing is NaN
    assert not np.isnan(
        np.concatenate(
            [
                d.hand_positions
                for d in synthesise_demonstrations(
                    dataclasses.replace(scenario, conditions=scenario.conditions[:1])
                )
            ]
        )
    ).any()


def test_dots_are_seen_near_their_scenario_positions(
    scenario: Scenario, demos: tuple[Demonstration, ...]
) -> None:
    seen = np.concatenate([d.dot_positions for d in demos if d.dots_present])
    true = np.array([d.position_m for d in scenario.dots])
    np.testing.assert_allclose(seen.mean(axis=0), true, atol=4 * 0.01 / np.sqrt(len(seen)))


def test_minimum_jerk_and_time_warp_shapes() -> None:
    s = np.linspace(0, 1, 1001)
    profile = minimum_jerk(s)
    assert profile[0] == 0.0 and profile[-1] == 1.0 and np.all(np.diff(profile) >= 0)
    assert abs(s[np.argmax(np.gradient(profile))] - 0.5) < 1e-3
    for peak in (0.4, 0.45, 0.6):
        warped = minimum_jerk(time_warp(s, peak))
        assert np.all(np.diff(time_warp(s, peak)) > 0)
        assert abs(s[np.argmax(np.gradient(warped))] - peak) < 2e-3


@pytest.fixture(scope="module")
def clean_motion(scenario: Scenario):
    quiet = with_sensors(scenario, joint_noise=0.0, vision_noise_m=0.0)
    return random_motion(quiet, "demonstrator", duration_s=20.0)


def test_random_motion_lasts_a_minute_by_default_and_is_deterministic(
    scenario: Scenario,
) -> None:
    motion = random_motion(scenario, "robot")
    assert motion.joint_time_s[-1] == pytest.approx(scenario.ramp.calibration_duration_s)
    assert motion.joint_angles.shape == (6001, 2, 4)
    assert motion.hand_positions.shape == (901, 2, 3)
    again = random_motion(scenario, "robot")
    np.testing.assert_array_equal(motion.joint_angles, again.joint_angles)
    other = random_motion(scenario, "robot", seed=scenario.seed + 1)
    assert not np.array_equal(motion.joint_angles, other.joint_angles)


def test_random_motion_moves_both_arms_widely_and_smoothly_within_limits(
    scenario: Scenario, human: ArmKinematics, clean_motion
) -> None:
    q = clean_motion.joint_angles
    assert np.degrees(q.std(axis=0)).min() > 10.0  # every joint of both arms moves
    for a, arm in enumerate(("left", "right")):
        lower, upper = human.joint_limits(arm)
        assert np.all((q[:, a] >= lower - 1e-12) & (q[:, a] <= upper + 1e-12))
        # minimum jerk: peak speed 1.875 * step / segment time, segments >= 0.6 * 1.5 s
        speed = np.abs(np.diff(q[:, a], axis=0)) / 0.01
        bound = 1.875 * (upper - lower) / (0.6 * scenario.demonstrations.duration_s)
        assert np.all(speed.max(axis=0) <= bound)
    # the random motion spreads much more than the reach's sensor noise: sigma_max > sigma_min
    assert q.std(axis=0).min() > 5 * scenario.ramp.joint_sigma_min


def test_random_motion_targets_lie_in_front_of_the_body_above_the_table(
    human: ArmKinematics, clean_motion
) -> None:
    # At rest points of the minimum-jerk segments the hand is at a target; most of
    # the time the hand is in the front half-space (the demonstrator faces -x).
    for a, arm in enumerate(("left", "right")):
        hands = clean_motion.hand_positions[:, a]
        forward = -(hands[:, 0] - human.shoulder_position(arm)[0])
        assert np.mean(forward > 0) > 0.8
        assert np.mean(hands[:, 2] > 0) > 0.8


def test_random_motion_rejects_an_unknown_body(scenario: Scenario) -> None:
    with pytest.raises(InputError, match="body = 'robotic'"):
        random_motion(scenario, "robotic")


def test_demonstration_rejects_bad_records() -> None:
    good = dict(
        arm="left",
        gesture="ipsilateral",
        dots_present=False,
        joint_time_s=[0.0, 0.01],
        joint_angles=np.zeros((2, 2, 4)),
        vision_time_s=[0.0],
        hand_positions=np.zeros((1, 2, 3)),
        dot_positions=np.zeros((1, 0, 3)),
        dot_names=(),
    )
    Demonstration(**good)
    for change, field in [
        ({"arm": "middle"}, "arm"),
        ({"gesture": "up"}, "gesture"),
        ({"joint_time_s": [0.0, 0.0]}, "joint_time_s"),
        ({"joint_angles": np.full((2, 2, 4), np.nan)}, "joint_angles"),
        ({"hand_positions": np.zeros((1, 2, 2))}, "hand_positions"),
        ({"dot_names": ("red",)}, "dot_positions"),
    ]:
        with pytest.raises(InputError, match=field):
            Demonstration(**{**good, **change})


def test_plot_demonstrations_draws_figure_6_left_column(
    demos: tuple[Demonstration, ...], tmp_path: Path
) -> None:
    group = of_condition(demos, "right-ipsilateral-dots")
    out = tmp_path / "figures" / "fig6.png"
    figure = plot_and_close(group, out)
    top, bottom = figure.axes[:2]
    assert len(top.lines) == len(group)
    for line, demo in zip(top.lines, group, strict=True):
        np.testing.assert_allclose(line.get_ydata(), np.degrees(demo.joint_angles[:, 1, 0]))
    assert "shoulder flexion" in top.get_ylabel()
    assert len(bottom.lines) >= len(group) + 2  # the hand paths and the two dot markers
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def plot_and_close(group: list[Demonstration], out: Path):
    import matplotlib.pyplot as plt

    from drake_imit.analysis.condition_figures import plot_demonstrations

    figure = plot_demonstrations(group, joint_index=0, out=out)
    plt.close(figure)
    return figure
