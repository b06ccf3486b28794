"""The contact surface of the hand (``robot.hand_contact``): the program's table rows and
the simulation's table filter leave out the same geometry, and a hand point behind other
geometry of the hand is reported, naming the link."""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from collections import Counter
from pathlib import Path

import pytest
from pydrake.multibody.tree import BodyIndex
from pydrake.systems.framework import DiagramBuilder

from drake_imit.checks.simulation_plant import add_robot_scene
from drake_imit.experiment import robot_setup
from drake_imit.io.scenario import ARMS
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.clearance import table_clearance
from drake_imit.robot.hand_contact import (
    hand_contact_bodies,
    hand_overreach,
    hand_point_warnings,
)
from drake_imit.robot.model_source import models_dir
from drake_imit.robot.scene import scene_of

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
SHIPPED = ["bekkering", "g1"]


def _scene(scenario):
    builder = DiagramBuilder()
    return add_robot_scene(builder, scenario.robot, scenario.scene)


@pytest.mark.parametrize("name", SHIPPED)
def test_program_and_simulation_exempt_the_same_geometry_from_the_table(name) -> None:
    scenario = load_scenario(PROBLEMS / f"{name}.toml")
    kin = robot_setup(scenario.robot).kinematics
    scene = _scene(scenario)
    inspector = scene.scene_graph.model_inspector()
    plant = scene.plant
    (table,) = plant.GetCollisionGeometriesForBody(plant.world_body())
    for arm in ARMS:
        contact = hand_contact_bodies(plant, scene.hand_frames[arm])
        # the program: every arm shape outside the contact surface has table rows, no other
        # (shape names need not be unique, e.g. the G1's "Convex": count the rows per name)
        rows = Counter(table_clearance(kin, arm).labels)
        arm_shapes = [s for s in scene_of(kin).shapes if s.body in kin.arm_bodies(arm)]
        assert any(s.body in contact for s in arm_shapes)
        expected = Counter({"fingertip": 1, "fingertip_sphere": 1})
        for shape in arm_shapes:
            if shape.body not in contact:
                expected[shape.name] += len(shape.support_points())
        assert rows == expected
        # the simulation: the same shapes meet the table, the fingertip sphere too
        for index, kind in scene.body_kind.items():
            if kind != arm:
                continue
            body = plant.get_body(BodyIndex(index))
            for g in plant.GetCollisionGeometriesForBody(body):
                fingertip = inspector.GetName(g).endswith("_fingertip")
                filtered = inspector.CollisionFiltered(g, table)
                assert filtered == (body.name() in contact and not fingertip), inspector.GetName(g)


@pytest.mark.parametrize("name", SHIPPED)
def test_the_shipped_hand_points_touch_first(name) -> None:
    scenario = load_scenario(PROBLEMS / f"{name}.toml")
    assert hand_point_warnings(robot_setup(scenario.robot).kinematics) == []


FINGER_BEYOND_M = 0.02
"""How far the added finger of :func:`_hoap2_with_a_finger` reaches past the hand point."""


def _hoap2_with_a_finger(folder: Path) -> Path:
    """The HOAP-2 with a finger link welded below the left hand link, a 4 cm box
    centred on the hand point: its tip 2 cm beyond it."""
    tree = ET.parse(models_dir() / "hoap2_arms.urdf")
    root = tree.getroot()
    finger = ET.SubElement(root, "link", name="left_finger")
    inertial = ET.SubElement(finger, "inertial")
    ET.SubElement(inertial, "mass", value="0.01")
    ET.SubElement(inertial, "inertia", ixx="1e-6", iyy="1e-6", izz="1e-6", ixy="0", ixz="0",
                  iyz="0")  # fmt: skip
    collision = ET.SubElement(finger, "collision", name="left_finger_collision")
    ET.SubElement(ET.SubElement(collision, "geometry"), "box", size="0.04 0.01 0.01")
    joint = ET.SubElement(root, "joint", name="left_finger_joint", type="fixed")
    ET.SubElement(joint, "parent", link="left_hand")
    ET.SubElement(joint, "child", link="left_finger")
    path = folder / "hoap2_finger.urdf"
    tree.write(path)
    return path


def test_a_hand_point_behind_the_hand_is_reported_naming_the_link(tmp_path) -> None:
    scenario = load_scenario()
    robot = dataclasses.replace(scenario.robot, model=str(_hoap2_with_a_finger(tmp_path)))
    kin = robot_setup(robot).kinematics
    (line,) = hand_point_warnings(kin)  # the left arm's; the right hand has no finger
    assert line.startswith("robot.arms.left_hand:") and "'left_finger'" in line
    reach_mm = float(line.split(" reaches ")[1].split(" mm")[0])
    assert reach_mm == pytest.approx(1000 * FINGER_BEYOND_M, abs=1e-6)
    assert hand_overreach(kin, "right") == []
