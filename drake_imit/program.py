"""The reproduction of one candidate as a Drake ``MathematicalProgram`` (build step).

Decision variables: the URDF plant positions of both arms, ``q`` (K, nq = 8),
at K knots on a uniform time base over ``reference.time_s[0] .. [-1]``. The
idle arm is held at the rest posture (bounding box lower = upper), so is the
moving arm's first knot.

Surrogate objective (the program's bound costs: what SNOPT, IPOPT, NLopt and scipy
minimise; the Gauss-Newton solver minimises the exact cost itself, see
``solvers``), a least-squares stand-in for the alpha-weighted eq. 4 goal costs;
with ``s_joint`` / ``s_pos`` the spans ``sigma_max - sigma_min`` of the
reference's ramps (the slope of f)::

    sum_k sum_i (a1 w1_i / N) (q_ki - ref_ki)^2 / s_joint^2 / K        joint term
  + sum_k sum_j (a2 w2_j / P) (p_kj - ref_kj)^2 / s_pos^2 / K          hand path
  + sum_o sum_j (a3 w3_oj / (O P)) (p_Kj - dot_oj - mu_oj)^2 / s_pos^2  hand-dot
  + SMOOTHNESS_WEIGHT (K - 1) sum_k |q_k+1 - q_k|^2                   smoothness

The squared error over the ramp span replaces the ramp of a mean absolute error
(smooth, least-squares form); the laterality term is constant per candidate and
left out. The smoothness term, ``SMOOTHNESS_WEIGHT (K-1) sum |dq|^2 ~
SMOOTHNESS_WEIGHT * int |dq/dtau|^2 dtau`` over normalised time tau in [0, 1],
does not change with K; its weight 1e-3 (per rad^2) is small next to the goal
terms (~0.1) and only removes knot-to-knot jitter the goal terms do not see.
Since ``q_urdf = +-q_anat + offset``, every squared joint error is the same in
either convention.

Each term is bound to its own knot's variables (sparse): the joint term by
``AddQuadraticErrorCost``, the hand terms by ``PositionCost`` (C++ evaluators),
the smoothness by one ``AddQuadraticCost`` per knot interval. Constraints at
every knot: joint limits, start at rest, joint velocity limits (a linear
constraint per interval), hand above the table (``PositionConstraint``, z >= 0
in W) and no collision of the moving arm with the torso or the other arm
(``MinimumDistanceLowerBoundConstraint`` on a plant with a scene graph; the
collisions within one arm are filtered out, its links are chained).

Table clearance (:class:`TableClearance`): the whole moving arm stays above the
table plane z = 0, not only the fingertip. The signed distance of a convex
shape to the half-space z <= 0 is the height of its lowest point, so the
constraint is ``z_WQ >= lower`` for a few points Q per shape: the 8 corners of
every collision box of the upper arm and forearm (lower ``TABLE_MARGIN_M``), the
fingertip (the hand frame, lower 0) and the centre of the simulation's
fingertip sphere (lower ``radius - FINGERTIP_TOUCH_M``: the fingertip may press
2 mm into the table, the arm may not touch it). The palm box is left out, as in
the simulation, which filters it against the table (it is a coarse bound of a
hand that tapers to the fingers). The plane is unbounded in x, y: the table
(1.2 m x 1.0 m in the scenarios) lies under every reach. Since the knots are
interpolated (PCHIP), :func:`constraint_violations` also checks the dense
trajectory (``table_dense``); the knot margin keeps its dips small.

"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet
from pydrake.multibody.inverse_kinematics import (
    MinimumDistanceLowerBoundConstraint,
    PositionConstraint,
    PositionCost,
)
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.solvers import MathematicalProgram
from pydrake.systems.framework import DiagramBuilder

from drake_imit.baseline import ArmLimits
from drake_imit.candidates import Candidate
from drake_imit.cost import (
    N_COORDS,
    N_JOINTS,
    ConditionReference,
    RampLimits,
    fixed_times,
    goal_costs,
    total_cost,
)
from drake_imit.errors import InputError
from drake_imit.pchip import densify
from drake_imit.robot_model import (
    ARMS,
    ArmKinematics,
    anatomical_to_urdf,
    build_arms,
    collision_shapes,
    urdf_to_anatomical,
)
from drake_imit.simulation import FINGERTIP_RADIUS_M

SMOOTHNESS_WEIGHT = 1e-3
"""Weight of the knot-difference term, per rad^2 of normalised-time joint speed."""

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

START_TOLERANCE = 1e-9
"""Slack (rad) allowed when checking the rest posture against the joint limits."""


@dataclass(frozen=True)
class LeastSquaresTerms:
    """The surrogate objective as weighted residuals over the moving arm's knots.

    All joint quantities in the anatomical convention (radians); positions in W (m).

    Attributes
    ----------
    knot_times : array, shape (K,), seconds
    joint_target : array, shape (K, 4), radians
        The joint reference at the knots.
    joint_weight : array, shape (4,)
        Coefficient of each squared joint error, 1/rad^2.
    hand_target : array, shape (K, 3), metres
    hand_weight : array, shape (3,)
        Coefficient of each squared hand-path error, 1/m^2.
    dot_target : array, shape (O, 3), metres
        Where eq. 4's hand-dot term wants the final hand: ``dot + mu``.
    dot_weight : array, shape (O, 3)
        Coefficient of each squared final hand-dot error, 1/m^2.
    smooth_weight : float
        Coefficient of each squared knot difference, 1/rad^2.
    """

    knot_times: np.ndarray
    joint_target: np.ndarray
    joint_weight: np.ndarray
    hand_target: np.ndarray
    hand_weight: np.ndarray
    dot_target: np.ndarray
    dot_weight: np.ndarray
    smooth_weight: float

    @property
    def knots(self) -> int:
        return len(self.knot_times)


def least_squares_terms(
    reference: ConditionReference, alpha: np.ndarray, knots: int
) -> LeastSquaresTerms:
    """The surrogate's targets and weights (module docstring) at ``knots`` knots."""
    alpha = np.asarray(alpha, dtype=float)
    t = np.linspace(reference.time_s[0], reference.time_s[-1], knots)
    joint_target, hand_target = reference.reference_at(*fixed_times(t))
    s_joint = reference.joint_ramp.sigma_max - reference.joint_ramp.sigma_min
    s_pos = reference.position_ramp.sigma_max - reference.position_ramp.sigma_min
    w = reference.weights
    n_dots = max(len(reference.dot_positions), 1)
    dot_weight = alpha[2] * np.asarray(w.dot, dtype=float) / (n_dots * N_COORDS) / s_pos**2
    return LeastSquaresTerms(
        knot_times=t,
        joint_target=joint_target,
        joint_weight=alpha[0] * np.asarray(w.joint, dtype=float) / N_JOINTS / s_joint**2 / knots,
        hand_target=hand_target,
        hand_weight=alpha[1] * np.asarray(w.hand, dtype=float) / N_COORDS / s_pos**2 / knots,
        dot_target=np.asarray(reference.dot_positions, float).reshape(-1, 3)
        + np.asarray(reference.dot_reference, float).reshape(-1, 3),
        dot_weight=dot_weight.reshape(-1, 3),
        smooth_weight=SMOOTHNESS_WEIGHT * (knots - 1),
    )


