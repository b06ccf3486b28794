"""``drake-imit compare-solvers``: every solver on every candidate of a scenario.

Each candidate of each condition and goal preference is solved by every solver, cold
and warm, beside the experiment's own reproduction and the best of a multi-start; each
run gets its optimality gap against the best any run found on its candidate.
:func:`compare_summary` answers, in Markdown, how often each solver succeeds, how far
from the best it ends, and whether the surrogate solvers agree; the files are
``compare_solvers.csv``, ``.md`` and two figures.
"""

from __future__ import annotations

import csv
import io
import math
from functools import partial
from pathlib import Path

import numpy as np

from drake_imit.analysis.bench import (
    SURROGATE_SOLVERS,
    Case,
    prepare_cases,
    rollouts_of,
    warm_knots,
)
from drake_imit.analysis.bench_report import count_text, short_status
from drake_imit.analysis.figure_style import figure_png
from drake_imit.analysis.solver_figures import plot_optimality_gaps, plot_solver_comparison
from drake_imit.io.scenario import DEFAULT_ORDER, SolverSettings
from drake_imit.reproduction.baseline import (
    BaselineResult,
    named_other_starts,
    reproduce_baseline,
)
from drake_imit.reproduction.candidates import Candidate
from drake_imit.reproduction.program import ReproductionProgram, start_knots
from drake_imit.reproduction.solvers import SOLVER_FUNCTIONS, ProgramResult, solve_program
from drake_imit.util.atomic_io import ensure_writable_dir, write_bytes, write_text
from drake_imit.util.parallel import fork_map
from drake_imit.util.progress import bar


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
    from drake_imit.io.scenario_files import load_scenario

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
    print(
        f"compared {len(solvers)} solvers on {candidates} candidates;"
        f" wrote {Path(out_dir) / 'compare_solvers.md'}"
    )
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
    rollouts = rollouts_of(case, candidate)
    baseline = reproduce_baseline(rollouts, case.alpha)
    named = named_other_starts(rollouts, baseline)  # the default path's other starts
    program = case.program(candidate, settings.knots)
    guesses = {
        "cold": np.tile(case.rest_posture, (settings.knots, 1)),
        "warm": warm_knots(program, baseline),
    }
    options = {
        "tolerance": settings.tolerance,
        "max_time_s": settings.max_time_s,
        "fallback": (baseline.joint_angles, baseline.hand_path),
    }
    runs = {
        (solver, start): solve_program(program, solver, guess, **options)
        for solver in solvers
        for start, guess in guesses.items()
    }
    warm_runs = {solver: runs[solver, "warm"] for solver in solvers}
    for solver, r in cross_starts(program, warm_runs, **options):
        runs[solver, CROSS_START] = r
    rows = [
        _row(label, candidate, solver, start, r, baseline) for (solver, start), r in runs.items()
    ]
    others = [Q for _, Q in named]
    default_path = _default_path_runs(
        case, candidate, settings.knots, program, baseline, others, options
    )
    for name, r in default_path:
        rows.append(_row(label, candidate, name, "warm", r, baseline))
    rows.append(_experiment_row(case, label, candidate, settings, baseline))
    # the gauss_newton rows' own solves are two of the multi-start's runs
    done = {
        "baseline": runs.get(("gauss_newton", "warm")),
        "rest": runs.get(("gauss_newton", "cold")),
    }
    names, multi = _multi_start_runs(program, named, guesses, seed, done, options)
    rows.append(_multi_start_row(label, candidate, baseline, names, multi))
    return rows


def _default_path_runs(
    case: Case,
    candidate: Candidate,
    knots: int,
    program: ReproductionProgram,
    baseline: BaselineResult,
    others: list[np.ndarray],
    options: dict,
) -> list[tuple[str, ProgramResult]]:
    """(row name, result) of the default path (Gauss-Newton from the baseline and the
    ``others`` starts, (T, 4) rad each) on the experiment's ``program`` of ``knots`` knots
    (``DEFAULT_STARTS``)
    and on the same with the baseline's constraints only (``RELAXED``): the limits, the
    start and the velocity; no table, torso, acceleration or held end (like for like)."""
    relaxed = case.program(
        candidate,
        knots,
        with_collision=False,
        with_table=False,
        acceleration_limit=None,
        end_at_rest=False,
    )
    runs = []
    for name, built in ((DEFAULT_STARTS, program), (RELAXED, relaxed)):
        starts = [start_knots(built, Q) for Q in others]
        runs.append(
            (
                name,
                solve_program(
                    built, "gauss_newton", warm_knots(built, baseline), **options, starts=starts
                ),
            )
        )
    return runs


def _multi_start_runs(
    program: ReproductionProgram,
    named: list[tuple[str, np.ndarray]],
    guesses: dict[str, np.ndarray],
    seed: tuple[int, int],
    done: dict,
    options: dict,
) -> tuple[list[str], list[ProgramResult]]:
    """The multi-start's start names and runs: Gauss-Newton from the baseline
    (``guesses["warm"]``), the default path's ``named`` other starts, the rest posture held
    (``guesses["cold"]``) and random reaches (:func:`random_starts`, drawn from ``seed``) up
    to ``MULTI_STARTS``; a start whose run is ``done`` already (name -> result) is not
    solved again."""
    starts = [
        ("baseline", guesses["warm"]),
        *((name, start_knots(program, Q)) for name, Q in named),
        ("rest", guesses["cold"]),
    ]
    rng = np.random.default_rng(seed)
    starts += [("random", X) for X in random_starts(program, MULTI_STARTS - len(starts), rng)]
    runs = [
        done.get(name) or solve_program(program, "gauss_newton", X0, **options)
        for name, X0 in starts
    ]
    return [name for name, _ in starts], runs


def _experiment_row(
    case: Case,
    label: str,
    candidate: Candidate,
    settings: SolverSettings,
    baseline: BaselineResult,
) -> dict:
    """The ``EXPERIMENT`` row: the candidate reproduced by ``experiment.reproduce_candidate``
    under the scenario's solver settings (``settings``), with its own best reach."""
    from drake_imit.experiment import BestReach, reproduce_candidate
    from drake_imit.reproduction.gesture_check import other_dot
    from drake_imit.reproduction.solvers import ReproductionRequest

    request = ReproductionRequest(
        case.kinematics,
        candidate,
        case.reference,
        case.rest_posture,
        case.limits(candidate.arm),
        settings,
    )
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
    ]
    with bar(len(jobs), "compare-solvers", unit="candidates") as advance:
        rows = _with_gaps(
            [
                row
                for rows in fork_map(jobs, stage="compare-solvers", on_done=advance)
                for row in rows
            ]
        )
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
            f" {count_text(r['iterations'])} | "
            f"{short_status(r['status'])} |"
        )
    write_text(out / "compare_solvers.md", "\n".join(lines) + "\n")
    if rows:
        write_bytes(out / "compare_solvers.png", figure_png(plot_solver_comparison(rows)))
        write_bytes(out / "compare_solvers_gaps.png", figure_png(plot_optimality_gaps(rows)))
