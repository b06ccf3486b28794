"""Benchmarks of the reproduction solvers: timings, scaling in K, solver comparison.

Benchmarks report ratios and scaling; they do not pass or fail on wall-clock
times. ``run_bench`` times every solver cold (rest posture at every knot) and
warm (from the baseline), the baseline itself, side by side in one process,
medians of ``repeats`` runs taken in turn (a change in the machine's load falls on
every solver alike), and fits the log-log slope of time against K.
``compare_solvers`` writes one table of exact J_tot, time, iterations and
status per solver per candidate.

``bench`` runs on :func:`synthetic_case`, a reach that needs no HMM encoding (so
the bench times the solvers alone): the robot's left arm from rest to the
ipsilateral dot, whose demonstrated joint angles and hand path disagree a
little (a lifted hand path, a different elbow/humeral posture), so no term can
be met exactly. Its reference has no Viterbi alignment, so on it the exact and
the fixed-time cost coincide; ``compare-solvers`` runs on the scenario's own
conditions.
"""

from __future__ import annotations

import csv
import io
import math
import textwrap
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path

import numpy as np

from drake_imit.analysis.figures import (
    figure_png,
    plot_bench,
    plot_optimality_gaps,
    plot_solver_comparison,
)
from drake_imit.encoding.weights import GoalWeights
from drake_imit.io.scenario import DEFAULT_ORDER, Scenario, SolverSettings
from drake_imit.reproduction.baseline import (
    BaselineResult,
    Rollouts,
    named_other_starts,
    reproduce_baseline,
)
from drake_imit.reproduction.candidates import Candidate, make_candidates, mirror
from drake_imit.reproduction.program import (
    ReproductionProgram,
    build_program,
    hessian_conditioning,
    start_knots,
)
from drake_imit.reproduction.reference import ConditionReference, RampLimits
from drake_imit.reproduction.solvers import SOLVER_FUNCTIONS, solve_program
from drake_imit.robot.robot_model import ARMS, ArmKinematics, ArmLimits
from drake_imit.util.atomic_io import ensure_writable_dir, write_bytes, write_json, write_text
from drake_imit.util.parallel import fork_map
from drake_imit.util.progress import bar

GOAL_DIRECTED = np.array([1 / 7, 2 / 7, 4 / 7, 0.0])
"""alpha of the paper's goal-directed setting."""


@dataclass(frozen=True)
class Case:
    """One benchmark case: the model, a condition reference and its candidates."""

    kinematics: ArmKinematics
    reference: ConditionReference
    candidates: tuple[Candidate, ...]
    rest_posture: np.ndarray
    alpha: np.ndarray

    def program(self, candidate: Candidate, knots: int, **options) -> ReproductionProgram:
        """The reproduction program of one of this case's candidates with ``knots`` knots."""
        return build_program(
            self.kinematics,
            candidate,
            self.reference,
            self.alpha,
            self.rest_posture,
            _limits(self.kinematics, candidate.arm),
            knots=knots,
            **options,
        )


def warm_knots(program: ReproductionProgram, baseline: BaselineResult) -> np.ndarray:
    """The baseline's joint angles at the program's knots (K, 4), inside the bounds."""
    return start_knots(program, baseline.joint_angles)


def synthetic_case(
    *,
    duration_s: float = 1.5,
    samples: int = 151,
    lift_m: float = 0.03,
    posture_offset: tuple[float, float, float, float] = (0.0, -0.08, 0.15, -0.1),
) -> Case:
    """A default-scenario-like condition built from a smooth reach (see module docstring).

    Parameters
    ----------
    duration_s : float
        Length of the reach, seconds.
    samples : int
        T, samples of the reference time base.
    lift_m : float
        Height of the bump added to the hand path half-way, metres.
    posture_offset : tuple of 4 float
        Added to the demonstrated joint angles at the end of the reach, radians.
    """
    kin = ArmKinematics("hoap2_arms.urdf", base_position_m=(-0.106, 0.0, 0.03))
    rest = np.radians([20.0, 10.0, 0.0, 80.0])
    dots = np.array([[0.0, 0.09, 0.0], [0.0, -0.09, 0.0]])
    q_end, _ = kin.closest_reach("left", dots[0])
    t = np.linspace(0.0, duration_s, samples)
    s = 0.5 * (1.0 - np.cos(np.pi * t / duration_s))  # cosine interpolation
    Q = rest + s[:, None] * (q_end - rest)
    H = kin.hand_positions("left", Q)
    H[:, 2] += lift_m * np.sin(np.pi * s)
    joint_reference = Q + s[:, None] * np.asarray(posture_offset)
    reference = ConditionReference(
        condition_id="right-ipsilateral-dots",
        time_s=t,
        joint_reference=joint_reference,
        hand_reference=H,
        dot_positions=dots,
        dot_reference=H[-1] - dots,
        weights=GoalWeights(np.ones(4), np.ones(3), np.ones((2, 3)), 1.0),
        p_left=1.0,
        joint_ramp=RampLimits(np.radians(1.5), np.radians(40.0)),
        position_ramp=RampLimits(0.01, 0.06),
    )
    rest_hand = {arm: kin.hand_position(arm, rest) for arm in ARMS}
    candidates = make_candidates(mirror(H), "right", rest_hand, dots[0])
    return Case(kin, reference, candidates, rest, GOAL_DIRECTED)