def surrogate_value(terms: LeastSquaresTerms, X: np.ndarray, P: np.ndarray) -> float:
    """The surrogate objective at knots X (K, 4) rad with hand positions P (K, 3) m."""
    joint = np.sum(terms.joint_weight * (X - terms.joint_target) ** 2)
    hand = np.sum(terms.hand_weight * (P - terms.hand_target) ** 2)
    dot = np.sum(terms.dot_weight * (P[-1] - terms.dot_target) ** 2)
    smooth = terms.smooth_weight * np.sum(np.diff(X, axis=0) ** 2)
    return float(joint + hand + dot + smooth)


@dataclass(frozen=True)
class RampTerms:
    """Eq. 4's goal terms at the knots, for the Gauss-Newton solver's reweighting.

    Each term is ``coef * f(error)`` with f the ramp of its kind; the errors are
    those of :class:`LeastSquaresTerms` (same targets), taken as the mean over
    the knots of the absolute error (joint, hand path) or the absolute final
    error (hand-dot): the fixed-time cost of ``cost.goal_costs`` with the knots
    as the samples. The laterality term is constant per candidate and left out.

    Attributes
    ----------
    joint_coef : array, shape (4,)
        ``a1 w1_i / N``.
    hand_coef : array, shape (3,)
        ``a2 w2_j / P``.
    dot_coef : array, shape (O, 3)
        ``a3 w3_oj / (O P)``.
    joint_ramp, position_ramp : RampLimits
        Radians and metres.
    """

    joint_coef: np.ndarray
    hand_coef: np.ndarray
    dot_coef: np.ndarray
    joint_ramp: RampLimits
    position_ramp: RampLimits


def ramp_terms(reference: ConditionReference, alpha: np.ndarray) -> RampTerms:
    """The coefficients of eq. 4's joint, hand-path and hand-dot terms (see RampTerms)."""
    alpha = np.asarray(alpha, dtype=float)
    w = reference.weights
    n_dots = max(len(reference.dot_positions), 1)
    return RampTerms(
        joint_coef=alpha[0] * np.asarray(w.joint, dtype=float) / N_JOINTS,
        hand_coef=alpha[1] * np.asarray(w.hand, dtype=float) / N_COORDS,
        dot_coef=(alpha[2] * np.asarray(w.dot, dtype=float) / (n_dots * N_COORDS)).reshape(-1, 3),
        joint_ramp=reference.joint_ramp,
        position_ramp=reference.position_ramp,
    )


@dataclass(frozen=True)
class KnotErrors:
    """Signed errors of a knot trajectory against the surrogate's targets.

    Attributes
    ----------
    joint : array, shape (K, 4), radians
    hand : array, shape (K, 3), metres
    dot : array, shape (O, 3), metres (final hand minus ``dot + mu``)
    """

    joint: np.ndarray
    hand: np.ndarray
    dot: np.ndarray


def knot_errors(terms: LeastSquaresTerms, X: np.ndarray, P: np.ndarray) -> KnotErrors:
    """The errors at knots X (K, 4) rad with hand positions P (K, 3) m."""
    return KnotErrors(X - terms.joint_target, P - terms.hand_target, P[-1] - terms.dot_target)


