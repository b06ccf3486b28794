"""Reproductions that make the demonstrated gesture (issue 17), on a real default run.

The run's ``results.json`` and exported trajectories are read as an outside script
would: crossing reaches that cross under a goal-directed alpha, motions that end at
rest without hooks, honest gesture checks, and trajectories a robot can run.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drake_imit.reproduction.gesture_check import MADE_TOLERANCE_M

pytestmark = pytest.mark.slow


def candidates(results: dict):
    """(condition, setting name, setting, candidate) for every candidate of the run."""
    for condition in results["conditions"]:
        for name, pref in condition["preferences"].items():
            for candidate in pref["candidates"]:
                yield condition, name, pref, candidate


def test_goal_directed_crossing_reaches_get_as_close_as_the_arm_allows(results: dict) -> None:
    """Under goal_directed with dots, every crossing candidate ends within 2 cm of its
    best reach (Drake IK): it crosses toward the far dot. On the code before this issue
    they all ended 13-15 cm from the target, next to the other dot."""
    crossing = [
        (c, cand)
        for c, name, _, cand in candidates(results)
        if c["dots"] and name == "goal_directed" and cand["gesture"] == "contralateral"
    ]
    assert len(crossing) == 4
    for condition, cand in crossing:
        check = cand["gesture_check"]
        where = (condition["id"], cand["arm"], check)
        assert not cand["target"]["reachable"], where  # the far dot: out of reach
        assert check["made"], where
        assert check["final_to_target_m"] <= check["best_reach_m"] + MADE_TOLERANCE_M, where
        assert check["final_to_other_dot_m"] > check["final_to_target_m"], where  # it crossed


def test_goal_directed_reachable_dots_are_reached_within_1_5_cm(results: dict) -> None:
    for condition, name, _, cand in candidates(results):
        if condition["dots"] and name == "goal_directed" and cand["target"]["reachable"]:
            assert cand["gesture_check"]["final_to_target_m"] <= 0.015, (condition["id"], cand)


def test_a_gesture_not_made_is_one_that_eq_4_prefers(results: dict) -> None:
    """Every candidate either makes its gesture or the best motion that does (the
    closest-reach solve) costs at least as much: the solver did not miss it."""
    for condition, name, _, cand in candidates(results):
        check = cand["gesture_check"]
        where = (condition["id"], name, cand["arm"], check)
        made = check["final_to_target_m"] <= check["best_reach_m"] + MADE_TOLERANCE_M
        assert check["made"] == made, where
        assert check["best_reach_m"] == cand["target"]["best_reach_distance_m"], where
        if not check["made"]:
            assert check["closest_reach_J_tot"] is not None, where
            assert check["closest_reach_J_tot"] >= cand["J_tot"] - 1e-12, where


def test_exported_trajectories_end_at_rest_within_limits(default_run: Path, results: dict) -> None:
    """Each candidate's CSV: 10 ms rows, URDF joint columns, at rest at the end
    (<= 0.05 rad/s), |acceleration| <= 20 rad/s^2, within the URDF's joint limits."""
    from drake_imit.experiment import robot_setup
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.reproduction.trajectory import read_trajectory

    setup = robot_setup(load_scenario().robot)
    files = set()
    for condition, name, _, cand in candidates(results):
        path = default_run / cand["trajectory_file"]
        files.add(path)
        header, data = read_trajectory(path)
        arm = cand["arm"]
        layout = setup.kinematics.layout(arm)
        assert header == ["time_s", *(f"{joint}_rad" for joint in layout.joints)]
        t, q = data[:, 0], data[:, 1:]
        np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)
        assert t[0] == 0.0
        speed = np.abs(np.diff(q, axis=0)) / 0.01
        accel = np.abs(np.diff(q, n=2, axis=0)) / 0.01**2
        where = (condition["id"], name, arm)
        assert speed[-1].max() <= 0.05, where
        assert accel.max() <= 20.0, (where, accel.max())
        limits = setup.limits[arm]
        lo, hi = layout.to_urdf(limits.lower), layout.to_urdf(limits.upper)
        lo, hi = np.minimum(lo, hi), np.maximum(lo, hi)
        assert np.all(q >= lo - 1e-6) and np.all(q <= hi + 1e-6), where
        # the file is the reproduction that was scored: it starts at rest and ends where
        # results.json says the hand ends
        hand = setup.kinematics.hand_position(arm, layout.to_anatomical(q[-1]))
        np.testing.assert_allclose(hand, cand["final_hand_m"], atol=2e-3)
    assert len(files) == 32