def _limits(kinematics: ArmKinematics, arm: str) -> ArmLimits:
    return ArmLimits(*kinematics.joint_limits(arm))


def rollouts_of(case: Case, candidate: Candidate) -> Rollouts:
    """Fresh baseline roll-outs of ``candidate`` (nothing memoised yet, so they can be timed)."""
    limits = _limits(case.kinematics, candidate.arm)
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
"""Runs of SNOPT, IPOPT and NLopt at K = 50 (their median is reported): one run took
between 1.6 and 2.7 s for the same IPOPT solve on this 2-core virtual machine."""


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
        SNOPT / IPOPT / NLopt are run only up to this K (three runs each at K = 50, the
        K of the issue's targets, one past it: they take seconds there, see
        ``docs/prototype_findings.md``).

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
    runs_at = partial(_runs_at, solvers=solvers, repeats=repeats,
                      slow_solver_max_knots=slow_solver_max_knots)  # fmt: skip
    like_for_like = {solver: repeats for solver in LIKE_FOR_LIKE_SOLVERS if solver in solvers}
    n_solves = sum(2 * (sum(runs_at(K).values()) + sum(like_for_like.values())) for K in knots)
    with bar(repeats + n_solves, "bench", unit="solves") as advance:
        baseline_times = []
        for _ in range(repeats):
            start = time.perf_counter()
            baseline = baseline_of(case, candidate)
            baseline_times.append(time.perf_counter() - start)
            advance()
        rows, bounds_rows, conditioning = [], [], {}
        for K in knots:
            rows += _bench_rows(case, candidate, baseline, K, runs_at(K), tolerance, max_time_s,
                                advance)  # fmt: skip
            bounds_rows += _bench_rows(case, candidate, baseline, K, like_for_like, tolerance,
                                       max_time_s, advance, **BOUNDS_ONLY)  # fmt: skip
            program = case.program(candidate, K)
            conditioning[str(K)] = hessian_conditioning(program, warm_knots(program, baseline))
    scaling, scaling_knots = fitted_growth(rows, solvers, max_time_s)
    bounds_scaling, bounds_knots = fitted_growth(bounds_rows, tuple(like_for_like), max_time_s)
    bench = {
        "condition": case.reference.condition_id,
        "arm": candidate.arm,
        "alpha": [float(a) for a in case.alpha],
        "solvers": list(solvers),
        "repeats": repeats,
        "max_time_s": max_time_s,
        "slow_solver_max_knots": slow_solver_max_knots,
        "baseline_s": float(np.median(baseline_times)),
        "baseline_J_tot": baseline.J_tot,
        "rows": rows,
        "scaling": scaling,
        "scaling_knots": scaling_knots,
        "conditioning": conditioning,
        "like_for_like": {
            "rows": bounds_rows,
            "scaling": bounds_scaling,
            "scaling_knots": bounds_knots,
        },
    }
    bench["summary"] = bench_summary(bench)
    return bench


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


STATUS_WIDTH = 72
"""Characters of a solver's status shown in a Markdown table (cut at a word, marked)."""


def short_status(status: str, width: int = STATUS_WIDTH) -> str:
    """A solver's status on one line, cut at a word boundary (``" ..."``) when too long; the
    ``|`` of a Markdown table escaped."""
    text = textwrap.shorten(" ".join(str(status).split()), width=width, placeholder=" ...")
    return text.replace("|", "\\|")


