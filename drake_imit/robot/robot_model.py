"""Robot and demonstrator arm models: model files, kinematics and plant builders.

The two URDFs in ``models/`` (``hoap2_arms.urdf``, ``human_arms.urdf``) share
one joint layout: per arm ``<arm>_shoulder_pitch``, ``<arm>_shoulder_roll``,
``<arm>_humeral_rotation``, ``<arm>_elbow`` and a fingertip frame
``<arm>_hand``; joint zero there is the Webots / real HOAP-2 convention (arm
pointing forward, horizontal). The code works in the *anatomical* convention of
``docs/internals.md`` (zero = arm hanging; positive = flexion, abduction,
external rotation, elbow flexion; the same meaning for both arms), and
:data:`SIGN_TABLE` is the one place that maps between the two::

    q_urdf = sign * q_anat + offset

All angles are in radians, all lengths in metres, positions in the world
frame W (``p_WH`` = hand position in W).
"""

from __future__ import annotations

import importlib.resources
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.geometry import Box, SceneGraph, Sphere
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.multibody.tree import JacobianWrtVariable, ModelInstanceIndex
from pydrake.solvers import MathematicalProgram, Solve
from pydrake.systems.framework import DiagramBuilder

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


ANATOMICAL_JOINTS: tuple[str, str, str, str] = (
    "shoulder_flexion",
    "shoulder_abduction",
    "humeral_rotation",
    "elbow_flexion",
)
"""The four anatomical joint angles, in the order of every ``(..., 4)`` array."""

URDF_JOINTS: tuple[str, str, str, str] = (
    "shoulder_pitch",
    "shoulder_roll",
    "humeral_rotation",
    "elbow",
)
"""URDF joint-name suffixes (``f"{arm}_{suffix}"``), in anatomical order."""

PACKAGE_NAME = "drake_imit_models"
"""The ROS package name of ``models/package.xml`` (``package://drake_imit_models/...``)."""


@dataclass(frozen=True)
class JointSign:
    """How one anatomical angle maps to one URDF joint: ``q_urdf = sign * q_anat + offset``.

    Attributes
    ----------
    joint : str
        URDF joint name, e.g. ``"left_shoulder_pitch"``.
    sign : float
        +1 or -1.
    offset_rad : float
        URDF angle at anatomical zero, in radians.
    """

    joint: str
    sign: float
    offset_rad: float


def _arm_signs(arm: str, lateral: float) -> tuple[JointSign, ...]:
    # Why each sign (checked by FK in tests/test_robot_model.py):
    # - pitch about +y: +pi/2 turns the forward arm down (hanging); a smaller angle
    #   raises it forward, so flexion = pi/2 - q.
    # - roll about the pitched z axis (forward when hanging): + swings the arm to +y,
    #   outward for the left arm, inward for the right one.
    # - humeral rotation about the upper-arm axis (down when hanging): with the
    #   forearm forward, + turns the hand to -y, inward for the left arm.
    # - elbow about +y: negative bends the forearm forward/up (flexion).
    return (
        JointSign(f"{arm}_shoulder_pitch", -1.0, np.pi / 2),
        JointSign(f"{arm}_shoulder_roll", lateral, 0.0),
        JointSign(f"{arm}_humeral_rotation", -lateral, 0.0),
        JointSign(f"{arm}_elbow", -1.0, 0.0),
    )


SIGN_TABLE: dict[str, tuple[JointSign, ...]] = {
    "left": _arm_signs("left", +1.0),
    "right": _arm_signs("right", -1.0),
}
"""Anatomical angle -> URDF joint, per arm, in :data:`ANATOMICAL_JOINTS` order."""

_SIGN = {arm: np.array([j.sign for j in SIGN_TABLE[arm]]) for arm in ARMS}
_OFFSET = {arm: np.array([j.offset_rad for j in SIGN_TABLE[arm]]) for arm in ARMS}


