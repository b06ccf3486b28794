"""Clearance of the moving arm from the table and the torso (the program's geometry).

Minimum distance (:func:`collision_model`): no collision of the moving arm with
the torso or the other arm, as Drake's ``MinimumDistanceLowerBoundConstraint``
(``MIN_DISTANCE_M``) on a plant with a scene graph; the collisions within one
arm are filtered out (its links are chained), and so are those of the idle arm
with the torso (neither moves).

Table clearance (:class:`TableClearance`): the whole moving arm stays above the
table plane z = 0, not only the fingertip. The signed distance of a convex
shape to the half-space z <= 0 is the height of its lowest point, so the
constraint is ``z_WQ >= lower`` for a few points Q per shape: the 8 corners of
every collision box of the upper arm and forearm (lower ``TABLE_MARGIN_M``), the
fingertip (the hand frame, lower 0) and the centre of the simulation's
fingertip sphere (lower ``radius - FINGERTIP_TOUCH_M``: the fingertip may press
2 mm into the table, the arm may not touch it). The hand's contact surface (the
hand link and its parent, :mod:`~drake_imit.robot.hand_contact`) is left out, as
in the simulation, which filters it against the table (a coarse bound of a hand
that tapers to the fingers). The plane is unbounded in x, y: the table
(1.2 m x 1.0 m in the scenarios) lies under every reach. Since the knots are
interpolated (PCHIP), ``feasibility.constraint_violations`` also checks the dense
trajectory (``table_dense``); the knot margin keeps its dips small.

The table points, the corners of the collision boxes (:func:`arm_corners`) and
the fingertip (:func:`hand_positions`) are evaluated at many knots at once by
:class:`PointKinematics`, the arm's chain in numpy (tested against Drake's own
kinematics).
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.multibody.inverse_kinematics import (
    MinimumDistanceLowerBoundConstraint,
    PositionConstraint,
)

from drake_imit.robot.hand_contact import hand_contact_bodies
from drake_imit.robot.robot_model import ARMS, FINGERTIP_RADIUS_M, ArmKinematics
from drake_imit.robot.scene import scene_of
from drake_imit.util.errors import InputError

MIN_DISTANCE_M = 0.006
"""Smallest allowed distance between the moving arm and the torso / other arm, metres."""

INFLUENCE_OFFSET_M = 0.010
"""Drake's ``influence_distance_offset``: pairs farther apart than ``MIN_DISTANCE_M`` plus
this (16 mm) do not enter the minimum-distance constraint, metres. Its value is then not 0
but a floor (about 0.03 here: Drake takes a smooth maximum over the candidate pairs)."""

TABLE_BOX_M = 10.0
"""Finite x, y (and upper z) bounds of the hand-above-table constraint, metres; far
beyond any reach, finite because Drake's NLopt wrapper fails on rows with two
infinite bounds."""

TABLE_MARGIN_M = 0.002
"""Smallest height (m) of the upper-arm and forearm collision boxes above the table at
the knots; covers the dips of the interpolated trajectory between knots."""

FINGERTIP_TOUCH_M = 0.002
"""How far (m) the fingertip sphere may press into the table at the knots (the touch)."""


# -- collision geometry -------------------------------------------------------
@dataclass
class CollisionModel:
    """A plant with a scene graph for the minimum-distance constraint (one per scene and
    moving arm).

    The constraint sees the pairs moving arm - torso and moving arm - idle arm.
    """

    diagram: object
    plant: object
    context: object
    constraint: MinimumDistanceLowerBoundConstraint
    root_context: object = None
    """The diagram context that owns ``context`` (and the collision filters)."""

    def value_and_gradient(self, q_plant: np.ndarray) -> tuple[float, np.ndarray]:
        """The constraint's penalty value (<= 1 is feasible) and its gradient (nq,)."""
        y = self.constraint.Eval(InitializeAutoDiff(q_plant))[0]
        return float(y.value()), np.asarray(y.derivatives(), dtype=float)

    def value(self, q_plant: np.ndarray) -> float:
        """The constraint's penalty value (<= 1 is feasible)."""
        return float(self.constraint.Eval(q_plant)[0])

    def clearance(self, q_plant: np.ndarray, horizon_m: float = 0.05) -> float:
        """Smallest distance (m) between unfiltered geometry pairs, capped at ``horizon_m``."""
        self.plant.SetPositions(self.context, q_plant)
        query = self.plant.get_geometry_query_input_port().Eval(self.context)
        pairs = query.ComputeSignedDistancePairwiseClosestPoints(horizon_m)
        return min((pair.distance for pair in pairs), default=horizon_m)