def knot_goal_cost(ramps: RampTerms, errors: KnotErrors) -> float:
    """Eq. 4 without laterality, on the knots as samples (fixed time base)."""
    joint = ramps.joint_ramp(np.mean(np.abs(errors.joint), axis=0))
    hand = ramps.position_ramp(np.mean(np.abs(errors.hand), axis=0))
    dot = ramps.position_ramp(np.abs(errors.dot))
    return float(
        np.dot(ramps.joint_coef, joint)
        + np.dot(ramps.hand_coef, hand)
        + np.sum(ramps.dot_coef * dot)
    )


def _ramp_slope(limits: RampLimits, value: np.ndarray, off_slope: float) -> np.ndarray:
    """The ramp's slope (per unit of ``value``) where it is linear, ``off_slope`` times it
    in the dead zone and in saturation (where it is 0: kept small, not 0, so every
    error stays weighted and the step problem well posed)."""
    span = limits.sigma_max - limits.sigma_min
    linear = (value >= limits.sigma_min) & (value <= limits.sigma_max)
    return np.where(linear, 1.0, off_slope) / span


def irls_weights(
    ramps: RampTerms,
    errors: KnotErrors,
    *,
    off_slope: float,
    floor_fraction: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample weights of the squared errors whose gradient is that of the ramp cost.

    For a term ``c f(mean_k |e_k|)`` in the ramp's linear region the gradient
    with respect to ``e_k`` is ``c / (span K) sign(e_k)``; the weight
    ``W_k = c / (2 span K max(|e_k|, delta))`` gives ``d/de_k sum W_k e_k^2`` the same
    value (iteratively reweighted least squares for a mean absolute error; the
    quadratic majorises ``|e|`` at the current error). ``delta = floor_fraction *
    sigma_min`` keeps the weights finite near zero error.

    Returns
    -------
    joint : array, shape (K, 4), 1/rad^2
    hand : array, shape (K, 3), 1/m^2
    dot : array, shape (O, 3), 1/m^2
    """
    K = len(errors.joint)
    jr, pr = ramps.joint_ramp, ramps.position_ramp
    aj, ah, ad = np.abs(errors.joint), np.abs(errors.hand), np.abs(errors.dot)
    sj = ramps.joint_coef * _ramp_slope(jr, aj.mean(axis=0), off_slope) / K
    sh = ramps.hand_coef * _ramp_slope(pr, ah.mean(axis=0), off_slope) / K
    sd = ramps.dot_coef * _ramp_slope(pr, ad, off_slope)
    return (
        sj / (2.0 * np.maximum(aj, floor_fraction * jr.sigma_min)),
        sh / (2.0 * np.maximum(ah, floor_fraction * pr.sigma_min)),
        sd / (2.0 * np.maximum(ad, floor_fraction * pr.sigma_min)),
    )


# -- collision geometry -------------------------------------------------------
@dataclass
class CollisionModel:
    """A plant with a scene graph for the minimum-distance constraint (built once per model).

    The constraint sees the pairs moving arm - torso and moving arm - idle arm.
    """

    diagram: object
    plant: object
    context: object
    constraint: MinimumDistanceLowerBoundConstraint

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


_COLLISION_CACHE: dict[tuple, CollisionModel] = {}


def _base_pose(kinematics: ArmKinematics) -> tuple[np.ndarray, float]:
    """The weld of the model's root link in W: position (3,) m and yaw (rad)."""
    plant = kinematics.plant
    chest = plant.GetJointByName("left_shoulder_pitch").parent_body()
    X_WB = plant.EvalBodyPoseInWorld(plant.CreateDefaultContext(), chest)
    R = X_WB.rotation().matrix()
    return X_WB.translation().copy(), float(np.arctan2(R[1, 0], R[0, 0]))


def collision_model(kinematics: ArmKinematics, arm_moving: str) -> CollisionModel:
    """The (cached) collision model of the arms, welded where ``kinematics`` has them.

    Only pairs that can change when ``arm_moving`` moves are kept: collisions
    within each arm, and between the idle arm and the torso, are filtered out.
    """
    p_WB, yaw = _base_pose(kinematics)
    key = (str(kinematics.model_file), tuple(np.round(p_WB, 12)), round(yaw, 12), arm_moving)
    if key not in _COLLISION_CACHE:
        builder = DiagramBuilder()
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        instance = build_arms(plant, kinematics.model_file, base_position_m=p_WB, base_yaw_rad=yaw)
        plant.Finalize()
        diagram = builder.Build()
        root_context = diagram.CreateDefaultContext()
        manager = scene_graph.collision_filter_manager(
            scene_graph.GetMyMutableContextFromRoot(root_context)
        )
        geometries_of = {}
        for arm in ARMS:
            geometries_of[arm] = [
                g
                for b in plant.GetBodyIndices(instance)
                if plant.get_body(b).name().startswith(f"{arm}_")
                for g in plant.GetCollisionGeometriesForBody(plant.get_body(b))
            ]
            manager.Apply(
                CollisionFilterDeclaration().ExcludeWithin(GeometrySet(geometries_of[arm]))
            )
        chest = plant.GetJointByName("left_shoulder_pitch").parent_body()
        fixed = geometries_of[_other(arm_moving)] + list(plant.GetCollisionGeometriesForBody(chest))
        manager.Apply(CollisionFilterDeclaration().ExcludeWithin(GeometrySet(fixed)))
        context = plant.GetMyMutableContextFromRoot(root_context)
        constraint = MinimumDistanceLowerBoundConstraint(
            plant, MIN_DISTANCE_M, context, None, INFLUENCE_OFFSET_M
        )
        _COLLISION_CACHE[key] = CollisionModel(diagram, plant, context, constraint)
    return _COLLISION_CACHE[key]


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
        p, Jp = _point_kinematics(kinematics, arm, self.frame_points).evaluate(X)
        return p[:, 0], Jp[:, 0], p[:, :, 2] - self.lower, Jp[:, :, 2, :]

    def margins(self, kinematics: ArmKinematics, arm: str, X: np.ndarray) -> np.ndarray:
        """Heights (K, N) m of the points above their bounds at knots X (K, 4) rad."""
        X = np.asarray(X, dtype=float).reshape(-1, 4)
        p, _ = _point_kinematics(kinematics, arm, self.frame_points).evaluate(X, jacobian=False)
        return p[:, :, 2] - self.lower


class _PointKinematics:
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
        joints = [plant.GetJointByName(f"{arm}_{s}", instance) for s in _SUFFIXES]
        for joint, parent in zip(joints[1:], joints[:-1], strict=True):
            if joint.type_name() != "revolute" or joint.parent_body().index() != (
                parent.child_body().index()
            ):
                raise InputError.at(
                    kinematics.model_file, "joints", joint.name(), "a serial revolute arm"
                )
        X_WC = joints[0].parent_body().body_frame().CalcPoseInWorld(context).GetAsMatrix4()
        X_PF = np.array([j.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix4()
                         for j in joints])  # fmt: skip
        X_MB = np.array([j.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix4()
                         for j in joints])  # fmt: skip
        self.R_WC, self.p_WC = X_WC[:3, :3], X_WC[:3, 3]
        self.R_PF, self.p_PF = X_PF[:, :3, :3], X_PF[:, :3, 3]
        self.R_MB, self.p_MB = X_MB[:, :3, :3], X_MB[:, :3, 3]
        # fixed transforms that are the identity, or rotate nothing, are skipped
        self.child_at_joint = [np.array_equal(X, np.eye(4)) for X in X_MB]
        self.parallel_frame = [np.array_equal(R, np.eye(3)) for R in self.R_PF]
        self.axes = np.array([j.revolute_axis() for j in joints])  # in F_j (= in M_j)
        self.cross = np.array([[[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]]
                               for a in self.axes])  # fmt: skip
        self.cross2 = self.cross @ self.cross
        affected = [
            {int(b) for b in plant.GetBodiesKinematicallyAffectedBy([j.index()])} for j in joints
        ]
        # each point: the last joint that moves it (its link), and p_Bj Q in that link's frame
        links, points = [], []
        for name, p_FQ in frame_points:
            frame = plant.GetFrameByName(name, instance)
            moved = [int(frame.body().index()) in bodies for bodies in affected]
            if not moved[0]:
                raise InputError.at(kinematics.model_file, "frame", name, "a frame on the arm")
            link = max(j for j in range(4) if moved[j])
            X_BF = frame.CalcPose(context, joints[link].child_body().body_frame())
            for p in np.asarray(p_FQ, float).reshape(-1, 3):
                links.append(link)
                points.append(X_BF.multiply(p))
        self.links, self.points = np.array(links), np.array(points)
        self.moves = (np.arange(4)[None, :] <= self.links[:, None]).astype(float)  # (N, 4)
        zero = np.zeros(4)
        self.zero = anatomical_to_urdf(arm, zero)
        self.sign = anatomical_to_urdf(arm, np.ones(4)) - self.zero

    def evaluate(
        self, X: np.ndarray, *, jacobian: bool = True
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Points (K, N, 3) m in W and d p / d q_anat (K, N, 3, 4) m/rad (None without
        ``jacobian``) at knots X (K, 4) rad."""
        q = self.sign * np.asarray(X, dtype=float).reshape(-1, 4) + self.zero  # URDF angles
        K = len(q)
        c, s = np.cos(q), np.sin(q)
        # Rodrigues, all joints at once: Rot = I + sin [a]x + (1 - cos) [a]x^2
        rot = (
            np.eye(3)
            + s[:, :, None, None] * self.cross[None]
            + (1.0 - c)[:, :, None, None] * self.cross2[None]
        )  # (K, 4, 3, 3)
        R, o = self.R_WC, self.p_WC  # the pose of the current link in W
        link_poses = []
        origins, axes = np.empty((K, 4, 3)), np.empty((K, 4, 3))  # of the joints, in W
        for j in range(4):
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
        for j in range(4):  # the points on each link, one matrix product per link
            on = self.links == j
            if on.any():
                R, o = link_poses[j]
                p[:, on] = np.swapaxes(R @ self.points[on].T, -1, -2) + o[..., None, :]
        if not jacobian:
            return p, None
        # a x lever, coordinate by coordinate on contiguous (K, N, 4) arrays; the lever is
        # masked to the joints that move each point, the axes carry the URDF signs
        lx, ly, lz = (
            (p[:, :, c, None] - origins[:, None, :, c]) * self.moves[None] for c in range(3)
        )
        ax, ay, az = (axes[:, None, :, c] * self.sign for c in range(3))
        J = np.stack([ay * lz - az * ly, az * lx - ax * lz, ax * ly - ay * lx], axis=2)
        return p, J


_POINT_KINEMATICS: dict[tuple, _PointKinematics] = {}


def _point_kinematics(kinematics: ArmKinematics, arm: str, frame_points: tuple) -> _PointKinematics:
    key = (id(kinematics), arm, id(frame_points))
    if key not in _POINT_KINEMATICS:
        _POINT_KINEMATICS[key] = _PointKinematics(kinematics, arm, frame_points)
    return _POINT_KINEMATICS[key]


_CORNERS_CACHE: dict[tuple, tuple | None] = {}


def arm_corners(kinematics: ArmKinematics, arm: str) -> tuple | None:
    """The corners of every collision box of ``arm`` as frame points (cached), or None
    when the arm has a shape that is not a box.

    A rigid motion moves the points of a box by an affine function of their body
    coordinates, so no point of the box moves farther than its farthest-moving
    corner: the largest corner displacement bounds how much any distance between
    the arm and fixed geometry can have changed.
    """
    key = (str(kinematics.model_file), arm)
    if key not in _CORNERS_CACHE:
        shapes = [
            s for s in collision_shapes(kinematics.model_file) if s.body.startswith(f"{arm}_")
        ]
        if any(s.kind != "box" for s in shapes):
            _CORNERS_CACHE[key] = None
        else:
            _CORNERS_CACHE[key] = tuple(
                _merge_frames([(s.body, s.support_points()) for s in shapes])
            )
    return _CORNERS_CACHE[key]


def corner_positions(kinematics: ArmKinematics, arm: str, X: np.ndarray) -> np.ndarray:
    """Positions (K, N, 3) m in W of :func:`arm_corners` at knots X (K, 4) rad."""
    points = arm_corners(kinematics, arm)
    return _point_kinematics(kinematics, arm, points).evaluate(X, jacobian=False)[0]


_CLEARANCE_CACHE: dict[tuple, TableClearance] = {}


def table_clearance(kinematics: ArmKinematics, arm: str) -> TableClearance:
    """The (cached) table-clearance points of ``arm`` (see the module docstring).

    Every collision shape on the arm's links except the palm (the link the hand
    frame hangs on, and the hand link itself) contributes its lowest-point candidates.
    """
    key = (str(kinematics.model_file), arm)
    if key not in _CLEARANCE_CACHE:
        plant = kinematics.plant
        hand = plant.GetFrameByName(f"{arm}_hand")
        palm = {hand.body().name()} | {
            plant.get_joint(j).parent_body().name()
            for j in plant.GetJointIndices(hand.body().model_instance())
            if plant.get_joint(j).child_body().index() == hand.body().index()
        }
        frame_points = [  # the fingertip first (TableClearance.evaluate returns it as P)
            (hand.name(), np.zeros((1, 3))),
            (hand.name(), np.array([[-FINGERTIP_RADIUS_M, 0.0, 0.0]])),
        ]
        lower = [0.0, FINGERTIP_RADIUS_M - FINGERTIP_TOUCH_M]
        labels = ["fingertip", "fingertip_sphere"]
        for shape in collision_shapes(kinematics.model_file):
            if not shape.body.startswith(f"{arm}_") or shape.body in palm:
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
        _CLEARANCE_CACHE[key] = TableClearance(
            tuple(frame_points), np.array(lower), tuple(labels), float(lever)
        )
    return _CLEARANCE_CACHE[key]


def no_table(kinematics: ArmKinematics, arm: str) -> TableClearance:
    """A :class:`TableClearance` that bounds nothing: the fingertip alone (which
    ``TableClearance.evaluate`` returns as the hand), ``TABLE_BOX_M`` below any table."""
    key = (str(kinematics.model_file), arm, "none")
    if key not in _CLEARANCE_CACHE:
        _CLEARANCE_CACHE[key] = TableClearance(
            ((f"{arm}_hand", np.zeros((1, 3))),),
            np.array([-TABLE_BOX_M]),
            ("fingertip",),
            table_clearance(kinematics, arm).lever_m,
        )
    return _CLEARANCE_CACHE[key]


def _merge_frames(frame_points: list) -> list[tuple[str, np.ndarray]]:
    """Consecutive groups of points on the same frame joined into one (one FK call each)."""
    merged: list[tuple[str, np.ndarray]] = []
    for name, points in frame_points:
        if merged and merged[-1][0] == name:
            merged[-1] = (name, np.vstack([merged[-1][1], points]))
        else:
            merged.append((name, np.asarray(points, dtype=float)))
    return merged


def dense_table_violation(
    program: ReproductionProgram, X: np.ndarray, M: np.ndarray | None = None
) -> float:
    """Deepest dip (m) of a clearance point below its bound on the dense trajectory of X.

    The dense trajectory is the PCHIP interpolation of the knots X (K, 4) rad on
    ``reference.time_s``. PCHIP keeps every joint between its two knot values
    within an interval, so an interval whose knots clear their bounds by more than
    ``lever * |x_k+1 - x_k|_1`` cannot dip and is skipped. ``M`` (K, N) m: the
    knot margins, when already known.
    """
    table = program.table
    if M is None:
        M = table.margins(program.kinematics, program.arm, X)
    time_s = program.reference.time_s
    t = program.knot_times
    step = table.lever_m * np.sum(np.abs(np.diff(X, axis=0)), axis=1)  # (K-1,)
    low = np.minimum(M[:-1].min(axis=1), M[1:].min(axis=1))
    worst = max(-float(np.min(M[1:])), 0.0)
    intervals = np.flatnonzero(low <= step)
    if len(intervals) == 0:
        return worst
    inside = (time_s > t[intervals, None]) & (time_s < t[intervals + 1, None])
    samples = time_s[inside.any(axis=0)]
    if len(samples) == 0:
        return worst
    Q = densify(t, X, samples)
    M_dense = table.margins(program.kinematics, program.arm, Q)
    return max(worst, -float(np.min(M_dense)))


# -- the program ----------------------------------------------------------------
@dataclass(frozen=True)
class DrakeProgram:
    """The ``MathematicalProgram`` of a reproduction (see the module docstring).

    Attributes
    ----------
    prog : MathematicalProgram
    q : array of Variable, shape (K, nq)
        URDF plant positions at the knots; decision-vector order is knot-major,
        i.e. ``prog.decision_variables()`` equals ``q.ravel()``.
    bindings : dict str -> list of Binding
        The program's bindings by term: ``joint``, ``hand``, ``dot``, ``smooth``,
        ``limits``, ``velocity``, ``table``, ``collision``.
    """

    prog: MathematicalProgram
    q: np.ndarray
    bindings: dict


@dataclass(frozen=True)
class ReproductionProgram:
    """A reproduction program and what its solvers need.

    The Drake ``MathematicalProgram`` itself (``prog``, ``q``, ``bindings``) is
    built on first use and kept: the Gauss-Newton and scipy solvers work on
    ``terms`` / ``ramps`` and the kinematics directly and never need it, and
    building its ~400 bindings costs ~20 ms at K = 50.

    Attributes
    ----------
    knot_times : array, shape (K,), seconds
    arm : str
        The moving arm.
    nq : int
        Plant positions (both arms).
    moving_index, idle_index : array of int, shape (4,)
        Indices of each arm's joints in the plant position vector.
    terms : LeastSquaresTerms
        The surrogate in residual form (same weights as the bound costs).
    ramps : RampTerms
        Eq. 4's terms at the knots (what the Gauss-Newton reweighting follows).
    lower, upper : array, shape (K, 4)
        Anatomical bounds of the moving arm per knot (knot 0 fixed at rest), rad.
    velocity_limit : float
        rad/s, per joint.
    rest_posture : array, shape (4,), radians
    kinematics, candidate, reference, alpha : the inputs
    table : TableClearance
        The moving arm's points kept above the table.
    collision : CollisionModel or None
    """

    knot_times: np.ndarray
    arm: str
    nq: int
    moving_index: np.ndarray
    idle_index: np.ndarray
    terms: LeastSquaresTerms
    ramps: RampTerms
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: float
    rest_posture: np.ndarray
    kinematics: ArmKinematics
    candidate: Candidate
    reference: ConditionReference
    alpha: np.ndarray
    table: TableClearance = field(repr=False)
    collision: CollisionModel | None = field(default=None, repr=False)
    cache: dict = field(default_factory=dict, repr=False, compare=False)
    """Objects built once per program on demand (the Drake program, the Gauss-Newton QP)."""

    @property
    def knots(self) -> int:
        return len(self.knot_times)

    @property
    def drake(self) -> DrakeProgram:
        """The Drake ``MathematicalProgram`` (built on first use)."""
        if "drake" not in self.cache:
            self.cache["drake"] = _drake_program(self)
        return self.cache["drake"]

    @property
    def prog(self) -> MathematicalProgram:
        return self.drake.prog

    @property
    def q(self) -> np.ndarray:
        return self.drake.q

    @property
    def bindings(self) -> dict:
        return self.drake.bindings

    def plant_positions(self, X: np.ndarray) -> np.ndarray:
        """Plant positions (K, nq) from the moving arm's anatomical knots X (K, 4) rad."""
        rest = np.asarray(self.rest_posture, dtype=float)
        Q = np.empty((len(X), self.nq))
        Q[:, self.moving_index] = anatomical_to_urdf(self.arm, X)
        Q[:, self.idle_index] = anatomical_to_urdf(_other(self.arm), rest)
        return Q

    def moving_angles(self, Q: np.ndarray) -> np.ndarray:
        """The moving arm's anatomical knots (K, 4) from plant positions (K, nq)."""
        return urdf_to_anatomical(self.arm, np.asarray(Q)[:, self.moving_index])


def _other(arm: str) -> str:
    return ARMS[1 - ARMS.index(arm)]


def _urdf_box(arm: str, lower: np.ndarray, upper: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a, b = anatomical_to_urdf(arm, lower), anatomical_to_urdf(arm, upper)
    return np.minimum(a, b), np.maximum(a, b)


def check_start(rest_posture: np.ndarray, limits: ArmLimits) -> np.ndarray:
    """The rest posture (4,) rad, or InputError when it lies outside the joint limits."""
    rest = np.asarray(rest_posture, dtype=float)
    if rest.shape != (4,) or not np.all(np.isfinite(rest)):
        raise InputError.at(None, "rest_posture", rest_posture, "4 finite angles in rad")
    outside = (rest < limits.lower - START_TOLERANCE) | (rest > limits.upper + START_TOLERANCE)
    if np.any(outside):
        i = int(np.argmax(outside))
        raise InputError.at(
            None,
            f"rest_posture[{i}]",
            float(rest[i]),
            f"an angle within the joint limits [{limits.lower[i]:.4f}, {limits.upper[i]:.4f}] rad"
            " (the start posture is infeasible)",
        )
    return rest


def _plant_and_context(program: ReproductionProgram) -> tuple[object, object]:
    if program.collision is not None:
        return program.collision.plant, program.collision.context
    plant = program.kinematics.plant
    return plant, plant.CreateDefaultContext()


def build_program(
    kinematics: ArmKinematics,
    candidate: Candidate,
    reference: ConditionReference,
    alpha: np.ndarray,
    rest_posture: np.ndarray,
    limits: ArmLimits,
    *,
    knots: int,
    velocity_limit: float = 5.0,
    with_collision: bool = True,
    with_table: bool = True,
) -> ReproductionProgram:
    """Build the reproduction program of one candidate (see the module docstring).

    Parameters
    ----------
    kinematics : ArmKinematics
    candidate : Candidate
        Gives the moving arm.
    reference : ConditionReference
    alpha : array, shape (4,)
        Goal preference of eq. 4.
    rest_posture : array, shape (4,)
        Anatomical start posture of both arms, radians.
    limits : ArmLimits
        The moving arm's anatomical joint limits, radians.
    knots : int
        K >= 3.
    velocity_limit : float
        Joint speed limit, rad/s (the URDF's 5 rad/s by default).
    with_collision : bool
        Add the minimum-distance constraint at every knot after the first.
    with_table : bool
        Keep the arm above the table (:class:`TableClearance`). Without it and
        without the collision constraint the program has the baseline's
        constraints only (joint limits, start, velocity): the like-for-like
        comparison of ``compare-solvers``.

    Raises
    ------
    InputError
        Too few knots, or a rest posture outside the limits (infeasible start).
    """
    if int(knots) < 3:
        raise InputError.at(None, "knots", knots, "at least 3 knots")
    if not velocity_limit > 0:
        raise InputError.at(None, "velocity_limit", velocity_limit, "a positive speed in rad/s")
    knots = int(knots)
    rest = check_start(rest_posture, limits)
    arm = candidate.arm
    terms = least_squares_terms(reference, alpha, knots)
    collision = collision_model(kinematics, candidate.arm) if with_collision else None
    plant = collision.plant if collision else kinematics.plant
    moving = np.array([plant.GetJointByName(f"{arm}_{s}").position_start() for s in _SUFFIXES])
    idle = np.array(
        [plant.GetJointByName(f"{_other(arm)}_{s}").position_start() for s in _SUFFIXES]
    )
    lower = np.tile(np.asarray(limits.lower, float), (knots, 1))
    upper = np.tile(np.asarray(limits.upper, float), (knots, 1))
    lower[0] = upper[0] = rest
    return ReproductionProgram(
        knot_times=terms.knot_times,
        arm=arm,
        nq=plant.num_positions(),
        moving_index=moving,
        idle_index=idle,
        terms=terms,
        ramps=ramp_terms(reference, alpha),
        lower=lower,
        upper=upper,
        velocity_limit=float(velocity_limit),
        rest_posture=rest,
        kinematics=kinematics,
        candidate=candidate,
        reference=reference,
        alpha=np.asarray(alpha, dtype=float),
        table=table_clearance(kinematics, arm) if with_table else no_table(kinematics, arm),
        collision=collision,
    )


def _drake_program(program: ReproductionProgram) -> DrakeProgram:
    """The MathematicalProgram of ``program``: costs and constraints bound knot by knot."""
    terms, arm, knots, nq = program.terms, program.arm, program.knots, program.nq
    moving, idle = program.moving_index, program.idle_index
    plant, context = _plant_and_context(program)
    hand_frame = plant.GetFrameByName(f"{arm}_hand")
    world = plant.world_frame()
    prog = MathematicalProgram()
    q = np.array([prog.NewContinuousVariables(nq, f"q{k}") for k in range(knots)])
    idle_urdf = anatomical_to_urdf(_other(arm), program.rest_posture)
    joint_target_urdf = anatomical_to_urdf(arm, terms.joint_target)
    bindings: dict[str, list] = {
        name: []
        for name in ("joint", "hand", "dot", "smooth", "limits", "velocity", "table", "collision")
    }
    table_points = [
        (plant.GetFrameByName(name), point, lower)
        for (name, point), lower in zip(
            _expand(program.table.frame_points), program.table.lower, strict=True
        )
    ]
    dt = np.diff(terms.knot_times)
    block = 2.0 * terms.smooth_weight * np.block([[np.eye(4), -np.eye(4)], [-np.eye(4), np.eye(4)]])
    for k in range(knots):
        lb, ub = np.empty(nq), np.empty(nq)
        lb[moving], ub[moving] = _urdf_box(arm, program.lower[k], program.upper[k])
        lb[idle] = ub[idle] = idle_urdf
        bindings["limits"].append(prog.AddBoundingBoxConstraint(lb, ub, q[k]))
        bindings["joint"].append(
            prog.AddQuadraticErrorCost(
                np.diag(terms.joint_weight), joint_target_urdf[k], q[k, moving]
            )
        )
        bindings["hand"].append(
            prog.AddCost(
                PositionCost(
                    plant,
                    world,
                    terms.hand_target[k],
                    hand_frame,
                    np.zeros(3),
                    np.diag(terms.hand_weight),
                    context,
                ),
                q[k],
            )
        )
        if k == 0:
            continue
        pair = np.concatenate([q[k - 1, moving], q[k, moving]])
        bindings["smooth"].append(prog.AddQuadraticCost(block, np.zeros(8), pair, is_convex=True))
        step = program.velocity_limit * dt[k - 1]
        bindings["velocity"].append(
            prog.AddLinearConstraint(
                np.hstack([-np.eye(4), np.eye(4)]), -step * np.ones(4), step * np.ones(4), pair
            )
        )
        for frame, point, lower in table_points:
            bindings["table"].append(
                prog.AddConstraint(
                    PositionConstraint(
                        plant,
                        world,
                        np.array([-TABLE_BOX_M, -TABLE_BOX_M, lower]),
                        np.full(3, TABLE_BOX_M),
                        frame,
                        point,
                        context,
                    ),
                    q[k],
                )
            )
        if program.collision is not None:
            bindings["collision"].append(prog.AddConstraint(program.collision.constraint, q[k]))
    for target, weight in zip(terms.dot_target, terms.dot_weight, strict=True):
        if np.any(weight > 0):
            bindings["dot"].append(
                prog.AddCost(
                    PositionCost(
                        plant, world, target, hand_frame, np.zeros(3), np.diag(weight), context
                    ),
                    q[-1],
                )
            )
    return DrakeProgram(prog=prog, q=q, bindings=bindings)


_SUFFIXES = ("shoulder_pitch", "shoulder_roll", "humeral_rotation", "elbow")


def _expand(frame_points: tuple) -> list[tuple[str, np.ndarray]]:
    """(frame name, point (3,)) per clearance point, in the order of ``TableClearance.lower``."""
    return [(name, point) for name, points in frame_points for point in np.asarray(points)]


# -- evaluation of a knot trajectory ----------------------------------------------
def hand_positions(kinematics: ArmKinematics, arm: str, Q: np.ndarray) -> np.ndarray:
    """Fingertip positions (T, 3) m at anatomical angles Q (T, 4) rad, all at once
    (the batched chain of the table-clearance points; equal to
    ``ArmKinematics.hand_positions``)."""
    points = _point_kinematics(kinematics, arm, _HAND_POINT[arm])
    return points.evaluate(np.asarray(Q, float), jacobian=False)[0][:, 0]


_HAND_POINT = {arm: ((f"{arm}_hand", np.zeros((1, 3))),) for arm in ARMS}
"""The fingertip as the frame points of :func:`hand_positions` (one object per arm: the
point-kinematics cache is keyed by it)."""


def hand_at_knots(program: ReproductionProgram, X: np.ndarray) -> np.ndarray:
    """Hand positions (K, 3) m at the moving arm's anatomical knots X (K, 4) rad."""
    return hand_positions(program.kinematics, program.arm, X)


def knots_from_dense(time_s: np.ndarray, Q: np.ndarray, knot_times: np.ndarray) -> np.ndarray:
    """A dense trajectory Q (T, 4) sampled at the knots (K, 4) by linear interpolation."""
    return np.column_stack([np.interp(knot_times, time_s, Q[:, i]) for i in range(Q.shape[1])])


def start_knots(program: ReproductionProgram, joint_angles: np.ndarray) -> np.ndarray:
    """A dense joint trajectory (T, 4) rad on ``reference.time_s`` at the program's knots
    (K, 4), inside the bounds: an initial guess."""
    return np.clip(
        knots_from_dense(program.reference.time_s, joint_angles, program.knot_times),
        program.lower,
        program.upper,
    )


def exact_cost(
    program: ReproductionProgram, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The dense trajectory of knots X (K, 4) rad and its exact eq. 4 cost.

    Returns
    -------
    joint_angles : array, shape (T, 4), radians, on ``reference.time_s``
    hand_path : array, shape (T, 3), metres
    goal_costs : array, shape (4,)
    J_tot : float
    """
    time_s = program.reference.time_s
    Q = densify(program.knot_times, X, time_s)
    H = hand_positions(program.kinematics, program.arm, Q)
    G = goal_costs(program.reference, program.arm, time_s, Q, H)
    return Q, H, G, total_cost(program.alpha, G)


def constraint_violations(program: ReproductionProgram, X: np.ndarray) -> dict[str, float]:
    """Largest violation of each constraint kind at knots X (K, 4) rad (0 = satisfied).

    Keys: ``limits`` and ``start`` (rad), ``velocity`` (rad/s), ``table`` (m below
    its bound, the deepest table-clearance point at the knots after the first),
    ``table_dense`` (the same on the dense trajectory, see
    :func:`dense_table_violation`), ``collision`` (penalty above 1; 0 without a
    collision model).
    """
    X = np.asarray(X, dtype=float)
    M = program.table.margins(program.kinematics, program.arm, X)
    speed = np.abs(np.diff(X, axis=0)) / np.diff(program.knot_times)[:, None]
    out = {
        "limits": float(max(np.max(program.lower - X), np.max(X - program.upper), 0.0)),
        "start": float(np.max(np.abs(X[0] - program.rest_posture))),
        "velocity": float(max(np.max(speed - program.velocity_limit), 0.0)),
        "table": float(max(-np.min(M[1:]), 0.0)),
        "table_dense": dense_table_violation(program, X, M),
        "collision": 0.0,
    }
    if program.collision is not None:
        Q = program.plant_positions(X)
        out["collision"] = float(max(max(program.collision.value(q) for q in Q[1:]) - 1.0, 0.0))
    return out