def anatomical_to_urdf(arm: str, q_anat: ArrayLike) -> NDArray[np.float64]:
    """Map anatomical angles to the arm's URDF joint angles.

    Parameters
    ----------
    arm : {"left", "right"}
    q_anat : array, shape (..., 4)
        Anatomical angles, in radians.

    Returns
    -------
    array, shape (..., 4)
        URDF joint angles, in radians, in :data:`URDF_JOINTS` order.
    """
    return _SIGN[_check_arm(arm)] * np.asarray(q_anat, dtype=float) + _OFFSET[arm]


def arm_sign(arm: str) -> NDArray[np.float64]:
    """d q_urdf / d q_anat (4,) of an arm: the sign table's signs."""
    return _SIGN[_check_arm(arm)].astype(float)


def urdf_to_anatomical(arm: str, q_urdf: ArrayLike) -> NDArray[np.float64]:
    """Inverse of :func:`anatomical_to_urdf`; shapes (..., 4) -> (..., 4), radians."""
    return (np.asarray(q_urdf, dtype=float) - _OFFSET[_check_arm(arm)]) * _SIGN[arm]


def _check_arm(arm: str) -> str:
    if arm not in _SIGN:
        raise InputError.at(None, "arm", arm, f"one of {ARMS}")
    return arm


def _check_q(q: ArrayLike, field: str = "q") -> NDArray[np.float64]:
    q = np.asarray(q, dtype=float)
    if q.shape != (4,):
        raise InputError.at(None, field, q.shape, "4 anatomical joint angles, shape (4,)")
    return q


def models_dir() -> Path:
    """The folder of the packaged model files (``drake_imit.models``)."""
    return Path(str(importlib.resources.files("drake_imit.models")))


def model_path(model: str | Path) -> Path:
    """Resolve a model name to a file.

    Parameters
    ----------
    model : str or Path
        A bare file name (``"hoap2_arms.urdf"``) is looked up in the packaged
        models folder first; anything else (or a bare name not found there) is
        a path, relative to the working directory.

    Returns
    -------
    Path
        The model file.

    Raises
    ------
    ModelError
        The file does not exist (one-line message naming it).
    """
    given = Path(model)
    bare = given.name == str(model)
    if bare and (models_dir() / given.name).is_file():
        return models_dir() / given.name
    if not given.is_file():
        also = f" (nor in {models_dir()})" if bare else ""
        raise ModelError(f"{model}: model file not found{also}")
    return given


def make_parser(plant: MultibodyPlant) -> Parser:
    """A strict Drake ``Parser`` for ``plant`` that knows ``package://drake_imit_models``."""
    parser = Parser(plant)
    parser.SetStrictParsing()
    if not parser.package_map().Contains(PACKAGE_NAME):
        parser.package_map().AddPackageXml(str(models_dir() / "package.xml"))
    return parser


def _first_line(error: Exception) -> str:
    lines = [line.strip() for line in str(error).splitlines() if line.strip()]
    return lines[0] if lines else type(error).__name__


def _root_body_name(plant: MultibodyPlant, instance: ModelInstanceIndex) -> str | None:
    children = {plant.get_joint(j).child_body().index() for j in plant.GetJointIndices(instance)}
    roots = [b for b in plant.GetBodyIndices(instance) if b not in children]
    return plant.get_body(roots[0]).name() if len(roots) == 1 else None


