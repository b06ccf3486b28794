"""Solving a reproduction program: one interface over five solvers, with fallback.

``solve_program(program, name, initial_guess)`` runs one solver and returns a
:class:`ProgramResult` scored by the exact eq. 4 cost; ``reproduce`` tries the
scenario's solvers in order until one succeeds and never returns something
worse (exact J_tot) than the warm start.

Solvers (``scenario.SOLVER_NAMES``):

- ``"gauss_newton"``: a Gauss-Newton SQP on the *exact* eq. 4 cost, the one the
  result is scored by (the dense trajectory, Viterbi-aligned; the constant
  laterality term left out) plus the smoothness term. Each iteration builds a
  least-squares model of it (:class:`Objective`): the Viterbi alignment of the
  current knots gives the model times at which the reference is the target
  (held fixed within the step), and the squared errors are re-weighted (IRLS for
  a mean absolute error, ``program.irls_weights``: weight
  ``c / (2 span K max(|e|, sigma_min/4))`` in a ramp's linear region, 5 % of it
  in the dead zone or saturation); a step is kept only if the exact merit falls.
  An infeasible warm start (the baseline ignores the table and collisions) is
  first made feasible: while infeasible a step is kept when it lowers the
  violation (up to ``RESTORATION_ITERATIONS`` extra iterations). Where the
  dense (interpolated) trajectory dips into the table between feasible knots,
  the bounds of those knots are raised by the dip and the run goes on
  (``DENSE_REPAIRS`` rounds). A run that ends feasible is a success, also at its
  iteration cap (``MAX_ITERATIONS_EXACT``) or when it stalls (a feasible start
  that no step improves on is its own answer): fallbacks are for real failures.
  A trial step that ends only a little outside the constraints (the curvature of
  the table heights and the collision penalty) is first projected back onto the
  constraints linearised at it (a second-order correction,
  :meth:`GaussNewtonQP.project`) and then judged; without it a run on a
  candidate with many active rows crept along them under heavy damping. Given
  further starts (``reproduce``'s ``other_starts``: the experiment passes the
  baseline's gamma = 0 roll-out, ``baseline.other_starts``), each start is first
  restored to feasibility alone and the run goes on from the one with the lowest
  merit there, with that restoration's damping: the ramps of eq. 4 saturate, so
  a start whose posture the IK carried into the table can end in a worse basin
  (on the default scenario one candidate ended at 0.17 from the baseline and
  0.09 from gamma = 0). ``"fixed_time"`` (an
  :class:`Objective`, not a listed solver) is the same on the knots' fixed time
  base. ``"gauss_newton_surrogate"`` is the same SQP on the least-squares
  surrogate (for comparing solvers on one objective); it stops when the
  relative decrease, or the decrease its model predicts, falls below the
  tolerance.

  Each iteration solves ``min |r + J dx|^2 + mu |dx|^2`` subject to the
  linearised constraints (limits, velocity limits, table clearance of the whole
  arm (``program.TableClearance``), minimum distance, start fixed). The model is
  block-tridiagonal in the knots, so the step QP is solved exactly by an
  active-set method on the banded normal equations
  (:meth:`GaussNewtonQP.active_set_step`: one banded Cholesky factorisation, the
  working set carried over from the previous step); Drake's OSQP (polished), on
  one ``MathematicalProgram`` built once and updated in place, solves a step the
  active set does not settle. Levenberg damping mu is relative to the model's
  mean diagonal. The minimum-distance constraint is only linearised at knots
  that can be near contact: a knot whose last evaluation found every pair farther
  than ``NEAR_CONTACT_M`` is skipped until a corner of the arm's collision boxes
  has moved farther than that margin (``program.arm_corners``: no point of a box
  moves farther than its farthest corner); its linearised row aims
  ``COLLISION_MARGIN`` inside the bound. The kinematics of all knots come at
  once from ``program.hand_positions`` and the batched chain of
  ``program.TableClearance``.
- ``"snopt"``, ``"ipopt"``, ``"nlopt"`` (SLSQP): the built program itself.
- ``"scipy"``: ``scipy.optimize.least_squares`` (dogbox, sparse analytic
  Jacobian) on the same residuals, an outside reference. It handles bounds only
  (limits, start); velocity, table and collision constraints are checked after
  the fact and a violation is reported as a failure.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg
import scipy.optimize
import scipy.sparse
from pydrake.solvers import (
    IpoptSolver,
    MathematicalProgram,
    NloptSolver,
    OsqpSolver,
    SnoptSolver,
    SolverOptions,
)
from scipy.linalg.lapack import dgesv as gesv

from drake_imit.baseline import ArmLimits, BaselineResult
from drake_imit.candidates import Candidate
from drake_imit.cost import ConditionReference, goal_costs, total_cost
from drake_imit.errors import SolveError
from drake_imit.program import (
    KnotErrors,
    ReproductionProgram,
    arm_corners,
    build_program,
    constraint_violations,
    corner_positions,
    dense_table_violation,
    densify,
    exact_cost,
    hand_at_knots,
    hand_positions,
    irls_weights,
    knot_errors,
    knot_goal_cost,
    knots_from_dense,
    pair_penalty,
    start_knots,
    surrogate_value,
)
from drake_imit.robot_model import anatomical_to_urdf
from drake_imit.scenario import SOLVER_NAMES, SolverSettings

FEASIBILITY_TOLERANCE = {
    "limits": 1e-6,
    "start": 1e-9,
    "velocity": 1e-4,
    "table": 1e-5,
    "table_dense": 1e-3,
    "collision": 1e-3,
}
"""Largest violation of each constraint kind (units of ``constraint_violations``) accepted."""

TABLE_WINDOW_M = 0.05
"""The Gauss-Newton step linearises a table-clearance point only where it is within this
height (m) of its bound."""

MAX_ITERATIONS = 100
"""Cap on Gauss-Newton iterations on the surrogate."""

MAX_ITERATIONS_EXACT = 6
"""Cap on Gauss-Newton iterations on the exact cost (a run that reaches it is usable). On the
default scenario, with two starts, 5, 6, 7 and 8 end at mean J/baseline 0.824, 0.817,
0.812 and 0.812, each iteration costing about a tenth of the solver time; from the
baseline alone, 8 end at 0.910."""

EXACT_TOLERANCE = 1e-4
"""Smallest relative decrease of the exact-cost merit that continues a run."""

IRLS_OFF_SLOPE = 0.05
"""Weight of a term in its ramp's dead zone or saturation, relative to the linear region."""

IRLS_FLOOR_FRACTION = 0.25
"""Errors below this fraction of sigma_min get the weight of that error (IRLS delta)."""

DENSE_REPAIRS = 2
"""Rounds of tightening the knot bounds where the dense trajectory dips into the table."""

DENSE_REPAIR_ITERATIONS = 4
"""Gauss-Newton iterations granted to each round of tightening."""

DENSE_REPAIR_MARGIN_M = 5e-4
"""Extra height (m) given at the knots of an interval that dipped, beyond the dip itself."""

RESTORATION_ITERATIONS = 10
"""Extra Gauss-Newton iterations allowed while an infeasible warm start is made feasible."""

TABLE_ROWS = 6
"""Table-clearance rows per knot in the step QP: the lowest points (relative to their
bounds) within ``TABLE_WINDOW_M``; a small fixed number keeps the QP small."""

NEAR_CONTACT_M = 0.010
"""A knot's minimum-distance constraint is linearised while some pair is nearer than this
(m; 4 mm from the bound); a farther knot is skipped until it can have come this near
(its arm moved farther than its clearance beyond it)."""

NEAR_PENALTY = pair_penalty(NEAR_CONTACT_M)
"""The penalty of one pair at ``NEAR_CONTACT_M`` (0.31): a linearised knot whose penalty
is lower may have moved away, and the distance query decides."""

REUSE_LINEARISATION_M = 1e-6
"""A knot whose arm moved less than this (m: the farthest box corner, or the bound
``reach * |dq|_1``) keeps its collision linearisation, i.e. only an unmoved knot does."""

TIME_CAP_SLACK_S = 0.25
"""A solver that returns this much (s) after its time cap has its overrun noted in its
status (it is still used: the cap is the solver's own option)."""

