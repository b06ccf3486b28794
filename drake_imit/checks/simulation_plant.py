"""The simulated scene: the robot's discrete plant (torso welded, contact on), the table and
the dots, the fingertip spheres, and its collision filters (within each arm, as the
program's; the hand's contact surface against the table, ``robot.hand_contact``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    Cylinder,
    GeometrySet,
    SceneGraph,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.multibody.tree import BodyIndex, ModelInstanceIndex
from pydrake.systems.framework import DiagramBuilder

from drake_imit.io.scenario import BodySpec, TableScene
from drake_imit.reproduction.trajectory import JointTrajectory
from drake_imit.robot.description import ArmLayout, RobotDescription, describe_body
from drake_imit.robot.hand_contact import hand_contact_bodies
from drake_imit.robot.robot_model import ARMS, FINGERTIP_RADIUS_M, build_arms
from drake_imit.robot.scene import exclude_within_arms
from drake_imit.util.errors import ModelError

TIME_STEP_S = 4e-3
"""Plant time step, in seconds. The contact solver is implicit and the tracking
gains are moderate (kp = 400/s^2: omega * dt = 0.08), so 4 ms tracks as well as
1 ms (final hand error 3.1 mm either way, measured) at a quarter of the cost."""


CONTACT_APPROXIMATION = "lagged"
"""Drake's discrete contact approximation (a convex SAP model; enforces joint limits)."""


TABLE_THICKNESS_M = 0.05
"""Thickness of the table box below its top face z = 0, in metres."""


DOT_RADIUS_M = 0.015
"""Radius of the dot markers (visual only), in metres."""


DOT_COLOURS: dict[str, tuple[float, float, float, float]] = {
    "red": (0.85, 0.1, 0.1, 1.0),
    "green": (0.1, 0.7, 0.2, 1.0),
    "blue": (0.1, 0.3, 0.9, 1.0),
    "yellow": (0.95, 0.85, 0.1, 1.0),
}
"""RGBA of dots named after a colour; other names are drawn dark grey."""


TABLE_RGBA = (0.72, 0.58, 0.42, 1.0)


# Contact kinds, by the bodies involved.
TABLE = "table"


TORSO = "torso"


# -- the plant ----------------------------------------------------------------
def add_table_and_dots(plant: MultibodyPlant, scene: TableScene, *, dots: bool = True) -> list:
    """Register the table (collision + visual box, top face z = 0) and the dots (visual) on W.

    Parameters
    ----------
    plant : MultibodyPlant
        Not yet finalized, registered with a SceneGraph.
    scene : TableScene
        Supplies ``table.centre_m`` / ``table.size_m`` and ``dots``, metres.
    dots : bool
        Register the dots too (the replay draws its own, shown or not per clip).

    Returns
    -------
    list of GeometryId
        The table's collision geometry.
    """
    world = plant.world_body()
    cx, cy = scene.table.centre_m
    sx, sy = scene.table.size_m
    X_WT = RigidTransform([cx, cy, -TABLE_THICKNESS_M / 2])
    box = Box(sx, sy, TABLE_THICKNESS_M)
    table_id = plant.RegisterCollisionGeometry(
        world, X_WT, box, "table_collision", CoulombFriction(0.5, 0.4)
    )
    plant.RegisterVisualGeometry(world, X_WT, box, "table_visual", np.array(TABLE_RGBA))
    for dot in scene.dots if dots else ():
        x, y, z = dot.position_m
        rgba = DOT_COLOURS.get(dot.name.lower(), (0.2, 0.2, 0.2, 1.0))
        plant.RegisterVisualGeometry(
            world,
            RigidTransform([x, y, z + 0.0005]),
            Cylinder(DOT_RADIUS_M, 0.001),
            f"dot_{dot.name}",
            np.array(rgba),
        )
    return [table_id]


