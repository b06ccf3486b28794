"""The solver bench: every solver timed cold and warm against K, and its bench cases.

Benchmarks report ratios and scaling; they do not pass or fail on wall-clock
times. :func:`run_bench` times every solver cold (rest posture at every knot) and
warm (from the baseline), the baseline itself, side by side in one process,
medians of ``repeats`` runs taken in turn (a change in the machine's load falls on
every solver alike), and fits the log-log slope of time against K;
:func:`bench_summary` answers the performance questions from its rows.

The bench runs on :func:`synthetic_case`, the reach that ``problems/bench_hoap2.toml``'s
``[bench]`` describes (:class:`~drake_imit.io.scenario.BenchReach`): it needs no HMM
encoding, so the bench times the solvers alone. Its reference has no Viterbi
alignment, so on it the exact and the fixed-time cost coincide. :func:`prepare_cases`
makes a scenario's own conditions into cases (``compare-solvers``,
:mod:`drake_imit.analysis.compare`); the Markdown report is
:mod:`drake_imit.analysis.bench_report`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from drake_imit.encoding.weights import GoalWeights, RampLimits
from drake_imit.io.scenario import BenchReach, Scenario
from drake_imit.io.scenario_files import load_scenario
from drake_imit.reproduction.baseline import BaselineResult, Rollouts, reproduce_baseline
from drake_imit.reproduction.candidates import Candidate, make_candidates, mirror
from drake_imit.reproduction.drake_nlp import hessian_conditioning
from drake_imit.reproduction.program import ReproductionProgram, build_program, start_knots
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.reproduction.solvers import SOLVER_FUNCTIONS, solve_program
from drake_imit.robot.robot_model import ARMS, ArmKinematics, ArmLimits, body_kinematics
from drake_imit.util.errors import InputError
from drake_imit.util.progress import bar

BENCH_SCENARIO = "bench_hoap2.toml"
"""The shipped scenario whose ``[bench]`` is the bench's case (in ``problems/``)."""


@dataclass(frozen=True)
class Case:
    """One benchmark case: the model, a condition reference and its candidates."""

    kinematics: ArmKinematics
    reference: ConditionReference
    candidates: tuple[Candidate, ...]
    rest_posture: np.ndarray
    alpha: np.ndarray

    def limits(self, arm: str) -> ArmLimits:
        """The joint limits of ``arm`` (rad)."""
        return ArmLimits(*self.kinematics.joint_limits(arm))

    def program(self, candidate: Candidate, knots: int, **options) -> ReproductionProgram:
        """The reproduction program of one of this case's candidates with ``knots`` knots."""
        return build_program(
            self.kinematics,
            candidate,
            self.reference,
            self.alpha,
            self.rest_posture,
            self.limits(candidate.arm),
            knots=knots,
            **options,
        )


def warm_knots(program: ReproductionProgram, baseline: BaselineResult) -> np.ndarray:
    """The baseline's joint angles at the program's knots (K, 4), inside the bounds."""
    return start_knots(program, baseline.joint_angles)


def synthetic_case(scenario: Scenario | str | Path = BENCH_SCENARIO, **changes: Any) -> Case:
    """The bench's case: the reach of a scenario's ``[bench]``, built without an encoding.

    The robot's arm that mirrors the condition's demonstrator arm goes from its rest
    posture to the closest reach of the target dot on a cosine-interpolated joint path;
    that path is the joint reference, with ``posture_offset`` added by the end, and its
    hand path, lifted ``lift_m`` half-way, the hand reference. Every goal weight is 1,
    the ramps are the scenario's ``[ramp]`` limits (none calibrated).

    Parameters
    ----------
    scenario : Scenario or str or Path
        A scenario with a ``[bench]`` section, or its file; by default the shipped
        ``problems/bench_hoap2.toml``.
    **changes
        Fields of its :class:`~drake_imit.io.scenario.BenchReach` to change, in its units
        (e.g. ``posture_offset=(0.0, -0.2, 1.0, 0.0)``, radians).

    Raises
    ------
    InputError
        The scenario has no ``[bench]``, names no such dot, condition or preference, or
        its ramps are to be calibrated.
    """
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario)
    reach = _bench_reach(scenario, changes)
    kin = body_kinematics(scenario.robot)
    rest = np.asarray(scenario.robot.rest_posture, dtype=float)
    dots = np.array([dot.position_m for dot in scenario.dots], dtype=float)
    target = dots[[dot.name for dot in scenario.dots].index(reach.target_dot)]
    demonstrator_arm = scenario.condition(reach.condition).arm
    robot_arm = "left" if demonstrator_arm == "right" else "right"  # mirror imitation
    Q, H = _reach_paths(kin, robot_arm, rest, target, reach)
    reference = ConditionReference(
        condition_id=reach.condition,
        time_s=np.linspace(0.0, reach.duration_s, reach.samples),
        joint_reference=Q + _ramp_in(reach)[:, None] * np.asarray(reach.posture_offset),
        hand_reference=H,
        dot_positions=dots,
        dot_reference=H[-1] - dots,
        weights=GoalWeights(np.ones(4), np.ones(3), np.ones((2, 3)), 1.0),
        p_left=1.0,
        joint_ramp=RampLimits(scenario.ramp.joint_sigma_min, scenario.ramp.joint_sigma_max),
        position_ramp=RampLimits(
            scenario.ramp.position_sigma_min_m, scenario.ramp.position_sigma_max_m
        ),
    )
    rest_hand = {arm: kin.hand_position(arm, rest) for arm in ARMS}
    candidates = make_candidates(mirror(H), demonstrator_arm, rest_hand, target)
    alpha = np.asarray(scenario.preference(reach.preference), dtype=float)
    return Case(kin, reference, candidates, rest, alpha)


