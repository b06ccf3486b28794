"""The reproduction of one candidate as a program (build step), and as a Drake
``MathematicalProgram``.

The unknowns are the moving arm's anatomical knots X (K, 4) rad on a uniform time base
over ``reference.time_s[0] .. [-1]``; the first knot is the rest posture (fixed), the
idle arm stays at rest. ``build_program`` gathers what every solver needs
(:class:`ReproductionProgram`); :func:`drake_program` writes it as one
``MathematicalProgram`` for SNOPT, IPOPT and NLopt. The terms themselves are written
once, in :mod:`drake_imit.reproduction.evaluators`.

Objective (what SNOPT, IPOPT, NLopt and scipy minimise; the Gauss-Newton solver
minimises the exact cost through the same terms re-weighted, see ``gauss_newton``), a
least-squares stand-in for the alpha-weighted eq. 4 goal costs; with ``s_joint`` /
``s_pos`` the spans ``sigma_max - sigma_min`` of the reference's ramps (the slope of
f)::

    sum_k sum_i (a1 w1_i / N) (x_ki - ref_ki)^2 / s_joint^2 / K        joint term
  + sum_k sum_j (a2 w2_j / P) (p_kj - ref_kj)^2 / s_pos^2 / K          hand path
  + sum_o sum_j (a3 w3_oj / (O P)) (p_Kj - dot_oj - mu_oj)^2 / s_pos^2  hand-dot
  + SMOOTHNESS_WEIGHT (K - 1) sum_k |x_k+1 - x_k|^2                   smoothness

The squared error over the ramp span replaces the ramp of a mean absolute error
(smooth, least-squares form); the laterality term is constant per candidate and
left out. Each goal's terms are its class in :mod:`drake_imit.reproduction.terms`,
and the program is built from a sequence of them (``build_program(goals=...)``). The
smoothness term, ``SMOOTHNESS_WEIGHT (K-1) sum |dx|^2 ~
SMOOTHNESS_WEIGHT * int |dx/dtau|^2 dtau`` over normalised time tau in [0, 1],
does not change with K; its weight 1e-3 (per rad^2) is small next to the goal
terms (~0.1) and only removes knot-to-knot jitter the goal terms do not see.

Constraints: joint limits, start at rest, joint velocity limits (the first interval
starting from rest and the last one held: the motion ends at rest) and accelerations
(second differences of the knots), all linear (:func:`motion_rows`); the whole moving
arm above the table (every clearance point of ``clearance.TableClearance``) and no
collision with the torso or the other arm (Drake's
``MinimumDistanceLowerBoundConstraint``; the collisions within one arm are filtered
out), at every knot after the first.

The Drake program has one binding per term over all knots, its variables the free knots
preconditioned by the Cholesky factors of the Gauss-Newton Hessian's knot blocks and its
objective scaled to about 1 at the initial guess (``drake_program``; ``docs/solvers.md``,
"What made SNOPT and IPOPT fast").
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram

from drake_imit.io.scenario import other_arm
from drake_imit.reproduction.candidates import Candidate
from drake_imit.reproduction.cost import goal_costs, total_cost
from drake_imit.reproduction.evaluators import CollisionRows, LeastSquaresTerms, TableRows
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.reproduction.terms import EQ4_TERMS, GoalTerm, Smoothness
from drake_imit.robot.clearance import (
    TABLE_BOX_M,
    CollisionModel,
    TableClearance,
    collision_model,
    hand_positions,
    no_table,
    table_clearance,
)
from drake_imit.robot.robot_model import ArmKinematics, ArmLimits
from drake_imit.util.errors import InputError, SolveError
from drake_imit.util.pchip import densify

ACCELERATION_LIMIT = 4.0
"""Joint acceleration limit at the knots, rad/s^2: ``|q_k+1 - 2 q_k + q_k-1| <= A h^2``
(h the knot spacing), with the arm at rest before the start. The PCHIP curve through
knots that meet it accelerates by a few times A between them (the slopes it blends
differ by up to A h): 6 gave up to 25 rad/s^2 on the 10 ms export grid of the default
scenario, 4 keeps it under 20. The generalised demonstrations peak at 0.4-1.7 rad/s^2,
so the limit removes hooks, not the demonstrated motion."""

END_HOLD_INTERVALS = 1
"""Knot intervals at the end over which the moving arm is held still (velocity 0): every
reproduction ends at rest, as the demonstrations do, instead of a last-instant hook
toward the hand-dot term, which sees only the final hand position."""

SMOOTHNESS_WEIGHT = 1e-3
"""Weight of the knot-difference term, per rad^2 of normalised-time joint speed."""

START_TOLERANCE = 1e-9
"""Slack (rad) allowed when checking the rest posture against the joint limits."""


def least_squares_terms(
    reference: ConditionReference,
    alpha: np.ndarray,
    knots: int,
    goals: tuple[type[GoalTerm], ...] = EQ4_TERMS,
) -> LeastSquaresTerms:
    """The surrogate's knot models (module docstring) at ``knots`` knots: one per goal that
    varies within a candidate, with its entry of alpha (n_goals,)."""
    alpha = np.asarray(alpha, dtype=float)
    if alpha.shape != (len(goals),):
        names = ", ".join(goal.name for goal in goals)
        raise InputError.at(None, "alpha", alpha.tolist(), f"{len(goals)} numbers ({names})")
    t = np.linspace(reference.time_s[0], reference.time_s[-1], knots)
    models = tuple(
        goal.at_knots(reference, alpha[i], t) for i, goal in enumerate(goals) if goal.varies
    )
    return LeastSquaresTerms(
        knot_times=t, goals=models, smoothness=Smoothness(SMOOTHNESS_WEIGHT * (knots - 1))
    )


def knot_goal_cost(terms: LeastSquaresTerms, X: np.ndarray, P: np.ndarray) -> float:
    """Eq. 4 without the goals constant within a candidate (laterality), on the knots as
    samples (fixed time base): the sum of the knot models' ramp costs."""
    total = 0.0
    for goal in terms.goals:
        total = total + goal.ramp_cost(goal.errors(X, P))
    return float(total)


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
class ReproductionProgram:
    """A reproduction program and what its solvers need.

    The Drake ``MathematicalProgram`` itself (``prog``, ``q``, ``bindings``) is
    built on first use and kept: the Gauss-Newton and scipy solvers work on
    ``terms`` and the kinematics directly and never need it, and
    building its ~400 bindings costs ~20 ms at K = 50.

    Attributes
    ----------
    knot_times : array, shape (K,), seconds
    arm : str
        The moving arm.
    nq : int
        Plant positions (both arms).
    moving_index, idle_index : array of int, shape (n,)
        Indices of each arm's joints in the plant position vector.
    terms : LeastSquaresTerms
        The goals' knot models: the surrogate in residual form (same weights as the
        bound costs), and what the Gauss-Newton reweighting follows.
    goals : tuple of GoalTerm subclasses
        The goals of the cost, in the order of alpha (eq. 4's by default).
    lower, upper : array, shape (K, 4)
        Anatomical bounds of the moving arm per knot (knot 0 fixed at rest), rad.
    velocity_limit : float
        rad/s, per joint.
    velocity_steps : array, shape (K - 1,)
        Largest change of each joint over each knot interval, rad: ``velocity_limit *
        dt``, at most ``acceleration_limit * dt^2`` over the first interval (from rest)
        and 0 over the last ``END_HOLD_INTERVALS`` (the motion ends at rest).
    acceleration_step : float
        Largest ``|q_k+1 - 2 q_k + q_k-1|`` at the inner knots, rad (``inf``: none).
    rest_posture : array, shape (4,), radians
    kinematics, candidate, reference, alpha : the inputs
    table : TableClearance
        The moving arm's points kept above the table.
    end_reach : (array (3,), float) or None
        ``(target, radius)``: the final hand position within ``radius`` m of ``target``
        (the gesture check's closest reach; only the Gauss-Newton solvers take it).
    collision : CollisionModel or None
    """

    knot_times: np.ndarray
    arm: str
    nq: int
    moving_index: np.ndarray
    idle_index: np.ndarray
    terms: LeastSquaresTerms
    goals: tuple[type[GoalTerm], ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity_limit: float
    velocity_steps: np.ndarray
    acceleration_step: float
    rest_posture: np.ndarray
    kinematics: ArmKinematics
    candidate: Candidate
    reference: ConditionReference
    alpha: np.ndarray
    table: TableClearance = field(repr=False)
    collision: CollisionModel | None = field(default=None, repr=False)
    end_reach: tuple[np.ndarray, float] | None = None
    cache: dict = field(default_factory=dict, repr=False, compare=False)
    """Objects built once per program on demand (the Gauss-Newton step QP)."""

    @property
    def knots(self) -> int:
        return len(self.knot_times)

    def plant_positions(self, X: np.ndarray) -> np.ndarray:
        """Plant positions (K, nq) from the moving arm's anatomical knots X (K, 4) rad."""
        rest = np.asarray(self.rest_posture, dtype=float)
        Q = np.empty((len(X), self.nq))
        Q[:, self.moving_index] = self.kinematics.layout(self.arm).to_urdf(X)
        Q[:, self.idle_index] = self.kinematics.layout(other_arm(self.arm)).to_urdf(rest)
        return Q

    def moving_angles(self, Q: np.ndarray) -> np.ndarray:
        """The moving arm's anatomical knots (K, 4) from plant positions (K, nq)."""
        return self.kinematics.layout(self.arm).to_anatomical(np.asarray(Q)[:, self.moving_index])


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


def _checked_knots(knots: int, velocity_limit: float, acceleration_limit: float | None) -> int:
    """The knot count K as an int, refused below 3; the speed and acceleration limits
    refused unless positive."""
    if int(knots) < 3:
        raise InputError.at(None, "knots", knots, "at least 3 knots")
    if not velocity_limit > 0:
        raise InputError.at(None, "velocity_limit", velocity_limit, "a positive speed in rad/s")
    if acceleration_limit is not None and not acceleration_limit > 0:
        raise InputError.at(
            None, "acceleration_limit", acceleration_limit, "a positive rate in rad/s^2"
        )
    return int(knots)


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
    acceleration_limit: float | None = ACCELERATION_LIMIT,
    end_at_rest: bool = True,
    with_collision: bool = True,
    with_table: bool = True,
    end_reach: tuple[np.ndarray, float] | None = None,
    goals: tuple[type[GoalTerm], ...] = EQ4_TERMS,
) -> ReproductionProgram:
    """Build the reproduction program of one candidate (see the module docstring).

    Parameters
    ----------
    kinematics : ArmKinematics
    candidate : Candidate
        Gives the moving arm.
    reference : ConditionReference
    alpha : array, shape (n_goals,)
        Goal preference of eq. 4, one entry per goal.
    rest_posture : array, shape (4,)
        Anatomical start posture of both arms, radians.
    limits : ArmLimits
        The moving arm's anatomical joint limits, radians.
    knots : int
        K >= 3.
    velocity_limit : float
        Joint speed limit, rad/s (the URDF's 5 rad/s by default).
    acceleration_limit : float or None
        Joint acceleration limit at the knots, rad/s^2 (``ACCELERATION_LIMIT``); None:
        no acceleration constraint.
    end_at_rest : bool
        Hold the arm still over the last ``END_HOLD_INTERVALS`` knot intervals.
    with_collision : bool
        Add the minimum-distance constraint at every knot after the first.
    with_table : bool
        Keep the arm above the table (:class:`TableClearance`). Without it and
        without the collision constraint the program has the baseline's
        constraints only (joint limits, start, velocity; pass also
        ``acceleration_limit=None, end_at_rest=False``): the like-for-like
        comparison of ``compare-solvers``.
    end_reach : (array (3,), float), optional
        ``(target, radius)``: end the motion with the hand within ``radius`` m of
        ``target`` (m, in W).
    goals : tuple of GoalTerm subclasses
        The goals of the cost (:data:`terms.EQ4_TERMS`: eq. 4's four).

    Raises
    ------
    InputError
        Too few knots, or a rest posture outside the limits (infeasible start).
    """
    knots = _checked_knots(knots, velocity_limit, acceleration_limit)
    rest = check_start(rest_posture, limits)
    arm = candidate.arm
    terms = least_squares_terms(reference, alpha, knots, goals)
    collision = collision_model(kinematics, candidate.arm) if with_collision else None
    plant = collision.plant if collision else kinematics.plant
    moving, idle = (
        np.array([plant.GetJointByName(j).position_start() for j in kinematics.layout(a).joints])
        for a in (arm, other_arm(arm))
    )
    lower = np.tile(np.asarray(limits.lower, float), (knots, 1))
    upper = np.tile(np.asarray(limits.upper, float), (knots, 1))
    lower[0] = upper[0] = rest
    steps, acceleration_step = motion_steps(
        terms.knot_times, velocity_limit, acceleration_limit, end_at_rest
    )
    return ReproductionProgram(
        knot_times=terms.knot_times,
        arm=arm,
        nq=plant.num_positions(),
        moving_index=moving,
        idle_index=idle,
        terms=terms,
        goals=tuple(goals),
        lower=lower,
        upper=upper,
        velocity_limit=float(velocity_limit),
        velocity_steps=steps,
        acceleration_step=acceleration_step,
        rest_posture=rest,
        kinematics=kinematics,
        candidate=candidate,
        reference=reference,
        alpha=np.asarray(alpha, dtype=float),
        table=table_clearance(kinematics, arm) if with_table else no_table(kinematics, arm),
        collision=collision,
        end_reach=None
        if end_reach is None
        else (np.asarray(end_reach[0], dtype=float), float(end_reach[1])),
    )


