"""Robot and demonstrator arm models: kinematics and plant builders.

A model is a URDF with two arms, each a serial chain of revolute joints from
the torso to a hand point, described by :mod:`drake_imit.robot.description`:
the packaged ``models/`` (``hoap2_arms.urdf``, ``human_arms.urdf``) share one
4-joint layout (``<arm>_shoulder_pitch``, ``<arm>_shoulder_roll``,
``<arm>_humeral_rotation``, ``<arm>_elbow``, hand frame ``<arm>_hand``); a
scenario's ``[robot.arms]`` names any other humanoid's joints (7-DOF arms with
held wrists, ...). The code works in the *anatomical* convention of
``docs/internals.md`` (zero = arm hanging; positive = flexion, abduction,
external rotation, elbow flexion; the same meaning for both arms), and each
arm's ``ArmLayout`` is the one place that maps between the two::

    q_urdf[driven] = sign * q_anat + angle

All angles are in radians, all lengths in metres, positions in the world
frame W (``p_WH`` = hand position in W).
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import (
    FixedOffsetFrame,
    JacobianWrtVariable,
    JointActuatorIndex,
    ModelInstanceIndex,
    RevoluteJoint,
)
from pydrake.systems.framework import DiagramBuilder

from drake_imit.io.scenario import ANATOMICAL_ANGLES, BodySpec
from drake_imit.robot.description import ArmLayout, RobotDescription, describe, describe_body
from drake_imit.robot.model_source import check_model_file, package_map
from drake_imit.util.errors import InputError, ModelError

ARMS: tuple[str, str] = ("left", "right")
"""Arm names, from the body's own point of view."""


FINGERTIP_RADIUS_M = 0.005
"""Radius of the fingertip contact sphere, in metres; its far surface is the hand frame."""


LIMIT_MARGIN = 1e-3
"""Joint angles are kept this far (rad) inside their limits, away from the stops."""


@dataclass(frozen=True)
class ArmLimits:
    """Anatomical joint limits (4,) of one arm, radians."""

    lower: np.ndarray
    upper: np.ndarray

    @property
    def middle(self) -> np.ndarray:
        """theta_r: the middle of each joint's range."""
        return 0.5 * (self.lower + self.upper)

    def clip(self, q: np.ndarray) -> np.ndarray:
        """``q`` clipped to :data:`LIMIT_MARGIN` inside the limits."""
        return np.clip(q, self.lower + LIMIT_MARGIN, self.upper - LIMIT_MARGIN)


ANATOMICAL_JOINTS = ANATOMICAL_ANGLES
"""The four anatomical joint angles, in the order of every ``(..., 4)`` array."""


def _check_arm(arm: str) -> str:
    if arm not in ARMS:
        raise InputError.at(None, "arm", arm, f"one of {ARMS}")
    return arm


def _check_q(q: ArrayLike, field: str = "q") -> NDArray[np.float64]:
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise InputError.at(None, field, q.shape, "4 anatomical joint angles, shape (4,)")
    return q


def model_path(model: str | Path | RobotDescription) -> Path:
    """The model file of a name, path, ``package://`` URI or description (see
    :func:`~drake_imit.robot.model_source.resolve_model`)."""
    return describe(model).path


def make_parser(plant: MultibodyPlant) -> Parser:
    """A strict Drake ``Parser`` for ``plant`` that knows the packaged models and the
    installed description packages."""
    parser = Parser(plant)
    parser.SetStrictParsing()
    parser.package_map().AddMap(package_map())
    return parser


def _parse_lenient(plant: MultibodyPlant, urdf: str) -> list[ModelInstanceIndex]:
    """Parse a prepared third-party URDF: Drake's warnings (e.g. Romeo's inertias that fail
    the triangle inequality, which Drake then uses as given) are not errors, and not shown."""
    parser = Parser(plant)
    parser.package_map().AddMap(package_map())
    logger = logging.getLogger("drake")
    previous = logger.level
    logger.setLevel(logging.ERROR)
    try:
        return parser.AddModelsFromString(urdf, "urdf")
    finally:
        logger.setLevel(previous)