def build_arms(
    plant: MultibodyPlant,
    model: str | Path,
    *,
    base_position_m: ArrayLike,
    base_yaw_rad: float = 0.0,
) -> ModelInstanceIndex:
    """Parse an arm model into ``plant`` and weld its root link to the world.

    Parameters
    ----------
    plant : MultibodyPlant
        Not yet finalized.
    model : str or Path
        See :func:`model_path`.
    base_position_m : array, shape (3,)
        Position of the model's root-link origin in W, in metres.
    base_yaw_rad : float
        Rotation of the root link about W's z axis, in radians (0 = facing +x).

    Returns
    -------
    ModelInstanceIndex
        The parsed model instance.

    Raises
    ------
    ModelError
        Missing or malformed file, or a model without the expected joints and
        hand frames (one line, naming the file).
    """
    path = model_path(model)
    p_WB = np.asarray(base_position_m, dtype=float)
    if p_WB.shape != (3,) or not np.all(np.isfinite(p_WB)):
        raise InputError.at(path, "base_position_m", base_position_m, "3 finite numbers in m")
    try:
        instances = make_parser(plant).AddModels(file_name=str(path))
    except RuntimeError as error:
        raise ModelError(f"{path}: malformed model file: {_first_line(error)}") from None
    if len(instances) != 1:
        raise ModelError(f"{path}: expected one model, found {len(instances)}")
    instance = instances[0]
    for arm in ARMS:
        for sign in SIGN_TABLE[arm]:
            if not plant.HasJointNamed(sign.joint, instance):
                raise ModelError(f"{path}: missing joint {sign.joint!r}")
        if not plant.HasFrameNamed(f"{arm}_hand", instance):
            raise ModelError(f"{path}: missing hand frame '{arm}_hand'")
    root = _root_body_name(plant, instance)
    if root is None:
        raise ModelError(f"{path}: expected one root link (a tree of links)")
    X_WB = RigidTransform(RotationMatrix.MakeZRotation(float(base_yaw_rad)), p_WB)
    plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(root, instance), X_WB)
    return instance


def _finalize(plant: MultibodyPlant, path: Path) -> None:
    """Finalize ``plant``; a model Drake rejects only now (e.g. bad inertia) is a ModelError."""
    try:
        plant.Finalize()
    except RuntimeError as error:
        raise ModelError(f"{path}: invalid model: {_first_line(error)}") from None


