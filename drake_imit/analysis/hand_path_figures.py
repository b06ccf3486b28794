"""Fig. 4-5 analogues: every condition's hand paths over the table, seen from above.

:func:`plot_hand_paths` draws one panel per condition and goal preference: the mirrored
demonstration, the candidate each arm made and the one chosen, on the table with its dots.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.analysis.figure_style import (
    ARM_COLOURS,
    DOT_MARGIN_M,
    TABLE_TOP,
    chosen_candidate,
    condition_grid,
    condition_title,
    dot_legend_handles,
    dot_names_of,
    draw_dots,
    new_figure,
    setting_title,
)
from drake_imit.util.errors import InputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from drake_imit.experiment import Experiment
    from drake_imit.outcomes import ConditionOutcome, PreferenceOutcome
    from drake_imit.reproduction.gesture_check import GestureCheck


def plot_hand_paths(experiment: Experiment) -> Figure:
    """Figures 4-5 analogue: every candidate's hand path, per condition and preference.

    One panel per (demonstration, dots, preference setting), seen from above
    (x, y in metres, W): the reproduction of each candidate in its arm's colour,
    the chosen one bold, the others thin dashed, the chosen arm drawn at its end pose
    (shoulder, elbow, hand); dots filled when present.

    Parameters
    ----------
    experiment : Experiment

    Returns
    -------
    matplotlib.figure.Figure
    """
    conditions = experiment.conditions
    if not conditions:
        raise InputError.at(None, "experiment.conditions", (), "at least one condition")
    prefixes, dots = condition_grid(conditions)
    names = list(conditions[0].preferences)
    figure, axes = _panel_grid(len(prefixes), len(dots) * len(names))
    arm_at_end = _arm_outline(experiment)
    view = _hand_path_view(conditions, arm_at_end)
    dot_names = dot_names_of(experiment.scenario.dots)
    figure.suptitle(
        "Robot hand paths of every candidate, top view (x towards the demonstrator;"
        " \u2713/\u2717: the chosen motion makes its gesture or not)"
    )
    for ax in axes.flat:
        ax.set_visible(False)
    for outcome in conditions:
        condition = outcome.encoded.condition
        row = prefixes.index(f"{condition.arm}-{condition.gesture}")
        for k, name in enumerate(names):
            ax = axes[row, dots.index(condition.dots) * len(names) + k]
            _hand_path_panel(ax, outcome, name, dot_names, view)
            best = chosen_candidate(outcome.preferences[name])
            outline = arm_at_end(best.candidate.arm, best.joint_angles[-1])
            ax.plot(*outline[:, :2].T, ls="-", marker=".", color="0.15", lw=1.2, ms=6, zorder=4.5)
    for ax in axes[-1]:
        ax.set_xlabel("x [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("y [m]")
    _hand_path_legend(figure, dot_names, absent=False in dots)
    return figure


def _panel_grid(n_rows: int, n_cols: int) -> tuple[Figure, np.ndarray]:
    """The figure of :func:`plot_hand_paths` and its (n_rows, n_cols) panels, sharing their
    axes, with room above for the titles and below for the legend."""
    # a fixed layout: constrained layout triples the render time of 16 panels
    figure = new_figure(3.0 * n_cols, 3.0 * n_rows + 1.8, layout=None)
    height = figure.get_figheight()  # inches: 0.85 above for the titles, 0.95 below for the legend
    figure.subplots_adjust(
        left=0.06, right=0.98, bottom=0.95 / height, top=1 - 0.85 / height, hspace=0.35, wspace=0.12
    )
    axes = figure.subplots(n_rows, n_cols, squeeze=False, sharex=True, sharey=True)
    return figure, axes


def _arm_outline(experiment: Experiment) -> Callable[[str, np.ndarray], np.ndarray]:
    """``outline(arm, q)``: the robot arm's shoulder, elbow and hand (3, 3) in W, metres, at
    anatomical angles q (4,) rad: the arm drawn at its end pose."""
    from drake_imit.experiment import robot_setup

    kinematics = robot_setup(experiment.scenario.robot).kinematics

    def outline(arm: str, q: np.ndarray) -> np.ndarray:
        return np.array(
            [
                kinematics.shoulder_position(arm),
                kinematics.elbow_position(arm, q),
                kinematics.hand_position(arm, q),
            ]
        )

    return outline


def _hand_path_view(
    conditions: Sequence[ConditionOutcome], arm_at_end: Callable | None = None
) -> tuple[np.ndarray, float]:
    """The square every hand-path panel shows: centre (2,) and half width, metres, around
    the dots (with a margin), every candidate's path and the chosen arms at their end."""
    points = [conditions[0].encoded.dot_positions[:, :2] + s * DOT_MARGIN_M for s in (-1, 1)]
    points += [
        r.hand_path[:, :2] for c in conditions for p in c.preferences.values() for r in p.candidates
    ]
    if arm_at_end is not None:
        chosen = [chosen_candidate(p) for c in conditions for p in c.preferences.values()]
        points += [arm_at_end(r.candidate.arm, r.joint_angles[-1])[:, :2] for r in chosen]
    low, high = np.min(np.vstack(points), axis=0), np.max(np.vstack(points), axis=0)
    return (low + high) / 2, 0.56 * float(np.max(high - low))