def bench_summary(bench: dict) -> dict:
    """The issue's performance questions answered from the bench rows.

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
    warm50 = {r["solver"]: r for r in like_for_like["rows"] if r["knots"] == 50
              and r["start"] == "warm"}  # fmt: skip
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


def _count(value: int | None) -> str:
    return "-" if value is None else str(value)


def bench_markdown(bench: dict) -> str:
    """The bench result as a Markdown report (times in ms)."""
    lines = [
        f"# Solver bench: synthetic reach ({bench['condition']}), {bench['arm']} arm",
        "",
        _runs_text(bench),
        f"Baseline: {1e3 * bench['baseline_s']:.1f} ms, J_tot {bench['baseline_J_tot']:.4f}.",
        "",
        *_bench_table(bench["rows"]),
        *_conditioning_table(bench.get("conditioning")),
        *_scaling_lines(bench),
        *_bench_summary_lines(bench.get("summary", {})),
        *_like_for_like_lines(bench),
    ]
    return "\n".join(lines) + "\n"


def _runs_text(bench: dict) -> str:
    """How many runs each time is the median of, read from the rows themselves."""
    groups: dict[int, dict[str, list[int]]] = {}
    for r in bench["rows"]:
        knots = groups.setdefault(int(r["runs"]), {}).setdefault(r["solver"], [])
        if r["knots"] not in knots:
            knots.append(r["knots"])
    parts = []
    for runs, solvers in sorted(groups.items(), reverse=True):
        where = "; ".join(f"{solver} at K = {', '.join(map(str, ks))}"
                          for solver, ks in solvers.items())  # fmt: skip
        parts.append(f"{runs} run{'s' if runs != 1 else ''} ({where})")
    slow = bench.get("slow_solver_max_knots")
    return (
        "Each time is the median of " + ", ".join(parts) + f"; every run capped at"
        f" {bench['max_time_s']:g} s" + (f", SNOPT/IPOPT/NLopt none past K = {slow}." if slow
                                         else ".")
    )  # fmt: skip


def _like_for_like_lines(bench: dict) -> list[str]:
    """The ``BOUNDS_ONLY`` table and the default path's Gauss-Newton SQP against scipy on it."""
    like = bench.get("like_for_like")
    if not like or not like["rows"]:
        return []
    lines = [
        "",
        "## Like for like: the problem scipy solves",
        "",
        "scipy's `least_squares` holds the joint limits and the start only; on the full program"
        " its answer breaks the velocity, acceleration and table rows. Here every solver gets"
        " that problem (`bench.BOUNDS_ONLY`): the default path's Gauss-Newton SQP on scipy's"
        " objective (`gauss_newton_surrogate`) and on the exact cost (`gauss_newton`, 6"
        " re-weighted iterations), and scipy.",
        "",
        *_bench_table(like["rows"]),
        "",
        "Fitted growth (warm):",
        "",
        *(f"- {name}: K^{slope:.2f}" for name, slope in like["scaling"].items()),
    ]
    s = bench.get("summary", {}).get("like_for_like_at_50")
    if s and "gauss_newton_surrogate" in s:
        g = s["gauss_newton_surrogate"]
        lines += [
            "",
            f"At K = 50 (warm), on the same problem and objective: the Gauss-Newton SQP"
            f" {1e3 * g['median_s']:.1f} ms, scipy {1e3 * s['scipy_s']:.1f} ms: ratio"
            f" {g['ratio_to_scipy']:.2f}; their answers' surrogate differs by"
            f" {s.get('surrogate_difference', float('nan')):+.1e} (relative).",
        ]
    return lines


def _bench_table(rows: list[dict]) -> list[str]:
    """One row per solver, knot count and start."""
    lines = [
        "`iterations`: Gauss-Newton steps (scipy: Jacobian evaluations); `evaluations`: the"
        " objective with its gradient (SNOPT, IPOPT, NLopt: counted in the Drake program's"
        " cost; scipy: residual evaluations).",
        "",
        "| solver | K | start | time (ms) | exact J_tot | surrogate | success | iterations |"
        " evaluations | status |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['solver']} | {r['knots']} | {r['start']} | {1e3 * r['median_s']:.1f} | "
            f"{r['J_tot']:.5f} | {r['surrogate']:.7f} | {r['success']} |"
            f" {_count(r.get('iterations'))} | {_count(r.get('evaluations'))} |"
            f" {short_status(r['status'])} |"
        )
    return lines


def _conditioning_table(conditioning: dict | None) -> list[str]:
    """The Gauss-Newton Hessian's condition numbers per K (nothing when not measured)."""
    if not conditioning:
        return []
    return [
        "",
        "Condition number of the Gauss-Newton Hessian at the warm start, in the knots and"
        " in the Drake program's preconditioned variables:",
        "",
        "| K | knots | preconditioned |",
        "|---|---|---|",
        *(f"| {K} | {c['raw']:.2g} | {c['preconditioned']:.2g} |" for K, c in conditioning.items()),
    ]


def _scaling_lines(bench: dict) -> list[str]:
    """The fitted growth of each solver's warm time with K."""
    lines = ["", "Fitted growth (log-log slope of warm time vs K, runs under the cap):", ""]
    fitted = bench.get("scaling_knots", {})
    for name, slope in bench["scaling"].items():
        over = f" (K = {', '.join(map(str, fitted[name]))})" if name in fitted else ""
        lines.append(f"- {name}: K^{slope:.2f}{over}")
    unfitted = [name for name in bench.get("solvers", ()) if name not in bench["scaling"]]
    if unfitted:
        lines.append(f"- not fitted (under the cap at fewer than two K): {', '.join(unfitted)}")
    return lines


def _bench_summary_lines(summary: dict) -> list[str]:
    """The fastest Drake path and the default one against scipy, and the agreement."""
    lines = []
    if "ratio_to_scipy" in summary:
        best = summary["fastest_drake_at_50"]
        lines += [
            "",
            f"Fastest Drake-solved path at K = 50 (warm): {best['solver']}, "
            f"{1e3 * best['median_s']:.1f} ms; scipy least_squares "
            f"{1e3 * summary['scipy_at_50']['median_s']:.1f} ms (ratio "
            f"{summary['ratio_to_scipy']:.2f}; scipy bounds the joints only).",
        ]
    if "default_at_50" in summary:
        d = summary["default_at_50"]
        growth = f", growth K^{d['growth']:.2f}" if d.get("growth") is not None else ""
        lines += [
            "",
            f"Default path (gauss_newton, warm) at K = 50: {1e3 * d['median_s']:.1f} ms,"
            f" {d['ratio_to_scipy']:.2f}x scipy least_squares{growth}.",
        ]
    if summary.get("agreement"):
        lines += ["", "Agreement of the successful surrogate solvers (warm), exact J_tot:", ""]
        lines += [
            f"- K = {K}: {a['solvers']} solvers within {a['spread']:.1e}"
            for K, a in summary["agreement"].items()
        ]
    return lines


