"""Link inertias no body could have are repaired on load, to the nearest valid one with
the same axes, and reported; valid ones are left as they are."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.description import describe_body
from drake_imit.robot.inertia_repair import repair_inertias, repaired_inertia
from drake_imit.robot.model_source import inertia_repairs

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _rotation(seed: int) -> np.ndarray:
    q, _ = np.linalg.qr(np.random.default_rng(seed).normal(size=(3, 3)))
    return q


def test_a_valid_inertia_is_left_alone() -> None:
    R = _rotation(1)
    box = np.diag([2.0, 3.0, 4.0]) * 1e-3  # a box's moments: each below the sum of the others
    assert repaired_inertia(R @ box @ R.T) is None
    assert repaired_inertia(np.zeros((3, 3))) is None  # a point mass


def test_a_broken_triangle_inequality_is_raised_to_the_nearest_valid_inertia() -> None:
    R = _rotation(2)
    moments = np.array([0.000662, 0.000679, 0.00657])  # Romeo's RShoulderYawLink
    fixed, before, after = repaired_inertia(R @ np.diag(moments) @ R.T)
    np.testing.assert_allclose(before, moments, rtol=1e-9)
    # the second moments of mass, S_k = (I_i + I_j - I_k) / 2, are none negative now
    second = 0.5 * (after.sum() - 2 * after)
    assert np.all(second >= -1e-15) and np.isclose(second.min(), 0.0, atol=1e-15)
    # the two positive second moments kept: the largest moment is their sum, unchanged
    assert np.isclose(after[2], moments[2], rtol=1e-9)
    # the same principal axes
    np.testing.assert_allclose(R.T @ fixed @ R, np.diag(after), atol=1e-12)


def test_the_urdf_is_repaired_in_place_and_each_link_named() -> None:
    root = ET.fromstring(
        '<robot name="r"><link name="good"><inertial><mass value="1"/>'
        '<inertia ixx="2e-3" ixy="0" ixz="0" iyy="3e-3" iyz="0" izz="4e-3"/></inertial></link>'
        '<link name="bad"><inertial><mass value="1"/>'
        '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-3"/></inertial></link>'
        "</robot>"
    )
    good_before = dict(root.find("link[@name='good']/inertial/inertia").attrib)
    (line,) = repair_inertias(root)
    assert line.startswith("link 'bad':")
    assert root.find("link[@name='good']/inertial/inertia").attrib == good_before
    bad = {k: float(v) for k, v in root.find("link[@name='bad']/inertial/inertia").attrib.items()}
    assert (bad["ixx"], bad["iyy"], bad["izz"]) == (0.0005, 0.0005, 0.001)


def test_romeos_two_impossible_links_are_reported_and_the_g1_has_none() -> None:
    romeo = describe_body(load_scenario(PROBLEMS / "romeo.toml").robot)
    lines = inertia_repairs(romeo)
    assert [line.split("'")[1] for line in lines] == ["RShoulderYawLink", "RElbowYawLink"]
    assert inertia_repairs(describe_body(load_scenario(PROBLEMS / "g1.toml").robot)) == ()
