"""Solving the reproduction program: constraint satisfaction, agreement, fallback."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.analysis.bench import baseline_of, warm_knots
from drake_imit.io.scenario import SolverSettings
from drake_imit.reproduction.feasibility import FEASIBILITY_TOLERANCE
from drake_imit.reproduction.program import RawSolution
from drake_imit.reproduction.solvers import (
    SOLVER_FUNCTIONS,
    ReproductionRequest,
    reproduce,
    solve_program,
)
from drake_imit.robot.robot_model import ArmLimits
from drake_imit.util.errors import SolveError

KNOTS = 15


def reproduce_candidate(case, candidate, baseline, settings):
    """`solvers.reproduce` on one of the synthetic case's candidates."""
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    request = ReproductionRequest(
        case.kinematics, candidate, case.reference, case.rest_posture, limits, settings
    )
    return reproduce(request, case.alpha, baseline)


def test_gauss_newton_and_scipy_agree_on_the_surrogate(left):
    program, warm, _ = left
    gn = solve_program(program, "gauss_newton_surrogate", warm)
    sp = solve_program(program, "scipy", warm)
    assert gn.success
    # scipy enforces bounds only: it solves a relaxation (no table clearance), so its
    # optimum is a lower bound; here only the fingertip sphere's touch at the dot is
    # active, so the two stay within a few per cent.
    assert sp.solution_surrogate <= gn.solution_surrogate * (1 + 1e-6)
    assert gn.solution_surrogate == pytest.approx(sp.solution_surrogate, rel=5e-2)
    assert gn.violations["table"] <= FEASIBILITY_TOLERANCE["table"]


def test_a_failing_solver_falls_back_to_the_next(case, monkeypatch):
    def broken(program, X0, *, tolerance, max_time_s):
        return RawSolution(np.full_like(X0, np.nan), True, "forced NaN", 1)

    monkeypatch.setitem(SOLVER_FUNCTIONS, "snopt", broken)
    candidate = case.candidates[0]
    baseline = baseline_of(case, candidate)
    settings = SolverSettings(
        knots=KNOTS, solvers=("snopt", "gauss_newton"), tolerance=1e-6, max_time_s=5.0
    )
    result = reproduce_candidate(case, candidate, baseline, settings)
    assert [a[0] for a in result.attempts] == ["snopt", "gauss_newton"]
    assert "NaN" in result.attempts[0][1]
    assert result.solver == "gauss_newton" and result.success
    assert result.J_tot <= baseline.J_tot


def test_result_is_never_worse_than_the_warm_start(case):
    candidate = case.candidates[1]  # the crossing arm, which cannot reach the dot
    baseline = baseline_of(case, candidate)
    settings = SolverSettings(knots=KNOTS, solvers=("scipy",), tolerance=1e-6, max_time_s=5.0)
    result = reproduce_candidate(case, candidate, baseline, settings)
    assert result.J_tot <= baseline.J_tot + 1e-12
    if result.used_warm_start:
        np.testing.assert_array_equal(result.joint_angles, baseline.joint_angles)


def test_unknown_solver_is_a_solve_error(left):
    program, warm, _ = left
    with pytest.raises(SolveError):
        solve_program(program, "simplex", warm)


def test_with_the_baselines_constraints_only_the_program_never_loses_to_it(case):
    """Like for like (limits, start and velocity only, as the baseline): the solver's own
    answer (not the never-worse guard's) is at most the baseline's exact J_tot, on every
    candidate."""
    for candidate in case.candidates:
        program = case.program(candidate, KNOTS, with_collision=False, with_table=False)
        assert program.collision is None and program.table.size == 1
        baseline = baseline_of(case, candidate)
        result = solve_program(program, "gauss_newton", warm_knots(program, baseline))
        assert result.success, result.status
        assert result.solution_J_tot <= baseline.J_tot + 1e-12


def test_snopt_stops_at_its_time_limit(left):
    """Drake turns SNOPT's clock off ("Timing level" 0), and with it its "Time limit";
    the solver turns it back on. A cap shorter than one major iteration stops it there."""
    program, warm, _ = left
    cold = np.tile(program.rest_posture, (len(warm), 1))
    capped = solve_program(program, "snopt", cold, max_time_s=1e-4)
    assert "info 34: time limit" in capped.status and not capped.success
    free = solve_program(program, "snopt", cold, max_time_s=60.0)
    assert "time limit" not in free.status


def test_the_clock_is_a_safety_net_that_reports_the_solves_it_stops(left):
    """A Gauss-Newton run ends on its iteration caps; one the clock stops says so."""
    from drake_imit.reproduction.gauss_newton import SAFETY_NET_STATUS

    program, warm, _ = left
    free = solve_program(program, "gauss_newton", warm, max_time_s=60.0)
    assert free.success and not free.time_capped and "time limit" not in free.status
    capped = solve_program(program, "gauss_newton", warm, max_time_s=1e-9, starts=(warm,))
    assert capped.time_capped and capped.status.startswith(SAFETY_NET_STATUS)
    assert capped.as_dict()["time_capped"] is True
    snopt = solve_program(program, "snopt", warm, max_time_s=1e-4)
    assert snopt.time_capped


def test_a_solver_that_overruns_its_time_cap_says_so(left, monkeypatch):
    """The NLP solvers check their caps coarsely; any overrun is named in the status."""
    import time

    def slow(program, X0, *, tolerance, max_time_s):
        time.sleep(max_time_s + 0.4)
        return RawSolution(X0, True, "done", 1)

    monkeypatch.setitem(SOLVER_FUNCTIONS, "snopt", slow)
    program, warm, _ = left
    result = solve_program(program, "snopt", warm, max_time_s=0.05)
    assert "against a 0.05 s cap" in result.status
    quick = solve_program(program, "scipy", warm, max_time_s=5.0)
    assert "cap" not in quick.status


@pytest.mark.parametrize("solver", ["snopt", "ipopt"])
def test_drake_nlp_solvers_solve_the_default_program_at_its_knots(scenario_reach, solver):
    """SNOPT and IPOPT on the default scenario's program (25 knots, table and torso): they
    succeed, meet every constraint, and agree with the default path's Gauss-Newton on the
    same objective (the least-squares terms) to 1e-3 of exact J_tot."""
    program, warm = scenario_reach
    assert program.knots == 25 and program.collision is not None
    reference = solve_program(program, "gauss_newton_surrogate", warm, max_time_s=10.0)
    result = solve_program(program, solver, warm, max_time_s=10.0)
    assert reference.success, reference.status
    assert result.success, result.status
    for key, value in result.violations.items():
        assert value <= FEASIBILITY_TOLERANCE[key], key
    assert result.solution_J_tot == pytest.approx(reference.solution_J_tot, abs=1e-3)
    assert result.solution_surrogate == pytest.approx(reference.solution_surrogate, rel=1e-3)
    assert result.evaluations > 0
