"""One step of the Gauss-Newton SQP: the step QP, with the table, collision and end-reach
rows linearised at the current knots (:class:`GaussNewtonQP`; the SQP loop is
:mod:`drake_imit.reproduction.gauss_newton`), solved by DAQP as one dense QP
(:mod:`drake_imit.reproduction.dense_qp`) or by a Drake QP solver on one Drake program
built once per program and updated in place (:class:`StepProgram`).
"""

from __future__ import annotations

import numpy as np
from pydrake.solvers import ClarabelSolver, MathematicalProgram, OsqpSolver, SolverOptions

from drake_imit.reproduction.dense_qp import DenseStepQP
from drake_imit.reproduction.feasibility import FEASIBILITY_TOLERANCE
from drake_imit.reproduction.program import (
    ReproductionProgram,
    collision_rows,
    dense_table_violation,
    densify,
    motion_rows,
)
from drake_imit.reproduction.terms import GoalTerm
from drake_imit.robot.clearance import arm_corners, corner_positions, pair_penalty
from drake_imit.util.errors import SolveError

TABLE_WINDOW_M = 0.05
"""The Gauss-Newton step linearises a table-clearance point only where it is within this
height (m) of its bound."""


DENSE_REPAIR_MARGIN_M = 5e-4
"""Extra height (m) given at the knots of an interval that dipped, beyond the dip itself."""


END_REACH_MARGIN_M = 1e-4
"""The linearised end-reach row aims this far (m) inside its radius (the hand's path is
curved in the joint angles)."""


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


COLLISION_MARGIN = 0.0
"""How far (penalty units) inside the bound the linearised minimum-distance row aims. 0.01
stalled the surrogate's run 0.2 % above SNOPT's and IPOPT's optimum on a candidate whose
optimum touches the bound (the steps aimed short of it and were rejected one by one);
at 0 the three agree, and the accepted steps are still checked against the exact
constraint."""


MOTION_TOLERANCE = 1e-10
"""Excess (rad) over the motion rows left after :meth:`GaussNewtonQP._exactly_within_limits`
that fails a step."""


STEP_QP_SOLVERS = ("daqp", "clarabel", "osqp")
"""The solvers of the step QPs: ``"daqp"`` (a dual active-set method for small dense QPs:
exact, to rounding, on its final active set), or, on the step QP as a Drake program,
Drake's ``"clarabel"`` (interior point: meets the rows to about 1e-8) or ``"osqp"``
(ADMM, 1e-5). ``docs/solvers.md``, "The default path is a Drake program, its steps dense
QPs", has their times and accuracy."""


STEP_QP_SOLVER = "daqp"
"""The default solver of the step QPs (one of ``STEP_QP_SOLVERS``)."""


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


def step_qp_solver(name: str) -> tuple[object, SolverOptions]:
    """Drake's QP solver ``name`` (``"clarabel"`` or ``"osqp"``) with the step QP's options."""
    options = SolverOptions()
    if name == "clarabel":
        solver = ClarabelSolver()
        for key, value in CLARABEL_OPTIONS.items():
            options.SetOption(solver.solver_id(), key, value)
        return solver, options
    if name != "osqp":
        raise SolveError(
            f"unknown Drake step QP solver {name!r} (one of clarabel, osqp)",
            solver="gauss_newton",
            status=name,
        )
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
        solver: str,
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
        self.solver, self.options = step_qp_solver(solver)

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
    solved by ``solver`` (one of ``STEP_QP_SOLVERS``): DAQP on the dense QP, or a Drake
    solver on one Drake program (:class:`StepProgram`, built at its first solve).
    """

    def __init__(self, program: ReproductionProgram, solver: str = STEP_QP_SOLVER) -> None:
        if solver not in STEP_QP_SOLVERS:
            raise SolveError(
                f"unknown step QP solver {solver!r} (one of {', '.join(STEP_QP_SOLVERS)})",
                solver="gauss_newton",
                status=solver,
            )
        K = program.knots
        self.program, self.solver = program, solver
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
        self.n_rows = n_rows
        self.dense = DenseStepQP(program.lower, program.upper, *self.motion)
        self._drake: StepProgram | None = None
        self.reset()

    @property
    def qp(self) -> StepProgram:
        """The step QP as one Drake program (built at first use; a Drake solver's)."""
        if self._drake is None:
            self._drake = StepProgram(self.program, self.smooth, self.n_rows, self.solver)
            self.on = np.zeros(self.program.knots, dtype=bool)  # its rows are all clear
        return self._drake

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
        if self._drake is not None:
            self._drake.clear_rows()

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

    def _pair_costs(self, H: np.ndarray, b: np.ndarray, *, smooth: bool) -> None:
        """The per-interval costs (``H8``, ``b8``) of the step model (H, b) over knot pairs."""
        H8, b8 = self.H8, self.b8
        H8[1:] = self.smooth if smooth else 0.0
        H8[1:, 4:, 4:] += 2.0 * H[1:]
        b8[1:, 4:] = 2.0 * b[1:]

    def push(
        self, H: np.ndarray, b: np.ndarray, active: np.ndarray, *, smooth: bool = True
    ) -> None:
        """Write the step model (H, b) and the active rows into the step program's bindings."""
        K = len(H)
        self._pair_costs(H, b, smooth=smooth)
        H8, b8 = self.H8, self.b8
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
        over the rows set by :meth:`_linearise`, with the QP's ``solver``."""
        if self.solver == "daqp":
            self._pair_costs(H, b, smooth=smooth)
            rows = (self.A, self.lb, self.ub)
            dense = self.dense.assemble(2.0 * H[0], 2.0 * b[0], self.H8, self.b8, rows, active)
            y, _, status = dense.solve()
        else:
            self.push(H, b, active, smooth=smooth)
            qp = self.qp
            result = qp.solver.Solve(qp.prog, X.ravel(), qp.options)
            status = result.get_solution_result().name
            y = np.asarray(result.get_x_val()) if result.is_success() else None
        if y is None:
            return None, status
        # the QP solver meets the rows to its tolerance: the nearest knots that meet the
        # linear ones exactly
        Y = self._exactly_within_limits(y.reshape(len(X), 4))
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
