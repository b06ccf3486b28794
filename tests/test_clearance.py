"""The arm's clearance from the table and the torso, and the batched point kinematics."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.analysis.bench import synthetic_case
from drake_imit.reproduction.feasibility import constraint_violations
from drake_imit.reproduction.program import build_program
from drake_imit.reproduction.terms import JointAngles
from drake_imit.robot.robot_model import ArmLimits


def test_collision_value_is_at_least_its_nearest_pairs_penalty(left):
    """``pair_penalty`` (what the Gauss-Newton screening relies on) bounds Drake's
    minimum-distance value from below: at random postures clear of the bound the value is
    at least the penalty of the nearest pair, nearly equal to it near the bound, at its floor
    (not 0) where every pair is beyond the influence distance."""
    from drake_imit.robot.clearance import INFLUENCE_OFFSET_M, MIN_DISTANCE_M, pair_penalty

    program = left[0]
    rng = np.random.default_rng(3)
    X = rng.uniform(program.lower[1], program.upper[1], size=(400, 4))
    Q = program.plant_positions(X)
    distance = np.array([program.collision.clearance(q, 0.1) for q in Q])
    value = np.array([program.collision.value(q) for q in Q])
    penalty = np.array([pair_penalty(d) for d in distance])
    influence = MIN_DISTANCE_M + INFLUENCE_OFFSET_M
    near = (distance > 0.0) & (distance < influence)
    assert near.sum() >= 10, "too few postures near contact: the test would not test"
    clear = distance >= MIN_DISTANCE_M  # (inside the bound Drake's value grows a little slower)
    assert np.all(value[clear] >= penalty[clear] - 1e-9)
    at_bound = np.abs(distance - MIN_DISTANCE_M) < 0.002
    assert at_bound.any()
    np.testing.assert_allclose(value[at_bound], penalty[at_bound], atol=0.05)
    far = distance > influence
    assert far.any() and np.ptp(value[far]) < 1e-9 and value[far][0] > 0.0
    assert pair_penalty(MIN_DISTANCE_M) == pytest.approx(1.0)


def _box_heights(kinematics, arm: str, Q: np.ndarray) -> dict[str, np.ndarray]:
    """Lowest corner height (T,) m of every upper-arm / forearm collision box, computed
    independently from the model's shapes (rigid transforms, not the program's points)."""
    from drake_imit.robot.scene import scene_of

    plant = kinematics.plant
    context = plant.CreateDefaultContext()
    out = {}
    for shape in scene_of(kinematics).shapes:
        if not shape.body.startswith(f"{arm}_") or "palm" in shape.body:
            continue
        half = 0.5 * shape.size_m
        heights = []
        for q in Q:
            plant.SetPositions(context, kinematics.to_plant_positions(q, q))
            X_WB = plant.GetBodyByName(shape.body).EvalPoseInWorld(context).GetAsMatrix4()
            R = (X_WB @ shape.X_BG)[:3, :3]
            z = (X_WB @ shape.X_BG)[2, 3]
            heights.append(z - np.sum(half * np.abs(R[2])))  # the box's signed height
        out[shape.name] = np.array(heights)
    return out


@pytest.fixture(scope="module")
def touching():
    """A reach whose fingertip ends on the table at the dot, with the demonstrated end
    posture rotated so that a level forearm would lie on the table: (program, results
    of the Gauss-Newton solver with the whole arm / only the fingertip kept above it)."""
    import dataclasses

    from drake_imit.reproduction.solvers import solve_program
    from drake_imit.robot.clearance import TableClearance

    case = synthetic_case(posture_offset=(0.0, -0.2, 1.0, 0.0))
    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    program = build_program(
        case.kinematics, candidate, case.reference, case.alpha, case.rest_posture, limits, knots=15
    )
    name, points = program.table.frame_points[0]
    hand_only = TableClearance(((name, points[:1]),), program.table.lower[:1], ("fingertip",), 0.3)
    loose = dataclasses.replace(program, table=hand_only, cache={})
    warm = np.clip(program.terms.goal(JointAngles).target, program.lower, program.upper)
    results = {}
    for name, prog in (("arm", program), ("fingertip", loose)):
        results[name] = solve_program(prog, "gauss_newton", warm)
    return program, results


def test_reach_keeps_forearm_and_upper_arm_out_of_the_table(case, touching):
    """Signed heights of the boxes (computed from the shapes, not the program's points)."""
    program, results = touching
    result = results["arm"]
    assert result.success, result.status
    dot = case.reference.dot_positions[0]
    assert np.min(result.hand_path[:, 2]) > -1e-3
    assert abs(result.hand_path[-1, 2]) < 0.012  # at the table (eq. 4: 1 cm dead zone)
    assert np.linalg.norm(result.hand_path[-1] - dot) < 0.02
    knots = _box_heights(case.kinematics, program.arm, result.knot_angles)
    dense = _box_heights(case.kinematics, program.arm, result.joint_angles)
    for name in knots:
        assert knots[name][1:].min() >= -1e-4, name
        assert dense[name].min() >= -1e-3, name


def test_without_the_arm_clearance_the_forearm_enters_the_table(case, touching):
    """The same reach with only the fingertip kept above z = 0 puts a forearm box
    into the table: the arm-clearance points are what keeps it out."""
    program, results = touching
    result = results["fingertip"]
    dense = _box_heights(case.kinematics, program.arm, result.joint_angles)
    assert min(h.min() for h in dense.values()) < -2e-3
    assert constraint_violations(program, result.knot_angles)["table"] > 2e-3


def test_dense_check_equals_the_unscreened_dense_minimum(case, touching):
    """The screened dense check returns the deepest dip of a brute-force evaluation of
    every dense sample (on a trajectory that does go into the table)."""
    from drake_imit.reproduction.program import dense_table_violation, densify

    program, results = touching
    X = results["fingertip"].knot_angles
    Q = densify(program.knot_times, X, case.reference.time_s)
    M = program.table.margins(program.kinematics, program.arm, Q[1:])
    brute = max(-M.min(), 0.0)
    assert brute > 2e-3
    assert dense_table_violation(program, X) == pytest.approx(brute, abs=1e-9)


@pytest.mark.parametrize("arm", ["left", "right"])
def test_batched_point_kinematics_equal_drake_fk_and_jacobian(case, arm):
    """The numpy chain of the table-clearance points equals Drake's FK and Jacobian, at
    random postures and with a yawed, shifted base."""
    from drake_imit.robot.clearance import point_kinematics, table_clearance
    from drake_imit.robot.robot_model import ArmKinematics

    rng = np.random.default_rng(5)
    for kinematics in (
        case.kinematics,
        ArmKinematics("human_arms.urdf", base_position_m=(0.5, 0.1, 0.3), base_yaw_rad=2.0),
    ):
        table = table_clearance(kinematics, arm)
        X = rng.uniform(-1.5, 1.5, (6, 4))
        p, J = point_kinematics(kinematics, arm, table.frame_points).evaluate(X)
        for k in range(len(X)):
            p_drake, J_drake = kinematics.points_and_jacobian(arm, X[k], table.frame_points)
            np.testing.assert_allclose(p[k], p_drake, atol=1e-12)
            np.testing.assert_allclose(J[k], J_drake, atol=1e-12)
