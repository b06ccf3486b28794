"""The Gauss-Newton SQP over Drake's Clarabel: the default solver of a reproduction program.

``gauss_newton`` (the solver ``"gauss_newton"``) minimises the *exact* eq. 4 cost,
the one the result is scored by (the dense trajectory, Viterbi-aligned; the
constant laterality term left out), plus the smoothness term. Each iteration
builds a least-squares model of it (:class:`Objective`): the Viterbi alignment of
the current knots gives the model times at which the reference is the target
(held fixed within the step), and the squared errors are re-weighted (IRLS for a
mean absolute error, ``terms.GoalTerm.irls_weight``: weight
``c / (2 span K max(|e|, sigma_min/4))`` in a ramp's linear region, 5 % of it in
the dead zone or saturation); a step is kept only if the exact merit falls.
``"fixed_time"`` (an :class:`Objective`, not a listed solver) is the same on the
knots' fixed time base. ``gauss_newton_surrogate`` is the same SQP on the
least-squares surrogate (for comparing solvers on one objective); it stops when
the relative decrease of a kept step, or the decrease its model predicts for the
step QP's own answer (before a correction moves it), falls below the tolerance,
while the damping is at most its start (a small gain under heavy damping, or a
corrected step the model rates no better, is no sign of an optimum: the run
stopped 0.6 % above SNOPT's optimum along the curved torso constraint).

Feasibility. An infeasible warm start (the baseline ignores the table and
collisions) is first made feasible: while infeasible a step is kept when it
lowers the violation (up to ``RESTORATION_ITERATIONS`` extra iterations). Where
the dense (interpolated) trajectory dips into the table between feasible knots,
the bounds of those knots are raised by the dip and the run goes on
(``DENSE_REPAIRS`` rounds). A trial step that ends only a little outside the
constraints (the curvature of the table heights and the collision penalty) is
first projected back onto the constraints linearised at it (a second-order
correction, :meth:`GaussNewtonQP.project`) and then judged; without it a run on a
candidate with many active rows crept along them under heavy damping. A run that
ends feasible is a success, also at its iteration cap (``MAX_ITERATIONS_EXACT``)
or when it stalls (a feasible start that no step improves on is its own answer):
fallbacks are for real failures.

Starts. Given further starts (``solvers.reproduce``'s ``other_starts``: the
experiment passes the baseline's gamma = 0 roll-out and a minimum-jerk reach to the
baseline's final posture, ``baseline.other_starts``),
a full run goes from each start and the lowest feasible merit wins: the ramps of
eq. 4 saturate, so a start whose posture the IK carried into the table can end in
a worse basin, and where a run starts out cheaper is no guide to where it ends (on
the default scenario, going on only from the start that was cheaper once restored
ended more than 1 % above a 10-start multi-start on 9 of 32 candidates, full runs
from both on 3).

Each iteration solves ``min |r + J dx|^2 + mu |dx|^2`` subject to the
linearised constraints (limits, velocity limits, table clearance of the whole
arm (``clearance.TableClearance``), minimum distance, start fixed); the model comes
from the program's least-squares terms (``evaluators.LeastSquaresTerms.gauss_newton``)
with the weights and targets of the objective. The step QP is one Drake
``MathematicalProgram`` built once per program and updated in place
(:class:`StepProgram`), solved by Clarabel. Levenberg damping mu is relative to the model's
mean diagonal. The minimum-distance constraint is only linearised at knots
that can be near contact: a knot whose last evaluation found every pair farther
than ``NEAR_CONTACT_M`` is skipped until a corner of the arm's collision boxes
has moved farther than that margin (``clearance.arm_corners``: no point of a box
moves farther than its farthest corner); its linearised row aims
``COLLISION_MARGIN`` inside the bound. The kinematics of all knots come at
once from ``clearance.hand_positions`` and the batched chain of
``clearance.TableClearance``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from drake_imit.reproduction.cost import goal_costs
from drake_imit.reproduction.feasibility import FEASIBILITY_TOLERANCE
from drake_imit.reproduction.program import (
    RawSolution,
    ReproductionProgram,
    collision_rows,
    dense_table_violation,
    densify,
    knot_goal_cost,
    motion_rows,
)
from drake_imit.reproduction.terms import GoalTerm
from drake_imit.robot.clearance import arm_corners, corner_positions, hand_positions, pair_penalty
from drake_imit.util.errors import SolveError

TABLE_WINDOW_M = 0.05
"""The Gauss-Newton step linearises a table-clearance point only where it is within this
height (m) of its bound."""

MAX_ITERATIONS = 100
"""Cap on Gauss-Newton iterations on the surrogate."""

MAX_ITERATIONS_EXACT = 6
"""Cap on Gauss-Newton iterations on the exact cost, per run (a run that reaches it is
usable). On the default scenario, with full runs from the baseline and its gamma = 0
roll-out (the third start not yet added), 4, 5, 6 and 12 end
within 1 % of a 10-start multi-start (6 iterations per start) on 18, 23, 29 and 30 of
the 32 candidates; 12 cost 1.4 times the CPU of 6."""

AT_CAP = "stopped at its iteration cap"
"""The status of a run that used its iterations (``MAX_ITERATIONS_EXACT`` on the exact cost,
by design: a success when it ends feasible)."""

SAFETY_NET_STATUS = "time limit (safety net)"
"""The status of a run stopped by the wall clock (``max_time_s``). The iteration caps and
tolerances decide where a run stops; the clock is only a safety net far above any normal
run, and a run it stops is reported (``RawSolution.time_capped``), since its answer would
depend on the machine's speed."""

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