def _first_line(error: Exception) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


def _root_body_name(plant: MultibodyPlant, instance: ModelInstanceIndex) -> str | None:
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    roots = [b for b in plant.GetBodyIndices(instance) if b not in children]
    return plant.get_body(roots[0]).name() if len(roots) == 1 else None


def build_arms(
    plant: MultibodyPlant,
    model: str | Path | RobotDescription,
    *,
    base_position_m: ArrayLike,
    base_yaw_rad: float = 0.0,
) -> ModelInstanceIndex:
    """Parse a robot into ``plant``: its arms, hand frames, and root link welded to the world.

    Parameters
    ----------
    plant : MultibodyPlant
        Not yet finalized.
    model : str, Path or RobotDescription
        A model with the packaged layout (see :func:`model_path`), or a
        description (its joints outside the arms are welded, ``model_source``).
    base_position_m : array, shape (3,)
        Position of the model's root-link origin in W, in metres.
    base_yaw_rad : float
        Rotation of the root link about W's z axis, in radians (0 = facing +x).

    Returns
    -------
    ModelInstanceIndex
        The parsed model instance. Every arm joint has an actuator (one is
        added where the model declares none) and each arm a frame ``<arm>_hand``.

    Raises
    ------
    ModelError
        Missing or malformed file, or a model without the described joints and
        hand points (one line, naming the field or the file).
    """
    description = describe(model)
    path = description.path
    p_WB = np.asarray(base_position_m, dtype=float)
    if p_WB.shape != (3,) or not np.all(np.isfinite(p_WB)):
        raise InputError.at(path, "base_position_m", base_position_m, "3 finite numbers in m")
    try:
        if description.is_packaged_layout:
            check_model_file(path)  # Drake opens it: not a FIFO, a device or a folder
            instances = make_parser(plant).AddModels(file_name=str(path))
        else:
            instances = _parse_lenient(plant, description.prepared_urdf)
    except RuntimeError as error:
        raise ModelError(f"{path}: malformed model file: {_first_line(error)}") from None
    if len(instances) != 1:
        raise ModelError(f"{path}: expected one model, found {len(instances)}")
    instance = instances[0]
    for arm in ARMS:
        _add_arm(plant, instance, description, arm)
    root = _root_body_name(plant, instance)
    if root is None:
        raise ModelError(f"{path}: expected one root link (a tree of links)")
    yaw = float(base_yaw_rad) + description.root_yaw  # the robot faces base_yaw
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(yaw), p_WB)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root, instance), X_WB)
    return instance


def _add_arm(
    plant: MultibodyPlant, instance: ModelInstanceIndex, description: RobotDescription, arm: str
) -> None:
    """Check one arm's joints, add its hand frame and the actuators it lacks."""
    layout, path, field = description.arm(arm), description.path, description.field
    for index, name in enumerate(layout.joints):
        where = f"{field}.arms.{arm}[{index}].joint" if layout.hand else f"{path}: joint"
        if not plant.HasJointNamed(name, instance):
            raise ModelError(f"{where} = {name!r}: missing joint in {path.name}")
        joint = plant.GetJointByName(name, instance)
        if not isinstance(joint, RevoluteJoint):
            raise ModelError(f"{where} = {name!r}: a {joint.type_name()} joint, not revolute")
        actuated = {
            int(plant.get_joint_actuator(JointActuatorIndex(a)).joint().index())
            for a in range(plant.num_actuators())
        }
        if int(joint.index()) not in actuated:
            plant.AddJointActuator(f"{name}_actuator", joint)
    if layout.hand is None:
        if not plant.HasFrameNamed(f"{arm}_hand", instance):
            raise ModelError(f"{path}: missing hand frame '{arm}_hand'")
        return
    body, point = layout.hand
    if plant.HasBodyNamed(body, instance):
        parent = plant.GetBodyByName(body, instance).body_frame()
    elif plant.HasFrameNamed(body, instance):  # a frame the model declares (a URDF link's)
        parent = plant.GetFrameByName(body, instance)
    else:
        raise ModelError(f"{field}.arms.{arm}_hand.body = {body!r}: no such link in {path.name}")
    if plant.HasFrameNamed(f"{arm}_hand", instance):
        raise ModelError(f"{path}: the model has a frame '{arm}_hand' already")
    p_BH = np.asarray(point, dtype=float)
    # the hand frame's x axis points from the link's origin (its joint) to the hand point
    R_BH = RotationMatrix() if not p_BH.any() else RotationMatrix.MakeFromOneVector(p_BH, 0)
    plant.AddFrame(FixedOffsetFrame(f"{arm}_hand", parent, RigidTransform(R_BH, p_BH)))


