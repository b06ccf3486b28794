"""The Gauss-Newton SQP: the default solver of a reproduction program.

``gauss_newton`` (the solver ``"gauss_newton"``) minimises the *exact* eq. 4 cost,
the one the result is scored by (the dense trajectory, Viterbi-aligned; the
constant laterality term left out), plus the smoothness term. Each iteration
builds a least-squares model of it (``objective.Objective``): the Viterbi alignment of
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
correction, ``step_qp.GaussNewtonQP.project``) and then judged; without it a run on a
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
with the weights and targets of the objective. The step QP is one dense QP solved by
DAQP (``dense_qp``; Drake's Clarabel or OSQP on ``step_qp.StepProgram``, a Drake
``MathematicalProgram`` built once per program and updated in place, are the
alternatives: ``step_qp.STEP_QP_SOLVERS``). Levenberg damping mu is relative to the model's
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

from drake_imit.reproduction.feasibility import FEASIBILITY_TOLERANCE
from drake_imit.reproduction.objective import Objective
from drake_imit.reproduction.program import RawSolution, ReproductionProgram
from drake_imit.reproduction.step_qp import GaussNewtonQP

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


DENSE_REPAIRS = 2
"""Rounds of tightening the knot bounds where the dense trajectory dips into the table."""


DENSE_REPAIR_ITERATIONS = 4
"""Gauss-Newton iterations granted to each round of tightening."""


RESTORATION_ITERATIONS = 10
"""Extra Gauss-Newton iterations allowed while an infeasible warm start is made feasible."""


CORRECTION_VIOLATION = 1.0
"""A trial step whose linearised violation (``_linearised_violation``: cm below the table,
or penalty above 1) is at most this is projected back before it is judged."""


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


def _evaluate(
    program: ReproductionProgram, X: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Hand P (K, 3) m, J (K, 3, 4) m/rad and table margins M (K, N) m, JM (K, N, 4) m/rad."""
    return program.table.evaluate(program.kinematics, program.arm, X)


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
        program,
        X0,
        tolerance=tolerance,
        max_time_s=max_time_s,
        objective="surrogate",
        starts=starts,
    )