END_REACH_MARGIN_M = 1e-4
"""The linearised end-reach row aims this far (m) inside its radius (the hand's path is
curved in the joint angles)."""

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

CORRECTION_VIOLATION = 1.0
"""A trial step whose linearised violation (``_linearised_violation``: cm below the table,
or penalty above 1) is at most this is projected back before it is judged."""

COLLISION_MARGIN = 0.0
"""How far (penalty units) inside the bound the linearised minimum-distance row aims. 0.01
stalled the surrogate's run 0.2 % above SNOPT's and IPOPT's optimum on a candidate whose
optimum touches the bound (the steps aimed short of it and were rejected one by one);
at 0 the three agree, and the accepted steps are still checked against the exact
constraint."""

MOTION_TOLERANCE = 1e-10
"""Excess (rad) over the motion rows left after :meth:`GaussNewtonQP._exactly_within_limits`
that fails a step."""

MU_MIN, MU_MAX = 1e-6, 1e4
"""Levenberg damping relative to the mean diagonal of the Gauss-Newton model: its floor,
and the value past which a run has stalled."""


@dataclass(frozen=True)
class Damping:
    """A Levenberg damping schedule: the damping a run starts with (from an infeasible start,
    which it first restores, and from a feasible one), and the factors it is multiplied by
    after an accepted and after a rejected step (a run keeps its damping from its
    restoration into its optimisation)."""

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

STEP_QP_SOLVER = "clarabel"
"""Drake's solver of the step QPs: ``"clarabel"`` (interior point: meets the rows to about
1e-8, so a step needs no repair beyond :meth:`GaussNewtonQP._exactly_within_limits`) or
``"osqp"`` (ADMM, 1e-5). On the default experiment Clarabel took 0.9x the time of the
hand-written active-set method it replaced, OSQP 1.2x (``docs/solvers.md``, "The default
path is a Drake solve")."""

CLARABEL_OPTIONS = {
    "tol_gap_abs": 1e-10,
    "tol_gap_rel": 1e-10,
    "tol_feas": 1e-10,
    "equilibrate_enable": False,
    "iterative_refinement_enable": False,
}
"""Clarabel settings of the step QP. Its default tolerances, 1e-8, left a feasible knot 5e-6
rad from itself when projected. Equilibration and iterative refinement are off: the step
QPs are small and well scaled (radians, the model's Hessian damped), and on 80 recorded
step QPs of the default experiment a solve took 2.0 instead of 3.5 ms (median, 13 instead
of 15 interior-point iterations) with solutions within 1e-5 rad of the refined ones (the
spread between solves at 1e-9 and 1e-10 is 4e-5); the 32 candidates' J_tot moved by at most
1.5e-5 (relative)."""

OSQP_OPTIONS = {
    "eps_abs": 1e-5,
    "eps_rel": 1e-5,
    "polishing": 1,
    "verbose": 0,
    "max_iter": 4000,
}
"""OSQP settings of the step QP."""