def bench_command(out_dir: str | Path, *, repeats: int = 5) -> int:
    """``drake-imit bench``: the bench on :func:`synthetic_case` into ``bench.json`` / ``.md``.

    Returns the exit code (0); the report is in the files.
    """
    out = ensure_writable_dir(out_dir)
    bench = run_bench(synthetic_case(), repeats=repeats)
    write_json(out / "bench.json", bench)
    write_text(out / "bench.md", bench_markdown(bench))
    write_bytes(out / "bench.png", figure_png(plot_bench(bench["rows"])))
    print(f"benched {len(bench['solvers'])} solvers at K = "
          f"{', '.join(str(K) for K in sorted({r['knots'] for r in bench['rows']}))};"
          f" wrote {out / 'bench.md'}, bench.json and bench.png (time and iterations"
          " against K)")  # fmt: skip
    return 0


def prepare_cases(scenario: Scenario) -> list[tuple[Case, str]]:
    """The experiment's stages up to the candidates, as one :class:`Case` per condition and
    preference setting (label ``"<condition id>/<preference name>"``).

    Uses the experiment's own stage functions (models as in ``run_experiment``,
    synthetic demonstrations, calibration, encoding, robot reference); the
    baseline is left to :func:`baseline_of`, so it can be timed.
    """
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.experiment import calibrated_ramps, encoding_inputs, robot_setup
    from drake_imit.reproduction.condition_model import encode_condition, robot_reference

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


def compare_solvers_command(scenario_paths: list, out_dir: str | Path) -> int:
    """``drake-imit compare-solvers``: :func:`compare_solvers` on each scenario's cases.

    Parameters
    ----------
    scenario_paths : list of path or None
        Scenario files; ``None`` is the default scenario (``bekkering``).
    out_dir : path
        Gets ``compare_solvers.md`` and ``compare_solvers.csv``.

    Returns the exit code (0).
    """
    from drake_imit.io.scenario import load_scenario

    solvers: tuple[str, ...] = tuple(SOLVER_FUNCTIONS)
    scenarios = [load_scenario(path) for path in scenario_paths]  # bad input fails first
    ensure_writable_dir(out_dir)
    prepared = []
    for scenario in scenarios:
        prefix = "" if len(scenarios) == 1 else f"{scenario.name}:"
        prepared += [(case, prefix + label) for case, label in prepare_cases(scenario)]
    settings = scenarios[-1].solver
    rows = compare_solvers(
        prepared,
        out_dir,
        solvers=solvers,
        knots=settings.knots,
        tolerance=settings.tolerance,
        max_time_s=settings.max_time_s,
        solver_order=settings.solvers,
    )
    candidates = len({(r["case"], r["arm"]) for r in rows})
    print(f"compared {len(solvers)} solvers on {candidates} candidates;"
          f" wrote {Path(out_dir) / 'compare_solvers.md'}")  # fmt: skip
    return 0


DEFAULT_STARTS = "gauss_newton, default starts"
"""The ``compare-solvers`` row of the experiment's program as the experiment solves it (the
default path): Gauss-Newton from the baseline, its gamma = 0 roll-out and a minimum-jerk
reach to its final posture (``baseline.other_starts``)."""

RELAXED = "gauss_newton, default starts, baseline's constraints"
"""The ``compare-solvers`` row of the like-for-like run: the experiment's program without
the table, collision, acceleration and end-at-rest constraints, i.e. with the constraints
the baseline also meets (joint limits, start at rest, velocity limits)."""

EXPERIMENT = "the experiment (default starts, gesture check)"
"""The ``compare-solvers`` row of the candidate's reproduction exactly as ``drake-imit
experiment`` makes it (``experiment.reproduce_candidate``): the default path and, where its
motion stops short of the arm's best reach, the gesture check's closest-reach solve and the
run that goes on from it when that is cheaper (so its J_tot is the one in
``results.json``)."""

MULTI_START = "multi-start"
"""The ``compare-solvers`` row of the best of ``MULTI_STARTS`` default-path runs."""

MULTI_STARTS = 10
"""Starts of the multi-start: the baseline, the default path's other starts
(``baseline.named_other_starts``), the rest posture held, and random ones
(:func:`random_starts`)."""

AGREEMENT_TOLERANCE = 1e-3
"""Successful surrogate solvers agree on a candidate when their answers' exact J_tot are
within this of each other (absolute); where they are not, each is restarted from the
answer with the lowest surrogate (``CROSS_START``)."""

CROSS_START = "from the lowest surrogate answer"
"""The ``compare-solvers`` start of the cross-start check: where the surrogate solvers'
warm answers disagree, each surrogate solver restarted from the one with the lowest
surrogate. A solver that stays there (within ``AGREEMENT_TOLERANCE``, relative, on the
surrogate) finds it a local optimum of the program it solves: the answers differ by which
optimum each solver went to, not by what each solves."""