def make_discrete_plant(
    model: str | Path,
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
        Finalized; one actuator per arm joint (8), gravity on.
    scene_graph : SceneGraph
    """
    if not time_step > 0:
        raise InputError.at(None, "time_step", time_step, "a positive time step in s")
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=time_step)
    build_arms(plant, model, base_position_m=base_position_m, base_yaw_rad=base_yaw_rad)
    _finalize(plant, model_path(model))
    return builder, plant, scene_graph


@dataclass(frozen=True)
class _ArmIndex:
    """Where one arm lives in the plant (built once)."""

    q_start: NDArray[np.intp]  # shape (4,), indices into the plant's q
    q_slice: slice | NDArray[np.intp]  # the same, as a slice when contiguous (faster)
    hand_frame: object
    shoulder_frame: object  # shoulder pitch joint's frame on the torso
    elbow_frame: object  # elbow joint's frame on the forearm


class ArmKinematics:
    """Forward kinematics, Jacobians and limits of both arms, in anatomical angles.

    Builds one continuous (time step 0) plant and one context, once; every
    query reuses them, so FK calls in inner loops stay cheap.

    Parameters
    ----------
    model : str or Path
        See :func:`model_path`.
    base_position_m : array, shape (3,)
        Root-link position in W, in metres.
    base_yaw_rad : float
        Root-link yaw about W's z axis, in radians.

    Attributes
    ----------
    plant : MultibodyPlant
        The finalized continuous plant.
    model_instance : ModelInstanceIndex
    model_file : Path
        The resolved model file.
    """

    def __init__(
        self,
        model: str | Path,
        *,
        base_position_m: ArrayLike = (0.0, 0.0, 0.0),
        base_yaw_rad: float = 0.0,
    ) -> None:
        self.model_file = model_path(model)
        self.plant = MultibodyPlant(time_step=0.0)
        self.model_instance = build_arms(
            self.plant, self.model_file, base_position_m=base_position_m, base_yaw_rad=base_yaw_rad
        )
        _finalize(self.plant, self.model_file)
        self._context = self.plant.CreateDefaultContext()
        self._world = self.plant.world_frame()
        self._origin = np.zeros(3)
        self._q = self.plant.GetPositions(self._context, self.model_instance).copy()
        self._arms: dict[str, _ArmIndex] = {}
        for arm in ARMS:
            joints = [
                self.plant.GetJointByName(s.joint, self.model_instance) for s in SIGN_TABLE[arm]
            ]
            q_start = np.array([j.position_start() for j in joints], dtype=np.intp)
            contiguous = bool(np.all(np.diff(q_start) == 1))
            self._arms[arm] = _ArmIndex(
                q_start=q_start,
                q_slice=slice(int(q_start[0]), int(q_start[0]) + 4) if contiguous else q_start,
                hand_frame=self.plant.GetFrameByName(f"{arm}_hand", self.model_instance),
                shoulder_frame=joints[0].frame_on_parent(),
                elbow_frame=joints[3].frame_on_child(),
            )
        lower = self.plant.GetPositionLowerLimits()
        upper = self.plant.GetPositionUpperLimits()
        self._limits = {}
        for arm in ARMS:
            idx = self._arms[arm].q_start
            a = urdf_to_anatomical(arm, lower[idx])
            b = urdf_to_anatomical(arm, upper[idx])
            self._limits[arm] = (np.minimum(a, b), np.maximum(a, b))

    # -- state ---------------------------------------------------------------
    def _set(self, arm: str, q: ArrayLike) -> _ArmIndex:
        index = self._arms[_check_arm(arm)]
        self._q[index.q_slice] = _SIGN[arm] * _check_q(q) + _OFFSET[arm]
        self.plant.SetPositions(self._context, self.model_instance, self._q)
        return index

    def to_plant_positions(self, q_left: ArrayLike, q_right: ArrayLike) -> NDArray[np.float64]:
        """Plant position vector, shape (nq,) = (8,), radians, from anatomical (4,) per arm."""
        q = np.zeros(self.plant.num_positions())
        for arm, qa in zip(ARMS, (q_left, q_right), strict=True):
            q[self._arms[arm].q_start] = anatomical_to_urdf(arm, _check_q(qa, f"q_{arm}"))
        return q

    def from_plant_positions(
        self, q_plant: ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Anatomical angles (q_left (4,), q_right (4,)), radians, from plant positions (nq,)."""
        q = np.asarray(q_plant, dtype=float)
        if q.shape != (self.plant.num_positions(),):
            raise InputError.at(None, "q_plant", q.shape, f"shape ({self.plant.num_positions()},)")
        left, right = (urdf_to_anatomical(arm, q[self._arms[arm].q_start]) for arm in ARMS)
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
        J_anat = J[:, index.q_slice]
        J_anat *= _SIGN[arm]  # d q_urdf / d q_anat = sign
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
            jacobians.append(J[:, index.q_slice].reshape(-1, 3, 4) * _SIGN[arm])
        return np.hstack(positions).T, np.concatenate(jacobians)

    def shoulder_position(self, arm: str) -> NDArray[np.float64]:
        """Shoulder joint centre in W, shape (3,), in metres (independent of q)."""
        frame = self._arms[_check_arm(arm)].shoulder_frame
        return frame.CalcPoseInWorld(self._context).translation().copy()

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
    ) -> tuple[NDArray[np.float64], float]:
        """The posture within the joint limits whose fingertip comes closest to a target.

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

        Returns
        -------
        q : array, shape (4,)
            Anatomical angles of the best posture, in radians, within the limits.
        distance_m : float
            Fingertip-to-target distance at ``q``, in metres.
        """
        target = np.asarray(p_W_target, dtype=float)
        if target.shape != (3,) or not np.all(np.isfinite(target)):
            raise InputError.at(None, "p_W_target", p_W_target, "3 finite numbers in m")
        if seeds < 1:
            raise InputError.at(None, "seeds", seeds, "at least 1")
        rng = np.random.default_rng(0) if rng is None else rng
        lower, upper = self.joint_limits(arm)
        scale = 1.0 / self.reach(arm) ** 2  # a dimensionless cost of order 1

        def cost(x: NDArray) -> float | AutoDiffXd:
            if x.dtype == object:
                p, J = self.hand_position_and_jacobian(arm, ExtractValue(x).ravel())
                d = p - target
                gradient = (2.0 * scale * d @ J) @ ExtractGradient(x)
                return AutoDiffXd(scale * float(d @ d), gradient)
            d = self.hand_position(arm, x) - target
            return scale * float(d @ d)

        prog = MathematicalProgram()
        q_var = prog.NewContinuousVariables(4, "q")
        prog.AddBoundingBoxConstraint(lower, upper, q_var)
        prog.AddCost(cost, q_var)
        starts = [0.5 * (lower + upper)] + [rng.uniform(lower, upper) for _ in range(seeds - 1)]
        best_q, best_d = starts[0], np.inf
        for start in starts:
            result = Solve(prog, start)
            q = np.clip(result.GetSolution(q_var), lower, upper)
            d = float(np.linalg.norm(self.hand_position(arm, q) - target))
            if d < best_d:
                best_q, best_d = q, d
        return best_q, best_d