CORRECTION_VIOLATION = 1.0
"""A trial step whose linearised violation (``_linearised_violation``: cm below the table,
or penalty above 1) is at most this is projected back before it is judged."""

COLLISION_MARGIN = 0.01
"""The linearised minimum-distance row aims this far (in penalty units) inside the bound,
so that the curvature of the penalty does not leave accepted steps just outside it."""

ACTIVE_SET_ITERATIONS = 150
"""Working-set changes allowed in one step QP before Drake's OSQP solves it instead (on the
default scenario some steps need 60-70; only linearly dependent rows then reach OSQP)."""

ACTIVE_SET_ADDS = 8
"""Violated rows that enter the working set per round, the most violated first. Letting
every violated row in made most of them leave again, one per round (default scenario:
6514 entered and 5356 left over 375 step QPs; with 8 entering at a time, and the
previous step's rows that pull the wrong way dropped all at once rather than one by
one, the active set's rounds fell from 5706 to 1793 and its time by a third). Dropping
several rows at once after that cycles."""

ACTIVE_SET_MAX_ROWS = 120
"""Largest working set of the active-set step; past it (a cold start far from the
optimum can bind hundreds of limits) Drake's OSQP solves the step instead."""

ACTIVE_SET_TOLERANCE = 1e-10
"""Constraint violation (rad or m) and negative multiplier tolerated at an active-set solution."""

MU_MIN, MU_MAX = 1e-6, 1e4
"""Levenberg damping relative to the mean diagonal of the Gauss-Newton model: its floor,
and the value past which a run has stalled."""


@dataclass(frozen=True)
class Damping:
    """A Levenberg damping schedule: the damping a run starts with (from an infeasible start,
    which it first restores, and from a feasible one), and the factors it is multiplied by
    after an accepted and after a rejected step. A run that goes on from a restoration keeps
    the restoration's damping."""

    start: float
    feasible_start: float
    down: float
    up: float = 10.0


DAMPING = {
    "surrogate": Damping(start=1e-2, feasible_start=1e-2, down=0.3),
    "fixed_time": Damping(start=0.5, feasible_start=0.1, down=0.5),
    "exact": Damping(start=0.5, feasible_start=0.1, down=0.5),
}
"""Damping per objective. The surrogate's model is its cost's own Gauss-Newton model, and
lightly damped steps converge fast (0.5 / 0.5 took it from 9 to 13 ms at K = 50, from
the baseline). The reweighted, re-aligned models of eq. 4 hold only near the knots they
were built at, and least of all while a start is pulled out of the table and the torso:
restoring from 1e-2 / 0.3, 59 % of the exact runs' steps on the default scenario were
rejected, against 40 % from 0.5 / 0.5, and the mean J/baseline went from 0.845 to 0.817
with 15 % less solver time (interleaved on five scenarios, the default, seeds 1-3 of it
and dots_close: 0.911 -> 0.866). From a feasible start (the like-for-like runs with the
baseline's constraints only) 0.1 ends lower than 0.5 (four scenarios: 0.726 against
0.744; 1e-2 / 0.3 gave 0.733)."""

OSQP_OPTIONS = {
    "eps_abs": 1e-5,
    "eps_rel": 1e-5,
    "polishing": 1,
    "verbose": 0,
    "max_iter": 4000,
}
"""OSQP settings of the step QP."""


@dataclass(frozen=True)
class ProgramResult:
    """A solved reproduction of one candidate, scored by the exact eq. 4 cost.

    Attributes
    ----------
    solver : str
    success : bool
        The solver reported success and its knots satisfy every constraint.
    status : str
        The solver's own status.
    iterations : int or None
        Major iterations, when the solver reports them.
    time_s : float
        Wall time in the solver, seconds.
    joint_angles : array, shape (T, 4)
        The moving arm's anatomical joint angles on ``reference.time_s``, radians.
    hand_path : array, shape (T, 3)
        Its hand positions in W, metres.
    goal_costs : array, shape (4,)
    J_tot : float
        Exact eq. 4 cost of ``joint_angles``.
    surrogate : float
        The surrogate objective of the returned knots.
    used_warm_start : bool
        The warm start was returned: every solver failed, or it was feasible
        and better on exact J_tot.
    warm_start_feasible : bool
        The warm start (the baseline) satisfies every constraint of the program;
        an infeasible one (through the table or the torso) never wins.
    knot_angles : array, shape (K, 4)
        The returned knots, anatomical, radians.
    solution_J_tot, solution_surrogate : float
        The solver's own solution's exact cost and surrogate (equal to the
        above unless ``used_warm_start``).
    violations : dict str -> float
        See ``program.constraint_violations`` (of the solver's own solution).
    attempts : tuple of (str, str)
        (solver, status) of every solver tried, in order.
    solve_time_s : float
        Wall time in all the solvers tried, seconds (``time_s`` is the last one's;
        equal for a single solve), without building the program or scoring the answers.
    """

    solver: str
    success: bool
    status: str
    iterations: int | None
    time_s: float
    joint_angles: np.ndarray
    hand_path: np.ndarray
    goal_costs: np.ndarray
    J_tot: float
    surrogate: float
    used_warm_start: bool
    knot_angles: np.ndarray
    solution_J_tot: float
    solution_surrogate: float
    violations: dict = field(default_factory=dict)
    attempts: tuple = ()
    warm_start_feasible: bool = True
    solve_time_s: float = 0.0

    def as_dict(self) -> dict:
        """The ``program`` entry of ``results.json`` (DESIGN.md keys first)."""
        return {
            "solver": self.solver,
            "success": bool(self.success),
            "status": self.status,
            "time_s": float(self.time_s),
            "solve_time_s": float(self.solve_time_s),
            "iterations": self.iterations,
            "used_warm_start": bool(self.used_warm_start),
            "warm_start_feasible": bool(self.warm_start_feasible),
            "solution_J_tot": float(self.solution_J_tot),
            "attempts": [{"solver": name, "status": status} for name, status in self.attempts],
        }


@dataclass(frozen=True)
class RawSolution:
    """What a solver function returns: knots (K, 4) rad, success, status, iterations."""

    knots: np.ndarray
    success: bool
    status: str
    iterations: int | None