def motion_steps(
    knot_times: np.ndarray,
    velocity_limit: float,
    acceleration_limit: float | None,
    end_at_rest: bool,
) -> tuple[np.ndarray, float]:
    """The per-interval joint steps (K - 1,) rad and the second-difference bound (rad) of
    ``ReproductionProgram.velocity_steps`` / ``acceleration_step`` (uniform knots)."""
    dt = np.diff(np.asarray(knot_times, dtype=float))
    steps = float(velocity_limit) * dt
    acceleration_step = math.inf
    if acceleration_limit is not None:
        h = float(np.mean(dt))
        acceleration_step = float(acceleration_limit) * h**2
        steps[0] = min(steps[0], acceleration_step)  # from rest: q_-1 = q_0
    if end_at_rest:
        steps[len(steps) - min(END_HOLD_INTERVALS, len(steps) - 1) :] = 0.0
    return steps, acceleration_step


def motion_rows(program: ReproductionProgram) -> tuple[scipy.sparse.csr_matrix, np.ndarray]:
    """The linear motion constraints as ``|D x| <= bound`` over x = X.ravel() (4K,),
    knot-major: the velocity rows ``x_k+1 - x_k`` (4 (K - 1), bound ``velocity_steps``)
    and, with an acceleration limit, the second differences at the inner knots
    (4 (K - 2), bound ``acceleration_step``). Every solver's form is built from these."""
    K = program.knots
    n = 4 * (K - 1)
    i = np.arange(n)
    rows, cols, vals = [i, i], [i + 4, i], [np.ones(n), -np.ones(n)]
    bound = [np.repeat(program.velocity_steps, 4)]
    if math.isfinite(program.acceleration_step) and K >= 3:
        m = 4 * (K - 2)
        a = np.arange(m)
        rows += [n + a, n + a, n + a]
        cols += [a + 8, a + 4, a]
        vals += [np.ones(m), -2.0 * np.ones(m), np.ones(m)]
        bound.append(np.full(m, program.acceleration_step))
    bound = np.concatenate(bound)
    D = scipy.sparse.csr_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(len(bound), 4 * K),
    )
    return D, bound