def test_the_baseline_is_checked_the_same_way(results: dict) -> None:
    """The baseline's motion check is reported, and a baseline that does not end at rest
    is not a valid reproduction (it never wins)."""
    for condition, name, _, cand in candidates(results):
        motion = cand["baseline"]["motion"]
        assert motion["final_speed_rad_s"] >= 0.0
        if motion["final_speed_rad_s"] > 0.05:
            assert not cand["baseline"]["feasible"], (condition["id"], name, motion)
            assert not cand["program"]["used_warm_start"], (condition["id"], name)


def test_the_program_is_feasible_on_every_candidate(results: dict) -> None:
    for condition, name, _, cand in candidates(results):
        assert cand["program"]["success"], (condition["id"], name, cand["program"]["status"])
        assert cand["motion"]["final_speed_rad_s"] <= 0.05


def test_each_joint_trajectory_export_is_its_csv_with_both_arms(
    default_run: Path, results: dict
) -> None:
    """The ROS-shaped JSON beside each CSV: the CSV's times and moving-arm joints, the idle
    arm's joints at rest, velocities of the spline the simulation tracks through them."""
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.reproduction.trajectory import (
        clamped_velocities,
        read_joint_trajectory,
        read_trajectory,
    )
    from drake_imit.robot.description import describe_body

    robot = load_scenario().robot
    description = describe_body(robot)
    files = set()
    for condition, name, _, cand in candidates(results):
        header, data = read_trajectory(default_run / cand["trajectory_file"])
        exported = read_joint_trajectory(default_run / cand["joint_trajectory_file"])
        files.add(cand["joint_trajectory_file"])
        where = (condition["id"], name, cand["arm"])
        moving = description.arm(cand["arm"])
        idle = description.arm("right" if cand["arm"] == "left" else "left")
        assert set(exported.joint_names) == set(moving.joints) | set(idle.joints), where
        np.testing.assert_allclose(exported.time_s, data[:, 0], atol=1e-9, err_msg=str(where))
        moving_columns = [h.removesuffix("_rad") for h in header[1:]]
        np.testing.assert_allclose(exported.columns(moving_columns), data[:, 1:], atol=6e-7,
                                   err_msg=str(where))  # fmt: skip
        at_rest = idle.to_urdf(np.asarray(robot.rest_posture))
        np.testing.assert_allclose(exported.columns(idle.joints), np.tile(at_rest, (len(data), 1)),
                                   atol=1e-12, err_msg=str(where))  # fmt: skip
        velocities = clamped_velocities(exported.time_s, exported.positions)
        np.testing.assert_allclose(exported.velocities, velocities, atol=1e-9, err_msg=str(where))
    assert len(files) == 32


def test_the_simulation_check_is_that_of_the_exported_file(
    default_run: Path, results: dict
) -> None:
    """Simulating the chosen reproduction's JSON export as read back gives the check that
    results.json stores: the simulation ran exactly those samples."""
    from drake_imit.checks.simulation import simulate_exported
    from drake_imit.io.results import Results
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.reproduction.trajectory import read_joint_trajectory

    scenario = load_scenario()
    condition = Results.from_dict(results).condition("right-contralateral-dots")
    pref = condition.preferences["goal_directed"]
    chosen = pref.chosen_candidate
    exported = read_joint_trajectory(default_run / chosen.joint_trajectory_file)
    check, _ = simulate_exported(scenario.robot, scenario.scene, chosen.arm, exported,
                                 target_dot_m=chosen.target_m)  # fmt: skip
    again = check.as_dict()
    stored = pref.simulation
    for key in ("max_tracking_error_rad", "final_hand_dot_distance_m", "max_table_force_n",
                "collision_free", "joint_limits_respected"):  # fmt: skip
        assert again[key] == pytest.approx(stored[key], rel=1e-9, abs=1e-12), key
