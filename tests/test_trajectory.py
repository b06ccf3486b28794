"""The 10 ms trajectory, its motion check, the CSV export and the gesture check."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.reproduction.baseline import reach_motion
from drake_imit.reproduction.gesture_check import check_gesture, other_dot
from drake_imit.reproduction.trajectory import (
    dense_motion,
    file_name,
    motion_check,
    read_trajectory,
    sample_times,
    write_trajectory,
)


def test_sample_times_cover_the_motion_every_10_ms():
    t = sample_times(1.893)
    np.testing.assert_allclose(np.diff(t), 0.01)
    assert t[0] == 0.0 and t[-1] >= 1.893 and t[-2] < 1.893


def test_dense_motion_passes_through_the_knots_and_holds_the_end():
    knots_t = np.linspace(0.0, 1.0, 6)
    X = np.column_stack([knots_t**2, np.sin(knots_t), -knots_t, 0 * knots_t])
    t, Q = dense_motion(knots_t, X)
    on_knots = np.isin(np.round(t, 9), np.round(knots_t, 9))
    np.testing.assert_allclose(Q[on_knots], X, atol=1e-12)
    _, Q_long = dense_motion(knots_t, X, time_s=np.array([1.0, 1.5, 2.0]))
    np.testing.assert_allclose(Q_long, np.tile(X[-1], (3, 1)))


def test_motion_check_matches_finite_differences_of_a_known_motion():
    t = 0.01 * np.arange(101)
    Q = np.column_stack([0.5 * 3.0 * t**2, np.zeros_like(t), t, np.zeros_like(t)])
    check = motion_check(t, Q)
    assert check.max_acceleration_rad_s2 == pytest.approx(3.0, rel=1e-9)
    assert check.final_speed_rad_s == pytest.approx(3.0 * 0.995, rel=1e-9)  # (q_n - q_n-1)/dt


def test_csv_round_trip_in_urdf_joints(tmp_path):
    from drake_imit.robot.description import PACKAGED_LAYOUT

    layout = PACKAGED_LAYOUT[1]
    t = 0.01 * np.arange(5)
    Q = np.linspace([0.1, 0.2, -0.3, 1.0], [0.2, 0.1, -0.2, 1.2], 5)
    path = write_trajectory(tmp_path / "r.csv", layout, t, Q)
    header, data = read_trajectory(path)
    assert header[0] == "time_s" and header[1] == "right_shoulder_pitch_rad"
    np.testing.assert_allclose(data[:, 0], t)
    np.testing.assert_allclose(data[:, 1:], layout.to_urdf(Q), atol=1e-6)


def test_file_names_stay_inside_the_reproductions_folder():
    name = file_name("left-contralateral-dots", "../../etc/x y", "left", "ipsilateral")
    assert name.startswith("reproductions/") and name.count("/") == 1
    assert ".." not in name.split("/")[1].split("__")[0]


def test_gesture_check_against_the_best_reach():
    target, other = np.array([0.0, -0.07, 0.0]), np.array([0.0, 0.07, 0.0])
    near = check_gesture(np.array([0.0, -0.01, 0.0]), target, other, best_reach_m=0.047)
    assert near.made and near.final_to_target_m == pytest.approx(0.06)
    assert near.final_to_other_dot_m == pytest.approx(0.08)
    far = check_gesture(np.array([0.0, 0.07, 0.0]), target, other, best_reach_m=0.047)
    assert not far.made and far.final_to_target_m == pytest.approx(0.14)


def test_other_dot_is_the_one_not_targeted():
    dots = np.array([[0.0, 0.07, 0.0], [0.0, -0.07, 0.0]])
    np.testing.assert_array_equal(other_dot(dots[1], dots), dots[0])
    assert other_dot(dots[1], dots[1:]) is None


def test_reach_motion_starts_at_rest_and_arrives_still():
    t = np.linspace(0.0, 2.0, 101)
    rest, posture = np.array([0.1, 0.2, 0.0, 1.0]), np.array([0.5, 0.0, -0.4, 0.6])
    Q = reach_motion(t, rest, posture)
    np.testing.assert_allclose(Q[0], rest)
    np.testing.assert_allclose(Q[-1], posture)
    assert np.max(np.abs(Q[-1] - Q[-2])) < 1e-5


def _exported():
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.reproduction.trajectory import exported_trajectory

    scenario = load_scenario()
    rest = np.asarray(scenario.robot.rest_posture)
    t = 0.01 * np.arange(60)
    s = np.sin(np.pi * t / t[-1]) ** 2
    Q = rest + np.outer(s, [0.4, 0.2, -0.1, -0.5])
    return scenario, t, Q, exported_trajectory(scenario.robot, "left", t, Q)


def test_joint_trajectory_export_holds_both_arms_and_round_trips_its_json(tmp_path):
    from drake_imit.reproduction.trajectory import read_joint_trajectory, write_joint_trajectory
    from drake_imit.robot.description import describe_body

    scenario, t, Q, exported = _exported()
    robot = describe_body(scenario.robot)
    left, right = robot.arm("left"), robot.arm("right")
    assert exported.joint_names == left.joints + right.joints
    np.testing.assert_allclose(exported.columns(left.joints), left.to_urdf(Q), atol=1e-12)
    rest = np.asarray(scenario.robot.rest_posture)
    at_rest = np.tile(right.to_urdf(rest), (60, 1))
    np.testing.assert_allclose(exported.columns(right.joints), at_rest)
    path = write_joint_trajectory(tmp_path / "r.joint_trajectory.json", exported)
    raw = __import__("json").loads(path.read_text())
    assert set(raw) == {"joint_names", "points"}
    assert raw["points"][1]["time_from_start"] == {"sec": 0, "nanosec": 10_000_000}
    assert raw["points"][-1]["time_from_start"] == {"sec": 0, "nanosec": 590_000_000}
    back = read_joint_trajectory(path)
    assert back.joint_names == exported.joint_names
    np.testing.assert_allclose(back.time_s, t, atol=1e-12)
    np.testing.assert_array_equal(back.positions, exported.positions)
    np.testing.assert_array_equal(back.velocities, exported.velocities)


def test_exported_velocities_are_the_simulated_c2_spline_and_its_curve_is_that_spline():
    from pydrake.trajectories import PiecewisePolynomial

    from drake_imit.checks.simulation import commanded_trajectory

    _, t, _, exported = _exported()
    P = exported.positions.T
    zero = np.zeros(P.shape[0])
    spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(t, P, zero, zero)
    np.testing.assert_allclose(spline.derivative(1).vector_values(t).T, exported.velocities,
                               atol=1e-9)  # fmt: skip
    position, acceleration = commanded_trajectory(t, exported.positions, exported.velocities, 0.5)
    between = np.linspace(0.0, t[-1], 437)
    np.testing.assert_allclose(position.vector_values(between), spline.vector_values(between),
                               atol=1e-9)  # fmt: skip
    np.testing.assert_allclose(position.vector_values(t).T, exported.positions, atol=1e-12)
    np.testing.assert_allclose(position.value(t[-1] + 0.4).ravel(), exported.positions[-1])
    np.testing.assert_allclose(acceleration.value(t[-1] + 0.4).ravel(), 0.0)


def test_a_damaged_joint_trajectory_file_is_refused_naming_the_field(tmp_path):
    from drake_imit.reproduction.trajectory import JointTrajectory
    from drake_imit.util.errors import InputError

    _, _, _, exported = _exported()
    data = exported.as_ros()
    data["points"][3]["positions"] = data["points"][3]["positions"][:-1]
    with pytest.raises(InputError, match=r"points\[3\]"):
        JointTrajectory.from_ros(data, tmp_path / "x.json")
    data = exported.as_ros()
    data["points"][5]["time_from_start"] = {"sec": 0, "nanosec": 0}
    with pytest.raises(InputError, match=r"points\.time_from_start"):
        JointTrajectory.from_ros(data, tmp_path / "x.json")
