"""The solvers' figures: ``compare-solvers``' cost, time and optimality gaps, and the bench.

:func:`plot_solver_comparison` and :func:`plot_optimality_gaps` read the rows of
``compare_solvers.csv`` (strings or typed values alike), :func:`plot_bench` those of
``bench.json``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.analysis.figure_style import new_figure
from drake_imit.util.errors import InputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure


def _truthy(value: object) -> bool:
    """A CSV cell or a bool: ``True``, ``"True"``, ``"true"``, ``"1"``."""
    return value is True or str(value).strip().lower() in ("true", "1")


START_COLOURS = {"cold": "tab:blue", "warm": "tab:orange"}
"""Colour of each start of the solver comparison (``compare-solvers``)."""


def plot_solver_comparison(rows: Sequence[dict]) -> Figure:
    """The ``compare-solvers`` runs: each solver's cost over the baseline's, and its time.

    One row per solver (names on the left, in full); every run is a point: cold
    starts above, warm starts below the row's line, a filled disc where the solver
    succeeded and a cross where it failed (its J_tot is then the fallback's). A
    bar marks the median of each (solver, start) over its successful runs.

    Parameters
    ----------
    rows : sequence of dict
        Rows of ``compare_solvers.csv`` (strings) or of :func:`compare.compare_solvers`:
        ``solver``, ``start``, ``ratio_to_baseline``, ``time_s``, ``success``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.lines import Line2D

    if not rows:
        raise InputError.at(None, "rows", [], "at least one compare-solvers row")
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    figure = new_figure(11.0, 1.4 + 0.45 * len(solvers), layout="constrained")
    cost_ax, time_ax = figure.subplots(1, 2, sharey=True)
    offsets = {"cold": 0.17, "warm": -0.17}  # other starts (the multi-start's) on the line
    for k, solver in enumerate(solvers):
        y0 = len(solvers) - 1 - k  # the first solver on top
        starts = dict.fromkeys(r["start"] for r in rows if r["solver"] == solver)
        for start in starts:
            dy = offsets.get(start, 0.0)
            mine = [r for r in rows if r["solver"] == solver and r["start"] == start]
            if not mine:
                continue
            ratio = np.array([float(r["ratio_to_baseline"]) for r in mine])
            time_ms = np.array([1e3 * float(r["time_s"]) for r in mine])
            ok = np.array([_truthy(r["success"]) for r in mine])
            colour = START_COLOURS.get(start, "0.4")
            for ax, values in ((cost_ax, ratio), (time_ax, time_ms)):
                y = np.full(len(values), y0 + dy)
                ax.plot(values[ok], y[ok], "o", ms=5, color=colour, alpha=0.7)
                ax.plot(values[~ok], y[~ok], "x", ms=7, mew=1.8, color=colour)
                if ok.any():
                    ax.plot(
                        [np.median(values[ok])] * 2,
                        [y0 + dy - 0.14, y0 + dy + 0.14],
                        color="black",
                        lw=2.0,
                    )
    cost_ax.axvline(1.0, color="0.3", lw=1.0, ls="--")
    cost_ax.set(
        xlabel="exact J_tot / baseline's J_tot (below 1: better than the baseline)", title="cost"
    )
    time_ax.set(xlabel="time [ms]", xscale="log", title="time")
    cost_ax.set_yticks(range(len(solvers)), solvers[::-1], fontsize="small")
    cost_ax.set_ylim(-0.6, len(solvers) - 0.4)
    for ax in (cost_ax, time_ax):
        ax.grid(axis="x", color="0.9")
    handles = [
        Line2D([], [], ls="", marker="o", color=c, label=f"{s} start, success")
        for s, c in START_COLOURS.items()
    ]
    handles += [
        Line2D([], [], ls="", marker="x", mew=1.8, color=c, label=f"{s} start, failed")
        for s, c in START_COLOURS.items()
    ]
    handles.append(Line2D([], [], color="black", lw=2.0, label="median of the successes"))
    figure.legend(
        handles=handles, loc="outside lower center", ncol=5, fontsize="small", frameon=False
    )
    return figure


def _solver_styles(solvers: Sequence[str]) -> dict[str, str]:
    """One colour per solver, in the order given."""
    return {solver: f"C{k % 10}" for k, solver in enumerate(solvers)}


def plot_bench(rows: Sequence[dict]) -> Figure:
    """``drake-imit bench``: each solver's median time and iterations against the knots K.

    Left: median solve time (seconds) against K on log-log axes, one line per solver
    and start (cold solid, warm dashed); a hollow marker where that run did not succeed.
    Right: the iterations of the last run, same lines (log K).

    Parameters
    ----------
    rows : sequence of dict
        ``bench.json``'s ``rows``: ``solver``, ``knots``, ``start``, ``median_s``,
        ``iterations`` (None where the solver does not count them), ``success``.
    """
    from matplotlib.lines import Line2D

    if not rows:
        raise InputError.at(None, "rows", [], "at least one bench row")
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    colours = _solver_styles(solvers)
    figure = new_figure(11.0, 4.6)
    time_ax, iter_ax = figure.subplots(1, 2)
    for solver in solvers:
        for start, ls in (("cold", "-"), ("warm", "--")):
            mine = sorted(
                (r for r in rows if r["solver"] == solver and r["start"] == start),
                key=lambda r: r["knots"],
            )
            if mine:
                _draw_bench_lines(time_ax, iter_ax, mine, ls=ls, colour=colours[solver])
    time_ax.set(
        xscale="log",
        yscale="log",
        xlabel="knots K",
        ylabel="median time [s]",
        title="solve time against K (log-log)",
    )
    iter_ax.set(
        xscale="log", xlabel="knots K", ylabel="iterations (last run)", title="iterations against K"
    )
    knots = sorted({int(r["knots"]) for r in rows})
    for ax in (time_ax, iter_ax):
        ax.grid(color="0.9", which="both")
        ax.set_xticks(knots, [str(K) for K in knots])  # the K benched, not powers of ten
        ax.xaxis.set_minor_formatter("")
    handles = [Line2D([], [], color=colours[s], lw=1.4, label=s) for s in solvers]
    handles += [
        Line2D([], [], color="0.3", ls="-", label="cold start"),
        Line2D([], [], color="0.3", ls="--", label="warm start"),
        Line2D([], [], ls="", marker="o", mfc="white", color="0.3", label="did not succeed"),
    ]
    figure.legend(
        handles=handles,
        loc="outside lower center",
        ncol=min(len(handles), 6),
        fontsize="small",
        frameon=False,
    )
    return figure


def _draw_bench_lines(
    time_ax: Axes, iter_ax: Axes, mine: Sequence[dict], *, ls: str, colour: str
) -> None:
    """One solver's and start's bench rows (sorted by K) as a line in both panels: median
    time (s) and iterations against K, a hollow marker where the run did not succeed."""
    K = np.array([r["knots"] for r in mine], dtype=float)
    ok = np.array([_truthy(r["success"]) for r in mine])
    for ax, values in (
        (time_ax, [r["median_s"] for r in mine]),
        (iter_ax, [r.get("iterations") for r in mine]),
    ):
        v = np.array([np.nan if x is None else float(x) for x in values])
        ax.plot(K, v, ls=ls, color=colour, lw=1.4)
        ax.plot(K[ok], v[ok], "o", ms=5, color=colour)
        ax.plot(K[~ok], v[~ok], "o", ms=6, mfc="white", color=colour)


def plot_optimality_gaps(rows: Sequence[dict]) -> Figure:
    """``drake-imit compare-solvers``: each solver's optimality gap on each candidate.

    One row per candidate (case and arm); a point per successful solver run at its gap
    (its exact J_tot over the lowest any successful run found on that candidate, minus
    1, in per cent) on a symmetric-log axis: 0 is "the best found". Cold starts are
    circles, warm starts squares; runs without a gap (failed, or solving another
    program) are not drawn, and counted in the title.

    Parameters
    ----------
    rows : sequence of dict
        Rows of :func:`compare.compare_solvers` (or ``compare_solvers.csv``): ``case``,
        ``arm``, ``solver``, ``start``, ``gap``.
    """
    from matplotlib.lines import Line2D

    if not rows:
        raise InputError.at(None, "rows", [], "at least one compare-solvers row")
    candidates = list(dict.fromkeys((r["case"], r["arm"]) for r in rows))
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    colours = _solver_styles(solvers)
    figure = new_figure(11.0, 1.8 + 0.26 * len(candidates), layout="constrained")
    ax = figure.add_subplot()
    skipped = 0
    for r in rows:
        gap = float(r["gap"])
        if not math.isfinite(gap):
            skipped += 1
            continue
        y = len(candidates) - 1 - candidates.index((r["case"], r["arm"]))
        marker = "s" if r["start"] == "warm" else "o"
        ax.plot(100 * max(gap, 0.0), y, marker, ms=5, color=colours[r["solver"]], alpha=0.75)
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlim(left=-0.02)
    labels = [f"{case.replace('/', ', ')}: {arm} arm" for case, arm in candidates]
    ax.set_yticks(range(len(candidates)), labels[::-1], fontsize=7)
    ax.set_ylim(-0.6, len(candidates) - 0.4)
    ax.grid(axis="x", color="0.9", which="both")
    ax.set(
        xlabel="optimality gap [%] (exact J_tot over the best found on the candidate, - 1)",
        title=f"optimality gap per candidate ({skipped} runs without a gap not drawn)",
    )
    handles = [Line2D([], [], ls="", marker="o", color=colours[s], label=s) for s in solvers]
    handles += [
        Line2D([], [], ls="", marker="o", color="0.3", label="cold start"),
        Line2D([], [], ls="", marker="s", color="0.3", label="warm start"),
    ]
    figure.legend(
        handles=handles, loc="outside lower center", ncol=3, fontsize="small", frameon=False
    )
    return figure