def preconditioner(program: ReproductionProgram, X: np.ndarray, kind: str) -> np.ndarray:
    """Per-knot maps S_k (K - 1, 4, 4) of the free knots, x_k = S_k z_k, that make the
    scaled objective's Gauss-Newton Hessian at knots X (K, 4) about the identity in z.

    ``kind``: ``"cholesky"`` (S_k the inverse of the Cholesky factor of knot k's 4x4
    block: each knot's block becomes the identity), ``"diagonal"`` (one over the square
    root of the block's diagonal: the bounds stay a box) or ``"none"`` (S_k = I).
    """
    K = program.knots
    if kind == "none":
        return np.broadcast_to(np.eye(4), (K - 1, 4, 4)).copy()
    B = hessian_blocks(program, X)
    idx = np.arange(4)
    B[:, idx, idx] += 1e-9 * np.trace(B, axis1=1, axis2=2)[:, None] + 1e-12
    B /= max(program.terms.value(X, hand_at_knots(program, X)), 1e-12)  # the scaled objective
    if kind == "diagonal":
        return np.stack([np.diag(1.0 / np.sqrt(np.diag(b))) for b in B])
    if kind != "cholesky":
        raise SolveError(f"unknown preconditioner {kind!r}", solver="drake", status=kind)
    L = np.linalg.cholesky(B)  # B = L L', z = L' x
    return np.linalg.inv(np.swapaxes(L, 1, 2))