# -- shared residual evaluation ---------------------------------------------------
def _hand_and_jacobians(
    program: ReproductionProgram, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Hand positions (K, 3) m and Jacobians (K, 3, 4) m/rad at knots X (K, 4) rad."""
    K = len(X)
    P, J = np.empty((K, 3)), np.empty((K, 3, 4))
    for k in range(K):
        P[k], J[k] = program.kinematics.hand_position_and_jacobian(program.arm, X[k])
    return P, J


def _evaluate(
    program: ReproductionProgram, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hand P (K, 3) m, J (K, 3, 4) m/rad and table margins M (K, N) m, JM (K, N, 4) m/rad."""
    return program.table.evaluate(program.kinematics, program.arm, X)


def _arm_sign(arm: str) -> np.ndarray:
    """d q_urdf / d q_anat (4,) = the sign table's signs."""
    return anatomical_to_urdf(arm, np.ones(4)) - anatomical_to_urdf(arm, np.zeros(4))


# -- Gauss-Newton SQP over OSQP --------------------------------------------------
@dataclass(frozen=True)
class Weights:
    """Per-sample coefficients of the squared errors in one Gauss-Newton model, and the
    targets they pull toward.

    Attributes
    ----------
    joint : array, shape (K, 4) or (4,), 1/rad^2
    hand : array, shape (K, 3) or (3,), 1/m^2
    dot : array, shape (O, 3), 1/m^2
    joint_target, hand_target : array (K, 4) rad / (K, 3) m, optional
        Default: the program's fixed-time targets (``program.terms``).
    """

    joint: np.ndarray
    hand: np.ndarray
    dot: np.ndarray
    joint_target: np.ndarray | None = None
    hand_target: np.ndarray | None = None


class Objective:
    """What a Gauss-Newton run minimises: its merit value and its model's weights.

    ``"surrogate"``: the least-squares surrogate (fixed weights, the program's
    costs). ``"fixed_time"``: eq. 4 at the knots (``program.knot_goal_cost``, the
    fixed time base) plus the same smoothness term, with iteratively reweighted
    least-squares models (``program.irls_weights``). ``"exact"``: the exact eq. 4
    cost that the result is scored by (dense trajectory, Viterbi-aligned, without
    the constant laterality term) plus the smoothness; each model re-aligns: its
    targets are the reference at the model times the Viterbi alignment of the
    current knots gives (the alignment is held fixed within one step), and its
    IRLS weights come from the errors against those targets.
    """

    KINDS = ("surrogate", "fixed_time", "exact")

    def __init__(self, program: ReproductionProgram, kind: str) -> None:
        if kind not in self.KINDS:
            raise SolveError(f"unknown objective {kind!r}", solver="gauss_newton", status=kind)
        self.program, self.kind = program, kind
        t = program.terms
        self.fixed = Weights(t.joint_weight, t.hand_weight, t.dot_weight)
        self._aligned: dict[bytes, tuple[float, np.ndarray, np.ndarray]] = {}

    def _alignment(self, X: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """Exact goal cost (alpha . G without laterality) of knots X and the reference's
        joint (K, 4) and hand (K, 3) targets at the knots' aligned model times."""
        key = X.tobytes()
        if key not in self._aligned:
            program = self.program
            reference, time_s = program.reference, program.reference.time_s
            Q = densify(program.knot_times, X, time_s)
            H = hand_positions(program.kinematics, program.arm, Q)
            joint_times, hand_times = reference.model_times(time_s, Q, H)
            G = goal_costs(
                reference, program.arm, time_s, Q, H, alignment=(joint_times, hand_times)
            )
            knots = program.knot_times
            joint_at = np.column_stack(
                [np.interp(knots, time_s, joint_times[:, i]) for i in range(4)]
            )
            hand_at = np.interp(knots, time_s, hand_times)
            targets = reference.reference_at(joint_at, hand_at)
            value = float(np.dot(program.alpha[:3], G[:3]))
            if len(self._aligned) >= 2:  # keep the current and the trial knots
                del self._aligned[next(iter(self._aligned))]
            self._aligned[key] = (value, *targets)
        return self._aligned[key]

    def predicted_decrease(self, X: np.ndarray, evaluation: tuple, Y: np.ndarray) -> float:
        """The decrease of the surrogate from X to Y that the linearised hand path predicts
        (``evaluation = _evaluate(program, X)``); +inf for the IRLS objectives (they stop
        at their iteration cap)."""
        if self.kind != "surrogate":
            return math.inf
        P, J = evaluation[0], evaluation[1]
        P_lin = P + np.einsum("kji,ki->kj", J, Y - X)
        terms = self.program.terms
        return surrogate_value(terms, X, P) - surrogate_value(terms, Y, P_lin)

    def value(self, X: np.ndarray, P: np.ndarray) -> float:
        terms = self.program.terms
        if self.kind == "surrogate":
            return surrogate_value(terms, X, P)
        smooth = terms.smooth_weight * float(np.sum(np.diff(X, axis=0) ** 2))
        if self.kind == "exact":
            return self._alignment(X)[0] + smooth
        return knot_goal_cost(self.program.ramps, knot_errors(terms, X, P)) + smooth

    def weights(self, X: np.ndarray, P: np.ndarray, *, align: bool = True) -> Weights:
        """The model at knots X with hand P; ``align=False`` keeps the fixed-time targets
        (while an infeasible start is restored, only the constraints matter)."""
        if self.kind == "surrogate":
            return self.fixed
        terms = self.program.terms
        joint_target, hand_target = terms.joint_target, terms.hand_target
        if self.kind == "exact" and align:
            _, joint_target, hand_target = self._alignment(X)
        errors = KnotErrors(X - joint_target, P - hand_target, P[-1] - terms.dot_target)
        weights = irls_weights(
            self.program.ramps,
            errors,
            off_slope=IRLS_OFF_SLOPE,
            floor_fraction=IRLS_FLOOR_FRACTION,
        )
        return Weights(*weights, joint_target=joint_target, hand_target=hand_target)


class GaussNewtonQP:
    """The step QP of the Gauss-Newton SQP, built once per program and updated in place.

    Its variables are the new knots y (K, 4) (not the step), so the joint limits,
    the start and the velocity limits are constant bounds (one bounding box, one
    sparse linear constraint, built once). Few bindings keep Drake's per-solve
    conversion to OSQP cheap: one quadratic cost per knot (over ``(y_k-1, y_k)``:
    its Gauss-Newton model plus the smoothness of the interval that ends there)
    and one linear constraint per knot holding its linearised table-clearance
    rows (one per clearance point, active where the point is within
    ``TABLE_WINDOW_M`` of its bound) and its linearised collision row; each
    iteration updates only these coefficients.
    """

    def __init__(self, program: ReproductionProgram) -> None:
        K = program.knots
        self.program = program
        self.qp = MathematicalProgram()
        self.y = [self.qp.NewContinuousVariables(4, f"y{k}") for k in range(K)]
        ws = program.terms.smooth_weight
        eye = np.eye(4)
        self.smooth = 2.0 * ws * np.block([[eye, -eye], [-eye, eye]])  # (8, 8) per interval
        self.costs = [self.qp.AddQuadraticCost(eye, np.zeros(4), self.y[0], is_convex=True)]
        for k in range(1, K):
            pair = np.concatenate([self.y[k - 1], self.y[k]])
            self.costs.append(
                self.qp.AddQuadraticCost(self.smooth, np.zeros(8), pair, is_convex=True)
            )
        every = np.concatenate(self.y)
        self.qp.AddBoundingBoxConstraint(program.lower.ravel(), program.upper.ravel(), every)
        step = np.repeat(program.velocity_limit * np.diff(program.knot_times), 4)
        n = 4 * (K - 1)  # rows y_k+1,i - y_k,i for k = 0..K-2
        i = np.arange(n)
        velocity = scipy.sparse.csc_matrix(
            (np.r_[-np.ones(n), np.ones(n)], (np.r_[i, i], np.r_[i, i + 4])), shape=(n, 4 * K)
        )
        self.qp.AddLinearConstraint(velocity, -step, step, every)
        self.velocity_step = program.velocity_limit * np.diff(program.knot_times)
        self.fixed_rows = self._fixed_rows()
        self.working: list[int] = []
        n_table = min(TABLE_ROWS, program.table.size)
        n_rows = n_table + (program.collision is not None)
        self.rows = [None]
        for k in range(1, K):
            self.rows.append(
                self.qp.AddLinearConstraint(
                    np.zeros((n_rows, 4)),
                    np.full(n_rows, -np.inf),
                    np.full(n_rows, np.inf),
                    self.y[k],
                )
            )
        self.solver = OsqpSolver()
        self.options = SolverOptions()
        for name, value in OSQP_OPTIONS.items():
            self.options.SetOption(self.solver.solver_id(), name, value)
        self.table_rows = n_table
        self.A = np.zeros((K, n_rows, 4))  # the per-knot rows: lb <= A y_k <= ub
        self.lb = np.full((K, n_rows), -np.inf)
        self.ub = np.full((K, n_rows), np.inf)
        self.H8 = np.zeros((K, 8, 8))  # the per-knot costs over (y_k-1, y_k)
        self.b8 = np.zeros((K, 8))
        self.reach = program.kinematics.reach(program.arm)
        self.sign = _arm_sign(program.arm)
        self.reset()

    def tighten_dense_dips(self, X: np.ndarray) -> bool:
        """Raise the knot bounds of the table-clearance points that dip below their bound
        between knots X (K, 4) (the dense PCHIP trajectory), at both knots of the
        interval, by the dip plus ``DENSE_REPAIR_MARGIN_M``; False when nothing dips
        beyond the dense tolerance."""
        program = self.program
        if dense_table_violation(program, X) <= FEASIBILITY_TOLERANCE["table_dense"]:
            return False
        time_s, t = program.reference.time_s, program.knot_times
        inside = (time_s > t[0]) & (time_s < t[-1])
        samples = time_s[inside]
        M = program.table.margins(program.kinematics, program.arm, densify(t, X, samples))
        interval = np.searchsorted(t, samples) - 1  # (T',)
        for s, j in zip(*np.nonzero(M < 0.0), strict=True):
            k = interval[s]
            need = -M[s, j] + DENSE_REPAIR_MARGIN_M
            for knot in (k, k + 1):
                self.extra[knot, j] = max(self.extra[knot, j], need)
        self.extra[0] = 0.0  # the start is fixed
        return True

    def reset(self) -> None:
        """Forget the previous solve's linearisations and collision screening."""
        K = self.program.knots
        self.extra = np.zeros((K, self.program.table.size))  # tightened clearance bounds, m
        self.collision_at: list[np.ndarray | None] = [None] * K  # knots at last evaluation
        self.corners_at: np.ndarray | None = None  # their arm corners (K, N, 3) m
        self.row_at: list[tuple | None] = [None] * K  # linearisation made there, if near
        self.clearance = np.zeros(K)
        self.on = np.zeros(K, dtype=bool)  # knots whose constraint has an active row
        self.working = []
        self.A[:] = 0.0
        self.lb[:] = -np.inf
        self.ub[:] = np.inf
        for k in range(1, K):
            self.rows[k].evaluator().UpdateCoefficients(self.A[k], self.lb[k], self.ub[k])

    def collision_rows(self, X: np.ndarray) -> list[tuple[int, float, np.ndarray, np.ndarray]]:
        """(knot, penalty, gradient (4,) per rad, x_k (4,)) at knots that may be near contact.

        A knot is skipped while its arm has moved less than its last measured clearance
        beyond ``NEAR_CONTACT_M`` (the farthest corner of its collision boxes, or the
        bound ``reach * |x_k - x_last|_1``): no pair can have come that near.
        """
        program = self.program
        rows = []
        if program.collision is None:
            return rows
        Q, moving = None, program.moving_index
        corners = moved_by = None
        if arm_corners(program.kinematics, program.arm) is not None:
            corners = corner_positions(program.kinematics, program.arm, X)
            if self.corners_at is None:
                self.corners_at = np.full_like(corners, np.nan)
            # the farthest any point of the arm has moved since each knot's last evaluation
            moved_by = np.max(np.linalg.norm(corners - self.corners_at, axis=2), axis=1)
        for k in range(1, len(X)):
            last = self.collision_at[k]
            if last is not None:
                if moved_by is not None:
                    moved = float(moved_by[k])
                else:
                    moved = self.reach * np.sum(np.abs(X[k] - last))
                if moved < self.clearance[k]:
                    continue
                row = self.row_at[k]
                if row is not None and moved < REUSE_LINEARISATION_M:
                    rows.append(row)  # the knot has not moved: its linearisation still holds
                    continue
            if Q is None:
                Q = program.plant_positions(X)
            self.collision_at[k] = X[k].copy()
            if corners is not None:
                self.corners_at[k] = corners[k]
            near = None
            if self.row_at[k] is not None:  # near contact last time: linearise straight away
                near = program.collision.value_and_gradient(Q[k])
                if near[0] >= NEAR_PENALTY:  # still near
                    self.row_at[k] = (k, near[0], near[1][moving] * self.sign, X[k].copy())
                    rows.append(self.row_at[k])
                    continue
            distance = program.collision.clearance(Q[k])
            self.clearance[k] = distance - NEAR_CONTACT_M
            self.row_at[k] = None
            if self.clearance[k] <= 0.0:
                value, gradient = near or program.collision.value_and_gradient(Q[k])
                self.row_at[k] = (k, value, gradient[moving] * self.sign, X[k].copy())
                rows.append(self.row_at[k])
        return rows

    def _fixed_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The step's constant constraints as rows ``G z <= h`` over z = y_1..y_K-1 (knot-major):
        the joint limits (two rows per variable) and the velocity limits (two per
        variable: ``+-(y_k+1 - y_k) <= step``, the fixed first knot moved to h).

        Rows are stored sparsely, four (column, value) pairs each (zero-padded):
        ``G z = sum(values * z[columns], axis=1)``.
        """
        program, K = self.program, self.program.knots
        n = 4 * (K - 1)
        i = np.arange(n)
        pad = np.zeros((n, 3))
        one = np.column_stack([np.ones(n), pad])
        col_one = np.column_stack([i, np.zeros((n, 3), dtype=int)])
        # y_k+1 - y_k over z: row i is variable i minus variable i - 4 (absent for knot 1)
        diff = np.column_stack([np.ones(n), np.where(i >= 4, -1.0, 0.0), np.zeros((n, 2))])
        col_diff = np.column_stack([i, np.maximum(i - 4, 0), np.zeros((n, 2), dtype=int)])
        step = np.repeat(self.velocity_step, 4)
        shift = np.zeros(n)
        shift[:4] = program.lower[0]  # row block 0 is y_1 - y_0, y_0 fixed
        columns = np.concatenate([col_one, col_one, col_diff, col_diff])
        values = np.concatenate([one, -one, diff, -diff])
        h = np.concatenate(
            [program.upper[1:].ravel(), -program.lower[1:].ravel(), step + shift, step - shift]
        )
        return columns, values, h

    def _step_rows(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The fixed rows and this step's linearised table / collision rows, ``G z <= h``
        (lb <= A y_k becomes ``-A y_k <= -lb``), in the layout of :meth:`_fixed_rows`.

        Every (knot, row, side) has a fixed place, so a working set carries over from
        one step to the next; a row without a bound has ``h = inf``.
        """
        A, lb, ub = self.A[1:], self.lb[1:], self.ub[1:]
        Km1, R = A.shape[0], A.shape[1]
        cols = np.broadcast_to((4 * np.arange(Km1)[:, None, None] + np.arange(4)), (Km1, R, 4))
        cols = cols.reshape(-1, 4)
        c0, v0, h0 = self.fixed_rows
        columns = np.concatenate([c0, cols, cols])
        values = np.concatenate([v0, -A.reshape(-1, 4), A.reshape(-1, 4)])
        h = np.concatenate([h0, -lb.ravel(), ub.ravel()])
        return columns, values, h

    def active_set_step(
        self, H: np.ndarray, b: np.ndarray, *, smooth: bool = True
    ) -> np.ndarray | None:
        """The exact minimiser (K, 4) of the step QP by a primal active-set method on the
        banded normal equations; None when the model is not positive definite or the
        working set does not settle within ``ACTIVE_SET_ITERATIONS`` changes (the Drake
        QP then solves the step).

        The model is ``1/2 z' M z + c' z`` over z = y_1..y_K-1 with ``M``
        block-tridiagonal (each knot's Gauss-Newton block plus the smoothness
        coupling: bandwidth 4), and the rows ``G z <= h`` of the limits, velocity
        limits and linearised table and collision rows. With the working set W held
        as equalities, ``z = z_u - M^-1 G_W' lambda`` with
        ``(G_W M^-1 G_W') lambda = G_W z_u - h_W``. The constraint with the most
        negative multiplier leaves W; otherwise the ``ACTIVE_SET_ADDS`` most violated
        ones enter; when neither happens z satisfies the KKT conditions of the
        (convex) QP, whatever W started from. The previous step's working set is the
        first guess, and its rows with negative multipliers at the first solve all
        leave at once.
        """
        K = len(H)
        n = 4 * (K - 1)
        ws = self.program.terms.smooth_weight if smooth else 0.0
        y0 = self.program.lower[0]
        Hb = H[1:].copy()
        idx = np.arange(4)
        Hb[:, idx, idx] += 2.0 * ws
        Hb[-1, idx, idx] -= ws  # the last knot has one neighbour
        ab = np.zeros((5, n))  # upper banded form: ab[4 + i - j, j] = M[i, j]
        base = 4 * np.arange(K - 1)[:, None]
        for d in range(4):
            i = np.arange(4 - d)
            ab[4 - d, (base + i + d).ravel()] = Hb[:, i, i + d].ravel()
        ab[0, 4:] = -ws
        c = b[1:].ravel().copy()
        c[:4] -= ws * y0
        try:
            factor = (scipy.linalg.cholesky_banded(ab, check_finite=False), False)
        except np.linalg.LinAlgError:
            return None
        z_u = scipy.linalg.cho_solve_banded(factor, -c, check_finite=False)
        columns, values, h = self._step_rows()
        finite = np.isfinite(h)
        working = [i for i in self.working if finite[i]]
        # the working set's rows G_W (m, n) and M^-1 G_W' (n, m), kept in step with it
        cap = ACTIVE_SET_MAX_ROWS
        Gw, MG, m = np.zeros((cap, n)), np.zeros((n, cap)), 0

        def add(rows: list[int]) -> None:
            nonlocal m
            block = np.zeros((len(rows), n))
            np.add.at(block, (np.arange(len(rows))[:, None], columns[rows]), values[rows])
            Gw[m : m + len(rows)] = block
            MG[:, m : m + len(rows)] = scipy.linalg.cho_solve_banded(
                factor, block.T, check_finite=False
            )
            m += len(rows)

        if len(working) > cap:
            return None
        if working:
            add(working)
        z = z_u
        carried = bool(working)  # the previous step's working set: a guess, pruned at once
        for _ in range(ACTIVE_SET_ITERATIONS):
            if m:
                # LAPACK gesv directly (numpy's solve costs 3x more in checks at this size)
                _, _, lam, info = gesv(Gw[:m] @ MG[:, :m], Gw[:m] @ z_u - h[working])
                if info != 0:  # singular: dependent rows in the working set
                    return None
                z = z_u - MG[:, :m] @ lam
                r = int(np.argmin(lam))
                if lam[r] < -ACTIVE_SET_TOLERANCE:
                    if carried:  # the previous step's guess: every row that pulls leaves
                        keep = np.flatnonzero(lam >= -ACTIVE_SET_TOLERANCE)
                        Gw[: len(keep)], MG[:, : len(keep)] = Gw[keep], MG[:, keep]
                        working, m = [working[i] for i in keep], len(keep)
                    else:  # the most negative leaves: the last row takes its place
                        m -= 1
                        working[r] = working[m]
                        Gw[r], MG[:, r] = Gw[m], MG[:, m]
                        working.pop()
                    carried = False
                    continue
            else:
                z = z_u
            carried = False
            with np.errstate(invalid="ignore"):
                slack = np.sum(values * z[columns], axis=1) - h
            violated = np.flatnonzero(slack > ACTIVE_SET_TOLERANCE)
            if len(violated) == 0:
                self.working = working
                return np.vstack([y0, z.reshape(K - 1, 4)])
            known = set(working)
            worst = violated[np.argsort(-slack[violated], kind="stable")]
            new = [int(i) for i in worst if int(i) not in known][:ACTIVE_SET_ADDS]
            if m + len(new) > cap:
                return None
            working += new
            add(new)
        return None

    def push(
        self, H: np.ndarray, b: np.ndarray, active: np.ndarray, *, smooth: bool = True
    ) -> None:
        """Write the step model (H, b) and the active rows into the Drake QP's bindings."""
        K = len(H)
        H8, b8 = self.H8, self.b8
        H8[1:] = self.smooth if smooth else 0.0
        H8[1:, 4:, 4:] += 2.0 * H[1:]
        b8[1:, 4:] = 2.0 * b[1:]
        costs = self.costs
        costs[0].evaluator().UpdateCoefficients(2.0 * H[0], 2.0 * b[0])
        for k in range(1, K):
            costs[k].evaluator().UpdateCoefficients(H8[k], b8[k])
        A, lb, ub = self.A, self.lb, self.ub
        for k in np.flatnonzero(active | self.on):
            if k > 0:
                self.rows[k].evaluator().UpdateCoefficients(A[k], lb[k], ub[k])
        self.on = active.copy()

    def step(
        self,
        X: np.ndarray,
        evaluation: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        W: Weights,
        mu: float,
        rows: list,
    ) -> tuple[np.ndarray | None, str]:
        """The new knots (K, 4) rad of one damped Gauss-Newton step, or None and OSQP's status.

        Minimises ``sum W e(y)^2 + mu |y - x|^2`` with e linearised at x (the
        smoothness exactly) over y; ``evaluation`` is ``_evaluate(program, X)``.
        """
        P, J, M, JM = evaluation
        terms = self.program.terms
        wj = np.broadcast_to(W.joint, X.shape)
        wh = np.broadcast_to(W.hand, P.shape)
        joint_target = terms.joint_target if W.joint_target is None else W.joint_target
        hand_target = terms.hand_target if W.hand_target is None else W.hand_target
        g = wj * (X - joint_target)
        g += np.einsum("kji,kj->ki", J, wh * (P - hand_target))
        H = np.einsum("kji,kj,kjl->kil", J, wh, J)
        idx = np.arange(4)
        H[:, idx, idx] += wj
        if len(W.dot):
            wd = W.dot.sum(axis=0)
            H[-1] += J[-1].T @ (wd[:, None] * J[-1])
            g[-1] += J[-1].T @ np.sum(W.dot * (P[-1] - terms.dot_target), axis=0)
        H[:, idx, idx] += mu * float(np.mean(H[:, idx, idx]))  # damping relative to the model
        b = g - np.einsum("kij,kj->ki", H, X)  # gradient at y = 0 of the model
        return self._solve(X, H, b, self._linearise(X, M, JM, rows), smooth=True)

    def project(
        self,
        X: np.ndarray,
        evaluation: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        rows: list,
    ) -> tuple[np.ndarray | None, str]:
        """The knots nearest X (K, 4) that satisfy the constraints linearised at X: the
        second-order correction of a step that ended a little outside them."""
        K = len(X)
        H = np.broadcast_to(np.eye(4), (K, 4, 4)).copy()
        _, _, M, JM = evaluation
        return self._solve(X, H, -X, self._linearise(X, M, JM, rows), smooth=False)

    def _linearise(self, X: np.ndarray, M: np.ndarray, JM: np.ndarray, rows: list) -> np.ndarray:
        """Fill the per-knot rows (A, lb, ub) with the table and collision constraints
        linearised at X; returns the knots that have an active row."""
        n_table = self.table_rows  # the lowest points: margin(y) ~ M + JM (y - x) >= 0
        lowest = np.argsort(M, axis=1)[:, :n_table]
        near = np.take_along_axis(M, lowest, axis=1) < TABLE_WINDOW_M  # (K, n_table)
        JMl = np.take_along_axis(JM, lowest[:, :, None], axis=1)  # (K, n_table, 4)
        A, lb, ub = self.A, self.lb, self.ub
        A[:, :n_table] = np.where(near[:, :, None], JMl, 0.0)
        lb[:, :n_table] = np.where(
            near,
            np.einsum("kri,ki->kr", JMl, X) - np.take_along_axis(M, lowest, axis=1),
            -np.inf,
        )
        active = near.any(axis=1)
        if self.program.collision is not None:
            A[:, n_table] = 0.0
            ub[:, n_table] = np.inf
            for k, value, gradient, x_k in rows:  # penalty(y) ~ value + gradient (y - x_k) <= 1
                active[k] = True
                A[k, n_table] = gradient
                ub[k, n_table] = 1.0 - COLLISION_MARGIN - value + gradient @ x_k
        return active

    def _solve(
        self, X: np.ndarray, H: np.ndarray, b: np.ndarray, active: np.ndarray, *, smooth: bool
    ) -> tuple[np.ndarray | None, str]:
        """Minimise ``sum_k y_k' H_k y_k + 2 b_k' y_k`` (plus the smoothness, if ``smooth``)
        over the rows set by :meth:`_linearise`: the active-set method, else Drake's OSQP."""
        Y = self.active_set_step(H, b, smooth=smooth)
        if Y is not None:
            return Y, "active set"
        self.working = []
        self.push(H, b, active, smooth=smooth)
        result = self.solver.Solve(self.qp, X.ravel(), self.options)
        status = result.get_solution_result().name
        if not result.is_success():
            return None, status
        return self._exactly_within_limits(
            np.asarray(result.get_x_val()).reshape(len(X), 4)
        ), status

    def _exactly_within_limits(self, Y: np.ndarray) -> np.ndarray:
        """Knots Y (K, 4) moved onto the joint and velocity limits, which OSQP meets only to
        its tolerance (1e-5: at K = 200 that broke the velocity limit by 1e-3 rad/s).
        Knot by knot from the fixed start, each is clamped to the limits intersected with
        the velocity step from the one before (never empty: that one is within them)."""
        program, Y = self.program, Y.copy()
        Y[0] = program.lower[0]
        for k in range(1, len(Y)):
            step = self.velocity_step[k - 1]
            low = np.maximum(program.lower[k], Y[k - 1] - step)
            high = np.minimum(program.upper[k], Y[k - 1] + step)
            Y[k] = np.clip(Y[k], low, high)
        return Y


def _linearised_violation(M: np.ndarray, rows: list) -> float:
    """Constraint violation seen by a Gauss-Newton run: table clearance (cm below the
    bounds, margins M (K, N) m) and collision (penalty above 1 + tolerance) at the
    screened knots; 0 when feasible."""
    table = max(-float(np.min(M[1:])) - FEASIBILITY_TOLERANCE["table"], 0.0) / 0.01
    collision = max(
        (value - 1.0 - FEASIBILITY_TOLERANCE["collision"] for _, value, _, _ in rows), default=0.0
    )
    return max(table, collision, 0.0)


def gauss_newton(
    program: ReproductionProgram,
    X0: np.ndarray,
    *,
    tolerance: float,
    max_time_s: float,
    objective: str = "exact",
    starts: Sequence[np.ndarray] = (),
    restore_only: bool = False,
) -> RawSolution:
    """Levenberg-damped Gauss-Newton SQP from knots X0 (K, 4) rad (module docstring).

    Parameters
    ----------
    objective : str
        ``"exact"`` (the scored eq. 4 cost, re-aligned and re-weighted every
        iteration), ``"fixed_time"`` (eq. 4 on the knots' fixed time base,
        re-weighted) or ``"surrogate"`` (the least-squares surrogate); see
        :class:`Objective`.
    starts : sequence of arrays (K, 4)
        Further initial knots: X0 and each of them are first made feasible, and
        the run goes on from the one with the lowest merit there (ties: the first).
    restore_only : bool
        Stop as soon as the knots are feasible (the restoration phase alone).

    Returns
    -------
    RawSolution
        ``success`` when the run ends feasible for the linearised constraints
        (converged, or stopped at its iteration or time limit, or stalled; the
        knots are then at least as good as the start on the merit, and a
        feasible start that no step improves on is its own answer);
        ``solve_program`` checks the constraints exactly.
    """
    if not starts:
        return _gauss_newton(program, X0, tolerance, max_time_s, objective, restore_only)[0]
    start = time.perf_counter()
    best, spent, every = None, 0, (X0, *starts)
    for i, X in enumerate(every):  # restore each; go on from the lowest merit (ties: the first)
        raw, state = _gauss_newton(program, X, tolerance, max_time_s, objective, True)
        spent += raw.iterations
        if raw.success and (best is None or state.merit < best[1].merit):
            best = (raw, replace(state, last=i == len(every) - 1))
    if best is None:  # none became feasible: the first start, as without starts
        return _gauss_newton(program, X0, tolerance, max_time_s, objective, restore_only)[0]
    if restore_only:
        return replace(best[0], iterations=spent)
    left = max_time_s - (time.perf_counter() - start)
    raw, _ = _gauss_newton(program, best[0].knots, tolerance, left, objective, False, best[1])
    return replace(raw, iterations=spent + raw.iterations)


@dataclass(frozen=True)
class _RunState:
    """Where a restoration ended, for the run that goes on from it: its merit, damping,
    its model (holding the alignment of its knots) and whether it was the last run on
    the program's step QP."""

    merit: float
    damping: float
    model: Objective
    last: bool = False


def _gauss_newton(
    program: ReproductionProgram,
    X0: np.ndarray,
    tolerance: float,
    max_time_s: float,
    objective: str,
    restore_only: bool,
    resume: _RunState | None = None,
) -> tuple[RawSolution, _RunState]:
    """One Gauss-Newton run (:func:`gauss_newton` without ``starts``), with its end state;
    ``resume`` carries the damping and the model of a restoration it goes on from."""
    start = time.perf_counter()
    qp = program.cache.get("gauss_newton")
    if qp is None:
        qp = program.cache["gauss_newton"] = GaussNewtonQP(program)
    if resume is None or not resume.last:
        qp.reset()  # (the restoration that ran last left its screening and rows to go on with)
    model = Objective(program, objective) if resume is None else resume.model
    limit = MAX_ITERATIONS if objective == "surrogate" else MAX_ITERATIONS_EXACT
    if restore_only:  # only the restoration's own budget
        limit = 0
    tol = tolerance if objective == "surrogate" else max(tolerance, EXACT_TOLERANCE)
    X = np.clip(X0, program.lower, program.upper)

    def evaluate(X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        P, J, M, JM = _evaluate(program, X)
        return P, J, M - qp.extra, JM  # the margins against the (tightened) bounds

    def trial(Y: np.ndarray) -> tuple:
        """Knots Y clipped to the bounds, with their evaluation, collision rows,
        linearised violation and merit (only needed, and only computed, when feasible:
        the exact one costs an alignment)."""
        X_t = np.clip(Y, program.lower, program.upper)
        E_t = evaluate(X_t)
        rows_t = qp.collision_rows(X_t)
        v_t = _linearised_violation(E_t[2], rows_t)
        return X_t, E_t, rows_t, v_t, model.value(X_t, E_t[0]) if v_t == 0.0 else math.inf

    E = evaluate(X)
    damping = DAMPING[objective]
    rows = qp.collision_rows(X)
    v = _linearised_violation(E[2], rows)
    if resume is not None:
        mu = resume.damping
    else:
        mu = damping.start if v > 0.0 else damping.feasible_start
    f = model.value(X, E[0]) if v == 0.0 else math.inf
    status, iterations = "iteration limit", 0
    restoring = RESTORATION_ITERATIONS if restore_only else 0
    for repair in range(DENSE_REPAIRS + 1):
        while iterations < limit + restoring:
            if restore_only and v == 0.0:
                status = "restored"
                break
            if time.perf_counter() - start > max_time_s:
                status = "time limit"
                break
            iterations += 1
            Y, qp_status = qp.step(X, E, model.weights(X, E[0], align=v == 0.0), mu, rows)
            if Y is None:  # a more damped step QP is better conditioned: retry as a rejection
                status = f"step QP failed: {qp_status}"
                mu *= damping.up
                if mu > MU_MAX:
                    break
                continue
            status = "iteration limit"  # (until something else ends the run)
            X_new, E_new, rows_new, v_new, f_new = trial(Y)
            if 0.0 < v_new <= CORRECTION_VIOLATION:  # just outside: correct the step
                Y, _ = qp.project(X_new, E_new, rows_new)
                corrected = trial(Y) if Y is not None else None
                if corrected is not None and corrected[3] == 0.0:
                    X_new, E_new, rows_new, v_new, f_new = corrected
            if v > 0.0:  # restoring feasibility (an infeasible warm start): any less violation
                better = v_new < v
                restoring = min(restoring + 1, RESTORATION_ITERATIONS * (repair + 1))
            else:
                better = v_new == 0.0 and f_new <= f
            if better:
                decrease = f - f_new
                was_feasible = v == 0.0
                X, E, f, rows, v = X_new, E_new, f_new, rows_new, v_new
                mu = max(mu * damping.down, MU_MIN)
                if was_feasible and decrease <= tol * max(f, 1e-12):
                    status = "converged"
                    break
            elif (
                v == 0.0
                and v_new == 0.0
                and mu <= damping.start  # a damped model predicts little whatever is left
                and model.predicted_decrease(X, E, X_new) <= tol * f
            ):
                status = "converged"  # the model sees no more to gain
                break
            else:
                if v_new > 0.0:  # keep the old rows, add the new contacts, linearised where met
                    known = {row[0] for row in rows}
                    rows = rows + [row for row in rows_new if row[0] not in known]
                mu *= damping.up
                if mu > MU_MAX:
                    status = "stalled (no decrease at any damping)"
                    break
        if restore_only or v > 0.0 or repair == DENSE_REPAIRS or not qp.tighten_dense_dips(X):
            break
        # a dip between knots: the tightened knots are infeasible, restore and go on
        limit = iterations - restoring + DENSE_REPAIR_ITERATIONS
        E = evaluate(X)
        v = _linearised_violation(E[2], rows)
        f = model.value(X, E[0]) if v == 0.0 else math.inf
        status = "iteration limit"
    if v > 0.0:
        status += " (infeasible)"
    usable = v == 0.0  # feasible: kept steps, or a feasible start no step improves on
    return RawSolution(X, usable, status, iterations), _RunState(f, mu, model)


def gauss_newton_surrogate(
    program: ReproductionProgram,
    X0: np.ndarray,
    *,
    tolerance: float,
    max_time_s: float,
    starts: Sequence[np.ndarray] = (),
) -> RawSolution:
    """:func:`gauss_newton` on the least-squares surrogate (to compare with the other solvers)."""
    return gauss_newton(
        program, X0, tolerance=tolerance, max_time_s=max_time_s, objective="surrogate",
        starts=starts,
    )  # fmt: skip


# -- scipy least_squares (outside reference) ----------------------------------------
def _residuals_and_jacobian(
    program: ReproductionProgram,
) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], scipy.sparse.csr_matrix]]:
    """Residual r(z) and its sparse Jacobian over the free knots z = X[1:].ravel()."""
    terms = program.terms
    K = program.knots
    x0 = program.rest_posture
    sj, sh = np.sqrt(terms.joint_weight), np.sqrt(terms.hand_weight)
    sd, ss = np.sqrt(terms.dot_weight), np.sqrt(terms.smooth_weight)
    n_free = 4 * (K - 1)
    n_dots = len(terms.dot_weight)
    cache: dict[str, object] = {}

    def knots(z: np.ndarray) -> np.ndarray:
        return np.vstack([x0, z.reshape(K - 1, 4)])

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = z.tobytes()
        if cache.get("key") != key:
            X = knots(z)
            P, J = _hand_and_jacobians(program, X)
            cache.update(key=key, value=(X, P, J))
        return cache["value"]  # type: ignore[return-value]

    def residual(z: np.ndarray) -> np.ndarray:
        X, P, _ = evaluate(z)
        return np.concatenate(
            [
                (sj * (X - terms.joint_target)).ravel(),
                (sh * (P - terms.hand_target)).ravel(),
                (sd * (P[-1] - terms.dot_target)).ravel(),
                (ss * np.diff(X, axis=0)).ravel(),
            ]
        )

    rows, cols = [], []
    n_joint = 4 * K
    # joint rows 4..4K-1 (knot 0 is fixed): diagonal
    rows.append(np.arange(4, n_joint))
    cols.append(np.arange(n_free))
    # hand rows: 3 per knot k >= 1, 4 columns each
    k = np.arange(1, K)
    r_hand = n_joint + 3 * k[:, None, None] + np.arange(3)[None, :, None]
    c_hand = 4 * (k[:, None, None] - 1) + np.arange(4)[None, None, :]
    rh, ch = np.broadcast_arrays(r_hand, c_hand)
    rows.append(rh.ravel())
    cols.append(ch.ravel())
    r0 = n_joint + 3 * K
    rd, cd = np.broadcast_arrays(
        r0 + np.arange(3 * n_dots).reshape(n_dots, 3)[:, :, None],
        4 * (K - 2) + np.arange(4)[None, None, :],
    )
    rows.append(rd.ravel())
    cols.append(cd.ravel())
    r1 = r0 + 3 * n_dots
    # smoothness rows: (x_{k+1} - x_k), k = 0..K-2; x_0 fixed
    i = np.arange(4 * (K - 1))
    rows.append(r1 + i)
    cols.append(i)
    rows.append(r1 + i[4:])
    cols.append(i[:-4])
    row, col = np.concatenate(rows), np.concatenate(cols)
    shape = (r1 + 4 * (K - 1), n_free)

    def jacobian(z: np.ndarray) -> scipy.sparse.csr_matrix:
        _, _, J = evaluate(z)
        data = [
            np.tile(sj, K - 1),
            (sh[None, :, None] * J[1:]).ravel(),
            (sd[:, :, None] * J[-1][None]).ravel(),
            np.full(4 * (K - 1), ss),
            np.full(4 * (K - 2), -ss),
        ]
        return scipy.sparse.csr_matrix((np.concatenate(data), (row, col)), shape=shape)

    return residual, jacobian