def _evaluate(
    program: ReproductionProgram, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hand P (K, 3) m, J (K, 3, 4) m/rad and table margins M (K, N) m, JM (K, N, 4) m/rad."""
    return program.table.evaluate(program.kinematics, program.arm, X)


# -- Gauss-Newton SQP over a Drake QP --------------------------------------------------
class Objective:
    """What a Gauss-Newton run minimises: its merit value and its model's weights.

    ``"surrogate"``: the least-squares surrogate (fixed weights, the program's
    costs). ``"fixed_time"``: eq. 4 at the knots (``program.knot_goal_cost``, the
    fixed time base) plus the same smoothness term, with iteratively reweighted
    least-squares models (``terms.GoalTerm.irls_weight``). ``"exact"``: the exact eq. 4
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
        self._aligned: dict[bytes, tuple[float, tuple[np.ndarray, ...]]] = {}

    def _alignment(self, X: np.ndarray) -> tuple[float, tuple[np.ndarray, ...]]:
        """Exact goal cost (alpha . G over the goals that vary within a candidate) of knots X
        and each knot model's targets at the knots' aligned model times."""
        key = X.tobytes()
        if key not in self._aligned:
            program = self.program
            reference, time_s = program.reference, program.reference.time_s
            Q = densify(program.knot_times, X, time_s)
            H = hand_positions(program.kinematics, program.arm, Q)
            joint_times, hand_times = reference.model_times(time_s, Q, H)
            G = goal_costs(
                reference,
                program.arm,
                time_s,
                Q,
                H,
                alignment=(joint_times, hand_times),
                goals=program.goals,
            )
            knots = program.knot_times
            joint_at = np.column_stack(
                [np.interp(knots, time_s, joint_times[:, i]) for i in range(4)]
            )
            hand_at = np.interp(knots, time_s, hand_times)
            targets = tuple(
                goal.target_at(reference, joint_at, hand_at) for goal in program.terms.goals
            )
            varies = [i for i, goal in enumerate(program.goals) if goal.varies]
            value = float(np.dot(program.alpha[varies], G[varies]))
            if len(self._aligned) >= 2:  # keep the current and the trial knots
                del self._aligned[next(iter(self._aligned))]
            self._aligned[key] = (value, targets)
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
        return terms.value(X, P) - terms.value(Y, P_lin)

    def value(self, X: np.ndarray, P: np.ndarray) -> float:
        terms = self.program.terms
        if self.kind == "surrogate":
            return terms.value(X, P)
        smooth = terms.smooth_weight * float(np.sum(np.diff(X, axis=0) ** 2))
        if self.kind == "exact":
            return self._alignment(X)[0] + smooth
        return knot_goal_cost(terms, X, P) + smooth

    def weights(self, X: np.ndarray, P: np.ndarray, *, align: bool = True) -> tuple[GoalTerm, ...]:
        """The model at knots X with hand P: each goal's knot model with its weights and
        targets; ``align=False`` keeps the fixed-time targets (while an infeasible start is
        restored, only the constraints matter)."""
        goals = self.program.terms.goals
        if self.kind == "surrogate":
            return goals
        targets = tuple(goal.target for goal in goals)
        if self.kind == "exact" and align:
            targets = self._alignment(X)[1]
        models = []
        for goal, target in zip(goals, targets, strict=True):
            model = goal.with_model(goal.weight, target)
            weight = model.irls_weight(
                model.errors(X, P), off_slope=IRLS_OFF_SLOPE, floor_fraction=IRLS_FLOOR_FRACTION
            )
            models.append(model.with_model(weight))
        return tuple(models)


def step_qp_solver(name: str) -> tuple[object, SolverOptions]:
    """Drake's QP solver ``name`` (``"clarabel"`` or ``"osqp"``) with the step QP's options."""
    options = SolverOptions()
    if name == "clarabel":
        solver = ClarabelSolver()
        for key, value in CLARABEL_OPTIONS.items():
            options.SetOption(solver.solver_id(), key, value)
        return solver, options
    if name != "osqp":
        raise SolveError(f"unknown step QP solver {name!r}", solver="gauss_newton", status=name)
    solver = OsqpSolver()
    for key, value in OSQP_OPTIONS.items():
        options.SetOption(solver.solver_id(), key, value)
    return solver, options


class StepProgram:
    """The step QP of :class:`GaussNewtonQP` as one Drake ``MathematicalProgram``.

    Few bindings keep Drake's per-solve conversion to the QP solver cheap: one quadratic cost
    per knot (over ``(y_k-1, y_k)``: its Gauss-Newton model plus the smoothness of
    the interval that ends there), the joint limits as one bounding box, the velocity and
    acceleration limits as one sparse linear constraint, and one linear constraint per knot holding
    its linearised rows; each solve updates only the coefficients
    (:meth:`GaussNewtonQP.push`).
    """

    def __init__(
        self,
        program: ReproductionProgram,
        smooth: np.ndarray,
        n_rows: int,
    ) -> None:
        K = program.knots
        self.prog = MathematicalProgram()
        self.y = [self.prog.NewContinuousVariables(4, f"y{k}") for k in range(K)]
        eye = np.eye(4)
        self.costs = [self.prog.AddQuadraticCost(eye, np.zeros(4), self.y[0], is_convex=True)]
        for k in range(1, K):
            pair = np.concatenate([self.y[k - 1], self.y[k]])
            self.costs.append(self.prog.AddQuadraticCost(smooth, np.zeros(8), pair, is_convex=True))
        every = np.concatenate(self.y)
        self.prog.AddBoundingBoxConstraint(program.lower.ravel(), program.upper.ravel(), every)
        D, bound = motion_rows(program)  # velocity and acceleration limits, the held end
        self.prog.AddLinearConstraint(D.tocsc(), -bound, bound, every)
        self.n_rows = n_rows
        self.rows = [None] + [
            self.prog.AddLinearConstraint(
                np.zeros((n_rows, 4)), np.full(n_rows, -np.inf), np.full(n_rows, np.inf), y
            )
            for y in self.y[1:]
        ]
        self.solver, self.options = step_qp_solver(STEP_QP_SOLVER)

    def clear_rows(self) -> None:
        """Every knot's linearised rows back to none (0 within (-inf, inf))."""
        zero, free = np.zeros((self.n_rows, 4)), np.full(self.n_rows, np.inf)
        for row in self.rows[1:]:
            row.evaluator().UpdateCoefficients(zero, -free, free)


class GaussNewtonQP:
    """The step QP of the Gauss-Newton SQP, built once per program and updated in place.

    Its variables are the new knots y (K, 4) (not the step), so the joint limits,
    the start and the velocity limits are constant bounds. Each knot has its
    linearised table-clearance rows (the ``TABLE_ROWS`` lowest points within
    ``TABLE_WINDOW_M`` of their bounds) and its linearised collision row. The QP is
    one Drake program (:class:`StepProgram`), solved by ``STEP_QP_SOLVER``.
    """

    def __init__(self, program: ReproductionProgram) -> None:
        K = program.knots
        self.program = program
        ws = program.terms.smooth_weight
        eye = np.eye(4)
        self.smooth = 2.0 * ws * np.block([[eye, -eye], [-eye, eye]])  # (8, 8) per interval
        self.velocity_step = program.velocity_steps
        self.motion = motion_rows(program)  # (D, bound): |D y| <= bound
        n_table = min(TABLE_ROWS, program.table.size)
        n_rows = n_table + (program.collision is not None) + (program.end_reach is not None)
        self.table_rows = n_table
        self.A = np.zeros((K, n_rows, 4))  # the per-knot rows: lb <= A y_k <= ub
        self.lb = np.full((K, n_rows), -np.inf)
        self.ub = np.full((K, n_rows), np.inf)
        self.H8 = np.zeros((K, 8, 8))  # the per-knot costs over (y_k-1, y_k)
        self.b8 = np.zeros((K, 8))
        self.reach = program.kinematics.reach(program.arm)
        self.collision = None if program.collision is None else collision_rows(program)
        self.qp = StepProgram(program, self.smooth, n_rows)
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

    def forget_missed_collisions(self, X: np.ndarray) -> bool:
        """Check the minimum-distance constraint exactly at every knot of X (K, 4); where it
        is broken at a knot the screening skipped, forget that knot's screening so that its
        next evaluation linearises it; False when nothing is broken.

        The screening skips a knot while its arm has moved less than its last clearance,
        which is sound for exact distances; Drake's box-box signed distance (GJK) can jump
        by a centimetre under a 2 mm motion, so a run checks its end once exactly."""
        program = self.program
        if program.collision is None:
            return False
        Q = program.plant_positions(X)
        bound = 1.0 + FEASIBILITY_TOLERANCE["collision"]
        missed = [k for k in range(1, len(X)) if program.collision.value(Q[k]) > bound]
        for k in missed:
            self.collision_at[k], self.row_at[k], self.clearance[k] = None, None, 0.0
        return bool(missed)

    def reset(self) -> None:
        """Forget the previous solve's linearisations and collision screening."""
        K = self.program.knots
        self.extra = np.zeros((K, self.program.table.size))  # tightened clearance bounds, m
        self.collision_at: list[np.ndarray | None] = [None] * K  # knots at last evaluation
        self.corners_at: np.ndarray | None = None  # their arm corners (K, N, 3) m
        self.row_at: list[tuple | None] = [None] * K  # linearisation made there, if near
        self.clearance = np.zeros(K)
        self.on = np.zeros(K, dtype=bool)  # knots whose constraint has an active row
        self.A[:] = 0.0
        self.lb[:] = -np.inf
        self.ub[:] = np.inf
        self.qp.clear_rows()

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
        Q, penalty = None, self.collision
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
                near = penalty.at(Q[k])
                if near[0] >= NEAR_PENALTY:  # still near
                    self.row_at[k] = (k, *near, X[k].copy())
                    rows.append(self.row_at[k])
                    continue
            distance = program.collision.clearance(Q[k])
            self.clearance[k] = distance - NEAR_CONTACT_M
            self.row_at[k] = None
            if self.clearance[k] <= 0.0:
                value, gradient = near or penalty.at(Q[k])
                self.row_at[k] = (k, value, gradient, X[k].copy())
                rows.append(self.row_at[k])
        return rows

    def push(
        self, H: np.ndarray, b: np.ndarray, active: np.ndarray, *, smooth: bool = True
    ) -> None:
        """Write the step model (H, b) and the active rows into the step program's bindings."""
        K = len(H)
        H8, b8 = self.H8, self.b8
        H8[1:] = self.smooth if smooth else 0.0
        H8[1:, 4:, 4:] += 2.0 * H[1:]
        b8[1:, 4:] = 2.0 * b[1:]
        qp = self.qp
        qp.costs[0].evaluator().UpdateCoefficients(2.0 * H[0], 2.0 * b[0])
        for k in range(1, K):
            qp.costs[k].evaluator().UpdateCoefficients(H8[k], b8[k])
        A, lb, ub = self.A, self.lb, self.ub
        for k in np.flatnonzero(active | self.on):
            if k > 0:
                qp.rows[k].evaluator().UpdateCoefficients(A[k], lb[k], ub[k])
        self.on = active.copy()

    def step(
        self,
        X: np.ndarray,
        evaluation: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray],
        W: tuple[GoalTerm, ...],
        mu: float,
        rows: list,
    ) -> tuple[np.ndarray | None, str]:
        """The new knots (K, 4) rad of one damped Gauss-Newton step (or None) and the QP
        solver's status.

        Minimises ``sum W e(y)^2 + mu |y - x|^2`` with e linearised at x (the
        smoothness exactly) over y; ``evaluation`` is ``_evaluate(program, X)``.
        """
        P, J = evaluation[:2]
        model = self.program.terms.with_goals(W)
        H, g = model.gauss_newton(X, P, J, smooth=False)
        idx = np.arange(4)
        H[:, idx, idx] += mu * float(np.mean(H[:, idx, idx]))  # damping relative to the model
        b = g - np.einsum("kij,kj->ki", H, X)  # gradient at y = 0 of the model
        return self._solve(X, H, b, self._linearise(X, evaluation, rows), smooth=True)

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
        return self._solve(X, H, -X, self._linearise(X, evaluation, rows), smooth=False)

    def onto_motion_limits(self, X: np.ndarray) -> np.ndarray:
        """The knots nearest X (K, 4) within the joint limits and the motion rows (velocity,
        acceleration, the held end): a start that breaks them (a baseline does not end at
        rest) is moved onto them before a run, with no table or collision row yet
        (call after :meth:`reset`); a start within them is returned as it is, without a QP."""
        K = len(X)
        inside = np.array_equal(np.clip(X, self.program.lower, self.program.upper), X)
        if inside and self._motion_violation(X) <= 0.0:
            return X
        H = np.broadcast_to(np.eye(4), (K, 4, 4)).copy()
        Y, _ = self._solve(X, H, -X, np.zeros(K, dtype=bool), smooth=False)
        return X if Y is None else Y

    def _linearise(self, X: np.ndarray, evaluation: tuple, rows: list) -> np.ndarray:
        """Fill the per-knot rows (A, lb, ub) with the table, collision and end-reach
        constraints linearised at X (``evaluation = _evaluate(program, X)``); returns the
        knots that have an active row."""
        P, J, M, JM = evaluation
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
        if self.program.end_reach is not None:  # |p(y_K) - t| ~ |d| + n' J (y_K - x_K) <= R
            target, radius = self.program.end_reach
            d = P[-1] - target
            n = d / max(float(np.linalg.norm(d)), 1e-12)
            row = n @ J[-1]
            A[-1, -1] = row
            ub[-1, -1] = radius - END_REACH_MARGIN_M - float(np.linalg.norm(d)) + row @ X[-1]
            active[-1] = True
        return active

    def _solve(
        self, X: np.ndarray, H: np.ndarray, b: np.ndarray, active: np.ndarray, *, smooth: bool
    ) -> tuple[np.ndarray | None, str]:
        """Minimise ``sum_k y_k' H_k y_k + 2 b_k' y_k`` (plus the smoothness, if ``smooth``)
        over the rows set by :meth:`_linearise`, with Drake's ``STEP_QP_SOLVER``."""
        self.push(H, b, active, smooth=smooth)
        qp = self.qp
        result = qp.solver.Solve(qp.prog, X.ravel(), qp.options)
        status = result.get_solution_result().name
        if not result.is_success():
            return None, status
        # the QP solver meets the rows to its tolerance: the nearest knots that meet the
        # linear ones exactly
        Y = self._exactly_within_limits(np.asarray(result.get_x_val()).reshape(len(X), 4))
        if self._motion_violation(Y) > MOTION_TOLERANCE:  # a failed step, not a bad one
            return None, f"{status}, off the motion limits"
        return Y, status

    def _motion_violation(self, Y: np.ndarray) -> float:
        """Largest excess (rad) of knots Y (K, 4) over the motion rows' bounds."""
        D, bound = self.motion
        return float(np.max(np.abs(D @ Y.ravel()) - bound, initial=0.0))

    def _exactly_within_limits(self, Y: np.ndarray) -> np.ndarray:
        """Knots Y (K, 4) moved onto the joint, velocity and acceleration limits, which the QP
        solver meets only to its tolerance (OSQP's 1e-5 broke the velocity limit by 1e-3 rad/s
        at K = 200). Knots that are already within the motion rows to a tenth of
        ``MOTION_TOLERANCE`` are only clipped to the joint limits. Otherwise, knot by knot
        from the fixed start (at rest before it), each is clamped
        to the limits intersected with the velocity step from the one before and the
        acceleration window the two before allow (where the last would empty the window,
        the first two decide: never empty, the knot before is within them)."""
        program, Y = self.program, Y.copy()
        Y[0] = program.lower[0]
        clipped = np.clip(Y, program.lower, program.upper)
        if self._motion_violation(clipped) <= 0.1 * MOTION_TOLERANCE:
            return clipped
        accel = program.acceleration_step
        for k in range(1, len(Y)):
            step = self.velocity_step[k - 1]
            low = np.maximum(program.lower[k], Y[k - 1] - step)
            high = np.minimum(program.upper[k], Y[k - 1] + step)
            coast = 2.0 * Y[k - 1] - Y[max(k - 2, 0)]  # the same velocity as before
            tight_low, tight_high = np.maximum(low, coast - accel), np.minimum(high, coast + accel)
            ok = tight_low <= tight_high
            Y[k] = np.clip(Y[k], np.where(ok, tight_low, low), np.where(ok, tight_high, high))
        return Y