GAP_TOLERANCE = 0.01
"""An optimality gap (exact J_tot over the multi-start best, minus 1) up to this is "at the
best found"."""


def random_starts(
    program: ReproductionProgram, n: int, rng: np.random.Generator
) -> list[np.ndarray]:
    """``n`` minimum-jerk motions (K, 4) rad from rest to random postures, uniform within the
    joint limits, whose end posture clears the table and the torso (drawn until ``n`` do,
    at most ``50 n`` draws; fewer if they run out)."""
    from drake_imit.reproduction.baseline import reach_motion

    lower, upper = program.lower[-1], program.upper[-1]
    starts = []
    for _ in range(50 * n):
        if len(starts) == n:
            break
        posture = rng.uniform(lower, upper)
        margins = program.table.margins(program.kinematics, program.arm, posture[None])
        collides = program.collision is not None and (
            program.collision.value(program.plant_positions(posture[None])[0]) > 1.0
        )
        if np.min(margins) < 0.0 or collides:
            continue
        starts.append(reach_motion(program.knot_times, program.rest_posture, posture))
    return starts


def _row(
    label: str, candidate: Candidate, solver: str, start: str, r, baseline: BaselineResult
) -> dict:
    return {
        "case": label,
        "arm": candidate.arm,
        "mirror": candidate.is_mirror,
        "solver": solver,
        "start": start,
        "J_tot": r.J_tot,
        "solution_J_tot": r.solution_J_tot,
        "solution_surrogate": r.solution_surrogate,
        "baseline_J_tot": baseline.J_tot,
        "ratio_to_baseline": r.J_tot / baseline.J_tot if baseline.J_tot > 0 else float("nan"),
        "solution_ratio": r.solution_J_tot / baseline.J_tot if baseline.J_tot > 0 else float("nan"),
        "baseline_feasible": r.warm_start_feasible,
        "time_s": r.time_s,
        "iterations": r.iterations,
        "evaluations": r.evaluations,
        "success": r.success,
        "status": r.status,
        "gap": float("nan"),
    }


def _with_gaps(rows: list[dict]) -> list[dict]:
    """Each row's optimality gap: its own exact J_tot over the lowest any successful run
    found on its candidate (the multi-start's included, on the experiment's program), minus
    1; NaN for failed runs and for the like-for-like rows (another program)."""
    best: dict[tuple, float] = {}
    for r in rows:
        if r["success"] and r["solver"] != RELAXED:
            key = (r["case"], r["arm"])
            best[key] = min(best.get(key, math.inf), r["solution_J_tot"])
    for r in rows:
        key = (r["case"], r["arm"])
        if r["success"] and r["solver"] != RELAXED and best.get(key, 0.0) > 0.0:
            r["gap"] = r["solution_J_tot"] / best[key] - 1.0
        r["best_J_tot"] = best.get(key, float("nan"))
    return rows


def compare_summary(rows: list[dict]) -> list[str]:
    """Markdown lines: per solver and start, how often it succeeds, how far its own
    solutions are from the best found (the optimality gap) and from the baseline, how long
    it takes; how far the successful surrogate solvers are apart; the like-for-like ratio."""
    warm = [r for r in rows if r["start"] == "warm"]
    return [
        *_solver_table(rows),
        "",
        *_baseline_and_agreement(warm),
        *_cross_start_lines(rows),
        *_against_the_multi_start(rows),
        *_ratios_by_arm(warm),
    ]


