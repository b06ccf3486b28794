"""The suggested anatomical map (``robot.shoulder_map``): from the joint axes at rest it
finds the shipped descriptions, joint for joint and sign for sign, on robots whose
shoulders differ (the HOAP-2's pitch-roll-yaw, the G1's, Romeo's turned inwards, the
iCub's tilted one with its root link facing backwards); Baxter's shoulder, whose first
joint is a yaw, is described by the documented recipe and passes the set-up checks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drake_imit.checks.setup_checks import check_arm_drives
from drake_imit.experiment import robot_setup
from drake_imit.io.scenario import ANATOMICAL_ANGLES, ARMS
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.shoulder_map import anatomical_axes, suggest_drives

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


@pytest.mark.parametrize("name", ["bekkering", "g1", "romeo", "icub"])
def test_the_suggestion_is_the_shipped_description(name) -> None:
    scenario = load_scenario(PROBLEMS / f"{name}.toml")
    setup = robot_setup(scenario.robot)
    for arm in ARMS:
        layout = setup.kinematics.layout(arm)
        suggested = suggest_drives(setup.kinematics, arm, setup.rest_posture)
        assert [s.joint for s in suggested] == list(layout.joints)
        for k, angle in enumerate(ANATOMICAL_ANGLES):
            joint = layout.driven[k]
            assert suggested[joint].drive == angle, (name, arm, layout.joints[joint])
            assert suggested[joint].sign == layout.signs[k], (name, arm, angle)
            assert suggested[joint].alignment > 0.85
        assert all(suggested[i].drive == "held" for i in layout.held)


def test_the_anatomical_axes_are_the_bodys_at_the_hoap2s_rest() -> None:
    """Flexion about -y, abduction about +-x, external rotation about the upper arm
    (down: -u is up for the left arm), all unit vectors."""
    scenario = load_scenario()
    setup = robot_setup(scenario.robot)
    for arm, side in zip(ARMS, (1.0, -1.0), strict=True):
        axes = anatomical_axes(setup.kinematics, arm, setup.rest_posture)
        np.testing.assert_allclose(np.linalg.norm(axes, axis=1), 1.0)
        np.testing.assert_allclose(axes[0], [0.0, -1.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(axes[1], [side, 0.0, 0.0], atol=1e-12)
        assert side * axes[2][2] > 0.8  # the upper arm hangs back-down at rest (-25 deg)


def test_a_shoulder_that_starts_with_a_yaw_joint_is_described_by_the_recipe() -> None:
    """Baxter: s0 (yaw, the arm mount turned 45 deg out) abducts, s1 flexes; its shoulder
    is s1's centre, 0.27 m above s0's, and the set-up checks pass."""
    scenario = load_scenario(PROBLEMS / "baxter.toml")
    setup = robot_setup(scenario.robot)
    kin = setup.kinematics
    check_arm_drives(kin, scenario.robot, scenario.source)  # raises on a wrong drive
    for arm in ARMS:
        assert kin.layout(arm).driven[:2] == (1, 0)  # flexion: s1; abduction: s0
        s0 = kin.plant.GetJointByName(kin.layout(arm).joints[0])
        p_s0 = s0.frame_on_parent().CalcPoseInWorld(kin.plant.CreateDefaultContext())
        assert kin.shoulder_position(arm)[2] - p_s0.translation()[2] == pytest.approx(
            0.27035, abs=1e-4
        )
        assert kin.reach(arm) == pytest.approx(1.135, abs=0.005)