def scipy_least_squares(
    program: ReproductionProgram, X0: np.ndarray, *, tolerance: float, max_time_s: float
) -> RawSolution:
    """``scipy.optimize.least_squares`` (dogbox) on the surrogate; bounds only."""
    residual, jacobian = _residuals_and_jacobian(program)
    lower, upper = program.lower[1:].ravel(), program.upper[1:].ravel()
    margin = 1e-6 * (upper - lower)
    z0 = np.clip(X0[1:].ravel(), lower + margin, upper - margin)
    result = scipy.optimize.least_squares(
        residual,
        z0,
        jac=jacobian,
        bounds=(lower, upper),
        method="dogbox",
        ftol=tolerance,
        xtol=1e-10,
        gtol=1e-10,
        tr_solver="lsmr",
        max_nfev=1000,
    )
    X = np.vstack([program.rest_posture, result.x.reshape(-1, 4)])
    return RawSolution(X, bool(result.success), result.message, int(result.nfev))


# -- Drake NLP solvers -----------------------------------------------------------------
SNOPT_INFO = {
    1: ": optimal",
    2: ": feasible point",
    3: ": accuracy not achieved",
    31: ": iteration limit",
    32: ": major iteration limit",
    34: ": time limit",
    41: ": cannot improve",
    43: ": cannot satisfy the constraints",
}
"""Meanings of SNOPT's exit codes (its user's guide for version 7, section 8.6); Drake
maps 34 to ``kSolverSpecificError``."""