def hessian_blocks(program: ReproductionProgram, X: np.ndarray) -> np.ndarray:
    """The knot blocks (K - 1, 4, 4) on the diagonal of the objective's Gauss-Newton Hessian
    over the free knots at knots X (K, 4) rad: twice the goal terms' block plus the
    smoothness of the knot's one or two intervals."""
    P, J, _, _ = program.table.evaluate(program.kinematics, program.arm, X)
    H, _ = program.terms.gauss_newton(X, P, J)
    neighbours = np.full(program.knots - 1, 2.0)
    neighbours[-1] = 1.0
    idx = np.arange(4)
    B = H[1:].copy()
    B[:, idx, idx] += program.terms.smooth_weight * neighbours[:, None]
    return 2.0 * B


def gauss_newton_hessian(program: ReproductionProgram, X: np.ndarray) -> np.ndarray:
    """The objective's Gauss-Newton Hessian (4 (K - 1), 4 (K - 1)) over the free knots at
    knots X (K, 4) rad: :func:`hessian_blocks` and the smoothness coupling between knots."""
    n = 4 * (program.knots - 1)
    B = scipy.sparse.block_diag(list(hessian_blocks(program, X))).toarray()
    coupling = np.eye(n, k=4) + np.eye(n, k=-4)
    return B - 2.0 * program.terms.smooth_weight * coupling.reshape(n, n)