def _solver_table(rows: list[dict]) -> list[str]:
    """The summary's table: one row per solver and start."""
    lines = [
        "`gap`: a run's exact J_tot over the lowest found on its candidate by any successful"
        f" run (the {MULTI_STARTS}-start `{MULTI_START}` included), minus 1, over its"
        " successful runs. `own / baseline`: the solver's own solution (before the"
        " never-worse-than-the-warm-start guard). Surrogate solvers minimise the"
        " least-squares stand-in of eq. 4, the Gauss-Newton rows eq. 4 itself.",
        "",
        "| solver | start | success | gap median | gap max | within 1 % |"
        " own / baseline (mean) | median time |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for solver, start in dict.fromkeys((r["solver"], r["start"]) for r in rows):
        mine = [r for r in rows if r["solver"] == solver and r["start"] == start]
        ok = [r for r in mine if r["success"]]
        gaps = [r["gap"] for r in ok if math.isfinite(r["gap"])]
        ratio = f"{np.mean([r['solution_ratio'] for r in ok]):.3f}" if ok else "-"
        time_ms = 1e3 * float(np.median([r["time_s"] for r in mine]))
        gap_cells = (
            f"{100 * np.median(gaps):.2f} % | {100 * max(gaps):.2f} % |"
            f" {sum(g <= GAP_TOLERANCE for g in gaps)}/{len(mine)}"
            if gaps
            else "- | - | -"
        )
        lines.append(
            f"| {solver} | {start} | {len(ok)}/{len(mine)} | {gap_cells} | {ratio} |"
            f" {time_ms:.1f} ms |"
        )
    return lines


def _baseline_and_agreement(warm: list[dict]) -> list[str]:
    """How often the baseline is feasible, and how far apart the successful surrogate
    solvers' answers are (warm starts)."""
    full = [r for r in warm if r["solver"] != RELAXED]
    candidates = {(r["case"], r["arm"]) for r in full}
    feasible = {(r["case"], r["arm"]) for r in full if r["baseline_feasible"]}
    lines = [
        f"The baseline satisfies the program's constraints on {len(feasible)} of"
        f" {len(candidates)} candidates.",
    ]
    spreads, surrogate_spreads = [], []
    for key in candidates:
        mine = _surrogate_answers(warm, key)
        if len(mine) >= 2:
            values = [r["solution_J_tot"] for r in mine]
            spreads.append(max(values) - min(values))
            surrogate = [r["solution_surrogate"] for r in mine]
            surrogate_spreads.append(max(surrogate) / min(surrogate) - 1.0)
    if spreads:
        agree = sum(s <= AGREEMENT_TOLERANCE for s in spreads)
        agree_surrogate = sum(s <= AGREEMENT_TOLERANCE for s in surrogate_spreads)
        lines.append(
            f"Successful surrogate solvers (warm) agree on exact J_tot within"
            f" {AGREEMENT_TOLERANCE:g} on {agree} of {len(spreads)} candidates (largest spread"
            f" {max(spreads):.1e}, median {float(np.median(spreads)):.1e}), on their own"
            f" objective (the surrogate) within {AGREEMENT_TOLERANCE:g} (relative) on"
            f" {agree_surrogate}."
        )
    return lines


def _surrogate_answers(warm: list[dict], key: tuple) -> list[dict]:
    """The successful surrogate solvers' warm rows of candidate ``key`` (case, arm)."""
    return [
        r
        for r in warm
        if (r["case"], r["arm"]) == key and r["success"] and r["solver"] in SURROGATE_SOLVERS
    ]


def _against_the_multi_start(rows: list[dict]) -> list[str]:
    """The default path's and the experiment's exact J_tot against the multi-start's best, per
    candidate: how many are within ``GAP_TOLERANCE`` (or below), and the largest excess."""
    best = {(r["case"], r["arm"]): r["solution_J_tot"] for r in rows if r["solver"] == MULTI_START}
    lines = []
    for name in (DEFAULT_STARTS, EXPERIMENT):
        mine = [r for r in rows if r["solver"] == name and (r["case"], r["arm"]) in best]
        if not mine:
            continue
        ratios = [r["solution_J_tot"] / best[r["case"], r["arm"]] - 1.0 for r in mine]
        lines.append(
            f"`{name}` against the multi-start's best: within {100 * GAP_TOLERANCE:g} % (or"
            f" below) on {sum(g <= GAP_TOLERANCE for g in ratios)} of {len(ratios)}, below it"
            f" on {sum(g < -1e-9 for g in ratios)}, at most {100 * max(ratios):+.2f} %."
        )
    return lines


def _cross_start_lines(rows: list[dict]) -> list[str]:
    """How the ``CROSS_START`` runs ended: how many stayed at the lowest surrogate answer."""
    warm = [r for r in rows if r["start"] == "warm"]
    from_lowest = [r for r in rows if r["start"] == CROSS_START]
    if not from_lowest:
        return []
    by_key: dict[tuple, list[dict]] = {}
    for r in from_lowest:
        by_key.setdefault((r["case"], r["arm"]), []).append(r)
    stayed, runs, exact_spreads = 0, 0, []
    for key, mine in by_key.items():
        lowest = min(r["solution_surrogate"] for r in _surrogate_answers(warm, key))
        ok = [r for r in mine if r["success"]]
        runs += len(mine)
        stayed += sum(r["solution_surrogate"] <= lowest * (1 + AGREEMENT_TOLERANCE) for r in ok)
        if len(ok) >= 2:
            values = [r["solution_J_tot"] for r in ok]
            exact_spreads.append(max(values) - min(values))
    exact = (
        f" their exact J_tot then agree within {AGREEMENT_TOLERANCE:g} on"
        f" {sum(s <= AGREEMENT_TOLERANCE for s in exact_spreads)} of {len(exact_spreads)}"
        f" (largest spread {max(exact_spreads):.1e}: the exact cost still varies along"
        " directions the surrogate barely sees)."
        if exact_spreads
        else ""
    )
    return [
        f"Where they disagree ({len(by_key)} candidates), each surrogate solver restarted from"
        f" the answer with the lowest surrogate stays within {AGREEMENT_TOLERANCE:g} of it"
        f" (relative) in {stayed} of {runs} runs: it is a local optimum of the program each"
        f" solves, and the warm answers differ by which optimum a solver went to;{exact}"
    ]


def _ratios_by_arm(warm: list[dict]) -> list[str]:
    """Own / baseline of the like-for-like solvers, mirror arm and other arm apart."""
    parts = []
    for solver in (DEFAULT_STARTS, RELAXED):
        ok = [r for r in warm if r["solver"] == solver and r["success"] and "mirror" in r]
        groups = [
            f"{name} {np.mean(ratios):.3f} ({len(ratios)})"
            for name, ratios in (
                ("mirror arm", [r["solution_ratio"] for r in ok if r["mirror"]]),
                ("other arm", [r["solution_ratio"] for r in ok if not r["mirror"]]),
            )
            if ratios
        ]
        if groups:
            parts.append(f"`{solver}`: " + ", ".join(groups))
    if not parts:
        return []
    return [
        "Own / baseline by candidate (the mirror arm imitates in mirror fashion): "
        + "; ".join(parts)
        + "."
    ]


def _compare_candidate(
    case: Case,
    label: str,
    candidate: Candidate,
    solvers: tuple[str, ...],
    settings: SolverSettings,
    seed: tuple[int, int],
) -> list[dict]:
    """The ``compare-solvers`` rows of one candidate: every solver cold and warm (and, where
    the surrogate solvers disagree, restarted from the lowest surrogate answer:
    :func:`cross_starts`), the experiment's program as the experiment solves it (the
    default path, and the experiment's whole reproduction with its gesture check), the
    same with the baseline's constraints only, and the best of the multi-start."""
    knots, tolerance, max_time_s = settings.knots, settings.tolerance, settings.max_time_s
    rows = []
    rollouts = rollouts_of(case, candidate)
    baseline = reproduce_baseline(rollouts, case.alpha)
    named = named_other_starts(rollouts, baseline)  # the default path's other starts
    others = [Q for _, Q in named]
    program = case.program(candidate, knots)
    warm = warm_knots(program, baseline)
    cold = np.tile(case.rest_posture, (knots, 1))
    fallback = (baseline.joint_angles, baseline.hand_path)
    gauss_newton_runs, warm_runs = {}, {}
    for solver in solvers:
        for start_label, guess in (("cold", cold), ("warm", warm)):
            r = solve_program(program, solver, guess, tolerance=tolerance, max_time_s=max_time_s,
                              fallback=fallback)  # fmt: skip
            rows.append(_row(label, candidate, solver, start_label, r, baseline))
            if solver == "gauss_newton":  # also two of the multi-start's runs
                gauss_newton_runs[start_label] = r
        warm_runs[solver] = r
    options = {"tolerance": tolerance, "max_time_s": max_time_s, "fallback": fallback}
    for solver, r in cross_starts(program, warm_runs, **options):
        rows.append(_row(label, candidate, solver, CROSS_START, r, baseline))
    # the experiment's program, and the same with the baseline's constraints only
    # (limits, start, velocity; no table, torso, acceleration or held end): like for like
    relaxed = case.program(
        candidate, knots, with_collision=False, with_table=False,
        acceleration_limit=None, end_at_rest=False,
    )  # fmt: skip
    for name, built in ((DEFAULT_STARTS, program), (RELAXED, relaxed)):
        r = solve_program(built, "gauss_newton", warm_knots(built, baseline), tolerance=tolerance,
                          max_time_s=max_time_s, fallback=fallback,
                          starts=[start_knots(built, Q) for Q in others])  # fmt: skip
        rows.append(_row(label, candidate, name, "warm", r, baseline))
    rows.append(_experiment_row(case, label, candidate, settings, baseline))
    starts = [("baseline", warm), *((name, start_knots(program, Q)) for name, Q in named),
              ("rest", cold)]  # fmt: skip
    rng = np.random.default_rng(seed)
    starts += [("random", X) for X in random_starts(program, MULTI_STARTS - len(starts), rng)]
    # the gauss_newton rows' own solves are two of the multi-start's runs
    done = {"baseline": gauss_newton_runs.get("warm"), "rest": gauss_newton_runs.get("cold")}
    runs = [
        done.get(name) or solve_program(program, "gauss_newton", X0, **options)
        for name, X0 in starts
    ]
    rows.append(_multi_start_row(label, candidate, baseline, [name for name, _ in starts], runs))
    return rows


def _experiment_row(
    case: Case, label: str, candidate: Candidate, settings: SolverSettings,
    baseline: BaselineResult,
) -> dict:  # fmt: skip
    """The ``EXPERIMENT`` row: the candidate reproduced by ``experiment.reproduce_candidate``
    under the scenario's solver settings (``settings``), with its own best reach."""
    from drake_imit.experiment import BestReach, reproduce_candidate
    from drake_imit.reproduction.gesture_check import other_dot
    from drake_imit.reproduction.solvers import ReproductionRequest

    request = ReproductionRequest(
        case.kinematics, candidate, case.reference, case.rest_posture,
        _limits(case.kinematics, candidate.arm), settings,
    )  # fmt: skip
    best_reach_m = BestReach(case.kinematics, case.rest_posture)(candidate.arm, candidate.target_m)
    other = other_dot(candidate.target_m, case.reference.dot_positions)
    reproduced = reproduce_candidate(request, [("alpha", case.alpha)], best_reach_m, other)
    _, result, check = reproduced.results["alpha"]
    row = _row(label, candidate, EXPERIMENT, "warm", result, baseline)
    row["solution_J_tot"] = result.J_tot  # what results.json reports
    row["solution_ratio"] = row["ratio_to_baseline"]
    row["time_s"] = reproduced.solve_s + reproduced.check_s
    if check.restarted:
        row["status"] = f"went on from the closest-reach motion: {result.status}"
    return row


def _multi_start_row(
    label: str, candidate: Candidate, baseline: BaselineResult, names: list[str], runs: list
) -> dict:
    """The ``MULTI_START`` row: the successful run (any run, if none succeeded) with the lowest
    exact J_tot, the time of them all, and the start it came from (``names``, in order)."""
    ok = [i for i, r in enumerate(runs) if r.success] or list(range(len(runs)))
    i = min(ok, key=lambda i: runs[i].solution_J_tot)
    row = _row(label, candidate, MULTI_START, f"{len(runs)} starts", runs[i], baseline)
    row["time_s"] = sum(r.time_s for r in runs)
    row["status"] = f"best from the {names[i]} start ({i + 1}/{len(runs)}): {runs[i].status}"
    return row


def cross_starts(program: ReproductionProgram, warm_runs: dict, **options) -> list[tuple]:
    """(solver, ProgramResult) of each surrogate solver restarted from the lowest surrogate
    answer among ``warm_runs`` (solver -> its warm ``ProgramResult``), where the successful
    ones disagree on exact J_tot by more than ``AGREEMENT_TOLERANCE``; none otherwise.
    ``options`` go to ``solve_program``."""
    ok = {name: r for name, r in warm_runs.items() if name in SURROGATE_SOLVERS and r.success}
    values = [r.solution_J_tot for r in ok.values()]
    if len(values) < 2 or max(values) - min(values) <= AGREEMENT_TOLERANCE:
        return []
    lowest = min(ok.values(), key=lambda r: r.solution_surrogate)
    return [
        (name, solve_program(program, name, lowest.knot_angles, **options))
        for name in warm_runs
        if name in SURROGATE_SOLVERS and name != "scipy"  # scipy holds the bounds only
    ]


def compare_solvers(
    prepared_conditions: list[tuple[Case, str]],
    out_dir: str | Path,
    *,
    solvers: tuple[str, ...] = tuple(SOLVER_FUNCTIONS),
    knots: int = 50,
    tolerance: float = 1e-6,
    max_time_s: float = 10.0,
    solver_order: tuple[str, ...] = DEFAULT_ORDER,
) -> list[dict]:
    """Every solver on every candidate, cold and warm; a Markdown and a CSV table.

    Parameters
    ----------
    prepared_conditions : list of (Case, label)
        Each case's candidates are solved under its ``alpha``; ``label`` names it.
    out_dir : path
        Gets ``compare_solvers.md`` and ``compare_solvers.csv``.
    knots, tolerance, max_time_s, solver_order
        The scenario's solver settings (``[solver]``); ``solver_order`` is the fallback
        order of the ``EXPERIMENT`` row.

    Returns
    -------
    list of dict
        One row per (case, candidate, solver, start): exact J_tot, its ratio to
        the baseline's, its optimality gap against the best found on the candidate
        (``_with_gaps``), time, iterations, status, success. The candidates run on the
        machine's cores (``parallel.fork_map``); each multi-start's random starts are
        seeded by its case's and candidate's indices.
    """
    out = ensure_writable_dir(out_dir)
    settings = SolverSettings(
        solvers=tuple(solver_order), knots=knots, tolerance=tolerance, max_time_s=max_time_s
    )
    jobs = [
        partial(_compare_candidate, case, label, candidate, solvers, settings, (i, j))
        for i, (case, label) in enumerate(prepared_conditions)
        for j, candidate in enumerate(case.candidates)
    ]  # fmt: skip
    with bar(len(jobs), "compare-solvers", unit="candidates") as advance:
        rows = _with_gaps(
            [row for rows in fork_map(jobs, stage="compare-solvers", on_done=advance)
             for row in rows]
        )  # fmt: skip
    _write_comparison(rows, out)
    return rows


def _write_comparison(rows: list[dict], out: Path) -> None:
    """``compare_solvers.csv`` (every row), ``compare_solvers.md`` (the summary, then every
    row), ``compare_solvers.png`` (cost and time per solver) and ``compare_solvers_gaps.png``
    (the optimality gap per candidate) into ``out``."""
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else ["case"])
    writer.writeheader()
    writer.writerows(rows)
    write_text(out / "compare_solvers.csv", buffer.getvalue())
    lines = ["# Solvers compared (exact J_tot of eq. 4; time in ms)", ""]
    lines += compare_summary(rows)
    lines += [
        "",
        "| case | arm | solver | start | J_tot | / baseline | gap | time | iterations | status |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        gap = f"{100 * r['gap']:.2f} %" if math.isfinite(r["gap"]) else "-"
        lines.append(
            f"| {r['case']} | {r['arm']} | {r['solver']} | {r['start']} | {r['J_tot']:.5f} | "
            f"{r['ratio_to_baseline']:.3f} | {gap} | {1e3 * r['time_s']:.1f} |"
            f" {_count(r['iterations'])} | "
            f"{short_status(r['status'])} |"
        )
    write_text(out / "compare_solvers.md", "\n".join(lines) + "\n")
    if rows:
        write_bytes(out / "compare_solvers.png", figure_png(plot_solver_comparison(rows)))
        write_bytes(out / "compare_solvers_gaps.png", figure_png(plot_optimality_gaps(rows)))
