"""Robot models a careless or hostile user might give (issue 37), each in the ledger.

A URDF whose joints form a cycle or give a link two parents, a mesh that is a FIFO,
an endless device or missing, a continuous joint in an arm: each is exit 2 with one
line naming the model file, never a hang or a traceback. A cached mesh that is not
what it claims is made again.
"""

from __future__ import annotations

import contextlib
import io
import os
from pathlib import Path

import pytest
from reliability import LEDGER, bounded

from drake_imit import cli
from drake_imit.robot import model_source
from drake_imit.robot.model_source import resolve_model

pytest.importorskip("trimesh")
PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
G1 = "package://example-robot-data/robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"
ELBOW_MESH = "package://example-robot-data/robots/g1_description/meshes/left_elbow_link.STL"
ELBOW_JOINT = '<joint name="left_elbow_joint" type="revolute">'


def _scenario(tmp_path: Path, urdf_text: str) -> Path:
    urdf = tmp_path / "robot.urdf"
    urdf.write_text(urdf_text)
    scenario = tmp_path / "robot.toml"
    scenario.write_text(f'extends = "{PROBLEMS / "g1.toml"}"\n[robot]\nmodel = "{urdf}"\n')
    return scenario


def _kinematics(kind: str, scenario: Path) -> str:
    """``drake-imit kinematics SCENARIO`` in-process, within 120 s: its one error line."""
    err = io.StringIO()
    with bounded(120), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = cli.main(["kinematics", str(scenario)])
    lines = err.getvalue().strip().splitlines()
    clean = status == 2 and len(lines) == 1 and "Traceback" not in err.getvalue()
    LEDGER.attack(kind, "rejected" if clean else "crash")
    assert clean, err.getvalue()
    return lines[0]


@pytest.fixture(scope="module")
def g1_text() -> str:
    return resolve_model(G1).read_text()


def test_a_urdf_whose_joints_form_a_cycle_is_refused_not_walked_forever(
    tmp_path: Path, g1_text: str
) -> None:
    loop = (
        '<joint name="loop" type="fixed"><parent link="left_elbow_link"/>'
        '<child link="pelvis"/></joint></robot>'
    )
    line = _kinematics("URDF joint cycle", _scenario(tmp_path, g1_text.replace("</robot>", loop)))
    assert "robot.urdf" in line and "cycle" in line


def test_a_link_with_two_parents_is_refused(tmp_path: Path, g1_text: str) -> None:
    twice = (
        '<joint name="again" type="fixed"><parent link="left_elbow_link"/>'
        '<child link="torso_link"/></joint></robot>'
    )
    line = _kinematics(
        "URDF link with two parents", _scenario(tmp_path, g1_text.replace("</robot>", twice))
    )
    assert "'again'" in line and "torso_link" in line


@pytest.mark.parametrize("mesh", ["fifo.STL", "fifo.obj", "/dev/zero", "missing.STL"])
def test_a_mesh_that_is_not_a_regular_file_is_refused_without_reading_it(
    tmp_path: Path, g1_text: str, mesh: str
) -> None:
    if mesh.startswith("fifo"):
        os.mkfifo(tmp_path / mesh)
    path = mesh if mesh.startswith("/") else str(tmp_path / mesh)
    assert ELBOW_MESH in g1_text
    line = _kinematics(f"mesh {mesh}", _scenario(tmp_path, g1_text.replace(ELBOW_MESH, path)))
    assert path in line and ("not a regular file" in line or "not found" in line), line


def test_a_continuous_joint_in_an_arm_is_refused_naming_it(tmp_path: Path, g1_text: str) -> None:
    assert ELBOW_JOINT in g1_text
    text = g1_text.replace(ELBOW_JOINT, ELBOW_JOINT.replace("revolute", "continuous"))
    line = _kinematics("continuous joint in an arm", _scenario(tmp_path, text))
    assert "left_elbow_joint" in line and "continuous" in line


def test_a_cached_mesh_that_is_not_what_it_claims_is_made_again(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    mesh = resolve_model(ELBOW_MESH)
    entry = model_source.convex_hull_obj(mesh)
    good = entry.read_text()
    assert model_source._verified_entry(entry)
    for bad in (good[: len(good) // 2], good.replace("v ", "v 1", 1), ""):
        entry.write_text(bad)  # truncated, edited, emptied
        assert model_source.convex_hull_obj(mesh) == entry
        behaved = entry.read_text() == good
        LEDGER.attack("cached mesh not what it claims", "handled" if behaved else "crash")
        assert behaved
