"""A URDF's ``<transmission>`` elements: the simulation tracks the same motion whatever
order they declare the actuators in, and whatever reduction and rotor they give them.

Drake makes one actuator per transmission, in the file's order, so the actuation
input is a permutation of the joints (the HOAP-2's declare them in joint order:
the identity). The copy of the HOAP-2 made here declares them backwards, with a
gear ratio and a rotor inertia (Drake adds the reflected inertia to the mass
matrix, and the inverse-dynamics controller sees it): its rest posture holds
with zero tracking error, and a reach tracks as on the packaged model.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from pydrake.multibody.plant import MultibodyPlant

from drake_imit.checks.simulation import simulate_reproduction
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.model_source import DRAKE_NAMESPACE, models_dir
from drake_imit.robot.robot_model import build_arms

GEAR_RATIO = 50.0
ROTOR_INERTIA_KG_M2 = 1e-6
"""Reflected inertia 50^2 * 1e-6 = 2.5e-3 kg m^2 per joint: of the order of the HOAP-2's
forearm about its elbow, enough to change the tracking if the controller ignored it."""


def _reordered_copy(folder: Path, *, rotor: bool) -> Path:
    """The packaged HOAP-2 with its transmissions declared in reverse joint order (and,
    with ``rotor``, a gear ratio and rotor inertia on every actuator)."""
    tree = ET.parse(models_dir() / "hoap2_arms.urdf")
    root = tree.getroot()
    transmissions = root.findall("transmission")
    for element in transmissions:
        root.remove(element)
    for element in reversed(transmissions):
        if rotor:
            actuator = element.find("actuator")
            ET.SubElement(actuator, f"{{{DRAKE_NAMESPACE}}}gear_ratio", value=str(GEAR_RATIO))
            ET.SubElement(
                actuator, f"{{{DRAKE_NAMESPACE}}}rotor_inertia", value=str(ROTOR_INERTIA_KG_M2)
            )
        root.append(element)
    path = folder / ("hoap2_rotors.urdf" if rotor else "hoap2_reordered.urdf")
    tree.write(path)
    return path


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    """The scenario's robot as packaged, reordered, and reordered with rotors."""
    scenario = load_scenario()
    folder = tmp_path_factory.mktemp("transmissions")
    variants = {"packaged": scenario.robot}
    for name, rotor in (("reordered", False), ("rotors", True)):
        model = str(_reordered_copy(folder, rotor=rotor))
        variants[name] = dataclasses.replace(scenario.robot, model=model)
    return scenario, variants


def _actuation_matrix(robot) -> np.ndarray:
    plant = MultibodyPlant(0.0)
    build_arms(plant, robot.model, base_position_m=robot.base_position_m)
    plant.Finalize()
    return plant.MakeActuationMatrix()


def test_the_copies_declare_their_actuators_out_of_joint_order(robots) -> None:
    _, variants = robots
    assert np.array_equal(_actuation_matrix(variants["packaged"]), np.eye(8))
    for name in ("reordered", "rotors"):
        B = _actuation_matrix(variants[name])
        assert np.array_equal(B, np.eye(8)[:, ::-1]), name  # a permutation, not the identity


def test_the_rest_posture_holds_with_zero_tracking_error(robots) -> None:
    scenario, variants = robots
    rest = np.tile(np.asarray(scenario.robot.rest_posture), (10, 1))
    for name, robot in variants.items():
        check, _ = simulate_reproduction(robot, scenario.scene, "left", np.linspace(0, 1, 10), rest)
        assert check.max_tracking_error_rad == 0.0, name
        assert check.collision_free and check.joint_limits_respected, name


def test_a_reach_tracks_as_on_the_packaged_model(robots) -> None:
    scenario, variants = robots
    t = np.linspace(0.0, 1.5, 40)
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    rest = np.asarray(scenario.robot.rest_posture)
    reach = rest + s[:, None] * (np.radians([50.0, 15.0, 10.0, 30.0]) - rest)
    checks = {
        name: simulate_reproduction(robot, scenario.scene, "right", t, reach)[0]
        for name, robot in variants.items()
    }
    packaged = checks["packaged"]
    assert 0.0 < packaged.max_tracking_error_rad < 0.005
    # the same actuators in another order: the same simulation
    assert checks["reordered"].max_tracking_error_rad == pytest.approx(
        packaged.max_tracking_error_rad, abs=1e-9
    )
    # heavier joints, the controller knows it: the same bound holds
    assert checks["rotors"].max_tracking_error_rad < 0.005
    for check in checks.values():
        assert check.collision_free and check.joint_limits_respected
