"""The robot of a scenario as one scene, built once: plant, scene graph, filters, tables.

A :class:`RobotScene` parses the robot's arms once into a continuous plant with a scene
graph (one diagram). Everything the reproduction asks of the robot's body reads it:

- the kinematics (:attr:`RobotScene.kinematics`, an ``ArmKinematics`` on the scene's
  plant);
- the geometry table (:attr:`RobotScene.shapes`: every collision shape of every link);
- per moving arm, the minimum-distance model (:meth:`RobotScene.collision_model`: a
  context of the scene's diagram with that arm's collision filters);
- the tables derived from them (``clearance``: table-clearance points, box corners),
  kept in the scene (:meth:`RobotScene.table`) for as long as the scene lives.

The scene lives as long as the run that built it: there is no module-level cache of
robot data. Worker processes are forked from the process that built it and share it.
The simulation builds its own discrete plant (with the table and the controllers) and
filters it with the same :func:`exclude_within_arms`.
"""

from __future__ import annotations

from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any

from numpy.typing import ArrayLike
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from drake_imit.robot.collision_shapes import CollisionShape, shapes_of
from drake_imit.robot.description import RobotDescription, describe, describe_body
from drake_imit.robot.robot_model import ARMS, ArmKinematics, build_arms, finalize_plant


def arm_geometries(
    plant: MultibodyPlant, model_instance: Any, description: RobotDescription
) -> dict[str, list]:
    """Each arm's collision geometries (finalized plant): those of the links its first
    joint moves (the arm's links, the hand's included)."""
    geometries = {}
    for arm in ARMS:
        first = plant.GetJointByName(description.arm(arm).joints[0], model_instance)
        moved = plant.GetBodiesKinematicallyAffectedBy([first.index()])
        geometries[arm] = [
            g for b in moved for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))
        ]
    return geometries


def exclude_within_arms(manager: Any, geometries: dict[str, list]) -> None:
    """Filter out the collisions within each arm (``manager``: a ``CollisionFilterManager``
    of a scene graph or of one of its contexts). An arm's links are chained, and a whole
    humanoid's coarse link hulls overlap around its joints (Romeo's by 2-3 cm)."""
    for arm in ARMS:
        manager.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(geometries[arm])))


class RobotScene:
    """The robot of a scenario, built once (see the module docstring).

    Parameters
    ----------
    model : str, Path or RobotDescription
        See ``robot_model.build_arms``.
    base_position_m : array, shape (3,)
        Root-link position in W, metres.
    base_yaw_rad : float
        Root-link yaw about W's z axis, radians.

    Attributes
    ----------
    description : RobotDescription
    diagram : Diagram
        The plant and its scene graph.
    plant : MultibodyPlant
        Continuous (time step 0), finalized.
    scene_graph : SceneGraph
    model_instance : ModelInstanceIndex
    kinematics : ArmKinematics
        On :attr:`plant`.
    shapes : tuple of CollisionShape
        Every collision geometry of every link, in the plant's body order.
    arm_geometries : dict str -> list of GeometryId
        Each arm's collision geometries.
    """

    def __init__(
        self,
        model: str | Path | RobotDescription,
        *,
        base_position_m: ArrayLike = (0.0, 0.0, 0.0),
        base_yaw_rad: float = 0.0,
    ) -> None:
        self.description = describe(model)
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        instance = build_arms(
            plant, self.description, base_position_m=base_position_m, base_yaw_rad=base_yaw_rad
        )
        finalize_plant(plant, self.description.path)
        self.diagram = builder.Build()
        self.plant, self.scene_graph, self.model_instance = plant, scene_graph, instance
        self.kinematics = ArmKinematics(
            self.description,
            base_position_m=base_position_m,
            base_yaw_rad=base_yaw_rad,
            plant=plant,
            model_instance=instance,
        )
        self.kinematics.scene = self
        self.shapes: tuple[CollisionShape, ...] = shapes_of(
            plant, scene_graph.model_inspector(), instance, self.description.path
        )
        self.arm_geometries = arm_geometries(plant, instance, self.description)
        self.tables: dict[Hashable, Any] = {}
        """Tables derived from the scene, by key (:meth:`table`)."""

    @classmethod
    def of_body(cls, body: Any, field: str = "robot") -> RobotScene:
        """The scene of a scenario's ``[robot]`` or ``[demonstrator]`` (a ``BodySpec``;
        ``field`` is named in the messages), at its base pose."""
        return cls(
            describe_body(body, field),
            base_position_m=body.base_position_m,
            base_yaw_rad=body.base_yaw,
        )

    def table(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """A table derived from the scene, built by ``build()`` on first use and kept."""
        if key not in self.tables:
            self.tables[key] = build()
        return self.tables[key]

    def filtered_context(self, arm_moving: str) -> Any:
        """A new root context of the diagram whose collision filters keep only the pairs
        that can change when ``arm_moving`` moves: no pair within an arm, none between the
        idle arm, the torso and whatever else keeps collision geometry."""
        root_context = self.diagram.CreateDefaultContext()
        manager = self.scene_graph.collision_filter_manager(
            self.scene_graph.GetMyMutableContextFromRoot(root_context)
        )
        exclude_within_arms(manager, self.arm_geometries)
        moving = set(self.arm_geometries[arm_moving])
        fixed = [
            g
            for b in self.plant.GetBodyIndices(self.model_instance)
            for g in self.plant.GetCollisionGeometriesForBody(self.plant.get_body(b))
            if g not in moving
        ]
        manager.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(fixed)))
        return root_context


def scene_of(kinematics: ArmKinematics) -> RobotScene:
    """The scene of ``kinematics``: the one it was built on, or (for kinematics built on
    their own plant, outside a run) a scene of the same robot and pose, kept on it."""
    if kinematics.scene is None:
        kinematics.scene = RobotScene(
            kinematics.description,
            base_position_m=kinematics.base_position_m,
            base_yaw_rad=kinematics.base_yaw_rad,
        )
    return kinematics.scene