def _drake_solver(name: str, tolerance: float, max_time_s: float) -> tuple[object, SolverOptions]:
    options = SolverOptions()
    if name == "snopt":
        solver = SnoptSolver()
        for key, value in (
            ("Major optimality tolerance", tolerance),
            ("Major feasibility tolerance", 1e-7),
            ("Time limit", max_time_s),  # CPU seconds, checked once per major iteration
            ("Timing level", 3),  # Drake sets it to 0, which turns SNOPT's clock (and limit) off
        ):
            options.SetOption(solver.solver_id(), key, value)
    elif name == "ipopt":
        solver = IpoptSolver()
        for key, value in (("tol", tolerance), ("max_cpu_time", max_time_s), ("print_level", 0)):
            options.SetOption(solver.solver_id(), key, value)
    else:
        solver = NloptSolver()
        options.SetOption(solver.solver_id(), NloptSolver.AlgorithmName(), "LD_SLSQP")
        options.SetOption(solver.solver_id(), NloptSolver.MaxTimeName(), max_time_s)
        options.SetOption(solver.solver_id(), NloptSolver.XRelativeToleranceName(), tolerance)
    return solver, options


def _drake_solve(name: str) -> Callable[..., RawSolution]:
    def solve(
        program: ReproductionProgram, X0: np.ndarray, *, tolerance: float, max_time_s: float
    ) -> RawSolution:
        solver, options = _drake_solver(name, tolerance, max_time_s)
        if not solver.available() or not solver.enabled():
            return RawSolution(X0, False, "unavailable", None)
        guess = program.plant_positions(X0).ravel()  # knot-major = decision-variable order
        result = solver.Solve(program.prog, guess, options)
        Q = np.asarray(result.GetSolution(program.q), dtype=float)
        details = result.get_solver_details()
        status = result.get_solution_result().name
        if name == "ipopt":
            status += f" ({details.ConvertStatusToString()})"
        elif name == "snopt":
            status += f" (info {details.info}{SNOPT_INFO.get(details.info, '')})"
        else:
            status += f" (status {details.status})"
        return RawSolution(program.moving_angles(Q), bool(result.is_success()), status, None)

    return solve