def _bench_reach(scenario: Scenario, changes: dict[str, Any]) -> BenchReach:
    """The scenario's ``[bench]`` with ``changes``, checked against its conditions, dots,
    preferences and ramps."""
    if scenario.bench is None:
        raise InputError.at(scenario.source, "bench", None, "a [bench] section")
    reach = replace(scenario.bench, **changes)
    known = {
        "condition": [condition.id for condition in scenario.conditions],
        "target_dot": [dot.name for dot in scenario.dots],
        "preference": [name for name, _ in scenario.preferences],
    }
    for field, names in known.items():
        if getattr(reach, field) not in names:
            raise InputError.at(
                scenario.source,
                f"bench.{field}",
                getattr(reach, field),
                f"one of: {', '.join(names)}",
            )
    ramp = scenario.ramp
    if ramp.joint_sigma_max is None or ramp.position_sigma_max_m is None:
        raise InputError.at(
            scenario.source, "ramp", "calibrate", "given sigma_max (the bench calibrates none)"
        )
    return reach


def _ramp_in(reach: BenchReach) -> np.ndarray:
    """The reach's progress s(t) in [0, 1] over its samples (cosine interpolation), (T,)."""
    t = np.linspace(0.0, reach.duration_s, reach.samples)
    return 0.5 * (1.0 - np.cos(np.pi * t / reach.duration_s))


def _reach_paths(
    kin: ArmKinematics, arm: str, rest: np.ndarray, target: np.ndarray, reach: BenchReach
) -> tuple[np.ndarray, np.ndarray]:
    """The reach's joint path (T, 4) rad from ``rest`` to the closest reach of ``target``,
    and its hand path (T, 3) m lifted by ``reach.lift_m`` half-way."""
    q_end, _ = kin.closest_reach(arm, target)
    s = _ramp_in(reach)
    Q = rest + s[:, None] * (q_end - rest)
    H = kin.hand_positions(arm, Q)
    H[:, 2] += reach.lift_m * np.sin(np.pi * s)
    return Q, H


def rollouts_of(case: Case, candidate: Candidate) -> Rollouts:
    """Fresh baseline roll-outs of ``candidate`` (nothing memoised yet, so they can be timed)."""
    limits = case.limits(candidate.arm)
    return Rollouts(case.kinematics, candidate, case.reference, case.rest_posture, limits)


def baseline_of(case: Case, candidate: Candidate) -> BaselineResult:
    """The baseline reproduction of ``candidate`` (fresh roll-outs, so it can be timed)."""
    return reproduce_baseline(rollouts_of(case, candidate), case.alpha)


def _slope(knots: list[int], times: list[float]) -> float:
    """Log-log slope of time against K (least squares)."""
    return float(np.polyfit(np.log(knots), np.log(times), 1)[0])


