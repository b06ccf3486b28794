"""The step QPs of the Gauss-Newton SQP, solved by DAQP, against an exact reference.

The QPs are recorded from real runs (the default scenario's reaches, both arms, the
exact cost): every one is checked by its KKT conditions (an optimality certificate
that does not depend on the solver) and by Drake's Clarabel on the same QP written as a
Drake program.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pytest
from pydrake.solvers import ClarabelSolver, MathematicalProgram, SolverOptions

from drake_imit.analysis.bench import baseline_of, warm_knots
from drake_imit.reproduction.dense_qp import DenseQP, kkt_residual
from drake_imit.reproduction.program import motion_rows
from drake_imit.reproduction.solvers import solve_program

RECORDED = 100
"""How many step QPs the tests check, at least."""


LABELS = (
    "left-ipsilateral-dots",
    "right-contralateral-dots",
    "left-contralateral-nodots",
    "right-ipsilateral-nodots",
)
"""The conditions whose reaches (both candidate arms) the QPs are recorded from."""


class Recorded(NamedTuple):
    """One recorded step QP, DAQP's solution and multipliers (simple bounds, then the
    motion rows, then the linearised rows from ``linearised`` on)."""

    qp: DenseQP
    x: np.ndarray
    lam: np.ndarray
    linearised: int


@pytest.fixture(scope="module")
def recorded(default_cases) -> list[Recorded]:
    """The step QPs of a few real runs, with DAQP's answers."""
    seen, motion = [], [0]
    original = DenseQP.solve

    def recording(qp):
        x, lam, status = original(qp)
        if x is not None:
            seen.append(Recorded(qp, x, lam, len(x) + motion[0]))
        return x, lam, status

    DenseQP.solve = recording
    try:
        for condition in LABELS:
            case = default_cases[f"{condition}/goal_directed"]
            for candidate in case.candidates:
                program = case.program(candidate, 25)
                motion[0] = len(motion_rows(program)[1])
                warm = warm_knots(program, baseline_of(case, candidate))
                solve_program(program, "gauss_newton", warm)
    finally:
        DenseQP.solve = original
    return seen


def _clarabel(qp: DenseQP) -> np.ndarray:
    """The QP solved by Drake's Clarabel at tight tolerances (the independent solver)."""
    prog = MathematicalProgram()
    n = len(qp.f)
    y = prog.NewContinuousVariables(n, "y")
    prog.AddQuadraticCost(qp.H, qp.f, y, is_convex=True)
    prog.AddBoundingBoxConstraint(qp.lower[:n], qp.upper[:n], y)
    prog.AddLinearConstraint(qp.A, qp.lower[n:], qp.upper[n:], y)
    solver, options = ClarabelSolver(), SolverOptions()
    for key in ("tol_gap_abs", "tol_gap_rel", "tol_feas"):
        options.SetOption(solver.solver_id(), key, 1e-12)
    result = solver.Solve(prog, None, options)
    assert result.is_success(), result.get_solution_result()
    return np.asarray(result.get_x_val())


def test_enough_step_qps_are_recorded_and_many_bind_a_linearised_row(recorded):
    assert len(recorded) >= RECORDED
    # a QP whose optimum binds none of its linearised rows (table, collision, end reach)
    # would not test them
    binding = sum(np.any(np.abs(r.lam[r.linearised :]) > 1e-9) for r in recorded)
    assert binding >= RECORDED // 4, binding


def test_every_recorded_step_meets_its_kkt_conditions(recorded):
    """Stationarity, feasibility, signs and complementarity to rounding (scaled by the
    size of the QP's data)."""
    for qp, x, lam, _ in recorded:
        scale = 1.0 + np.max(np.abs(qp.H)) * (1.0 + np.max(np.abs(x))) + np.max(np.abs(qp.f))
        residual = kkt_residual(qp, x, lam)
        assert residual["stationarity"] <= 1e-9 * scale, residual
        assert residual["primal"] <= 1e-9, residual
        assert residual["sign"] == 0.0, residual
        assert residual["complementarity"] <= 1e-8 * scale, residual


def test_every_recorded_step_is_clarabels_answer_and_no_costlier(recorded):
    """Clarabel (interior point, tolerances 1e-12) on the same QP: the same minimiser to
    1e-5 rad and no lower cost (the QP is strictly convex: one minimiser)."""
    worst = 0.0
    for qp, x, _, _ in recorded[:: max(1, len(recorded) // RECORDED)]:
        y = _clarabel(qp)
        cost = 0.5 * x @ qp.H @ x + qp.f @ x
        reference = 0.5 * y @ qp.H @ y + qp.f @ y
        assert cost <= reference + 1e-9 * (1.0 + abs(reference))
        worst = max(worst, float(np.max(np.abs(x - y))))
    assert worst <= 1e-5, worst


def test_the_certificate_rejects_a_step_that_is_not_the_optimum(recorded):
    """The KKT check can fail: a step moved off the optimum, or its multipliers dropped."""
    qp, x, lam, _ = next(r for r in recorded if np.any(np.abs(r.lam[r.linearised :]) > 1e-6))
    moved = kkt_residual(qp, x + 1e-4, lam)
    assert moved["stationarity"] > 1e-6 or moved["primal"] > 1e-6
    dropped = kkt_residual(qp, x, np.zeros_like(lam))
    assert dropped["stationarity"] > 1e-6
