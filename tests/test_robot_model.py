"""Tests of robot.robot_model: FK against the fact sheet, Jacobians, signs, limits, plants."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import InverseDynamicsController
from pydrake.systems.primitives import ConstantVectorSource

from drake_imit.robot.description import PACKAGED_LAYOUT
from drake_imit.robot.robot_model import (
    ARMS,
    ArmKinematics,
    build_arms,
    kinematics_summary,
    make_discrete_plant,
    model_path,
)
from drake_imit.util.errors import ModelError

LAYOUT = dict(zip(ARMS, PACKAGED_LAYOUT, strict=True))
MODELS = ("hoap2_arms.urdf", "human_arms.urdf")
REST_DEG = np.array([20.0, 10.0, 0.0, 80.0])

# Fact sheet (docs/hoap2_arm_facts.md), sections 2-4 and 7.
HOAP2_SHOULDER = {"left": (-0.034, 0.0995, 0.090), "right": (-0.034, -0.0995, 0.090)}
HOAP2_UPPER_ARM_M = 0.101
HOAP2_STRAIGHT_REACH_M = 0.248
HUMAN_SHOULDER = {"left": (0.0, 0.185, 0.0), "right": (0.0, -0.185, 0.0)}
HUMAN_UPPER_ARM_M = 0.326
HUMAN_STRAIGHT_REACH_M = 0.326 + 0.256 + 0.189
# Webots limits in URDF terms (section 3), per arm: pitch, roll, humeral, elbow.
HOAP2_URDF_LIMITS = {
    "left": [(-1.5882, 2.6354), (-0.0175, 1.6755), (-1.5882, 1.5882), (-2.0071, 0.01745)],
    "right": [(-1.5882, 2.6354), (-1.6755, 0.0175), (-1.5882, 1.5882), (-2.0071, 0.01745)],
}


@pytest.fixture(scope="module")
def robot() -> ArmKinematics:
    return ArmKinematics("hoap2_arms.urdf")


@pytest.fixture(scope="module")
def human() -> ArmKinematics:
    return ArmKinematics("human_arms.urdf")


@pytest.fixture(scope="module", params=MODELS)
def kin(request: pytest.FixtureRequest) -> ArmKinematics:
    return ArmKinematics(request.param)


def _random_postures(kin: ArmKinematics, arm: str, n: int, seed: int) -> np.ndarray:
    lower, upper = kin.joint_limits(arm)
    margin = 0.02  # keep finite-difference steps inside the limits
    return np.random.default_rng(seed).uniform(lower + margin, upper - margin, size=(n, 4))


# -- forward kinematics against the fact sheet ---------------------------------------


@pytest.mark.parametrize("arm", ARMS)
def test_robot_shoulders_elbow_and_straight_reach_match_fact_sheet(
    robot: ArmKinematics, arm: str
) -> None:
    shoulder = robot.shoulder_position(arm)
    np.testing.assert_allclose(shoulder, HOAP2_SHOULDER[arm], atol=1e-3)
    q = np.zeros(4)
    assert abs(np.linalg.norm(robot.elbow_position(arm, q) - shoulder) - HOAP2_UPPER_ARM_M) < 1e-3
    assert abs(robot.reach(arm) - HOAP2_STRAIGHT_REACH_M) < 1e-3
    # Hanging straight: the fingertip is straight below the shoulder.
    np.testing.assert_allclose(
        robot.hand_position(arm, q), shoulder - [0, 0, HOAP2_STRAIGHT_REACH_M], atol=1e-3
    )


@pytest.mark.parametrize("arm", ARMS)
def test_human_shoulders_elbow_and_straight_reach_match_segment_lengths(
    human: ArmKinematics, arm: str
) -> None:
    shoulder = human.shoulder_position(arm)
    np.testing.assert_allclose(shoulder, HUMAN_SHOULDER[arm], atol=1e-3)
    elbow = human.elbow_position(arm, np.zeros(4))
    assert abs(np.linalg.norm(elbow - shoulder) - HUMAN_UPPER_ARM_M) < 1e-3
    assert abs(human.reach(arm) - HUMAN_STRAIGHT_REACH_M) < 1e-3


def test_real_robot_standing_posture_matches_fact_sheet_fk() -> None:
    """Fact sheet section 6: W posture (90, +-10, -+10, -25) deg, set on the plant directly."""
    kin = ArmKinematics("hoap2_arms.urdf")
    plant = kin.plant
    context = plant.CreateDefaultContext()
    for arm, s in (("left", 1.0), ("right", -1.0)):
        for name, deg in zip(LAYOUT[arm].joints, (90.0, 10.0 * s, -10.0 * s, -25.0), strict=True):
            plant.GetJointByName(name).set_angle(context, np.radians(deg))
    for arm, s in (("left", 1.0), ("right", -1.0)):
        p = plant.GetFrameByName(f"{arm}_hand").CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(p, [0.027, 0.151 * s, -0.139], atol=1e-3)
        # The same posture through the sign table: anatomical (0, 10, 10, 25) deg.
        np.testing.assert_allclose(
            kin.hand_position(arm, np.radians([0.0, 10.0, 10.0, 25.0])), p, atol=1e-12
        )


def test_base_pose_moves_and_yaws_the_model() -> None:
    base, yaw = np.array([0.45, 0.0, 0.35]), np.pi
    kin = ArmKinematics("human_arms.urdf", base_position_m=base, base_yaw_rad=yaw)
    # Facing -x: its left shoulder is at -y.
    np.testing.assert_allclose(
        kin.shoulder_position("left"), base + np.array([0, -0.185, 0]), atol=1e-12
    )
    # Flexion 90 deg points the arm along its forward direction, -x in W.
    p = kin.hand_position("left", np.radians([90.0, 0, 0, 0]))
    np.testing.assert_allclose(p, base + np.array([-HUMAN_STRAIGHT_REACH_M, -0.185, 0]), atol=1e-9)


# -- sign table semantics --------------------------------------------------------------


def _outward(arm: str) -> float:
    return 1.0 if arm == "left" else -1.0


@pytest.mark.parametrize("arm", ARMS)
def test_sign_table_semantics(kin: ArmKinematics, arm: str) -> None:
    rad = np.radians
    hang = kin.hand_position(arm, np.zeros(4)).copy()
    shoulder = kin.shoulder_position(arm)
    # Positive flexion raises the hand forward (+x) and up.
    flexed = kin.hand_position(arm, rad([30.0, 0, 0, 0]))
    assert flexed[0] > hang[0] + 0.01 and flexed[2] > hang[2] + 0.01
    # Positive abduction moves the hand outward (away from the mid-line) and up.
    abducted = kin.hand_position(arm, rad([0, 30.0, 0, 0]))
    assert _outward(arm) * (abducted[1] - hang[1]) > 0.01 and abducted[2] > hang[2]
    # Positive elbow flexion brings the forearm forward and up when hanging.
    bent = kin.hand_position(arm, rad([0, 0, 0, 45.0]))
    assert bent[0] > hang[0] + 0.01 and bent[2] > hang[2] + 0.01
    # With the elbow at 90 deg, positive (external) rotation turns the hand outward.
    q90 = rad([0, 0, 0, 90.0])
    ahead = kin.hand_position(arm, q90).copy()
    assert ahead[0] - shoulder[0] > 0.3 * kin.reach(arm)  # the forearm points forward
    external = kin.hand_position(arm, q90 + rad([0, 0, 30.0, 0]))
    assert _outward(arm) * (external[1] - ahead[1]) > 0.01


@pytest.mark.parametrize("arm", ARMS)
def test_anatomical_urdf_maps_are_inverse(arm: str) -> None:
    q = np.random.default_rng(3).normal(size=(5, 4))
    layout = LAYOUT[arm]
    np.testing.assert_allclose(layout.to_anatomical(layout.to_urdf(q)), q, atol=1e-15)


def test_plant_positions_round_trip(robot: ArmKinematics) -> None:
    q_left, q_right = np.radians([20.0, 10.0, 5.0, 80.0]), np.radians([-10.0, 30.0, -20.0, 40.0])
    q_plant = robot.to_plant_positions(q_left, q_right)
    assert q_plant.shape == (robot.plant.num_positions(),)
    back = robot.from_plant_positions(q_plant)
    np.testing.assert_allclose(back[0], q_left, atol=1e-15)
    np.testing.assert_allclose(back[1], q_right, atol=1e-15)
    # The plant's own FK at those positions agrees with hand_position.
    context = robot.plant.CreateDefaultContext()
    robot.plant.SetPositions(context, q_plant)
    for arm, q in zip(ARMS, back, strict=True):
        p = robot.plant.GetFrameByName(f"{arm}_hand").CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(robot.hand_position(arm, q), p, atol=1e-15)


# -- Jacobian and symmetry -------------------------------------------------------------


@pytest.mark.parametrize("arm", ARMS)
def test_hand_jacobian_matches_central_differences(kin: ArmKinematics, arm: str) -> None:
    h = 1e-6
    for q in _random_postures(kin, arm, 10, seed=11):
        J = kin.hand_jacobian(arm, q)
        J_fd = np.empty((3, 4))
        for i in range(4):
            dq = np.zeros(4)
            dq[i] = h
            J_fd[:, i] = (kin.hand_position(arm, q + dq) - kin.hand_position(arm, q - dq)) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-6)
        p, J2 = kin.hand_position_and_jacobian(arm, q)
        np.testing.assert_allclose(p, kin.hand_position(arm, q), atol=1e-15)
        np.testing.assert_allclose(J2, J, atol=1e-15)


def test_left_hand_mirrors_right_hand_through_sagittal_plane(kin: ArmKinematics) -> None:
    mirror = np.array([1.0, -1.0, 1.0])
    Q = _random_postures(kin, "left", 20, seed=5)
    np.testing.assert_allclose(
        kin.hand_positions("left", Q), kin.hand_positions("right", Q) * mirror, atol=1e-9
    )


def test_hand_positions_stack_single_calls(robot: ArmKinematics) -> None:
    Q = _random_postures(robot, "right", 6, seed=2)
    P = robot.hand_positions("right", Q)
    assert P.shape == (6, 3)
    np.testing.assert_allclose(P[3], robot.hand_position("right", Q[3]), atol=1e-15)


# -- joint limits ----------------------------------------------------------------------


@pytest.mark.parametrize("arm", ARMS)
def test_robot_plant_limits_equal_fact_sheet(robot: ArmKinematics, arm: str) -> None:
    plant = robot.plant
    for name, (lo, hi) in zip(LAYOUT[arm].joints, HOAP2_URDF_LIMITS[arm], strict=True):
        joint = plant.GetJointByName(name)
        assert joint.position_lower_limits()[0] == pytest.approx(lo, abs=1e-9)
        assert joint.position_upper_limits()[0] == pytest.approx(hi, abs=1e-9)
        assert joint.velocity_upper_limits()[0] == pytest.approx(5.0)


@pytest.mark.parametrize("arm", ARMS)
def test_anatomical_limits_are_consistent(kin: ArmKinematics, arm: str) -> None:
    lower, upper = kin.joint_limits(arm)
    assert np.all(lower < upper)
    # The mapped limits are the URDF limits, in some order, for each joint.
    urdf = np.sort(LAYOUT[arm].to_urdf(np.stack([lower, upper])), axis=0)
    for i, name in enumerate(LAYOUT[arm].joints):
        joint = kin.plant.GetJointByName(name)
        np.testing.assert_allclose(
            urdf[:, i],
            [joint.position_lower_limits()[0], joint.position_upper_limits()[0]],
            atol=1e-12,
        )
    # Both arms share anatomical limits; the hanging arm and the rest posture are inside.
    other = kin.joint_limits("right" if arm == "left" else "left")
    np.testing.assert_allclose(lower, other[0], atol=1e-12)
    np.testing.assert_allclose(upper, other[1], atol=1e-12)
    rest = np.radians(REST_DEG)
    assert np.all((lower <= rest) & (rest <= upper))
    assert np.all((lower <= 0) & (upper >= 0))


def test_robot_anatomical_limits_in_degrees(robot: ArmKinematics) -> None:
    lower, upper = robot.joint_limits("left")
    np.testing.assert_allclose(np.degrees(lower), [-61.0, -1.0, -91.0, -1.0], atol=0.05)
    np.testing.assert_allclose(np.degrees(upper), [181.0, 96.0, 91.0, 115.0], atol=0.05)


# -- closest reach ---------------------------------------------------------------------


@pytest.mark.parametrize("arm", ARMS)
def test_closest_reach_finds_reachable_target(robot: ArmKinematics, arm: str) -> None:
    q_true = _random_postures(robot, arm, 1, seed=8)[0]
    target = robot.hand_position(arm, q_true).copy()
    q, distance = robot.closest_reach(arm, target, seeds=4)
    lower, upper = robot.joint_limits(arm)
    assert np.all((lower <= q) & (q <= upper))
    assert distance < 1e-4
    assert np.linalg.norm(robot.hand_position(arm, q) - target) == pytest.approx(distance)


def test_closest_reach_of_far_target_is_straight_arm_gap(robot: ArmKinematics) -> None:
    shoulder = robot.shoulder_position("left")
    target = shoulder + np.array([0.5, 0.0, 0.0])  # straight ahead, twice the reach
    _, distance = robot.closest_reach("left", target, seeds=3)
    assert distance == pytest.approx(0.5 - robot.reach("left"), abs=1e-4)


# -- discrete plant and simulation -----------------------------------------------------


def _simulate_rest(controlled: bool, duration_s: float = 1.0) -> float:
    """Largest joint drift from the rest posture, in rad, after ``duration_s`` under gravity."""
    base = np.array([-0.106, 0.0, 0.03])
    builder, plant, _ = make_discrete_plant("hoap2_arms.urdf", base_position_m=base)
    kin = ArmKinematics("hoap2_arms.urdf", base_position_m=base)
    rest = np.radians(REST_DEG)
    q_rest = kin.to_plant_positions(rest, rest)
    if controlled:
        controller = builder.AddSystem(
            InverseDynamicsController(
                kin.plant,
                kp=[400.0] * 8,
                ki=[0.0] * 8,
                kd=[40.0] * 8,
                has_reference_acceleration=False,
            )
        )
        target = builder.AddSystem(ConstantVectorSource(np.concatenate([q_rest, np.zeros(8)])))
        builder.Connect(plant.get_state_output_port(), controller.get_input_port_estimated_state())
        builder.Connect(target.get_output_port(), controller.get_input_port_desired_state())
        builder.Connect(controller.get_output_port_control(), plant.get_actuation_input_port())
    else:
        zero = builder.AddSystem(ConstantVectorSource(np.zeros(8)))
        builder.Connect(zero.get_output_port(), plant.get_actuation_input_port())
    simulator = Simulator(builder.Build())
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(context, q_rest)
    simulator.AdvanceTo(duration_s)
    return float(np.abs(plant.GetPositions(context) - q_rest).max())


def test_discrete_plant_has_one_actuator_per_arm_joint() -> None:
    _, plant, _ = make_discrete_plant("hoap2_arms.urdf", base_position_m=[0, 0, 0])
    assert plant.num_actuators() == 8
    assert plant.time_step() == pytest.approx(1e-3)
    # InverseDynamicsController outputs generalised forces; they equal u only if B = I.
    np.testing.assert_array_equal(plant.MakeActuationMatrix(), np.eye(8))


def test_controlled_plant_holds_rest_posture_under_gravity() -> None:
    assert _simulate_rest(controlled=True) < 1e-4  # rad, after 1 s


def test_uncontrolled_arms_fall_from_rest_posture() -> None:
    # The check above means something: gravity alone moves the arms a lot.
    assert _simulate_rest(controlled=False, duration_s=0.3) > 0.1


# -- files and errors ------------------------------------------------------------------


def test_model_path_resolves_packaged_models_via_importlib_resources() -> None:
    packaged = Path(str(importlib.resources.files("drake_imit.models")))
    for name in MODELS:
        assert model_path(name) == packaged / name
        assert model_path(name).is_file()
    assert (packaged / "package.xml").is_file()
    explicit = packaged / "hoap2_arms.urdf"
    assert model_path(explicit) == explicit


def test_missing_model_file_is_one_line_model_error(tmp_path: Path) -> None:
    missing = tmp_path / "no_such_robot.urdf"
    with pytest.raises(ModelError) as info:
        ArmKinematics(missing)
    message = str(info.value)
    assert "no_such_robot.urdf" in message and "\n" not in message
    with pytest.raises(ModelError, match=r"nor_this\.urdf"):
        model_path("nor_this.urdf")


def test_malformed_model_file_is_one_line_model_error(tmp_path: Path) -> None:
    broken = tmp_path / "broken_robot.urdf"
    broken.write_text('<?xml version="1.0"?>\n<robot name="x">\n  <link name="a">\n</robot>\n')
    with pytest.raises(ModelError) as info:
        build_arms(MultibodyPlant(0.0), broken, base_position_m=[0, 0, 0])
    message = str(info.value)
    assert "broken_robot.urdf" in message and "\n" not in message


def test_model_without_hand_frame_is_model_error(tmp_path: Path) -> None:
    text = model_path("hoap2_arms.urdf").read_text()
    stripped = tmp_path / "handless.urdf"
    stripped.write_text(
        text.replace('<link name="left_hand"/>', "")
        .replace('<child link="left_hand"/>', '<child link="left_palm_copy"/>')
        .replace("</robot>", '<link name="left_palm_copy"/></robot>')
    )
    with pytest.raises(ModelError, match=r"handless\.urdf.*left_hand"):
        ArmKinematics(stripped)


def test_kinematics_summary_reports_reach_and_rest_hands(robot: ArmKinematics) -> None:
    rest = np.radians(REST_DEG)
    dot = np.array([0.0, 0.07, 0.0])
    text = kinematics_summary(robot, rest, [("the dot", dot)])
    lines = text.splitlines()
    assert len(lines) == 1 + 2 * (1 + 4 + 1)  # per arm: itself, its 4 joints, the dot
    left, right = lines[1], lines[7]
    assert f"reach {robot.reach('left'):.3f} m" in left
    hand = robot.hand_position("right", rest)
    assert f"({', '.join(f'{v:+.3f}' for v in hand)})" in right
    assert "left_elbow" in lines[5] and "-elbow_flexion" in lines[5]
    # the reach to the dot is the IK's (the left arm's own side: touched; the right falls short)
    assert lines[6].endswith(f"{100 * robot.closest_reach('left', dot)[1]:.1f} cm")
    assert float(lines[12].split()[-2]) > 2.0


def test_collision_shapes_are_the_urdf_boxes():
    from drake_imit.robot.scene import RobotScene

    shapes = {s.name.split("::")[-1]: s for s in RobotScene("hoap2_arms.urdf").shapes}
    forearm = shapes["right_forearm_collision"]
    assert forearm.body == "right_forearm" and forearm.kind == "box"
    np.testing.assert_allclose(forearm.size_m, [0.06, 0.042, 0.03])
    np.testing.assert_allclose(forearm.X_BG[:3, 3], [0.05, 0.0, 0.0])
    corners = forearm.support_points()
    assert corners.shape == (8, 3)
    np.testing.assert_allclose(corners.min(axis=0), [0.02, -0.021, -0.015])
    np.testing.assert_allclose(corners.max(axis=0), [0.08, 0.021, 0.015])
    assert len(shapes) == 11


def test_points_and_jacobian_match_fk_and_finite_differences():
    kin = ArmKinematics("hoap2_arms.urdf", base_position_m=(-0.106, 0.0, 0.03))
    q = np.radians([30.0, 20.0, -10.0, 70.0])
    frame_points = [("right_hand", np.zeros((1, 3))), ("right_forearm", np.eye(3) * 0.05)]
    p, J = kin.points_and_jacobian("right", q, frame_points)
    assert p.shape == (4, 3) and J.shape == (4, 3, 4)
    np.testing.assert_allclose(p[0], kin.hand_position("right", q), atol=1e-12)
    np.testing.assert_allclose(J[0], kin.hand_jacobian("right", q), atol=1e-12)
    h = 1e-6
    for i in range(4):
        e = np.eye(4)[i] * h
        up = kin.points_and_jacobian("right", q + e, frame_points)[0]
        down = kin.points_and_jacobian("right", q - e, frame_points)[0]
        np.testing.assert_allclose(J[:, :, i], (up - down) / (2 * h), atol=1e-7)