def fitted_growth(
    rows: list[dict], solvers: Sequence[str], max_time_s: float
) -> tuple[dict[str, float], dict[str, list[int]]]:
    """Each solver's log-log slope of warm time against K, and the K it was fitted over.

    A run stopped by its time cap timed the cap, not the solver: only the K whose
    warm run took less than ``max_time_s`` count, and a solver with fewer than two
    of them gets no slope.
    """
    slopes, fitted = {}, {}
    for solver in solvers:
        points = [
            (r["knots"], r["median_s"])
            for r in rows
            if r["solver"] == solver and r["start"] == "warm" and r["median_s"] < max_time_s
        ]
        if len(points) >= 2:
            slopes[solver] = _slope([k for k, _ in points], [t for _, t in points])
            fitted[solver] = [k for k, _ in points]
    return slopes, fitted


def _bench_rows(
    case: Case,
    candidate: Candidate,
    baseline: BaselineResult,
    K: int,
    runs: dict[str, int],
    tolerance: float,
    max_time_s: float,
    advance: Callable[[], None],
    **options,
) -> list[dict]:
    """The bench rows of one K: each solver cold and warm, ``runs[solver]`` times each, on
    the candidate's program (built with ``options``, see ``Case.program``)."""
    program = case.program(candidate, K, **options)
    warm = warm_knots(program, baseline)
    cold = np.tile(case.rest_posture, (K, 1))
    times = {(solver, label): [] for solver in runs for label in ("cold", "warm")}
    last = {}
    # round robin over the solvers, so that a change in the machine's load between
    # repetitions falls on every solver alike (their ratios are what is reported)
    for label, guess in (("cold", cold), ("warm", warm)):
        for repeat in range(max(runs.values(), default=0)):
            for solver, n in runs.items():
                if repeat < n:
                    last[solver, label] = solve_program(
                        program, solver, guess, tolerance=tolerance, max_time_s=max_time_s
                    )
                    times[solver, label].append(last[solver, label].time_s)
                    advance()
    rows = []
    for solver, label in times:
        result = last[solver, label]
        rows.append(
            {
                "solver": solver,
                "knots": K,
                "start": label,
                "median_s": float(np.median(times[solver, label])),
                "runs": runs[solver],
                "J_tot": result.solution_J_tot,
                "surrogate": result.solution_surrogate,
                "success": result.success,
                "status": result.status,
                "iterations": result.iterations,
                "evaluations": result.evaluations,
            }
        )
    return rows


BOUNDS_ONLY = {
    "with_collision": False,
    "with_table": False,
    "acceleration_limit": None,
    "end_at_rest": False,
    "velocity_limit": math.inf,
}
"""``Case.program`` options of the program with only the constraints scipy's ``least_squares``
can hold (the joint limits and the start): the problem on which the default path's
Gauss-Newton SQP and scipy are timed like for like (on the full program scipy's answer
breaks the velocity, acceleration and table rows, so its time is that of another problem)."""

LIKE_FOR_LIKE_SOLVERS = ("gauss_newton_surrogate", "gauss_newton", "scipy")
"""The solvers timed on the ``BOUNDS_ONLY`` program: the Gauss-Newton SQP on scipy's own
objective (the least-squares surrogate) and on the exact cost, and scipy."""

SLOW_RUNS_AT_50 = 3
"""Runs of SNOPT, IPOPT and NLopt at K = 50 (their median is reported): one of their solves
takes seconds, and the same solve's time varies by more than half with the machine's load,
so a median of three is what a ratio can rest on, at a fraction of ``repeats`` runs' cost."""


