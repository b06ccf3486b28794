"""The figures a run writes, and the one import of every figure function.

:func:`write_figures` renders an experiment's set (Fig. 4-6 analogues, Table I and II,
the goal-preference maps) on the machine's cores. The figure functions live by family
(:mod:`~drake_imit.analysis.condition_figures`,
:mod:`~drake_imit.analysis.hand_path_figures`, :mod:`~drake_imit.analysis.table_figures`,
:mod:`~drake_imit.analysis.solver_figures`, :mod:`~drake_imit.analysis.figure_style`);
``__all__`` names those a notebook uses (``from drake_imit.analysis import figures``).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.analysis.condition_figures import (
    ConditionCanvas,
    plot_condition,
    plot_demonstrations,
    robot_limits,
)
from drake_imit.analysis.figure_style import (
    condition_title,
    figure_png,
    new_figure,
    save_figure,
    save_png,
)
from drake_imit.analysis.hand_path_figures import plot_hand_paths
from drake_imit.analysis.solver_figures import (
    plot_bench,
    plot_optimality_gaps,
    plot_solver_comparison,
)
from drake_imit.analysis.table_figures import plot_table1_weights, plot_table2_heatmap
from drake_imit.util.parallel import MAX_WORKERS, fork_map
from drake_imit.util.progress import bar

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from drake_imit.experiment import Experiment
    from drake_imit.outcomes import ConditionOutcome

__all__ = [
    "figure_png",
    "plot_bench",
    "plot_condition",
    "plot_demonstrations",
    "plot_hand_paths",
    "plot_optimality_gaps",
    "plot_preference_maps",
    "plot_solver_comparison",
    "plot_table1_weights",
    "plot_table2_heatmap",
    "save_figure",
    "write_figures",
]


def preference_map_conditions(experiment: Experiment) -> list[ConditionOutcome]:
    """The conditions whose preference map is drawn: contralateral with dots (Table II's)."""
    return [
        c
        for c in experiment.conditions
        if c.encoded.condition.gesture == "contralateral" and c.encoded.condition.dots
    ]


def plot_preference_maps(outcome: ConditionOutcome) -> Figure:
    """The goal-preference map of one condition
    (:func:`~drake_imit.analysis.preference_plots.plot_preference_rows`).

    The candidates' goal costs differ per setting (each reproduction is
    optimised for its alpha), so there is one row of ternary slices per setting,
    drawn from the goal costs of that setting's reproductions; every row marks
    all the settings, each with its margin and ΔJ in its own row.
    """
    from drake_imit.analysis.preference_geometry import slice_values
    from drake_imit.analysis.preference_plots import plot_preference_rows

    prefs = outcome.preferences
    rows = [
        (name, pref.alpha, np.array([r.goal_costs for r in pref.candidates]))
        for name, pref in prefs.items()
    ]
    first = next(iter(prefs.values()))
    labels = [f"{r.candidate.arm} arm ({r.candidate.gesture})" for r in first.candidates]
    slices = slice_values(pref.alpha for pref in prefs.values())
    figure = new_figure(4.2 * len(slices) + 0.4, 3.6 * len(rows) + 1.0)
    return plot_preference_rows(
        rows, labels, condition_title(outcome.encoded.condition.id), figure=figure
    )


def write_figures(experiment: Experiment, folder: str | Path) -> list[Path]:
    """Write every figure of an experiment as PNGs into ``folder`` (atomically, each).

    Files: ``fig6_<condition>.png`` (:func:`plot_condition`),
    ``fig45_hand_paths.png`` (:func:`plot_hand_paths`), ``table2_heatmap.png``
    (:func:`plot_table2_heatmap`), ``table1_weights.png``
    (:func:`plot_table1_weights`) and ``preference_map_<condition>.png``
    (:func:`plot_preference_maps`) for the contralateral conditions with dots.

    Returns
    -------
    list of Path
        The files written, in that order.
    """
    folder = Path(folder)
    limits = robot_limits(experiment.scenario.robot)
    # Fig. 6 in one batch per worker (consecutive conditions), each on one canvas (its axes
    # made once); the batches first, the slowest single figure next, so that the workers
    # finish together.
    conditions = experiment.conditions
    per_batch = max(1, -(-len(conditions) // MAX_WORKERS))  # ceiling division
    batches: list[list[tuple[str, Callable[..., Figure]]]] = [
        [
            (
                f"fig6_{outcome.encoded.condition.id}.png",
                partial(plot_condition, outcome, experiment.scenario.dots, limits=limits),
            )
            for outcome in conditions[first : first + per_batch]
        ]
        for first in range(0, len(conditions), per_batch)
    ]
    jobs: list[tuple[str, Callable[[], Figure]]] = [
        ("fig45_hand_paths.png", partial(plot_hand_paths, experiment))
    ]
    jobs += [
        ("table2_heatmap.png", partial(plot_table2_heatmap, experiment)),
        ("table1_weights.png", partial(plot_table1_weights, experiment.results)),
    ]
    for outcome in preference_map_conditions(experiment):
        jobs.append(
            (
                f"preference_map_{outcome.encoded.condition.id}.png",
                partial(plot_preference_maps, outcome),
            )
        )
    return _render(batches, jobs, folder)


def _render(
    batches: list[list[tuple[str, Callable[..., Figure]]]],
    jobs: list[tuple[str, Callable[[], Figure]]],
    folder: Path,
) -> list[Path]:
    """Render and save the Fig. 6 batches (each on one :class:`ConditionCanvas`) and the
    other jobs on the machine's cores (:func:`parallel.fork_map`).

    Each file is written atomically by the process that renders it.
    """
    tasks = [partial(_render_batch, batch, folder) for batch in batches]
    tasks += [partial(_render_batch, [job], folder, canvas=False) for job in jobs]
    with bar(len(tasks), "figures", unit="figure jobs") as done:
        return [path for paths in fork_map(tasks, stage="figures", on_done=done) for path in paths]


def _render_batch(
    batch: list[tuple[str, Callable[..., Figure]]], folder: Path, *, canvas: bool = True
) -> list[Path]:
    """Render and save each job of a batch in turn, on one shared canvas if ``canvas``."""
    shared = ConditionCanvas() if canvas else None
    written = []
    for name, make in batch:
        figure = make(canvas=shared) if canvas else make()
        written.append(save_png(figure, folder / name))
    return written