MADE_COLOURS = {True: "#1a7f37", False: "#c0392b"}
"""The colour of a "gesture made" (True) or "not made" (False) mark."""

_NOTE_BOX = {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8}


def _hand_path_panel(
    ax: Axes,
    outcome: ConditionOutcome,
    name: str,
    dot_names: Sequence[str],
    view: tuple[np.ndarray, float],
) -> None:
    """One panel of :func:`plot_hand_paths`: one condition under the setting ``name``.

    Drawn: the dots (under everything), the demonstration mirrored into the chosen
    arm's space (its IK target, grey dotted), every candidate's path (the chosen one
    bold), each path's end as a small hollow mark, the chosen candidate's target
    (black plus) and whether the chosen motion makes its gesture (a tick or a cross
    at an edge where nothing drawn lies under it, with the distance from the target).
    """
    condition = outcome.encoded.condition
    centre, half = view
    ax.set_visible(True)
    pref = outcome.preferences[name]
    draw_dots(ax, dot_names, outcome.encoded.dot_positions, present=condition.dots)
    best = chosen_candidate(pref)
    target = best.candidate.hand_path
    ax.plot(target[:, 0], target[:, 1], ls=":", lw=1.5, color="0.35", zorder=2)
    _draw_candidate_paths(ax, pref)
    ax.plot(*best.candidate.target_m[:2], "+", ms=10, mew=2.0, color="black", zorder=5)
    title = (
        f"{condition_title(condition.id)}\n{setting_title(name)}: "
        f"{best.candidate.arm} arm, {best.candidate.gesture}"
    )
    ax.set(title=title, aspect="equal", facecolor=TABLE_TOP)
    ax.title.set_fontsize("small")
    ax.set(xlim=(centre[0] - half, centre[0] + half), ylim=(centre[1] - half, centre[1] + half))
    ax.tick_params(labelsize="small")
    if best.gesture_check is not None:  # after the limits: it goes where no point is
        _gesture_note(ax, best.gesture_check)


def _draw_candidate_paths(ax: Axes, pref: PreferenceOutcome) -> None:
    """Every candidate's hand path (m, top view) in its arm's colour, the chosen one bold,
    each ending in a small hollow mark."""
    for index, result in enumerate(pref.candidates):
        chosen = index == pref.chosen
        path = result.hand_path
        ax.plot(
            path[:, 0],
            path[:, 1],
            color=ARM_COLOURS[result.candidate.arm],
            lw=2.5 if chosen else 1.0,
            ls="-" if chosen else "--",
            zorder=3,
        )
        ax.plot(
            path[-1, 0],
            path[-1, 1],
            "o",
            ms=5 if chosen else 3,
            mfc="white",
            mew=1.2,
            color=ARM_COLOURS[result.candidate.arm],
            zorder=4,
        )


NOTE_PLACES = (
    ("right", "center", 0.97, 0.5, (0.55, 1.0), (0.38, 0.62)),
    ("left", "center", 0.03, 0.5, (0.0, 0.45), (0.38, 0.62)),
    ("left", "top", 0.03, 0.97, (0.0, 0.45), (0.73, 1.0)),
    ("left", "bottom", 0.03, 0.03, (0.0, 0.45), (0.0, 0.27)),
    ("right", "top", 0.97, 0.97, (0.55, 1.0), (0.73, 1.0)),
    ("right", "bottom", 0.97, 0.03, (0.55, 1.0), (0.0, 0.27)),
)
"""Where the gesture note may go, in order of preference (half way up, between the two
dots' sides, first): its alignment, its anchor and the box it may cover, in axes
fractions."""