SOLVER_FUNCTIONS: dict[str, Callable[..., RawSolution]] = {
    "gauss_newton": gauss_newton,
    "gauss_newton_surrogate": gauss_newton_surrogate,
    "snopt": _drake_solve("snopt"),
    "ipopt": _drake_solve("ipopt"),
    "nlopt": _drake_solve("nlopt"),
    "scipy": scipy_least_squares,
}
"""Solver name -> function(program, X0 (K, 4), *, tolerance, max_time_s) -> RawSolution; the
``MULTI_START_SOLVERS`` also take ``starts`` (when there are any)."""

MULTI_START_SOLVERS = ("gauss_newton", "gauss_newton_surrogate")
"""The solvers that also take further initial guesses (``starts``), see :func:`gauss_newton`."""


def _feasible(violations: dict[str, float]) -> bool:
    return all(violations[key] <= FEASIBILITY_TOLERANCE[key] for key in violations)


def solve_program(
    program: ReproductionProgram,
    solver: str,
    initial_guess: np.ndarray,
    *,
    tolerance: float = 1e-6,
    max_time_s: float = 10.0,
    fallback: tuple[np.ndarray, np.ndarray] | None = None,
    fallback_goal_costs: np.ndarray | None = None,
    starts: Sequence[np.ndarray] = (),
) -> ProgramResult:
    """Solve a built program with one named solver, scored by the exact eq. 4 cost.

    Parameters
    ----------
    program : ReproductionProgram
    solver : str
        One of ``scenario.SOLVER_NAMES``.
    initial_guess : array, shape (K, 4)
        The moving arm's anatomical knots, radians.
    tolerance : float
        Relative tolerance handed to the solver.
    max_time_s : float
        Time cap handed to the solver, seconds.
    fallback : (joint_angles (T, 4), hand_path (T, 3)), optional
        The dense warm start to return instead when it is better on exact
        J_tot; by default the densified initial guess.
    fallback_goal_costs : array, shape (4,), optional
        Its exact goal costs when already known (saves one Viterbi alignment).
    starts : sequence of arrays (K, 4)
        Further initial guesses, for the ``MULTI_START_SOLVERS`` (the others start
        from ``initial_guess`` alone).

    Returns
    -------
    ProgramResult
        ``success`` is False when the solver failed, returned NaN or broke a
        constraint; the returned trajectory is then the warm start's.
    """
    if solver not in SOLVER_FUNCTIONS:
        raise SolveError(f"unknown solver {solver!r}", solver=solver, status="unknown solver")
    X0 = np.asarray(initial_guess, dtype=float)
    if X0.shape != (program.knots, 4):
        raise SolveError(
            f"initial guess of shape {X0.shape}, expected ({program.knots}, 4)",
            solver=solver,
            status="bad initial guess",
        )
    start = time.perf_counter()
    try:
        options = {"starts": tuple(starts)} if starts and solver in MULTI_START_SOLVERS else {}
        raw = SOLVER_FUNCTIONS[solver](
            program, X0, tolerance=tolerance, max_time_s=max_time_s, **options
        )
    except Exception as error:  # a solver that throws is a failed attempt, not a crash
        raw = RawSolution(X0, False, f"error: {str(error).splitlines()[0]}", None)
    elapsed = time.perf_counter() - start
    X = raw.knots
    finite = bool(np.all(np.isfinite(X)))
    if not finite:
        X = X0
    Q, H, G, J_tot = exact_cost(program, X)
    surrogate = surrogate_value(program.terms, X, hand_at_knots(program, X))
    violations = constraint_violations(program, X)
    success = raw.success and finite and _feasible(violations)
    status = raw.status if finite else f"{raw.status} (NaN in solution)"
    if elapsed > max_time_s + TIME_CAP_SLACK_S:  # the NLP solvers check their caps coarsely
        status += f" (took {elapsed:.1f} s against a {max_time_s:g} s cap)"
    if raw.success and finite and not success:
        bad = [k for k in violations if violations[k] > FEASIBILITY_TOLERANCE[k]]
        status += f" (violates {', '.join(bad)})"

    if fallback is None:
        fallback = exact_cost(program, X0)[:2]
    if fallback_goal_costs is None:
        wG = goal_costs(program.reference, program.arm, program.reference.time_s, *fallback)
    else:
        wG = np.asarray(fallback_goal_costs, dtype=float)
    wJ = total_cost(program.alpha, wG)
    Xw = knots_from_dense(program.reference.time_s, fallback[0], program.knot_times)
    # The warm start wins only if it is better AND a valid reproduction: a baseline
    # that goes through the table or the torso does not beat a feasible answer.
    warm_feasible = _feasible(constraint_violations(program, Xw))
    use_warm = (not success) or (wJ < J_tot and warm_feasible)
    if use_warm:
        Qr, Hr, Gr, Jr, Xr = fallback[0], fallback[1], wG, wJ, Xw
        Sr = surrogate_value(program.terms, Xr, hand_at_knots(program, Xr))
    else:
        Qr, Hr, Gr, Jr, Xr, Sr = Q, H, G, J_tot, X, surrogate
    return ProgramResult(
        solver=solver,
        success=success,
        status=status,
        iterations=raw.iterations,
        time_s=elapsed,
        solve_time_s=elapsed,
        joint_angles=Qr,
        hand_path=Hr,
        goal_costs=Gr,
        J_tot=Jr,
        surrogate=Sr,
        used_warm_start=use_warm,
        warm_start_feasible=warm_feasible,
        knot_angles=Xr,
        solution_J_tot=J_tot,
        solution_surrogate=surrogate,
        violations=violations,
        attempts=((solver, status),),
    )