def _linearised_violation(program: ReproductionProgram, E: tuple, rows: list) -> float:
    """Constraint violation seen by a Gauss-Newton run at an evaluation E (``_evaluate``):
    table clearance (cm below the bounds, margins M (K, N) m), collision (penalty above
    1 + tolerance) at the screened knots and the end reach (cm beyond its radius, when
    the program has one); 0 when feasible."""
    M = E[2]
    table = max(-float(np.min(M[1:])) - FEASIBILITY_TOLERANCE["table"], 0.0) / 0.01
    if program.end_reach is not None:
        target, radius = program.end_reach
        beyond = float(np.linalg.norm(E[0][-1] - target)) - radius
        table = max(table, (beyond - FEASIBILITY_TOLERANCE["end_reach"]) / 0.01)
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
        Further initial knots: a full run goes from X0 and from each of them, and the
        feasible end with the lowest merit wins (ties: the first; X0's run when none
        ends feasible). All of them share the one ``max_time_s``.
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

    def left() -> float:
        return max_time_s - (time.perf_counter() - start)

    best, spent, capped = None, 0, False
    for X in (X0, *starts):  # a full run from each; the lowest merit wins (ties: the first)
        raw, merit = _gauss_newton(program, X, tolerance, left(), objective, restore_only)
        spent += raw.iterations
        capped = capped or raw.time_capped
        if best is None or (raw.success and (not best[0].success or merit < best[1])):
            best = (raw, merit)
    return replace(best[0], iterations=spent, time_capped=capped)


