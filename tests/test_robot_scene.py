"""One robot scene per scenario: the robot is parsed once in a run, and no module keeps a
cache of robot or scenario data."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

import drake_imit
from drake_imit.robot import robot_model, scene
from drake_imit.robot.clearance import collision_model, table_clearance
from drake_imit.robot.scene import RobotScene, scene_of

PACKAGE = Path(drake_imit.__file__).resolve().parent

PURE_MEMOS = {
    ("util/pchip.py", "_basis"): "Hermite basis of a time grid, keyed by the grids' bytes",
    ("encoding/keypoints.py", "_savgol_operator"): "a filter's matrix, keyed by (n, window)",
    ("util/schema.py", "_specs"): "a dataclass's field specs, keyed by the class",
}
"""Memos of pure functions of immutable arguments: no robot, scenario or run data."""


def _module_caches() -> list[tuple[str, str]]:
    """(module file, name) of every module-level cache: a function decorated with a cache,
    or an empty dict at module level (filled as the program runs)."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        name = str(path.relative_to(PACKAGE))
        for node in tree.body:
            if isinstance(node, ast.FunctionDef):
                for decorator in node.decorator_list:
                    text = ast.unparse(decorator)
                    if "cache" in text:
                        found.append((name, node.name))
            value = getattr(node, "value", None)
            empty_dict = (isinstance(value, ast.Dict) and not value.keys) or (
                isinstance(value, ast.Call) and ast.unparse(value.func) == "dict" and not value.args
            )
            if isinstance(node, ast.Assign | ast.AnnAssign) and empty_dict:
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                found += [(name, ast.unparse(t)) for t in targets]
    return found


def test_no_module_keeps_a_cache_of_robot_or_run_data():
    assert sorted(set(_module_caches()) - set(PURE_MEMOS)) == []


def test_the_robot_is_parsed_once_per_run(monkeypatch):
    """An in-process run builds one scene of the robot (kinematics, geometry, collision
    models and clearance tables all read it); each simulated motion builds its own
    discrete plant with the table, and nothing else parses the robot."""
    from drake_imit.checks import simulation
    from drake_imit.experiment import run_experiment
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.util.parallel import worker_limit

    scenes, own_plants, simulated = [], [], []
    real_scene, real_kinematics = RobotScene.__init__, robot_model.ArmKinematics.__init__
    real_simulated = simulation.add_robot_scene

    def count_scene(self, model, **kw):
        scenes.append(model)
        real_scene(self, model, **kw)

    def count_kinematics(self, model, **kw):
        if kw.get("plant") is None:
            own_plants.append(robot_model.describe(model).field)
        real_kinematics(self, model, **kw)

    def count_simulated(*args, **kw):
        simulated.append(args[1])
        return real_simulated(*args, **kw)

    monkeypatch.setattr(RobotScene, "__init__", count_scene)
    monkeypatch.setattr(robot_model.ArmKinematics, "__init__", count_kinematics)
    monkeypatch.setattr(simulation, "add_robot_scene", count_simulated)
    with worker_limit(1):
        experiment = run_experiment(load_scenario(), preferences=["goal_directed"])
    assert len(scenes) == 1
    assert "robot" not in own_plants  # the demonstrator's model is another body
    assert len(simulated) == len(experiment.conditions)


def test_a_scene_keeps_its_tables_and_kinematics_built_outside_get_one(tmp_path):
    kinematics = robot_model.ArmKinematics("hoap2_arms.urdf", base_position_m=(-0.1, 0.0, 0.03))
    assert kinematics.scene is None
    built = scene_of(kinematics)
    assert scene_of(kinematics) is built
    assert collision_model(kinematics, "left") is collision_model(kinematics, "left")
    assert table_clearance(kinematics, "right") is table_clearance(kinematics, "right")
    assert collision_model(kinematics, "left") is not collision_model(kinematics, "right")
    q = np.zeros(4)
    np.testing.assert_allclose(
        built.kinematics.hand_position("left", q), kinematics.hand_position("left", q)
    )


@pytest.mark.parametrize("arm_moving", ["left", "right"])
def test_the_collision_filters_keep_only_pairs_the_moving_arm_changes(arm_moving):
    """Each moving arm's context: no pair within an arm, none among the idle arm and the
    torso; every pair left involves the moving arm."""
    robot = RobotScene("hoap2_arms.urdf", base_position_m=(-0.1, 0.0, 0.03))
    model = collision_model(robot.kinematics, arm_moving)
    query = robot.plant.get_geometry_query_input_port().Eval(model.context)
    inspector = query.inspector()
    moving = set(robot.arm_geometries[arm_moving])
    pairs = inspector.GetCollisionCandidates()
    assert pairs
    assert all(a in moving or b in moving for a, b in pairs)
    assert not any(a in moving and b in moving for a, b in pairs)


def test_within_arm_filtering_is_one_rule():
    """The simulation and the program filter the same pairs within an arm: one function."""
    from drake_imit.checks import simulation_plant

    source = Path(simulation_plant.__file__).read_text(encoding="utf-8")
    assert "exclude_within_arms" in source and "ExcludeWithin" not in source
    assert scene.exclude_within_arms.__module__ == "drake_imit.robot.scene"