def arm_position_index(plant, kinematics: ArmKinematics) -> dict[str, np.ndarray]:
    """Each arm's joints' indices (n,) in ``plant``'s position vector (a plant of the same
    robot as ``kinematics``: its own, or its scene's)."""
    return {
        side: np.array(
            [plant.GetJointByName(j).position_start() for j in kinematics.layout(side).joints]
        )
        for side in ARMS
    }


class TorsoClearance:
    """``keep_clear(q) -> (penalty, gradient (4,))``: the minimum-distance constraint of an
    arm at anatomical q (4,) rad, the other arm at an idle posture (for
    ``ArmKinematics.closest_reach``: the best reach of an arm that cannot pass through its
    torso).

    The best-reach program binds :attr:`model`'s Drake constraint to the plant positions
    :attr:`q_plant` (the idle arm's, and the moving arm's where the program puts them).
    """

    def __init__(self, kinematics: ArmKinematics, arm: str, idle_posture: np.ndarray) -> None:
        self.model = model = collision_model(kinematics, arm)
        index = arm_position_index(model.plant, kinematics)
        self.layout, other = kinematics.layout(arm), ARMS[1 - ARMS.index(arm)]
        self.index = index[arm]
        self.driven = index[arm][list(self.layout.driven)]
        self.signs = np.asarray(self.layout.signs, dtype=float)
        self.q_plant = np.zeros(model.plant.num_positions())
        """Plant positions: the idle arm at its posture, the moving arm at the last q."""
        self.q_plant[index[other]] = kinematics.layout(other).to_urdf(
            np.asarray(idle_posture, float)
        )

    def __call__(self, q: np.ndarray) -> tuple[float, np.ndarray]:
        self.q_plant[self.index] = self.layout.to_urdf(q)
        value, gradient = self.model.value_and_gradient(self.q_plant)
        return value, gradient[self.driven] * self.signs


def torso_clearance(
    kinematics: ArmKinematics, arm: str, idle_posture: np.ndarray
) -> TorsoClearance:
    """The :class:`TorsoClearance` of ``arm``, the other arm at ``idle_posture``."""
    return TorsoClearance(kinematics, arm, idle_posture)


class TableRows:
    """``keep_above(q, rows=None) -> (margins (N,) m, Jacobian (N, 4) m/rad)``: the table
    rows of an arm (:func:`table_clearance`) at anatomical q (4,) rad, or the rows of the
    mask ``rows`` (for ``ArmKinematics.closest_reach``: the best reach of an arm whose
    other geometry stays above the table, as in the reproduction program).

    :meth:`constraint` is a row as a Drake ``PositionConstraint`` on the plant positions,
    for the best-reach program.
    """

    def __init__(self, kinematics: ArmKinematics, arm: str) -> None:
        self.kinematics, self.arm = kinematics, arm
        self.table = table = table_clearance(kinematics, arm)
        self.points = point_kinematics(kinematics, arm, table.frame_points)
        self.subsets: dict[bytes, tuple[PointKinematics, np.ndarray]] = {}
        self.row_points = [(name, p) for name, ps in table.frame_points for p in ps]
        self.made: dict[int, PositionConstraint] = {}
        self.context = None

    def __call__(self, q: np.ndarray, rows: np.ndarray | None = None) -> tuple:
        chain, lower = self.points, self.table.lower
        if rows is not None:
            key = np.asarray(rows, dtype=bool).tobytes()
            if key not in self.subsets:
                self.subsets[key] = (self.points.subset(rows), self.table.lower[rows])
            chain, lower = self.subsets[key]
        p, J = chain.evaluate(np.asarray(q, dtype=float)[None])
        return p[0, :, 2] - lower, J[0, :, 2, :]

    def constraint(self, row: int) -> PositionConstraint:
        """Row ``row`` as ``lower <= z_WQ`` (x, y within ``TABLE_BOX_M``) on the positions
        of the kinematics' plant (made once per row; the rows share a context, so a posture's
        kinematics are computed once for all of them)."""
        if row not in self.made:
            plant = self.kinematics.plant
            if self.context is None:
                self.context = plant.CreateDefaultContext()
            name, p_FQ = self.row_points[row]
            box = np.full(3, TABLE_BOX_M)
            low = np.array([-TABLE_BOX_M, -TABLE_BOX_M, self.table.lower[row]])
            frame = plant.GetFrameByName(name, self.kinematics.model_instance)
            self.made[row] = PositionConstraint(
                plant, plant.world_frame(), low, box, frame, p_FQ, self.context
            )
        return self.made[row]