def reproduce(
    kinematics,
    candidate: Candidate,
    reference: ConditionReference,
    alpha: np.ndarray,
    rest_posture: np.ndarray,
    limits: ArmLimits,
    warm_start: BaselineResult,
    settings: SolverSettings,
    *,
    solver: str | None = None,
    with_collision: bool = True,
    other_starts: Sequence[np.ndarray] = (),
) -> ProgramResult:
    """Reproduce one candidate: build its program, try the solvers in order, keep the best.

    Parameters
    ----------
    warm_start : BaselineResult
        The baseline's reproduction: the initial guess and the floor on J_tot.
    settings : SolverSettings
        Knots, solver order, tolerance and time cap.
    solver : str, optional
        Try only this solver (still falling back to the warm start).
    other_starts : sequence of arrays (T, 4)
        Further dense joint trajectories (rad, on ``reference.time_s``) to start from,
        e.g. the baseline's gamma = 0 roll-out (see ``solve_program``'s ``starts``).

    Returns
    -------
    ProgramResult
        From the first solver that succeeds (or the last tried); ``attempts``
        lists every (solver, status); never worse than the warm start on exact J_tot.

    Raises
    ------
    InputError
        The rest posture lies outside the joint limits (an infeasible start).
    """
    program = build_program(
        kinematics,
        candidate,
        reference,
        alpha,
        rest_posture,
        limits,
        knots=settings.knots,
        with_collision=with_collision,
    )
    X0, *starts = (start_knots(program, Q) for Q in (warm_start.joint_angles, *other_starts))
    order = (solver,) if solver is not None else tuple(settings.solvers)
    unknown = [name for name in order if name not in SOLVER_NAMES]
    if unknown:
        raise SolveError(f"unknown solver {unknown[0]!r}", solver=unknown[0], status="unknown")
    attempts: list[tuple[str, str]] = []
    result = None
    spent = 0.0
    for name in order:
        result = solve_program(
            program,
            name,
            X0,
            tolerance=settings.tolerance,
            max_time_s=settings.max_time_s,
            fallback=(warm_start.joint_angles, warm_start.hand_path),
            fallback_goal_costs=warm_start.goal_costs,
            starts=starts,
        )
        attempts.append((name, result.status))
        spent += result.time_s
        if result.success:
            break
    assert result is not None  # order is non-empty (SolverSettings is validated)
    return replace(result, attempts=tuple(attempts), solve_time_s=spent)