def finalize_plant(plant: MultibodyPlant, path: Path) -> None:
    """Finalize ``plant``; a model Drake rejects only now (e.g. bad inertia) is a ModelError."""
    try:
        plant.Finalize()
    except RuntimeError as error:
        raise ModelError(f"{path}: invalid model: {_first_line(error)}") from None


def make_discrete_plant(
    model: str | Path | RobotDescription,
    *,
    base_position_m: ArrayLike,
    base_yaw_rad: float = 0.0,
    time_step: float = 1e-3,
) -> tuple[DiagramBuilder, MultibodyPlant, object]:
    """A diagram builder with a finalized discrete plant + scene graph holding the arms.

    Parameters
    ----------
    model : str or Path
        See :func:`model_path`.
    base_position_m : array, shape (3,)
        Root-link position in W, in metres.
    base_yaw_rad : float
        Root-link yaw about W's z axis, in radians.
    time_step : float
        Plant time step, in seconds (> 0).

    Returns
    -------
    builder : DiagramBuilder
    plant : MultibodyPlant
        Finalized; one actuator per arm joint, gravity on.
    scene_graph : SceneGraph
    """
    if not time_step > 0:
        raise InputError.at(None, "time_step", time_step, "a positive time step in s")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=time_step)
    build_arms(plant, model, base_position_m=base_position_m, base_yaw_rad=base_yaw_rad)
    finalize_plant(plant, model_path(model))
    return builder, plant, scene_graph


@dataclass(frozen=True)
class _ArmIndex:
    """Where one arm lives in the plant (built once)."""

    layout: ArmLayout
    q_start: NDArray[np.intp]  # shape (n,), indices of the arm's joints in the plant's q
    q_driven: slice | NDArray[np.intp]  # (4,) those the anatomical angles drive (a slice
    # when contiguous: faster)
    sign: NDArray[np.float64]  # (4,) d q_urdf / d q_anat of the driven joints
    offset: NDArray[np.float64]  # (4,) their URDF angles at anatomical zero
    hand_frame: object
    shoulder_frame: object  # the shoulder-flexion joint's frame on its parent
    elbow_frame: object  # the elbow-flexion joint's frame on the forearm