def _gauss_newton(
    program: ReproductionProgram,
    X0: np.ndarray,
    tolerance: float,
    max_time_s: float,
    objective: str,
    restore_only: bool,
) -> tuple[RawSolution, float]:
    """One Gauss-Newton run (:func:`gauss_newton` without ``starts``) and its end merit:
    steps (restoring feasibility first, then optimising), then up to ``DENSE_REPAIRS``
    rounds of repairing dips of the dense trajectory into the table, each followed by
    more steps."""
    run = _Run(program, X0, tolerance, max_time_s, objective, restore_only)
    for repair in range(DENSE_REPAIRS + 1):
        run.steps(repair)
        if not run.repair_dense_dips(repair):
            break
    return run.result()


class _Run:
    """One Gauss-Newton run's state: the knots X with their evaluation E, collision rows and
    linearised violation v, the merit f (inf while infeasible), the damping mu, the status
    and the iteration budget (``limit`` plus ``restoring`` while a start is restored)."""

    def __init__(
        self,
        program: ReproductionProgram,
        X0: np.ndarray,
        tolerance: float,
        max_time_s: float,
        objective: str,
        restore_only: bool,
    ) -> None:
        self.start = time.perf_counter()
        qp = program.cache.get("gauss_newton")
        if qp is None:
            qp = program.cache["gauss_newton"] = GaussNewtonQP(program)
        qp.reset()
        self.program, self.qp = program, qp
        self.model = Objective(program, objective)
        self.limit = MAX_ITERATIONS if objective == "surrogate" else MAX_ITERATIONS_EXACT
        if restore_only:  # only the restoration's own budget
            self.limit = 0
        self.tol = tolerance if objective == "surrogate" else max(tolerance, EXACT_TOLERANCE)
        self.max_time_s, self.restore_only = max_time_s, restore_only
        X = qp.onto_motion_limits(np.clip(X0, program.lower, program.upper))
        self.X, self.E = X, self.evaluate(X)
        self.damping = DAMPING[objective]
        self.rows = qp.collision_rows(X)
        self.v = _linearised_violation(program, self.E, self.rows)
        self.mu = self.damping.start if self.v > 0.0 else self.damping.feasible_start
        self.f = self.model.value(X, self.E[0]) if self.v == 0.0 else math.inf
        self.status, self.iterations, self.time_capped = AT_CAP, 0, False
        self.restoring = RESTORATION_ITERATIONS if restore_only else 0

    def evaluate(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        P, J, M, JM = _evaluate(self.program, X)
        return P, J, M - self.qp.extra, JM  # the margins against the (tightened) bounds

    def trial(self, Y: np.ndarray) -> tuple:
        """Knots Y clipped to the bounds, with their evaluation, collision rows,
        linearised violation and merit (only needed, and only computed, when feasible:
        the exact one costs an alignment)."""
        program = self.program
        X_t = np.clip(Y, program.lower, program.upper)
        E_t = self.evaluate(X_t)
        rows_t = self.qp.collision_rows(X_t)
        v_t = _linearised_violation(program, E_t, rows_t)
        return X_t, E_t, rows_t, v_t, self.model.value(X_t, E_t[0]) if v_t == 0.0 else math.inf

    def steps(self, repair: int) -> None:
        """Steps until the budget, the clock, convergence or a stall ends this round."""
        while self.iterations < self.limit + self.restoring:
            if self.restore_only and self.v == 0.0:
                self.status = "restored"
                return
            if time.perf_counter() - self.start > self.max_time_s:  # the safety net only
                self.status, self.time_capped = SAFETY_NET_STATUS, True
                return
            self.iterations += 1
            if not self.step(repair):
                return

    def step(self, repair: int) -> bool:
        """One damped step, kept or rejected; False when the run is to stop."""
        qp, model, damping = self.qp, self.model, self.damping
        X, E, v = self.X, self.E, self.v
        Y, qp_status = qp.step(X, E, model.weights(X, E[0], align=v == 0.0), self.mu, self.rows)
        if Y is None:  # a more damped step QP is better conditioned: retry as a rejection
            self.status = f"step QP failed: {qp_status}"
            self.mu *= damping.up
            return self.mu <= MU_MAX
        self.status = AT_CAP  # (until something else ends the run)
        X_new, E_new, rows_new, v_new, f_new = self.trial(Y)
        # what the QP's own step gains in the model (before a correction moves it)
        predicted = model.predicted_decrease(X, E, X_new)
        if 0.0 < v_new <= CORRECTION_VIOLATION:  # just outside: correct the step
            Y, _ = qp.project(X_new, E_new, rows_new)
            corrected = self.trial(Y) if Y is not None else None
            if corrected is not None and corrected[3] == 0.0:
                X_new, E_new, rows_new, v_new, f_new = corrected
        if v > 0.0:  # restoring feasibility (an infeasible warm start): any less violation
            better = v_new < v
            self.restoring = min(self.restoring + 1, RESTORATION_ITERATIONS * (repair + 1))
        else:
            better = v_new == 0.0 and f_new <= self.f
        if better:
            decrease = self.f - f_new
            trusted = self.mu <= damping.start  # a heavily damped step's small gain is no sign
            self.X, self.E, self.f, self.rows, self.v = X_new, E_new, f_new, rows_new, v_new
            self.mu = max(self.mu * damping.down, MU_MIN)
            if v == 0.0 and trusted and decrease <= self.tol * max(f_new, 1e-12):
                self.status = "converged"
                return False
            return True
        if (
            v == 0.0
            and v_new == 0.0
            and self.mu <= damping.start  # a damped model predicts little whatever is left
            and predicted <= self.tol * self.f
        ):
            self.status = "converged"  # the model sees no more to gain
            return False
        if v_new > 0.0:  # keep the old rows, add the new contacts, linearised where met
            known = {row[0] for row in self.rows}
            self.rows = self.rows + [row for row in rows_new if row[0] not in known]
        self.mu *= damping.up
        if self.mu > MU_MAX:
            self.status = "stalled (no decrease at any damping)"
            return False
        return True

    def repair_dense_dips(self, repair: int) -> bool:
        """Where the dense trajectory of feasible knots dips into the table, tighten those
        knots' bounds, and where a knot the collision screening skipped is in collision,
        linearise it (the knots are then infeasible: the next round restores and goes on);
        False when there is nothing to repair, or no round left."""
        if self.restore_only or self.v > 0.0 or repair == DENSE_REPAIRS:
            return False
        dips = self.qp.tighten_dense_dips(self.X)
        if not (self.qp.forget_missed_collisions(self.X) or dips):
            return False
        self.limit = self.iterations - self.restoring + DENSE_REPAIR_ITERATIONS
        self.E = self.evaluate(self.X)
        self.rows = self.qp.collision_rows(self.X)
        self.v = _linearised_violation(self.program, self.E, self.rows)
        self.f = self.model.value(self.X, self.E[0]) if self.v == 0.0 else math.inf
        self.status = AT_CAP
        return True

    def result(self) -> tuple[RawSolution, float]:
        status = self.status + (" (infeasible)" if self.v > 0.0 else "")
        usable = self.v == 0.0  # feasible: kept steps, or a feasible start no step improves on
        raw = RawSolution(self.X, usable, status, self.iterations, time_capped=self.time_capped)
        return raw, self.f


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