def run_bench(
    case: Case,
    *,
    candidate_index: int = 0,
    solvers: tuple[str, ...] = tuple(SOLVER_FUNCTIONS),
    knots: tuple[int, ...] = (25, 50, 100, 200, 400),
    repeats: int = 5,
    tolerance: float = 1e-6,
    max_time_s: float = 5.0,
    slow_solver_max_knots: int = 100,
) -> dict:
    """Time each solver cold and warm at each K, with the baseline, in one process (the
    solvers' repetitions taken in turn, round robin).

    Parameters
    ----------
    case : Case
    candidate_index : int
        Which candidate of ``case`` to solve.
    solvers : tuple of str
    knots : tuple of int
    repeats : int
        Runs per (solver, K, start); the median is reported.
    slow_solver_max_knots : int
        SNOPT / IPOPT / NLopt are run only up to this K (``SLOW_RUNS_AT_50`` runs each at
        K = 50, the K :func:`bench_summary` compares at, one past it: they take seconds
        there, see ``docs/prototype_findings.md``).

    Returns
    -------
    dict
        ``{"rows": [...], "scaling": {solver: slope}, "scaling_knots": {solver: [K, ...]},
        "baseline_s": float, "like_for_like": {"rows", "scaling", "scaling_knots"}, ...}``;
        each row has solver, knots, start, median_s, J_tot, surrogate, success, status;
        ``like_for_like`` holds the ``LIKE_FOR_LIKE_SOLVERS`` on the ``BOUNDS_ONLY``
        program. A slope is fitted over the K whose warm run stopped before ``max_time_s``
        (a capped run times the cap), where there are two or more.
    """
    candidate = case.candidates[candidate_index]
    runs_at = partial(
        _runs_at, solvers=solvers, repeats=repeats, slow_solver_max_knots=slow_solver_max_knots
    )
    like_for_like = {solver: repeats for solver in LIKE_FOR_LIKE_SOLVERS if solver in solvers}
    n_solves = sum(2 * (sum(runs_at(K).values()) + sum(like_for_like.values())) for K in knots)
    with bar(repeats + n_solves, "bench", unit="solves") as advance:
        baseline, baseline_s = _timed_baseline(case, candidate, repeats, advance)
        rows, bounds_rows, conditioning = [], [], {}
        for K in knots:
            solve_at = partial(_bench_rows, case, candidate, baseline, K)
            rows += solve_at(runs_at(K), tolerance, max_time_s, advance)
            bounds_rows += solve_at(like_for_like, tolerance, max_time_s, advance, **BOUNDS_ONLY)
            program = case.program(candidate, K)
            conditioning[str(K)] = hessian_conditioning(program, warm_knots(program, baseline))
    bench = {
        "condition": case.reference.condition_id,
        "arm": candidate.arm,
        "alpha": [float(a) for a in case.alpha],
        "solvers": list(solvers),
        "repeats": repeats,
        "max_time_s": max_time_s,
        "slow_solver_max_knots": slow_solver_max_knots,
        "baseline_s": baseline_s,
        "baseline_J_tot": baseline.J_tot,
        **_growth_table(rows, solvers, max_time_s),
        "conditioning": conditioning,
        "like_for_like": _growth_table(bounds_rows, tuple(like_for_like), max_time_s),
    }
    bench["summary"] = bench_summary(bench)
    return bench


def _timed_baseline(
    case: Case, candidate: Candidate, repeats: int, advance: Callable[[], None]
) -> tuple[BaselineResult, float]:
    """The baseline of ``candidate``, made ``repeats`` times from fresh roll-outs, and the
    median time of one (s)."""
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        baseline = baseline_of(case, candidate)
        seconds.append(time.perf_counter() - start)
        advance()
    return baseline, float(np.median(seconds))


def _growth_table(rows: list[dict], solvers: Sequence[str], max_time_s: float) -> dict:
    """``{"rows", "scaling", "scaling_knots"}``: the bench rows with each solver's fitted
    growth of warm time against K (:func:`fitted_growth`)."""
    scaling, scaling_knots = fitted_growth(rows, solvers, max_time_s)
    return {"rows": rows, "scaling": scaling, "scaling_knots": scaling_knots}


def _runs_at(
    K: int, *, solvers: Sequence[str], repeats: int, slow_solver_max_knots: int
) -> dict[str, int]:
    """Runs per solver at K knots (SNOPT / IPOPT / NLopt fewer, and not past the cap)."""
    runs = {}
    for solver in solvers:
        if solver not in ("snopt", "ipopt", "nlopt") or K <= 25:
            runs[solver] = repeats
        elif slow_solver_max_knots < K:
            continue  # not past the cap
        elif K <= 50:
            runs[solver] = min(SLOW_RUNS_AT_50, repeats)
        else:
            runs[solver] = 1
    return runs


DRAKE_SOLVERS = ("gauss_newton", "gauss_newton_surrogate", "snopt", "ipopt", "nlopt")
"""The solvers that solve the Drake program (scipy is the outside reference)."""

SURROGATE_SOLVERS = ("gauss_newton_surrogate", "snopt", "ipopt", "nlopt", "scipy")
"""The solvers that minimise the least-squares surrogate (the program's bound costs)."""