@dataclass
class SimulatedRobot:
    """The robot, the table and the dots in one finalized plant, with index maps.

    Holds Drake objects: lives within one call, never crosses a process boundary.
    """

    plant: MultibodyPlant
    scene_graph: SceneGraph
    instance: ModelInstanceIndex
    q_index: dict[str, NDArray[np.intp]]  # arm -> (n,) indices of its joints into q
    layouts: dict[str, ArmLayout]
    lower: NDArray[np.float64]  # (nq,) URDF limits
    upper: NDArray[np.float64]
    body_kind: dict[int, str]  # body index -> "left" | "right" | "torso" | "table"
    hand_frames: dict[str, Any]

    def plant_samples(
        self, exported: JointTrajectory
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Plant q and v, shape (n, nq), of an exported trajectory, joint by joint name
        (rad, rad/s; joints outside the arms at 0)."""
        names = [name for arm in ARMS for name in self.layouts[arm].joints]
        index = np.concatenate([self.q_index[arm] for arm in ARMS])
        q = np.zeros((len(exported.time_s), self.plant.num_positions()))
        v = np.zeros_like(q)
        q[:, index] = exported.columns(names)
        v[:, index] = exported.velocities[:, [exported.joint_names.index(n) for n in names]]
        return q, v

    def anatomical(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Anatomical angles (..., 2, 4), radians, from plant q (..., nq)."""
        return np.stack(
            [self.layouts[arm].to_anatomical(q[..., self.q_index[arm]]) for arm in ARMS], -2
        )


def add_robot_scene(
    builder: DiagramBuilder,
    robot: BodySpec,
    scene: TableScene,
    description: RobotDescription | None = None,
) -> SimulatedRobot:
    """Add the discrete plant of the robot (torso welded), table, dots and fingertips.

    Parameters
    ----------
    builder : DiagramBuilder
    robot : BodySpec
        The robot's model, base pose and arms.
    scene : TableScene
    description : RobotDescription, optional
        The robot's description (default: described from ``robot``); one object for a
        run's simulations keeps its prepared URDF text.

    Returns
    -------
    SimulatedRobot
        With the plant finalized and the palm boxes filtered against the table.
    """
    config = MultibodyPlantConfig(
        time_step=TIME_STEP_S,
        contact_model="point",
        discrete_contact_approximation=CONTACT_APPROXIMATION,
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    description = description or describe_body(robot)
    instance = build_arms(
        plant,
        description,
        base_position_m=robot.base_position_m,
        base_yaw_rad=robot.base_yaw,
    )
    table_ids = add_table_and_dots(plant, scene)
    hand_frames = {arm: plant.GetFrameByName(f"{arm}_hand", instance) for arm in ARMS}
    for frame in hand_frames.values():
        add_fingertip(plant, frame)
    plant.Finalize()
    _filter_palms_against_table(plant, scene_graph, hand_frames, table_ids)
    layouts = {arm: description.arm(arm) for arm in ARMS}
    joints = {arm: [plant.GetJointByName(j, instance) for j in layouts[arm].joints] for arm in ARMS}
    q_index = {
        arm: np.array([j.position_start() for j in joints[arm]], dtype=np.intp) for arm in ARMS
    }
    body_kind = _body_kinds(plant, instance, joints)
    _filter_within_arms(plant, scene_graph, body_kind)
    return SimulatedRobot(
        plant=plant,
        scene_graph=scene_graph,
        instance=instance,
        q_index=q_index,
        layouts=layouts,
        lower=plant.GetPositionLowerLimits(),
        upper=plant.GetPositionUpperLimits(),
        body_kind=body_kind,
        hand_frames=hand_frames,
    )


def _body_kinds(plant: MultibodyPlant, instance: Any, joints: dict[str, list]) -> dict[int, str]:
    """Each body's kind by index: an arm (the links its first joint moves), the torso (the
    rest of the robot) or the table (the world body)."""
    body_kind = {int(index): TORSO for index in plant.GetBodyIndices(instance)}
    body_kind[int(plant.world_body().index())] = TABLE
    for arm in ARMS:
        for index in plant.GetBodiesKinematicallyAffectedBy([joints[arm][0].index()]):
            body_kind[int(index)] = arm
    return body_kind


def add_fingertip(plant: MultibodyPlant, hand_frame: Any) -> None:
    """Register the fingertip contact sphere on the body of ``hand_frame`` (not finalized).

    The sphere (radius :data:`FINGERTIP_RADIUS_M`, metres) is centred one radius
    behind the fingertip along the hand's x axis (the palm's long axis), so its
    far surface is the fingertip.
    """
    X_BH = hand_frame.GetFixedPoseInBodyFrame()
    X_BS = X_BH @ RigidTransform([-FINGERTIP_RADIUS_M, 0.0, 0.0])
    plant.RegisterCollisionGeometry(
        hand_frame.body(),
        X_BS,
        Sphere(FINGERTIP_RADIUS_M),
        f"{hand_frame.name()}_fingertip",
        CoulombFriction(0.5, 0.4),
    )


def _filter_within_arms(
    plant: MultibodyPlant, scene_graph: SceneGraph, body_kind: dict[int, str]
) -> None:
    """Exclude contact between the links of one arm (finalized), as the program's
    minimum-distance constraint does (``scene.exclude_within_arms``, one rule for both)."""
    geometries = {
        arm: [
            g
            for index, kind in body_kind.items()
            if kind == arm
            for g in plant.GetCollisionGeometriesForBody(plant.get_body(BodyIndex(index)))
        ]
        for arm in ARMS
    }
    exclude_within_arms(scene_graph.collision_filter_manager(), geometries)


def _filter_palms_against_table(
    plant: MultibodyPlant, scene_graph: SceneGraph, hand_frames: dict[str, Any], table_ids: list
) -> None:
    """Exclude table contact of the hands' contact surfaces but their fingertip spheres
    (``hand_contact.hand_contact_bodies``: the program's rule; finalized)."""
    palm_ids = []
    for frame in hand_frames.values():
        for name in sorted(hand_contact_bodies(plant, frame)):
            body = plant.GetBodyByName(name, frame.body().model_instance())
            palm_ids += [
                g
                for g in plant.GetCollisionGeometriesForBody(body)
                if not scene_graph.model_inspector().GetName(g).endswith("_fingertip")
            ]
    scene_graph.collision_filter_manager().Apply(
        CollisionFilterDeclaration().ExcludeBetween(GeometrySet(palm_ids), GeometrySet(table_ids))
    )


def actuation_inverse(plant: MultibodyPlant) -> NDArray[np.float64] | None:
    """None if the actuation matrix B is the identity, else B^-1 (generalised force -> u)."""
    B = plant.MakeActuationMatrix()
    if B.shape == (plant.num_velocities(),) * 2 and np.allclose(B, np.eye(B.shape[0])):
        return None
    if B.shape[0] != B.shape[1] or abs(np.linalg.det(B)) < 1e-9:
        raise ModelError(
            f"robot model: actuation matrix of shape {B.shape} is not invertible; "
            "inverse-dynamics tracking needs one actuator per joint"
        )
    return np.linalg.inv(B)