def _gesture_note(ax: Axes, check: GestureCheck) -> None:
    """Whether the chosen motion makes its gesture: a tick or a cross at the panel's edge,
    with its final distance from the target (cm); at the first place of
    :data:`NOTE_PLACES` under which fewest of the points drawn in the panel lie (paths,
    the arm, dots, marks; call it with the panel's limits set)."""
    made = bool(check.made)
    to_target = 100 * float(check.final_to_target_m)
    points = [_along(ax.transLimits.transform(line.get_xydata())) for line in ax.lines]
    xy = np.vstack(points) if points else np.zeros((0, 2))

    def covered(place: tuple) -> int:
        (x0, x1), (y0, y1) = place[4], place[5]
        inside = (xy[:, 0] >= x0) & (xy[:, 0] <= x1) & (xy[:, 1] >= y0) & (xy[:, 1] <= y1)
        return int(np.count_nonzero(inside))

    ha, va, x, y, _, _ = min(NOTE_PLACES, key=covered)  # ties: the first
    ax.text(
        x,
        y,
        ("\u2713 gesture made" if made else "\u2717 not made")
        + f"\n{to_target:.0f} cm from target",
        transform=ax.transAxes,
        fontsize="small",
        color=MADE_COLOURS[made],
        ha=ha,
        va=va,
        zorder=6,
        bbox=_NOTE_BOX,
    )


def _along(xy: np.ndarray, step: float = 0.01) -> np.ndarray:
    """The points (n, 2) of a polyline and points on its segments at most ``step`` apart
    (the arm outline is a few long segments)."""
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 2:
        return xy
    out = [xy[:1]]
    for a, b in itertools.pairwise(xy):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + (b - a) * (np.arange(1, n + 1) / n)[:, None])
    return np.vstack(out)


LEGEND_MARKS = (
    {"color": "0.35", "lw": 1.5, "ls": ":", "label": "demonstration, mirrored to the chosen arm"},
    {"ls": "", "marker": "o", "ms": 5, "mfc": "white", "color": "0.3", "label": "end of the path"},
    {
        "ls": "",
        "marker": "+",
        "ms": 10,
        "mew": 2.0,
        "color": "black",
        "label": "the chosen arm's target",
    },
    {
        "ls": "-",
        "marker": ".",
        "ms": 6,
        "lw": 1.2,
        "color": "0.15",
        "label": "the chosen arm at its end: shoulder, elbow, hand",
    },
)
"""The hand-path legend's entries after the arms' (Line2D styles, each with its label)."""


def _hand_path_legend(figure: Figure, dot_names: Sequence[str], *, absent: bool) -> None:
    """The legend under :func:`plot_hand_paths`: arms chosen and not, the mirrored
    demonstration, path ends, the target, dots (and, if some panels are without dots,
    ``absent``, the hollow marks of where they would be)."""
    from matplotlib.lines import Line2D

    handles = [
        Line2D([], [], color=ARM_COLOURS[arm], lw=2.5, label=f"{arm} arm, chosen")
        for arm in ARM_COLOURS
    ]
    handles += [
        Line2D([], [], color=ARM_COLOURS[arm], lw=1.0, ls="--", label=f"{arm} arm, not chosen")
        for arm in ARM_COLOURS
    ]
    handles += [Line2D([], [], **style) for style in LEGEND_MARKS]
    handles += dot_legend_handles(dot_names, present=True)
    if absent:
        handles += dot_legend_handles(dot_names, present=False)
    rows = math.ceil(len(handles) / LEGEND_ROW)  # a row of entries is as wide as 4 panels
    if rows > 1:  # room for the rows under the x labels
        figure.subplots_adjust(bottom=(0.75 + 0.2 * rows) / figure.get_figheight())
    figure.legend(
        handles=handles,
        loc="lower center",
        ncol=math.ceil(len(handles) / rows),
        fontsize="small",
        bbox_to_anchor=(0.5, 0.01),
        frameon=False,
    )


LEGEND_ROW = 5
"""Entries the hand-path legend fits in one row under four panels."""