def hessian_conditioning(program: ReproductionProgram, X: np.ndarray) -> dict[str, float]:
    """Condition numbers of the Gauss-Newton Hessian at knots X, in the knots (``raw``) and
    in the Drake program's preconditioned variables (``preconditioned``)."""
    B = gauss_newton_hessian(program, X)
    S = scipy.sparse.block_diag(list(preconditioner(program, X, "cholesky"))).toarray()

    def condition(matrix: np.ndarray) -> float:
        eig = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
        return float(eig[-1] / eig[0]) if eig[0] > 0 else math.inf

    return {"raw": condition(B), "preconditioned": condition(S.T @ B @ S)}


@dataclass(frozen=True)
class DrakeProgram:
    """The ``MathematicalProgram`` of a reproduction for Drake's NLP solvers.

    Its decision variables z (4 (K - 1),) are the free knots (the first knot is the
    fixed start) in preconditioned coordinates, ``x_k = S_k z_k``; its objective is the
    least-squares terms (:class:`evaluators.LeastSquaresTerms`) times ``scale``. Each
    term is one binding over all knots (see :func:`drake_program`).

    Attributes
    ----------
    prog : MathematicalProgram
    z : array of Variable, shape (4 (K - 1),)
    S : array, shape (K - 1, 4, 4)
        The preconditioner.
    scale : float
        The objective's scale (1 / its value at the initial guess).
    bindings : dict str -> Binding
        One cost per term, by its name (``joint_angles``, ``hand_path``, ``hand_dot``,
        ``smoothness`` for eq. 4's goals), and ``limits``, ``motion``, ``table``,
        ``collision``, ``end_reach`` (those the program has).
    """

    prog: MathematicalProgram
    z: np.ndarray
    S: np.ndarray
    scale: float
    bindings: dict
    evaluations: list = field(default_factory=lambda: [0])
    """Evaluations of the cost with its gradient so far (one counter, in a list)."""

    def knots(self, rest_posture: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The anatomical knots (K, 4) rad of a value of z, from the fixed first knot."""
        free = np.einsum("kij,kj->ki", self.S, np.asarray(z, dtype=float).reshape(-1, 4))
        return np.vstack([rest_posture, free])

    def guess(self, X: np.ndarray) -> np.ndarray:
        """The value of z (4 (K - 1),) of knots X (K, 4) rad."""
        return np.linalg.solve(self.S, np.asarray(X, dtype=float)[1:, :, None])[..., 0].ravel()


def _with_gradient(function: Callable[..., tuple[np.ndarray, np.ndarray | None]]) -> Callable:
    """A Drake evaluator from ``function(z, gradient) -> (values (m,), jacobian (m, n) or
    None)``: floats in, values out; AutoDiffXd in, AutoDiffXd out, the chain rule applied
    (skipped when z's derivatives are the identity, as the NLP solvers pass them)."""

    def evaluate(z: np.ndarray) -> np.ndarray:
        if z.dtype != object:
            return function(z, False)[0]
        values, jacobian = function(ExtractValue(z).ravel(), True)
        dz = ExtractGradient(z)
        if not _is_identity(dz):
            jacobian = jacobian @ dz
        return InitializeAutoDiff(values, jacobian).ravel()

    return evaluate


def _is_identity(matrix: np.ndarray) -> bool:
    n = matrix.shape[0]
    return (
        matrix.shape == (n, n)
        and bool(np.all(matrix.diagonal() == 1.0))
        and np.count_nonzero(matrix) == n
    )


def _scalar(function: Callable) -> Callable:
    """A scalar Drake cost from a one-row :func:`_with_gradient` evaluator."""

    def evaluate(z: np.ndarray):
        return function(z)[0]

    return evaluate


def _knot_block_jacobian(blocks: np.ndarray) -> np.ndarray:
    """The dense Jacobian (n * m, 4 n) of rows that depend on their own knot only, from
    their blocks (n, m, 4), knot-major."""
    n, m = blocks.shape[:2]
    jac = np.zeros((n, m, n, 4))
    jac[np.arange(n), :, np.arange(n), :] = blocks
    return jac.reshape(n * m, 4 * n)


def _knot_pattern(knots: int, per_knot: int) -> list[tuple[int, int]]:
    """The gradient sparsity of :func:`_knot_block_jacobian`: row r depends on the four
    variables of knot ``r // per_knot``."""
    return [(r, 4 * (r // per_knot) + j) for r in range(knots * per_knot) for j in range(4)]


class _FreeKnots:
    """The Drake program's variables z as knots (``x_k = S_k z_k`` after the fixed start),
    with the kinematics of the last z kept (the cost and the table rows are evaluated at
    the same z, one after the other)."""

    def __init__(self, program: ReproductionProgram, S: np.ndarray) -> None:
        self.program, self.S = program, S
        self.S_sparse = scipy.sparse.block_diag(list(S), format="csr")
        self.last: dict = {}

    def knots(self, zv: np.ndarray) -> np.ndarray:
        free = (self.S_sparse @ zv).reshape(-1, 4)
        return np.vstack([self.program.rest_posture, free])

    def hand(self, zv: np.ndarray) -> np.ndarray:
        """The hand positions (K, 3) at the knots of z (kept for the next term's cost)."""
        key = zv.tobytes()
        if self.last.get("hand_key") != key:
            self.last.update(hand_key=key, hand=hand_at_knots(self.program, self.knots(zv)))
        return self.last["hand"]

    def kinematics(self, zv: np.ndarray) -> tuple[np.ndarray, ...]:
        """Knots X (K, 4) and ``TableClearance.evaluate`` at them: P, J, M, JM."""
        key = zv.tobytes()
        if self.last.get("key") != key:
            X, program = self.knots(zv), self.program
            value = (X, *program.table.evaluate(program.kinematics, program.arm, X))
            self.last.update(key=key, value=value)
        return self.last["value"]


def drake_program(
    program: ReproductionProgram, X0: np.ndarray, *, precondition: str = "cholesky"
) -> DrakeProgram:
    """The reproduction as a ``MathematicalProgram``, preconditioned at knots X0 (K, 4) rad.

    One cost per term (each goal's knot model and the smoothness, with their analytic
    gradients, named after the term: ``bindings[term.name]``), the joint limits (a
    bounding box in z, or linear rows when the preconditioner mixes the joints), the
    motion rows (one sparse linear constraint), the table rows and the collision rows
    (one constraint each over all knots, with its gradient sparsity pattern), and the end
    reach. Every term comes from :mod:`drake_imit.reproduction.evaluators`.
    """
    X0 = np.clip(np.asarray(X0, dtype=float), program.lower, program.upper)
    S = preconditioner(program, X0, precondition)
    scale = 1.0 / max(program.terms.value(X0, hand_at_knots(program, X0)), 1e-12)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(4 * (program.knots - 1), "z")
    free = _FreeKnots(program, S)
    evaluations = [0]
    bindings = _add_costs(prog, z, free, scale, evaluations)
    bindings.update(_add_linear_rows(prog, z, free, precondition == "cholesky"))
    if program.table.lower.min() > -TABLE_BOX_M:  # a table to stay above
        bindings["table"] = _add_table_rows(prog, z, free)
    if program.collision is not None:
        bindings["collision"] = _add_collision_rows(prog, z, free)
    if program.end_reach is not None:
        bindings["end_reach"] = _add_end_reach(prog, z, free)
    return DrakeProgram(prog, z, S, scale, bindings, evaluations)


def _add_costs(prog, z, free: _FreeKnots, scale: float, evaluations: list) -> dict:
    """One cost per goal term and one for the smoothness, each times ``scale`` with its
    analytic gradient and named after its term (``set_description``); the gradient
    evaluations of the objective are counted once per point."""
    program = free.program
    bindings = {}
    for goal in program.terms.goals:
        bindings[goal.name] = _add_term_cost(prog, z, free, scale, goal, None)
    smoothness = program.terms.smoothness
    bindings[smoothness.name] = _add_term_cost(prog, z, free, scale, smoothness, evaluations)
    return bindings


def _add_term_cost(prog, z, free: _FreeKnots, scale: float, term, evaluations) -> object:
    """The cost of one term (a goal's knot model or the smoothness) times ``scale``."""
    is_goal = not isinstance(term, Smoothness)

    def cost(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if not gradient:
            X = free.knots(zv)
            value = term.value(X, free.hand(zv)) if is_goal else term.value(X)
            return np.array([scale * value]), None
        if evaluations is not None:
            evaluations[0] += 1
        X, P, J, _, _ = free.kinematics(zv)
        g = np.zeros(X.shape)
        if is_goal:
            term.add_normal_equations(np.zeros((*X.shape, X.shape[1])), g, X, P, J)
        else:
            term.add_gradient(g, X)
        value = term.value(X, P) if is_goal else term.value(X)
        return np.array([scale * value]), 2.0 * scale * (free.S_sparse.T @ g[1:].ravel())[None]

    binding = prog.AddCost(_scalar(_with_gradient(cost)), z)
    binding.evaluator().set_description(term.name)
    return binding


def _add_linear_rows(prog, z, free: _FreeKnots, mixed: bool) -> dict:
    """The joint limits (linear rows when S mixes the joints, else a box) and the motion
    rows of :func:`motion_rows`, in z."""
    program, S = free.program, free.S
    lower, upper = program.lower[1:].ravel(), program.upper[1:].ravel()
    if mixed:
        limits = prog.AddLinearConstraint(free.S_sparse.tocsc(), lower, upper, z)
    else:
        s = np.einsum("kii->ki", S).ravel()
        limits = prog.AddBoundingBoxConstraint(lower / s, upper / s, z)
    D, bound = motion_rows(program)
    D = D.tocsc()
    fixed = D[:, :4] @ program.rest_posture
    A = (D[:, 4:] @ free.S_sparse).tocsc()
    return {
        "limits": limits,
        "motion": prog.AddLinearConstraint(A, -bound - fixed, bound - fixed, z),
    }


def _add_table_rows(prog, z, free: _FreeKnots) -> object:
    """Each clearance shape's lowest point above its bound, at every knot after the first."""
    program, S, K = free.program, free.S, free.program.knots
    rows = TableRows(program.kinematics, program.arm, program.table)
    m = rows.per_knot

    def table_rows(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if not gradient:
            return rows.values(free.knots(zv)).ravel(), None
        _, _, _, M, JM = free.kinematics(zv)
        values, jacobians = rows.lowest(M[1:], JM[1:])
        return values.ravel(), _knot_block_jacobian(np.einsum("ksi,kij->ksj", jacobians, S))

    n_rows = m * (K - 1)
    binding = prog.AddConstraint(
        _with_gradient(table_rows), np.zeros(n_rows), np.full(n_rows, np.inf), z
    )
    binding.evaluator().SetGradientSparsityPattern(_knot_pattern(K - 1, m))
    return binding


def collision_rows(program: ReproductionProgram) -> CollisionRows:
    """The program's minimum-distance rows in the moving arm's angles (it has a collision
    model)."""
    layout = program.kinematics.layout(program.arm)
    return CollisionRows(
        program.collision,
        program.plant_positions,
        program.moving_index[list(layout.driven)],
        np.asarray(layout.signs, dtype=float),
    )


def _add_collision_rows(prog, z, free: _FreeKnots) -> object:
    """The minimum-distance penalty <= 1 at every knot after the first."""
    program, S, K = free.program, free.S, free.program.knots
    collision = collision_rows(program)

    def penalties(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if not gradient:
            return collision.values(free.knots(zv)), None
        values, gradients = collision.values_and_jacobians(free.knots(zv))
        return values, _knot_block_jacobian(np.einsum("ki,kij->kj", gradients, S)[:, None])

    binding = prog.AddConstraint(
        _with_gradient(penalties), np.full(K - 1, -np.inf), np.ones(K - 1), z
    )
    binding.evaluator().SetGradientSparsityPattern(_knot_pattern(K - 1, 1))
    return binding


def _add_end_reach(prog, z, free: _FreeKnots) -> object:
    """The final hand within the end reach's radius: ``|p_K - target|^2 <= radius^2``."""
    program, S, n = free.program, free.S, len(z)
    target, radius = program.end_reach

    def end_reach(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray]:
        X = free.knots(zv)
        p, J = program.kinematics.hand_position_and_jacobian(program.arm, X[-1])
        jac = np.zeros((1, n))
        jac[0, -4:] = 2.0 * (p - target) @ J @ S[-1]
        return np.array([(p - target) @ (p - target)]), jac

    binding = prog.AddConstraint(_with_gradient(end_reach), [-np.inf], [radius**2], z)
    binding.evaluator().SetGradientSparsityPattern([(0, n - 4 + j) for j in range(4)])
    return binding


# -- evaluation of a knot trajectory ----------------------------------------------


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
    goal_costs : array, shape (n_goals,)
    J_tot : float
    """
    time_s = program.reference.time_s
    Q = densify(program.knot_times, X, time_s)
    H = hand_positions(program.kinematics, program.arm, Q)
    G = goal_costs(program.reference, program.arm, time_s, Q, H, goals=program.goals)
    return Q, H, G, total_cost(program.alpha, G)


def constraint_violations(program: ReproductionProgram, X: np.ndarray) -> dict[str, float]:
    """Largest violation of each constraint kind at knots X (K, 4) rad (0 = satisfied).

    Keys: ``limits`` and ``start`` (rad), ``velocity`` (rad/s; over a held interval any
    motion), ``acceleration`` (rad/s^2, the knots' second differences), ``table`` (m below
    its bound, the deepest table-clearance point at the knots after the first),
    ``table_dense`` (the same on the dense trajectory, see
    :func:`dense_table_violation`), ``collision`` (penalty above 1; 0 without a
    collision model), and, when the program has an end reach, ``end_reach`` (m beyond
    its radius).
    """
    X = np.asarray(X, dtype=float)
    M = program.table.margins(program.kinematics, program.arm, X)
    dt = np.diff(program.knot_times)
    excess = np.abs(np.diff(X, axis=0)) - program.velocity_steps[:, None]
    second = np.abs(np.diff(X, n=2, axis=0)) - program.acceleration_step
    out = {
        "limits": float(max(np.max(program.lower - X), np.max(X - program.upper), 0.0)),
        "start": float(np.max(np.abs(X[0] - program.rest_posture))),
        "velocity": float(max(np.max(excess / dt[:, None]), 0.0)),
        "acceleration": float(max(np.max(second, initial=0.0) / np.mean(dt) ** 2, 0.0)),
        "table": float(max(-np.min(M[1:]), 0.0)),
        "table_dense": dense_table_violation(program, X, M),
        "collision": 0.0,
    }
    if program.end_reach is not None:
        target, radius = program.end_reach
        end = hand_positions(program.kinematics, program.arm, X[-1:])[0]
        out["end_reach"] = max(float(np.linalg.norm(end - target)) - radius, 0.0)
    if program.collision is not None:
        Q = program.plant_positions(X)
        out["collision"] = float(max(max(program.collision.value(q) for q in Q[1:]) - 1.0, 0.0))
    return out


# -- feasibility ----------------------------------------------------------------
FEASIBILITY_TOLERANCE = {
    "limits": 1e-6,
    "start": 1e-9,
    "velocity": 1e-4,
    "acceleration": 0.05,
    "table": 1e-5,
    "table_dense": 1e-3,
    "collision": 1e-3,
    "end_reach": 1e-4,
}
"""Largest violation of each constraint kind (units of ``constraint_violations``) accepted."""


def is_feasible(violations: dict[str, float]) -> bool:
    """Every violation of :func:`constraint_violations` within ``FEASIBILITY_TOLERANCE``."""
    return all(violations[key] <= FEASIBILITY_TOLERANCE[key] for key in violations)


# -- what a solver returns ------------------------------------------------------
@dataclass(frozen=True)
class RawSolution:
    """What a solver function returns: knots (K, 4) rad, success, status, iterations (the
    Gauss-Newton steps, or scipy's Jacobian evaluations), evaluations of the objective
    with its gradient (the NLP solvers', counted in the Drake program's cost), and whether
    the wall-clock safety net stopped it (``time_capped``: the answer then depends on the
    machine's speed, and the run says so)."""

    knots: np.ndarray
    success: bool
    status: str
    iterations: int | None
    evaluations: int | None = None
    time_capped: bool = False