class ArmKinematics:
    """Forward kinematics, Jacobians and limits of both arms, in anatomical angles.

    Builds one continuous (time step 0) plant (or takes a finalized one: a
    ``scene.RobotScene``'s) and one context, once; every query reuses them, so FK calls
    in inner loops stay cheap. The arms' held
    joints (``description.ArmLayout``) stay at their held angles.

    Parameters
    ----------
    model : str, Path or RobotDescription
        See :func:`build_arms`.
    base_position_m : array, shape (3,)
        Root-link position in W, in metres.
    base_yaw_rad : float
        Root-link yaw about W's z axis, in radians.
    plant, model_instance : MultibodyPlant, ModelInstanceIndex, optional
        A finalized continuous plant holding the robot at this pose, and its instance
        (default: these kinematics parse their own).

    Attributes
    ----------
    plant : MultibodyPlant
        The finalized continuous plant.
    model_instance : ModelInstanceIndex
    description : RobotDescription
    model_file : Path
        The resolved model file.
    base_position_m, base_yaw_rad
        The weld of the root link, as given.
    """

    def __init__(
        self,
        model: str | Path | RobotDescription,
        *,
        base_position_m: ArrayLike = (0.0, 0.0, 0.0),
        base_yaw_rad: float = 0.0,
        plant: MultibodyPlant | None = None,
        model_instance: ModelInstanceIndex | None = None,
    ) -> None:
        self.description = describe(model)
        self.model_file = self.description.path
        self.base_position_m = np.asarray(base_position_m, dtype=float).copy()
        self.base_yaw_rad = float(base_yaw_rad)
        self.scene = None
        """The ``scene.RobotScene`` these kinematics belong to (set by the scene)."""
        if plant is None:
            plant = MultibodyPlant(time_step=0.0)
            model_instance = build_arms(
                plant, self.description, base_position_m=base_position_m, base_yaw_rad=base_yaw_rad
            )
            finalize_plant(plant, self.model_file)
        self.plant, self.model_instance = plant, model_instance
        self._context = self.plant.CreateDefaultContext()
        self._world = self.plant.world_frame()
        self._origin = np.zeros(3)
        self._q = self.plant.GetPositions(self._context, self.model_instance).copy()
        self._arms = {arm: self._arm_index(arm) for arm in ARMS}
        for arm in ARMS:
            self._q[self._arms[arm].q_start] = self._arms[arm].layout.to_urdf(np.zeros(4))
        lower = self.plant.GetPositionLowerLimits()
        upper = self.plant.GetPositionUpperLimits()
        self._limits = {}
        for arm in ARMS:
            index = self._arms[arm]
            a = index.layout.to_anatomical(lower[index.q_start])
            b = index.layout.to_anatomical(upper[index.q_start])
            self._limits[arm] = (np.minimum(a, b), np.maximum(a, b))
            self._check_held(arm, lower[index.q_start], upper[index.q_start])

    def _arm_index(self, arm: str) -> _ArmIndex:
        layout = self.description.arm(arm)
        joints = [self.plant.GetJointByName(name, self.model_instance) for name in layout.joints]
        q_start = np.array([j.position_start() for j in joints], dtype=np.intp)
        driven = q_start[list(layout.driven)]
        contiguous = bool(np.all(np.diff(driven) == 1))
        return _ArmIndex(
            layout=layout,
            q_start=q_start,
            q_driven=slice(int(driven[0]), int(driven[0]) + 4) if contiguous else driven,
            sign=np.asarray(layout.signs, dtype=float),
            offset=np.asarray(layout.angles, dtype=float)[list(layout.driven)],
            hand_frame=self.plant.GetFrameByName(f"{arm}_hand", self.model_instance),
            shoulder_frame=joints[layout.driven[0]].frame_on_parent(),
            elbow_frame=joints[layout.driven[3]].frame_on_child(),
        )

    def _check_held(self, arm: str, lower: NDArray, upper: NDArray) -> None:
        layout = self.description.arm(arm)
        for i in layout.held:
            if not lower[i] <= layout.angles[i] <= upper[i]:
                raise InputError.at(
                    None,
                    f"{self.description.field}.arms.{arm}[{i}].angle_deg",
                    round(float(np.degrees(layout.angles[i])), 3),
                    f"a held angle within the limits of {layout.joints[i]} "
                    f"({np.degrees(lower[i]):.1f} to {np.degrees(upper[i]):.1f} deg)",
                )

    def layout(self, arm: str) -> ArmLayout:
        """The joints of ``arm`` and the map from the anatomical angles onto them."""
        return self._arms[_check_arm(arm)].layout

    def position_indices(self, arm: str) -> NDArray[np.intp]:
        """Indices (n,) of the arm's joints in the plant's position vector."""
        return self._arms[_check_arm(arm)].q_start.copy()

    def arm_bodies(self, arm: str) -> frozenset[str]:
        """Names of the links the arm's first joint moves (the arm's links)."""
        first = self.plant.GetJointByName(self.layout(arm).joints[0], self.model_instance)
        moved = self.plant.GetBodiesKinematicallyAffectedBy([first.index()])
        return frozenset(self.plant.get_body(b).name() for b in moved)

    # -- state ---------------------------------------------------------------
    def _set(self, arm: str, q: ArrayLike) -> _ArmIndex:
        index = self._arms[_check_arm(arm)]
        self._q[index.q_driven] = index.sign * _check_q(q) + index.offset
        self.plant.SetPositions(self._context, self.model_instance, self._q)
        return index

    def to_plant_positions(self, q_left: ArrayLike, q_right: ArrayLike) -> NDArray[np.float64]:
        """Plant position vector (nq,) = both arms' joints, radians, from anatomical (4,) per
        arm (held joints at their angles)."""
        q = np.zeros(self.plant.num_positions())
        for arm, qa in zip(ARMS, (q_left, q_right), strict=True):
            index = self._arms[arm]
            q[index.q_start] = index.layout.to_urdf(_check_q(qa, f"q_{arm}"))
        return q

    def from_plant_positions(
        self, q_plant: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Anatomical angles (q_left (4,), q_right (4,)), radians, from plant positions (nq,)."""
        q = np.asarray(q_plant, dtype=float)
        if q.shape != (self.plant.num_positions(),):
            raise InputError.at(None, "q_plant", q.shape, f"shape ({self.plant.num_positions()},)")
        left, right = (self.layout(arm).to_anatomical(q[self._arms[arm].q_start]) for arm in ARMS)
        return left, right

    # -- kinematics ----------------------------------------------------------
    def hand_position(self, arm: str, q: ArrayLike) -> NDArray[np.float64]:
        """Fingertip position p_WH, shape (3,), in metres, at anatomical q (4,), radians."""
        index = self._set(arm, q)
        return index.hand_frame.CalcPoseInWorld(self._context).translation()

    def hand_positions(self, arm: str, Q: ArrayLike) -> NDArray[np.float64]:
        """Fingertip positions, shape (T, 3), in metres, for anatomical Q (T, 4), radians."""
        Q = np.asarray(Q, dtype=float)
        if Q.ndim != 2 or Q.shape[1] != 4:
            raise InputError.at(None, "Q", Q.shape, "shape (T, 4)")
        return np.array([self.hand_position(arm, q) for q in Q]).reshape(len(Q), 3)

    def hand_position_and_jacobian(
        self, arm: str, q: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """p_WH (3,) in m and d p_WH / d q_anat (3, 4) in m/rad, with one state update."""
        index = self._set(arm, q)
        p_WH = index.hand_frame.CalcPoseInWorld(self._context).translation()
        J = self.plant.CalcJacobianTranslationalVelocity(
            self._context,
            JacobianWrtVariable.kQDot,
            index.hand_frame,
            self._origin,
            self._world,
            self._world,
        )
        J_anat = J[:, index.q_driven]
        J_anat *= index.sign  # d q_urdf / d q_anat = sign
        return p_WH, J_anat

    def hand_jacobian(self, arm: str, q: ArrayLike) -> NDArray[np.float64]:
        """Translational Jacobian d p_WH / d q_anat, shape (3, 4), in m/rad."""
        return self.hand_position_and_jacobian(arm, q)[1]

    def points_and_jacobian(
        self, arm: str, q: ArrayLike, frame_points: Sequence[tuple[str, ArrayLike]]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Points fixed on the arm's frames, in W, and their Jacobians, with one state update.

        Parameters
        ----------
        arm : {"left", "right"}
        q : array, shape (4,)
            Anatomical angles, radians.
        frame_points : sequence of (frame name, array of shape (n_i, 3))
            Points p_FQ in metres, each in the named frame of the model (a body
            frame such as ``"right_forearm"`` or the hand frame).

        Returns
        -------
        p_WQ : array, shape (N, 3), metres
            N = sum of n_i, in the order given.
        J : array, shape (N, 3, 4), m/rad
            d p_WQ / d q_anat.
        """
        index = self._set(arm, q)
        positions, jacobians = [], []
        for name, points in frame_points:
            frame = self.plant.GetFrameByName(name, self.model_instance)
            p_FQ = np.asarray(points, dtype=float).reshape(-1, 3).T
            positions.append(
                self.plant.CalcPointsPositions(self._context, frame, p_FQ, self._world)
            )
            J = self.plant.CalcJacobianTranslationalVelocity(
                self._context, JacobianWrtVariable.kQDot, frame, p_FQ, self._world, self._world
            )
            jacobians.append(J[:, index.q_driven].reshape(-1, 3, 4) * index.sign)
        return np.hstack(positions).T, np.concatenate(jacobians)

    def shoulder_position(self, arm: str) -> NDArray[np.float64]:
        """Shoulder centre in W, shape (3,), in metres: the shoulder-flexion joint's frame,
        with the joints before it at anatomical zero (the first joint on the HOAP-2, G1,
        Romeo and iCub; Baxter's s1, above the yaw joint s0 that carries it)."""
        index = self._arms[_check_arm(arm)]
        if index.layout.driven[0] != 0:  # a joint before it moves it: fix them at zero
            self._set(arm, np.zeros(4))
        return index.shoulder_frame.CalcPoseInWorld(self._context).translation().copy()

    def elbow_position(self, arm: str, q: ArrayLike) -> NDArray[np.float64]:
        """Elbow joint centre in W, shape (3,), in metres, at anatomical q (4,)."""
        index = self._set(arm, q)
        return index.elbow_frame.CalcPoseInWorld(self._context).translation()

    def joint_limits(self, arm: str) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Anatomical joint limits (lower (4,), upper (4,)), in radians, from the plant."""
        lower, upper = self._limits[_check_arm(arm)]
        return lower.copy(), upper.copy()

    def reach(self, arm: str) -> float:
        """Shoulder-to-fingertip length of the straight arm, in metres."""
        return float(
            np.linalg.norm(self.hand_position(arm, np.zeros(4)) - self.shoulder_position(arm))
        )

    def closest_reach(
        self,
        arm: str,
        p_W_target: ArrayLike,
        *,
        seeds: int = 8,
        rng: np.random.Generator | None = None,
        keep_clear: Any = None,
        keep_above: Any = None,
    ) -> tuple[NDArray[np.float64], float]:
        """The posture within the joint limits whose fingertip comes closest to a target
        (:func:`drake_imit.robot.best_reach.closest_reach`).

        Solves ``min |p_WH(q) - p_W_target|^2`` subject to the anatomical joint
        limits as a small Drake ``MathematicalProgram`` (the double-plant FK and
        Jacobian supply the gradient), from ``seeds`` starts: the middle of the
        limits, then uniform draws within them; the best result is kept.

        Parameters
        ----------
        arm : {"left", "right"}
        p_W_target : array, shape (3,)
            Target in W, in metres.
        seeds : int
            Number of starts (>= 1).
        rng : numpy Generator, optional
            Source of the random starts; ``np.random.default_rng(0)`` when None
            (deterministic).
        keep_clear : clearance.TorsoClearance, optional
            ``clearance.torso_clearance(self, arm, idle_posture)``: ``keep_clear(q) ->
            (value, gradient (4,))``, feasible where value <= 1. When the best posture
            within the limits breaks it, the solves are repeated with its Drake
            constraint and the best posture that meets it is kept.
        keep_above : clearance.TableRows, optional
            ``clearance.table_rows(self, arm)``: ``keep_above(q) -> (margins (N,),
            Jacobian (N, 4))``, feasible where every margin >= 0 (the table rows); used
            as ``keep_clear`` is, and together with it.

        Returns
        -------
        q : array, shape (4,)
            Anatomical angles of the best posture, in radians, within the limits.
        distance_m : float
            Fingertip-to-target distance at ``q``, in metres.
        """
        from drake_imit.robot.best_reach import closest_reach

        return closest_reach(
            self,
            arm,
            p_W_target,
            seeds=seeds,
            rng=rng,
            keep_clear=keep_clear,
            keep_above=keep_above,
        )


def body_kinematics(body: BodySpec, field: str = "robot") -> ArmKinematics:
    """The kinematics of a scenario's ``[robot]`` or ``[demonstrator]`` (``field``, named in
    the messages), at its base pose."""
    return ArmKinematics(
        describe_body(body, field), base_position_m=body.base_position_m, base_yaw_rad=body.base_yaw
    )


def kinematics_summary(
    kin: ArmKinematics,
    rest_posture: Sequence[float] | NDArray,
    targets: Sequence[tuple[str, ArrayLike]] = (),
    keep_clear: Callable[[str], Callable] | None = None,
    keep_above: Callable[[str], Callable] | None = None,
) -> str:
    """Lines on the model: per arm its joints (drive, limits), reach, shoulder, rest hand,
    and how close it comes to each target (Drake IK, :meth:`ArmKinematics.closest_reach`).

    Parameters
    ----------
    kin : ArmKinematics
    rest_posture : array, shape (4,)
        Anatomical rest posture, in radians (the same for both arms).
    targets : sequence of (name, array (3,))
        Points in W (metres), e.g. the dots.
    keep_clear : callable, optional
        ``keep_clear(arm)``: the ``closest_reach`` constraint of that arm.
    keep_above : callable, optional
        ``keep_above(arm)``: the ``closest_reach`` table rows of that arm.

    Returns
    -------
    str
        Lengths and positions in metres (W), angles shown in degrees.
    """
    q = _check_q(rest_posture, "rest_posture")
    lines = [
        f"model {kin.model_file.name}; rest posture (anatomical, deg): "
        + ", ".join(
            f"{name} {v:.1f}" for name, v in zip(ANATOMICAL_JOINTS, np.degrees(q), strict=True)
        )
    ]
    lower, upper = kin.plant.GetPositionLowerLimits(), kin.plant.GetPositionUpperLimits()
    for arm in ARMS:
        shoulder = ", ".join(f"{v:+.3f}" for v in kin.shoulder_position(arm))
        hand = ", ".join(f"{v:+.3f}" for v in kin.hand_position(arm, q))
        lines.append(
            f"{arm:5s} arm: reach {kin.reach(arm):.3f} m, shoulder ({shoulder}) m, "
            f"hand at rest ({hand}) m"
        )
        layout = kin.layout(arm)
        drives = {
            i: (k, s) for k, (i, s) in enumerate(zip(layout.driven, layout.signs, strict=True))
        }
        for i, name in enumerate(layout.joints):
            joint = kin.plant.GetJointByName(name, kin.model_instance)
            start = joint.position_start()
            limits = f"[{np.degrees(lower[start]):+7.1f}, {np.degrees(upper[start]):+7.1f}] deg"
            if i in drives:
                k, sign = drives[i]
                how = f"{'+' if sign > 0 else '-'}{ANATOMICAL_JOINTS[k]}"
                how += f" {np.degrees(layout.angles[i]):+.1f} deg"
            else:
                how = f"held at {np.degrees(layout.angles[i]):+.1f} deg"
            lines.append(f"    {name:28s} {limits}  = {how}")
        for target_name, target in targets:
            clear = keep_clear(arm) if keep_clear else None
            above = keep_above(arm) if keep_above else None
            _, distance = kin.closest_reach(arm, target, keep_clear=clear, keep_above=above)
            lines.append(f"    closest to {target_name}: {100 * distance:.1f} cm")
    return "\n".join(lines)