@dataclass(frozen=True)
class CollisionShape:
    """One collision geometry of a model link, as the model file declares it.

    Attributes
    ----------
    name : str
        The geometry's name (``"hoap2_arms::right_forearm_collision"``).
    body : str
        The link (body) it is fixed to.
    X_BG : array, shape (4, 4)
        Its pose in the body frame (homogeneous transform, metres).
    kind : str
        ``"box"`` or ``"sphere"``.
    size_m : array, shape (3,) or (1,)
        Box edge lengths, or the sphere radius, metres.
    """

    name: str
    body: str
    X_BG: NDArray[np.float64]
    kind: str
    size_m: NDArray[np.float64]

    def support_points(self) -> NDArray[np.float64]:
        """Points (n, 3) in the body frame, metres, whose lowest height is the shape's
        lowest height (a box's 8 corners; a sphere's centre, lower by the radius)."""
        if self.kind == "box":
            signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
            p_GQ = 0.5 * signs * self.size_m
        else:
            p_GQ = np.zeros((1, 3))
        return p_GQ @ self.X_BG[:3, :3].T + self.X_BG[:3, 3]


_SHAPES_CACHE: dict[Path, tuple[CollisionShape, ...]] = {}


def collision_shapes(model: str | Path) -> tuple[CollisionShape, ...]:
    """The collision geometries (boxes and spheres) of every link of a model (cached).

    Raises
    ------
    ModelError
        A collision geometry of another shape (the table clearance of
        ``drake_imit.reproduction.program`` handles boxes and spheres only).
    """
    path = model_path(model)
    if path not in _SHAPES_CACHE:
        plant = MultibodyPlant(time_step=0.0)
        scene_graph = SceneGraph()
        plant.RegisterAsSourceForSceneGraph(scene_graph)
        instance = build_arms(plant, path, base_position_m=np.zeros(3))
        _finalize(plant, path)
        inspector = scene_graph.model_inspector()
        shapes = []
        for b in plant.GetBodyIndices(instance):
            body = plant.get_body(b)
            for gid in plant.GetCollisionGeometriesForBody(body):
                shape = inspector.GetShape(gid)
                X_BG = inspector.GetPoseInFrame(gid).GetAsMatrix4()
                if isinstance(shape, Box):
                    kind, size = "box", np.array([shape.width(), shape.depth(), shape.height()])
                elif isinstance(shape, Sphere):
                    kind, size = "sphere", np.array([shape.radius()])
                else:
                    raise ModelError(
                        f"{path}: collision geometry {inspector.GetName(gid)!r} is a "
                        f"{type(shape).__name__}; only boxes and spheres are supported"
                    )
                shapes.append(CollisionShape(inspector.GetName(gid), body.name(), X_BG, kind, size))
        _SHAPES_CACHE[path] = tuple(shapes)
    return _SHAPES_CACHE[path]


def kinematics_summary(kin: ArmKinematics, rest_posture: Sequence[float] | NDArray) -> str:
    """A few lines on the model: each arm's reach, shoulder and rest-posture hand position.

    Parameters
    ----------
    kin : ArmKinematics
    rest_posture : array, shape (4,)
        Anatomical rest posture, in radians (the same for both arms).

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
    for arm in ARMS:
        shoulder = ", ".join(f"{v:+.3f}" for v in kin.shoulder_position(arm))
        hand = ", ".join(f"{v:+.3f}" for v in kin.hand_position(arm, q))
        lines.append(
            f"{arm:5s} arm: reach {kin.reach(arm):.3f} m, shoulder ({shoulder}) m, "
            f"hand at rest ({hand}) m"
        )
    return "\n".join(lines)