def table_rows(kinematics: ArmKinematics, arm: str) -> TableRows:
    """The :class:`TableRows` of ``arm``."""
    return TableRows(kinematics, arm)


def pair_penalty(distance_m: float) -> float:
    """The minimum-distance constraint's penalty for one pair at ``distance_m`` (<= 1 is
    feasible): Drake's default, the exponentially smoothed hinge
    ``phi(x) = -x exp(1/x)`` (0 from x = 0) of ``x = (d - d_influence) / (d_influence -
    MIN_DISTANCE_M)``, over ``phi(-1)``. The constraint's value is a smooth maximum over
    the pairs: where no pair is inside the bound it is at least the penalty of the nearest
    pair (tested against Drake)."""
    influence = MIN_DISTANCE_M + INFLUENCE_OFFSET_M
    x = (distance_m - influence) / INFLUENCE_OFFSET_M
    return 0.0 if x >= 0.0 else float(-x * math.exp(1.0 / x) / math.exp(-1.0))


def collision_model(kinematics: ArmKinematics, arm_moving: str) -> CollisionModel:
    """The collision model of the arms of ``kinematics``' scene (built once per scene and
    moving arm).

    Only pairs that can change when ``arm_moving`` moves are kept: collisions
    within each arm, and between the idle arm and the torso, are filtered out
    (``RobotScene.filtered_context``).
    """
    scene = scene_of(kinematics)

    def build() -> CollisionModel:
        root_context = scene.filtered_context(arm_moving)
        context = scene.plant.GetMyMutableContextFromRoot(root_context)
        constraint = MinimumDistanceLowerBoundConstraint(
            scene.plant, MIN_DISTANCE_M, context, None, INFLUENCE_OFFSET_M
        )
        return CollisionModel(scene.diagram, scene.plant, context, constraint, root_context)

    return scene.table(("collision_model", arm_moving), build)


