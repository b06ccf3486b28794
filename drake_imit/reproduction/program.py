"""The reproduction of one candidate as a program: what every solver needs (build step).

The unknowns are the moving arm's anatomical knots X (K, 4) rad on a uniform time base
over ``reference.time_s[0] .. [-1]``; the first knot is the rest posture (fixed), the
idle arm stays at rest. ``build_program`` gathers what every solver needs
(:class:`ReproductionProgram`); :func:`~drake_imit.reproduction.drake_nlp.drake_program`
writes it as one ``MathematicalProgram`` for SNOPT, IPOPT and NLopt, and
:mod:`~drake_imit.reproduction.feasibility` says whether knots meet its constraints. The
terms themselves are written once, in :mod:`drake_imit.reproduction.evaluators`.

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
objective scaled to about 1 at the initial guess (``drake_nlp``; ``docs/solvers.md``,
"What made SNOPT and IPOPT fast").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from drake_imit.io.scenario import other_arm
from drake_imit.reproduction.candidates import Candidate
from drake_imit.reproduction.cost import goal_costs, total_cost
from drake_imit.reproduction.evaluators import CollisionRows, LeastSquaresTerms
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.reproduction.terms import EQ4_TERMS, GoalTerm, Smoothness
from drake_imit.robot.clearance import (
    CollisionModel,
    TableClearance,
    collision_model,
    hand_positions,
    no_table,
    table_clearance,
)
from drake_imit.robot.robot_model import ArmKinematics, ArmLimits
from drake_imit.util.errors import InputError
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