def bench_summary(bench: dict) -> dict:
    """The bench's performance questions answered from its rows: the fastest Drake-solved
    path and the default one against scipy at K = 50, and how far the solvers agree.

    Returns
    -------
    dict
        ``fastest_drake_at_50``: the fastest successful Drake solver (warm, K = 50)
        and its time; ``scipy_at_50``: scipy's time; ``ratio_to_scipy``;
        ``agreement``: per K, the largest difference of exact J_tot between
        successful warm runs of the surrogate solvers (scipy only if it satisfied
        every constraint).
    """
    rows = bench["rows"]
    warm50 = [r for r in rows if r["knots"] == 50 and r["start"] == "warm"]
    drake = [r for r in warm50 if r["solver"] in DRAKE_SOLVERS and r["success"]]
    scipy_rows = [r for r in warm50 if r["solver"] == "scipy"]
    summary: dict = {}
    default = [r for r in warm50 if r["solver"] == "gauss_newton"]
    if default and scipy_rows:
        summary["default_at_50"] = {
            "median_s": default[0]["median_s"],
            "ratio_to_scipy": default[0]["median_s"] / scipy_rows[0]["median_s"],
            "growth": bench.get("scaling", {}).get("gauss_newton"),
        }
    if drake and scipy_rows:
        best = min(drake, key=lambda r: r["median_s"])
        summary["fastest_drake_at_50"] = {"solver": best["solver"], "median_s": best["median_s"]}
        summary["scipy_at_50"] = {"median_s": scipy_rows[0]["median_s"]}
        summary["ratio_to_scipy"] = best["median_s"] / scipy_rows[0]["median_s"]
    summary.update(_like_for_like_summary(bench.get("like_for_like")))
    agreement = {}
    for K in sorted({r["knots"] for r in rows}):
        values = [
            r["J_tot"]
            for r in rows
            if r["knots"] == K
            and r["start"] == "warm"
            and r["success"]
            and r["solver"] in SURROGATE_SOLVERS
        ]
        if len(values) >= 2:
            agreement[str(K)] = {"solvers": len(values), "spread": max(values) - min(values)}
    summary["agreement"] = agreement
    return summary


def _like_for_like_summary(like_for_like: dict | None) -> dict:
    """``like_for_like_at_50``: on the ``BOUNDS_ONLY`` program (warm, K = 50), each
    Gauss-Newton objective's time over scipy's, its growth, and how far the surrogate
    run's answer is from scipy's on their shared objective (relative)."""
    if not like_for_like:
        return {}
    warm50 = {
        r["solver"]: r for r in like_for_like["rows"] if r["knots"] == 50 and r["start"] == "warm"
    }
    scipy_row = warm50.get("scipy")
    if scipy_row is None:
        return {}
    out: dict = {"scipy_s": scipy_row["median_s"], "scipy_success": scipy_row["success"]}
    for solver in ("gauss_newton_surrogate", "gauss_newton"):
        if solver in warm50:
            row = warm50[solver]
            out[solver] = {
                "median_s": row["median_s"],
                "ratio_to_scipy": row["median_s"] / scipy_row["median_s"],
                "growth": like_for_like["scaling"].get(solver),
                "success": row["success"],
            }
    if "gauss_newton_surrogate" in warm50 and scipy_row["surrogate"] > 0:
        own = warm50["gauss_newton_surrogate"]["surrogate"]
        out["surrogate_difference"] = own / scipy_row["surrogate"] - 1.0
    return {"like_for_like_at_50": out}


def prepare_cases(scenario: Scenario) -> list[tuple[Case, str]]:
    """The experiment's stages up to the candidates, as one :class:`Case` per condition and
    preference setting (label ``"<condition id>/<preference name>"``).

    Uses the experiment's own stage functions (models as in ``run_experiment``,
    synthetic demonstrations, calibration, encoding, robot reference); the
    baseline is left to :func:`baseline_of`, so it can be timed.
    """
    from drake_imit.encoding.condition import encode_condition
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.experiment import calibrated_ramps, encoding_inputs, robot_setup
    from drake_imit.reproduction.condition_model import robot_reference

    setup = robot_setup(scenario.robot)
    kinematics, rest, rest_hand = setup.kinematics, setup.rest_posture, setup.rest_hand_m
    demonstrations = tuple(synthesise_demonstrations(scenario))
    ramps = calibrated_ramps(scenario)
    cases = []
    with bar(len(scenario.conditions), "encoding", unit="conditions") as advance:
        for condition in scenario.conditions:
            encoded = encode_condition(
                condition, demonstrations, ramps, **encoding_inputs(scenario)
            )
            reference, candidates = robot_reference(encoded, rest_hand, rest, ramps)
            for name, alpha in scenario.preferences:
                case = Case(
                    kinematics, reference, tuple(candidates), rest, np.asarray(alpha, float)
                )
                cases.append((case, f"{condition.id}/{name}"))
            advance()
    return cases