# -- table clearance ------------------------------------------------------------
@dataclass(frozen=True)
class TableClearance:
    """Points of one arm that must stay above the table plane z = 0 (module docstring).

    Attributes
    ----------
    frame_points : tuple of (str, array of shape (n_i, 3))
        Points p_FQ (metres) in the named frames, as ``ArmKinematics.points_and_jacobian``
        takes them.
    lower : array, shape (N,)
        Smallest allowed height z_WQ of each point, metres.
    labels : tuple of str, length N
        What each point bounds (``"fingertip"``, ``"fingertip_sphere"`` or a geometry name).
    lever_m : float
        No point moves farther than ``lever_m * |dq|_1`` (m, dq in rad) for a joint
        change dq (the sum of the link lengths to the farthest point).
    """

    frame_points: tuple
    lower: np.ndarray
    labels: tuple
    lever_m: float

    @property
    def size(self) -> int:
        return len(self.lower)

    def evaluate(
        self, kinematics: ArmKinematics, arm: str, X: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Fingertip and clearance margins, with Jacobians, at knots X (K, 4) rad.

        Returns
        -------
        P : array, shape (K, 3), metres
            The fingertip (hand frame origin, the first point) in W.
        J : array, shape (K, 3, 4), m/rad
            d P / d q_anat.
        M : array, shape (K, N), metres
            Height of each point above its bound (>= 0 is clear).
        JM : array, shape (K, N, 4), m/rad
            d M / d q_anat.
        """
        X = np.asarray(X, dtype=float).reshape(-1, 4)
        p, Jp = point_kinematics(kinematics, arm, self.frame_points).evaluate(X)
        return p[:, 0], Jp[:, 0], p[:, :, 2] - self.lower, Jp[:, :, 2, :]

    def margins(self, kinematics: ArmKinematics, arm: str, X: np.ndarray) -> np.ndarray:
        """Heights (K, N) m of the points above their bounds at knots X (K, 4) rad."""
        X = np.asarray(X, dtype=float).reshape(-1, 4)
        p, _ = point_kinematics(kinematics, arm, self.frame_points).evaluate(X, jacobian=False)
        return p[:, :, 2] - self.lower


class PointKinematics:
    """Points fixed on an arm's links and their Jacobians at many postures, batched in numpy.

    The arm is a serial chain of four revolute joints from a welded chest, so
    ``X_WB_j = X_WB_j-1 X_PF_j Rot(a_j, q_j) X_BM_j^-1`` (F_j, M_j the joint's frames
    on its parent and child bodies, ``a_j`` its axis) and the Jacobian of a point Q
    is ``d p_WQ / d q_j = a_Wj x (p_WQ - o_Wj)`` for the joints between the chest
    and Q. Every fixed transform, axis and sign is read from the Drake plant once;
    a batch of K postures is then a few array products (about 30x faster than K
    Drake Jacobian queries from Python). ``ArmKinematics.points_and_jacobian``
    (Drake's own FK and Jacobian) is the reference it is tested against.
    """

    def __init__(self, kinematics: ArmKinematics, arm: str, frame_points: tuple) -> None:
        plant = kinematics.plant
        self.kinematics = kinematics  # kept alive: the cache is keyed by its id
        instance = kinematics.model_instance
        context = plant.CreateDefaultContext()
        self.layout = layout = kinematics.layout(arm)
        joints = [plant.GetJointByName(name, instance) for name in layout.joints]
        for joint, parent in zip(joints[1:], joints[:-1], strict=True):
            if int(joint.index()) not in _joints_below(plant, parent):
                raise InputError.at(
                    kinematics.model_file, "joints", joint.name(), "a serial revolute arm"
                )
        X_WC = joints[0].parent_body().body_frame().CalcPoseInWorld(context).GetAsMatrix4()
        X_PF = np.array([_joint_on_previous_link(context, joints, j) for j in range(len(joints))])
        X_MB = np.array(
            [j.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4() for j in joints]
        )
        self.R_WC, self.p_WC = X_WC[:3, :3], X_WC[:3, 3]
        self.R_PF, self.p_PF = X_PF[:, :3, :3], X_PF[:, :3, 3]
        self.R_MB, self.p_MB = X_MB[:, :3, :3], X_MB[:, :3, 3]
        # fixed transforms that are the identity, or rotate nothing, are skipped
        self.child_at_joint = [np.array_equal(X, np.eye(4)) for X in X_MB]
        self.parallel_frame = [np.array_equal(R, np.eye(3)) for R in self.R_PF]
        self.axes = np.array([j.revolute_axis() for j in joints])  # in F_j (= in M_j)
        self.cross = np.array(
            [[[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]] for a in self.axes]
        )
        self.cross2 = self.cross @ self.cross
        affected = [
            {int(b) for b in plant.GetBodiesKinematicallyAffectedBy([j.index()])} for j in joints
        ]
        # each point: the last joint that moves it (its link), and p_Bj Q in that link's frame
        links, points = [], []
        n = len(joints)
        for name, p_FQ in frame_points:
            frame = plant.GetFrameByName(name, instance)
            moved = [int(frame.body().index()) in bodies for bodies in affected]
            if not moved[0]:
                raise InputError.at(kinematics.model_file, "frame", name, "a frame on the arm")
            link = max(j for j in range(n) if moved[j])
            X_BF = frame.CalcPose(context, joints[link].child_body().body_frame())
            for p in np.asarray(p_FQ, float).reshape(-1, 3):
                links.append(link)
                points.append(X_BF.multiply(p))
        self.links, self.points = np.array(links), np.array(points)
        self.driven = np.array(layout.driven)
        # (N, 4): whether the joint each anatomical angle drives moves the point
        self.moves = (self.driven[None, :] <= self.links[:, None]).astype(float)
        self.zero = layout.to_urdf(np.zeros(4))
        self.sign = np.asarray(layout.signs, dtype=float)

    def subset(self, rows: np.ndarray) -> PointKinematics:
        """The same chain for the points of the mask ``rows`` (N,) only."""
        chain = copy.copy(self)
        chain.links, chain.points = self.links[rows], self.points[rows]
        chain.moves = self.moves[rows]
        return chain

    def evaluate(
        self, X: np.ndarray, *, jacobian: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Points (K, N, 3) m in W and d p / d q_anat (K, N, 3, 4) m/rad (None without
        ``jacobian``) at knots X (K, 4) rad."""
        q = self.layout.to_urdf(np.asarray(X, dtype=float).reshape(-1, 4))  # URDF angles
        K, n = q.shape
        c, s = np.cos(q), np.sin(q)
        # Rodrigues, all joints at once: Rot = I + sin [a]x + (1 - cos) [a]x^2
        rot = (
            np.eye(3)
            + s[:, :, None, None] * self.cross[None]
            + (1.0 - c)[:, :, None, None] * self.cross2[None]
        )  # (K, n, 3, 3)
        R, o = self.R_WC, self.p_WC  # the pose of the current link in W
        link_poses = []
        origins, axes = np.empty((K, n, 3)), np.empty((K, n, 3))  # of the joints, in W
        for j in range(n):
            o_F = o + R @ self.p_PF[j]  # the joint's frame F_j on its parent, in W
            R_F = R if self.parallel_frame[j] else R @ self.R_PF[j]
            R = R_F @ rot[:, j]
            o = o_F
            if not self.child_at_joint[j]:
                o = o_F + R @ self.p_MB[j]
                R = R @ self.R_MB[j]
            link_poses.append((R, o))
            if jacobian:
                origins[:, j] = o_F
                axes[:, j] = R_F @ self.axes[j]
        p = np.empty((K, len(self.links), 3))
        for j in range(n):  # the points on each link, one matrix product per link
            on = self.links == j
            if on.any():
                R, o = link_poses[j]
                p[:, on] = np.swapaxes(R @ self.points[on].T, -1, -2) + o[..., None, :]
        if not jacobian:
            return p, None
        # a x lever for the driven joints, coordinate by coordinate on contiguous (K, N, 4)
        # arrays; the lever is masked to the joints that move each point, the axes carry
        # the URDF signs
        origins, axes = origins[:, self.driven], axes[:, self.driven]
        lx, ly, lz = (
            (p[:, :, c, None] - origins[:, None, :, c]) * self.moves[None] for c in range(3)
        )
        ax, ay, az = (axes[:, None, :, c] * self.sign for c in range(3))
        J = np.stack([ay * lz - az * ly, az * lx - ax * lz, ax * ly - ay * lx], axis=2)
        return p, J


def _joints_below(plant, joint) -> set:
    """Indices of the joints whose motion the child link of ``joint`` carries."""
    below = {int(b) for b in plant.GetBodiesKinematicallyAffectedBy([joint.index()])}
    return {
        int(j)
        for j in plant.GetJointIndices()
        if int(plant.get_joint(j).parent_body().index()) in below
    }


def _joint_on_previous_link(context, joints: list, j: int) -> np.ndarray:
    """The pose (4, 4) of joint j's frame on its parent, in the previous joint's child link
    (the parent link itself, or one welded to it); joint 0's in its own parent link."""
    frame = joints[j].frame_on_parent()
    if j == 0 or joints[j].parent_body().index() == joints[j - 1].child_body().index():
        return frame.GetFixedPoseInBodyFrame().GetAsMatrix4()
    return frame.CalcPose(context, joints[j - 1].child_body().body_frame()).GetAsMatrix4()


def point_kinematics(kinematics: ArmKinematics, arm: str, frame_points: tuple) -> PointKinematics:
    """The :class:`PointKinematics` of ``frame_points`` on ``arm`` (kept in the scene)."""
    key = ("point_kinematics", id(kinematics), arm, id(frame_points))
    return scene_of(kinematics).table(key, lambda: PointKinematics(kinematics, arm, frame_points))


def arm_corners(kinematics: ArmKinematics, arm: str) -> tuple | None:
    """The corners of every collision box of ``arm`` as frame points (kept in the scene),
    or None when the arm has a shape that is not a box.

    A rigid motion moves the points of a box by an affine function of their body
    coordinates, so no point of the box moves farther than its farthest-moving
    corner: the largest corner displacement bounds how much any distance between
    the arm and fixed geometry can have changed.
    """
    scene = scene_of(kinematics)

    def build() -> tuple | None:
        bodies = kinematics.arm_bodies(arm)
        shapes = [s for s in scene.shapes if s.body in bodies]
        if any(s.kind != "box" for s in shapes):
            return None
        return tuple(_merge_frames([(s.body, s.support_points()) for s in shapes]))

    return scene.table(("arm_corners", arm), build)


def corner_positions(kinematics: ArmKinematics, arm: str, X: np.ndarray) -> np.ndarray:
    """Positions (K, N, 3) m in W of :func:`arm_corners` at knots X (K, 4) rad."""
    points = arm_corners(kinematics, arm)
    return point_kinematics(kinematics, arm, points).evaluate(X, jacobian=False)[0]


def table_clearance(kinematics: ArmKinematics, arm: str) -> TableClearance:
    """The table-clearance points of ``arm`` (see the module docstring; kept in the scene).

    Every collision shape on the arm's links except the hand's contact surface (the hand
    link and its parent: ``hand_contact`` states the rule) contributes its lowest-point
    candidates.
    """
    scene, key = scene_of(kinematics), ("table_clearance", arm)
    if key not in scene.tables:
        plant = kinematics.plant
        hand = plant.GetFrameByName(f"{arm}_hand")
        palm = hand_contact_bodies(plant, hand)
        frame_points = [  # the fingertip first (TableClearance.evaluate returns it as P)
            (hand.name(), np.zeros((1, 3))),
            (hand.name(), np.array([[-FINGERTIP_RADIUS_M, 0.0, 0.0]])),
        ]
        lower = [0.0, FINGERTIP_RADIUS_M - FINGERTIP_TOUCH_M]
        labels = ["fingertip", "fingertip_sphere"]
        bodies = kinematics.arm_bodies(arm)
        for shape in scene.shapes:
            if shape.body not in bodies or shape.body in palm:
                continue
            points = shape.support_points()
            radius = float(shape.size_m[0]) if shape.kind == "sphere" else 0.0
            frame_points.append((shape.body, points))
            lower += [TABLE_MARGIN_M + radius] * len(points)
            labels += [shape.name] * len(points)
        frame_points = _merge_frames(frame_points)
        rest = np.zeros(4)
        p, _ = kinematics.points_and_jacobian(arm, rest, frame_points)
        shoulder = kinematics.shoulder_position(arm)
        elbow = kinematics.elbow_position(arm, rest)
        lever = np.linalg.norm(elbow - shoulder) + np.max(np.linalg.norm(p - elbow, axis=1))
        scene.tables[key] = TableClearance(
            tuple(frame_points), np.array(lower), tuple(labels), float(lever)
        )
    return scene.tables[key]


def no_table(kinematics: ArmKinematics, arm: str) -> TableClearance:
    """A :class:`TableClearance` that bounds nothing: the fingertip alone (which
    ``TableClearance.evaluate`` returns as the hand), ``TABLE_BOX_M`` below any table."""
    build = lambda: TableClearance(  # noqa: E731
        ((f"{arm}_hand", np.zeros((1, 3))),),
        np.array([-TABLE_BOX_M]),
        ("fingertip",),
        table_clearance(kinematics, arm).lever_m,
    )
    return scene_of(kinematics).table(("no_table", arm), build)


def _merge_frames(frame_points: list) -> list[tuple[str, np.ndarray]]:
    """Consecutive groups of points on the same frame joined into one (one FK call each)."""
    merged: list[tuple[str, np.ndarray]] = []
    for name, points in frame_points:
        if merged and merged[-1][0] == name:
            merged[-1] = (name, np.vstack([merged[-1][1], points]))
        else:
            merged.append((name, np.asarray(points, dtype=float)))
    return merged


def hand_positions(kinematics: ArmKinematics, arm: str, Q: np.ndarray) -> np.ndarray:
    """Fingertip positions (T, 3) m at anatomical angles Q (T, 4) rad, all at once
    (the batched chain of the table-clearance points; equal to
    ``ArmKinematics.hand_positions``)."""
    points = point_kinematics(kinematics, arm, _HAND_POINT[arm])
    return points.evaluate(np.asarray(Q, float), jacobian=False)[0][:, 0]


_HAND_POINT = {arm: ((f"{arm}_hand", np.zeros((1, 3))),) for arm in ARMS}
"""The fingertip as the frame points of :func:`hand_positions` (one object per arm: the
point-kinematics cache is keyed by it)."""
