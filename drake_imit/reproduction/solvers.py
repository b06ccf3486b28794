"""Solving a reproduction program: one interface over five solvers, with fallback.

``solve_program(program, name, initial_guess)`` runs one solver and returns a
:class:`ProgramResult` scored by the exact eq. 4 cost; ``reproduce`` tries the
scenario's solvers in order until one succeeds and never returns something
worse (exact J_tot) than the warm start.

Solvers (``scenario.SOLVER_NAMES``):

- ``"gauss_newton"``, ``"gauss_newton_surrogate"``: the Gauss-Newton SQP of
  :mod:`drake_imit.reproduction.gauss_newton` (the default), on the exact eq. 4 cost and on
  the least-squares surrogate.
- ``"snopt"``, ``"ipopt"``, ``"nlopt"`` (SLSQP): the built program itself.
- ``"scipy"``: ``scipy.optimize.least_squares`` (dogbox, sparse analytic
  Jacobian) on the same residuals, an outside reference. It handles bounds only
  (limits, start); velocity, table and collision constraints are checked after
  the fact and a violation is reported as a failure.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.optimize
import scipy.sparse
from pydrake.solvers import IpoptSolver, NloptSolver, SnoptSolver, SolverOptions

from drake_imit.io.scenario import SOLVER_NAMES, SolverSettings
from drake_imit.reproduction.baseline import BaselineResult
from drake_imit.reproduction.candidates import Candidate
from drake_imit.reproduction.cost import goal_costs, total_cost
from drake_imit.reproduction.drake_nlp import drake_program
from drake_imit.reproduction.feasibility import (
    FEASIBILITY_TOLERANCE,
    constraint_violations,
    is_feasible,
)
from drake_imit.reproduction.gauss_newton import gauss_newton, gauss_newton_surrogate
from drake_imit.reproduction.program import (
    RawSolution,
    ReproductionProgram,
    build_program,
    exact_cost,
    hand_at_knots,
    knots_from_dense,
    start_knots,
)
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.robot.robot_model import ArmKinematics, ArmLimits
from drake_imit.util.errors import SolveError

TIME_CAP_SLACK_S = 0.25
"""A solver that returns this much (s) after its time cap has its overrun noted in its
status (it is still used: the cap is the solver's own option)."""

SNOPT_MAJOR_ITERATIONS = 500
"""SNOPT's major-iteration cap (its own default is 1000). With the time cap a safety net
only, the iteration caps decide where a Drake NLP solve stops, so the same program gives
the same answer on any machine; the default program (25 knots) needs 20-60 major
iterations."""

IPOPT_MAX_ITERATIONS = 1000
"""IPOPT's iteration cap (``max_iter``; its own default is 3000); the default program needs
30-150."""

NLOPT_MAX_EVALUATIONS = 2000
"""NLopt's cap on objective evaluations (``maxeval``; NLopt has none of its own)."""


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
        Gauss-Newton steps, or scipy's Jacobian evaluations.
    evaluations : int or None
        Evaluations of the objective with its gradient (the Drake NLP solvers, scipy).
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
        See ``feasibility.constraint_violations`` (of the solver's own solution).
    attempts : tuple of (str, str)
        (solver, status) of every solver tried, in order.
    solve_time_s : float
        Wall time in all the solvers tried, seconds (``time_s`` is the last one's;
        equal for a single solve), without building the program or scoring the answers.
    knot_times : array, shape (K,), seconds
        The program's knot times.
    time_capped : bool
        Some solver tried stopped at the wall-clock safety net (``max_time_s``) rather than
        on its iteration caps and tolerances: the answer depends on the machine's speed.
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
    knot_times: np.ndarray | None = None
    evaluations: int | None = None
    time_capped: bool = False

    def as_dict(self) -> dict:
        """The ``program`` entry of ``results.json`` (``docs/design.md`` keys first)."""
        return {
            "solver": self.solver,
            "success": bool(self.success),
            "status": self.status,
            "time_s": float(self.time_s),
            "solve_time_s": float(self.solve_time_s),
            "iterations": self.iterations,
            "evaluations": self.evaluations,
            "used_warm_start": bool(self.used_warm_start),
            "warm_start_feasible": bool(self.warm_start_feasible),
            "solution_J_tot": float(self.solution_J_tot),
            "time_capped": bool(self.time_capped),
            "attempts": [{"solver": name, "status": status} for name, status in self.attempts],
        }


# -- scipy least_squares (outside reference) ----------------------------------------
def _residuals_and_jacobian(
    program: ReproductionProgram,
) -> tuple[Callable[[np.ndarray], np.ndarray], Callable[[np.ndarray], scipy.sparse.csr_matrix]]:
    """Residual r(z) and its sparse Jacobian over the free knots z = X[1:].ravel(), both from
    the program's one least-squares evaluator (``evaluators.LeastSquaresTerms``)."""
    terms, rest = program.terms, program.rest_posture
    cache: dict[str, object] = {}

    def evaluate(z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        key = z.tobytes()
        if cache.get("key") != key:
            X = np.vstack([rest, z.reshape(-1, 4)])
            P, J, _, _ = program.table.evaluate(program.kinematics, program.arm, X)
            cache.update(key=key, value=(X, P, J))
        return cache["value"]  # type: ignore[return-value]

    def residual(z: np.ndarray) -> np.ndarray:
        X, P, _ = evaluate(z)
        return terms.residuals(X, P)

    def jacobian(z: np.ndarray) -> scipy.sparse.csr_matrix:
        X, _, J = evaluate(z)
        return terms.residual_jacobian(X, J)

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
    return RawSolution(X, bool(result.success), result.message, int(result.njev), int(result.nfev))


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


SNOPT_OPTIMALITY_FLOOR = 1e-5
"""Smallest major optimality tolerance handed to SNOPT. Its test is relative to the size
of the multipliers, and SNOPT's guide advises raising it when a run ends in "info 41:
current point cannot be improved": at 1e-6 it did so on Romeo's right-ipsilateral-dots
goal-directed right-arm program (convex-hull distance rows, whose gradient jumps across
hull faces) at the point IPOPT reports optimal (surrogate equal to 9 digits). On the
synthetic bench 1e-5 ends at the objective of 1e-6 to 7 digits in 0.6x the evaluations
(``docs/solvers.md``, "What made SNOPT and IPOPT fast")."""


def _drake_solver(name: str, tolerance: float, max_time_s: float) -> tuple[object, SolverOptions]:
    options = SolverOptions()
    if name == "snopt":
        solver = SnoptSolver()
        for key, value in (
            ("Major optimality tolerance", max(tolerance, SNOPT_OPTIMALITY_FLOOR)),
            ("Major feasibility tolerance", 1e-7),
            ("Major iterations limit", SNOPT_MAJOR_ITERATIONS),
            ("Time limit", max_time_s),  # the safety net: CPU s, checked per major iteration
            ("Timing level", 3),  # Drake sets it to 0, which turns SNOPT's clock (and limit) off
        ):
            options.SetOption(solver.solver_id(), key, value)
    elif name == "ipopt":
        solver = IpoptSolver()
        for key, value in (
            ("tol", tolerance),
            ("max_iter", IPOPT_MAX_ITERATIONS),
            ("max_cpu_time", max_time_s),  # the safety net
            ("print_level", 0),
            ("mu_strategy", "adaptive"),  # 0.9 -> 0.6 s at K = 25, 3.4 -> 2.2 s at K = 50
        ):
            options.SetOption(solver.solver_id(), key, value)
    else:
        solver = NloptSolver()
        options.SetOption(solver.solver_id(), NloptSolver.AlgorithmName(), "LD_SLSQP")
        options.SetOption(solver.solver_id(), NloptSolver.MaxEvalName(), NLOPT_MAX_EVALUATIONS)
        options.SetOption(solver.solver_id(), NloptSolver.MaxTimeName(), max_time_s)  # safety net
        options.SetOption(solver.solver_id(), NloptSolver.XRelativeToleranceName(), tolerance)
    return solver, options


NLOPT_MAXTIME_REACHED = 6
"""NLopt's result code for a stop at its time limit (``nlopt.h``: NLOPT_MAXTIME_REACHED)."""


def _hit_time_cap(name: str, result: object, details: object) -> bool:
    """Whether a Drake NLP solve stopped at its time cap (the safety net)."""
    if name == "snopt":
        return details.info == 34
    if name == "ipopt":
        return "time" in details.ConvertStatusToString().lower()
    return details.status == NLOPT_MAXTIME_REACHED


def _drake_solve(name: str) -> Callable[..., RawSolution]:
    def solve(
        program: ReproductionProgram, X0: np.ndarray, *, tolerance: float, max_time_s: float
    ) -> RawSolution:
        solver, options = _drake_solver(name, tolerance, max_time_s)
        if not solver.available() or not solver.enabled():
            return RawSolution(X0, False, "unavailable", None)
        drake = drake_program(program, X0)
        result = solver.Solve(drake.prog, drake.guess(X0), options)
        evaluations = drake.evaluations[0]
        X = drake.knots(program.rest_posture, result.GetSolution(drake.z))
        details = result.get_solver_details()
        status = result.get_solution_result().name
        if name == "ipopt":
            status += f" ({details.ConvertStatusToString()})"
        elif name == "snopt":
            status += f" (info {details.info}{SNOPT_INFO.get(details.info, '')})"
        else:
            status += f" (status {details.status})"
        capped = _hit_time_cap(name, result, details)
        return RawSolution(X, bool(result.is_success()), status, None, evaluations, capped)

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
    raw, elapsed = _run_solver(program, solver, X0, tolerance, max_time_s, starts)
    own = _judged(program, raw, X0, elapsed, max_time_s)
    warm = _Scored.of_warm_start(program, X0, fallback, fallback_goal_costs)
    # The warm start wins only if it is better AND a valid reproduction: a baseline
    # that goes through the table or the torso does not beat a feasible answer.
    use_warm = (not own.success) or (warm.J_tot < own.J_tot and warm.feasible)
    kept = warm if use_warm else own
    return ProgramResult(
        solver=solver,
        success=own.success,
        status=own.status,
        iterations=raw.iterations,
        evaluations=raw.evaluations,
        time_s=elapsed,
        solve_time_s=elapsed,
        joint_angles=kept.joint_angles,
        hand_path=kept.hand_path,
        goal_costs=kept.goal_costs,
        J_tot=kept.J_tot,
        surrogate=kept.surrogate,
        used_warm_start=use_warm,
        warm_start_feasible=warm.feasible,
        knot_angles=kept.knots,
        solution_J_tot=own.J_tot,
        solution_surrogate=own.surrogate,
        violations=own.violations,
        attempts=((solver, own.status),),
        knot_times=program.knot_times,
        time_capped=raw.time_capped or elapsed > max_time_s,
    )


def _run_solver(
    program: ReproductionProgram,
    solver: str,
    X0: np.ndarray,
    tolerance: float,
    max_time_s: float,
    starts: Sequence[np.ndarray],
) -> tuple[RawSolution, float]:
    """The solver's raw answer and its wall time (s); a solver that throws is a failed
    attempt, not a crash."""
    start = time.perf_counter()
    try:
        options = {"starts": tuple(starts)} if starts and solver in MULTI_START_SOLVERS else {}
        raw = SOLVER_FUNCTIONS[solver](
            program, X0, tolerance=tolerance, max_time_s=max_time_s, **options
        )
    except Exception as error:  # any solver error is a failed attempt
        raw = RawSolution(X0, False, f"error: {str(error).splitlines()[0]}", None)
    return raw, time.perf_counter() - start


@dataclass(frozen=True)
class _Scored:
    """A knot trajectory scored on the program: its dense motion, exact eq. 4, surrogate,
    and (for a solver's answer) its constraint check, success and status."""

    knots: np.ndarray
    joint_angles: np.ndarray
    hand_path: np.ndarray
    goal_costs: np.ndarray
    J_tot: float
    surrogate: float
    feasible: bool
    success: bool = False
    status: str = ""
    violations: dict = field(default_factory=dict)

    @staticmethod
    def of_warm_start(
        program: ReproductionProgram,
        X0: np.ndarray,
        fallback: tuple[np.ndarray, np.ndarray] | None,
        fallback_goal_costs: np.ndarray | None,
    ) -> _Scored:
        """The dense warm start (by default the densified initial guess), scored."""
        if fallback is None:
            fallback = exact_cost(program, X0)[:2]
        if fallback_goal_costs is None:
            G = goal_costs(
                program.reference,
                program.arm,
                program.reference.time_s,
                *fallback,
                goals=program.goals,
            )
        else:
            G = np.asarray(fallback_goal_costs, dtype=float)
        X = knots_from_dense(program.reference.time_s, fallback[0], program.knot_times)
        return _Scored(
            knots=X,
            joint_angles=fallback[0],
            hand_path=fallback[1],
            goal_costs=G,
            J_tot=total_cost(program.alpha, G),
            surrogate=program.terms.value(X, hand_at_knots(program, X)),
            feasible=is_feasible(constraint_violations(program, X)),
        )


def _judged(
    program: ReproductionProgram,
    raw: RawSolution,
    X0: np.ndarray,
    elapsed: float,
    max_time_s: float,
) -> _Scored:
    """The solver's answer scored and checked: success needs the solver's own success,
    finite knots (else the initial guess stands in) and every constraint met; the status
    says what went wrong."""
    X = raw.knots
    finite = bool(np.all(np.isfinite(X)))
    if not finite:
        X = X0
    Q, H, G, J_tot = exact_cost(program, X)
    violations = constraint_violations(program, X)
    success = raw.success and finite and is_feasible(violations)
    status = raw.status if finite else f"{raw.status} (NaN in solution)"
    if elapsed > max_time_s + TIME_CAP_SLACK_S:  # the NLP solvers check their caps coarsely
        status += f" (took {elapsed:.1f} s against a {max_time_s:g} s cap)"
    if raw.success and finite and not success:
        bad = [k for k in violations if violations[k] > FEASIBILITY_TOLERANCE[k]]
        status += f" (violates {', '.join(bad)})"
    return _Scored(
        knots=X,
        joint_angles=Q,
        hand_path=H,
        goal_costs=G,
        J_tot=J_tot,
        surrogate=program.terms.value(X, hand_at_knots(program, X)),
        feasible=is_feasible(violations),
        success=success,
        status=status,
        violations=violations,
    )


@dataclass(frozen=True, eq=False)
class ReproductionRequest:
    """What the program of one candidate is built from, the same under every goal preference.

    Attributes
    ----------
    kinematics : ArmKinematics
        The robot at its scenario pose.
    candidate : Candidate
        Gives the moving arm.
    reference : ConditionReference
    rest_posture : array, shape (4,)
        Anatomical start posture of both arms, radians.
    limits : ArmLimits
        The moving arm's anatomical joint limits, radians.
    settings : SolverSettings
        Knots, solver order, tolerance and time cap (the scenario's ``[solver]``).
    solver : str, optional
        Try only this solver (still falling back to the warm start).
    with_collision : bool
        Add the minimum-distance constraint (``build_program``).
    """

    kinematics: ArmKinematics
    candidate: Candidate
    reference: ConditionReference
    rest_posture: np.ndarray
    limits: ArmLimits
    settings: SolverSettings
    solver: str | None = None
    with_collision: bool = True


def reproduce(
    request: ReproductionRequest,
    alpha: np.ndarray,
    warm_start: BaselineResult,
    *,
    other_starts: Sequence[np.ndarray] = (),
    end_reach: tuple[np.ndarray, float] | None = None,
    initial: np.ndarray | None = None,
) -> ProgramResult:
    """Reproduce one candidate: build its program, try the solvers in order, keep the best.

    Parameters
    ----------
    request : ReproductionRequest
        The candidate, its reference, the robot and the solver settings.
    alpha : array, shape (4,)
        Goal preference of eq. 4.
    warm_start : BaselineResult
        The baseline's reproduction: the initial guess and the floor on J_tot.
    other_starts : sequence of arrays (T, 4)
        Further dense joint trajectories (rad, on ``reference.time_s``) to start from,
        e.g. the baseline's gamma = 0 roll-out (see ``solve_program``'s ``starts``).
    end_reach : (array (3,), float), optional
        End the motion with the hand within a radius (m) of a target (``build_program``);
        only the Gauss-Newton solvers of the order are tried.
    initial : array, shape (T, 4), optional
        A dense joint trajectory (rad) to start from instead of the warm start (which
        stays the floor on J_tot).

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
    settings = request.settings
    program = build_program(
        request.kinematics,
        request.candidate,
        request.reference,
        alpha,
        request.rest_posture,
        request.limits,
        knots=settings.knots,
        with_collision=request.with_collision,
        end_reach=end_reach,
    )
    first = warm_start.joint_angles if initial is None else initial
    X0, *starts = (start_knots(program, Q) for Q in (first, *other_starts))
    order = (request.solver,) if request.solver is not None else tuple(settings.solvers)
    if end_reach is not None:
        order = tuple(name for name in order if name in MULTI_START_SOLVERS) or ("gauss_newton",)
    unknown = [name for name in order if name not in SOLVER_NAMES]
    if unknown:
        raise SolveError(f"unknown solver {unknown[0]!r}", solver=unknown[0], status="unknown")
    attempts: list[tuple[str, str]] = []
    result = None
    spent, capped = 0.0, False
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
        capped = capped or result.time_capped
        if result.success:
            break
    assert result is not None  # order is non-empty (SolverSettings is validated)
    return replace(result, attempts=tuple(attempts), solve_time_s=spent, time_capped=capped)
