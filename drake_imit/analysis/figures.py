"""Matplotlib figures of the experiment (analogues of the paper's Figures 4-6).

Every function returns the ``Figure`` and, given ``out``, saves it as a PNG
atomically. ``matplotlib.pyplot`` is imported inside the functions, so importing
this module is cheap and the backend can be chosen first (``MPLBACKEND=Agg`` in
tests and on servers).
"""

from __future__ import annotations

import io
import math
from collections.abc import Callable, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.robot.robot_model import ANATOMICAL_JOINTS
from drake_imit.util.atomic_io import write_bytes
from drake_imit.util.errors import InputError
from drake_imit.util.parallel import fork_map
from drake_imit.util.progress import bar

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from drake_imit.encoding.demonstrations import Demonstration
    from drake_imit.experiment import (
        CandidateOutcome,
        ConditionOutcome,
        Experiment,
        PreferenceOutcome,
    )
    from drake_imit.io.scenario import BodySpec, Dot
    from drake_imit.reproduction.condition_model import EncodedCondition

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

DOT_COLOURS = {"red": "tab:red", "green": "tab:green", "blue": "tab:blue", "yellow": "gold"}


def save_figure(figure: Figure, out: str | Path, *, dpi: int = 120) -> Path:
    """Save ``figure`` as a PNG at ``out`` atomically (rendered to memory first)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    return write_bytes(out, buffer.getvalue())


def plot_demonstrations(
    demos: Sequence[Demonstration],
    *,
    joint_index: int = 0,
    out: str | Path | None = None,
    ax: Sequence[Axes] | None = None,
) -> Figure:
    """Figure 6, left column: one joint angle of each demonstration, and the hand paths.

    Drawn as :func:`plot_condition` draws its left column
    (:func:`_draw_demonstrations`). Top: the joint angle ``joint_index`` of the
    demonstrating arm (degrees) against time (seconds), one line per
    demonstration. Bottom: the demonstrating hand's path seen by the camera, top
    view (x, y in metres, W), ending in a square, with the dots at their mean
    detected positions (when the dots were present).

    Parameters
    ----------
    demos : sequence of Demonstration
        Usually the ``per_condition`` demonstrations of one condition.
    joint_index : int
        0..3 in :data:`drake_imit.robot.robot_model.ANATOMICAL_JOINTS` order
        (0 = shoulder flexion).
    out : str or Path, optional
        Where to save the PNG.
    ax : pair of matplotlib Axes, optional
        (top, bottom) axes to draw into; a new two-row figure when None.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    demos = tuple(demos)
    if not demos:
        raise InputError.at(None, "demos", [], "at least one demonstration")
    if not 0 <= joint_index < len(ANATOMICAL_JOINTS):
        raise InputError.at(None, "joint_index", joint_index, "0, 1, 2 or 3")
    if ax is None:
        figure, (top, bottom) = plt.subplots(2, 1, figsize=(5.0, 7.0))
    else:
        top, bottom = ax
        figure = top.figure
    handles = _draw_demonstrations([top], bottom, demos, joint_indices=[joint_index])
    shown = [demo for demo in demos if demo.dots_present]
    if shown:  # where the camera saw the dots: their mean detected positions
        centres_m = np.nanmean(shown[0].dot_positions, axis=0)
        _draw_dots(bottom, shown[0].dot_names, centres_m, present=True)
        handles += _dot_handles(shown[0].dot_names, present=True)
    ids = sorted({demo.condition_id for demo in demos})
    joint = ANATOMICAL_JOINTS[joint_index].replace("_", " ")
    top.set(xlabel="time [s]", ylabel=f"{joint} [deg]", title=", ".join(ids))
    _top_view(bottom, "hand paths (end: square)")
    bottom.legend(handles=handles, fontsize="small")
    figure.tight_layout()
    if out is not None:
        save_figure(figure, out)
    return figure


# ---------------------------------------------------------------- the experiment's figures

ARM_COLOURS = {"left": "tab:blue", "right": "tab:orange"}
"""One colour per robot arm in every figure of an experiment."""

FIGURE_DPI = 80
"""Resolution of the experiment's PNGs (the whole set renders in a few seconds)."""

_TABLE_TOP = "#f3ead8"
_SHORT_GESTURE = {"ipsilateral": "ipsi.", "contralateral": "contra."}


def _new_figure(width_in: float, height_in: float, *, layout: str | None = "constrained") -> Figure:
    """A pyplot-free figure: nothing leaks into pyplot's global state."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), layout=layout)


def figure_png(figure: Figure, *, dpi: int = FIGURE_DPI) -> bytes:
    """The PNG bytes of a figure (one render, no tight bbox); e.g. to show it in a notebook."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi)
    return buffer.getvalue()


def _save(figure: Figure, out: str | Path) -> Path:
    """Save a figure as a PNG atomically."""
    return write_bytes(out, figure_png(figure))


DOT_MARGIN_M = 0.03
"""Room kept around a dot's centre in a top view (its marker is about 2 cm across), metres."""


def _draw_demonstrations(
    joint_axes: Sequence[Axes],
    hand_ax: Axes,
    demos: Sequence[Demonstration],
    *,
    joint_indices: Sequence[int] = range(len(ANATOMICAL_JOINTS)),
    coordinate_axes: Sequence[Axes] = (),
) -> list:
    """Draw the demonstrating arm of each demonstration (Fig. 6, left column).

    Parameters
    ----------
    joint_axes : sequence of Axes
        One per entry of ``joint_indices``: that anatomical joint angle
        (degrees) against time (seconds), one line per demonstration.
    hand_ax : Axes
        The hand path seen by the camera from above (x, y in metres, W), its
        end a hollow circle (the dots stay visible under it).
    demos : sequence of Demonstration
    joint_indices : sequence of int
        Joints in :data:`drake_imit.robot.robot_model.ANATOMICAL_JOINTS` order.
    coordinate_axes : sequence of up to 3 Axes
        The hand's x, y, z (metres, W) against the camera's time (seconds).

    Returns
    -------
    list of Line2D
        One legend entry per demonstration (``demo 1``, ...), in its colour.
    """
    from matplotlib.lines import Line2D

    handles = []
    for number, demo in enumerate(demos, start=1):
        a = demo.arm_index
        hand = demo.hand_positions[:, a]
        (line,) = hand_ax.plot(hand[:, 0], hand[:, 1], "-o", ms=2, lw=0.9)
        colour = line.get_color()
        hand_ax.plot(*hand[-1, :2], "o", ms=5, mfc="white", mew=1.2, color=colour, zorder=4)
        for ax, j in zip(joint_axes, joint_indices, strict=True):
            ax.plot(demo.joint_time_s, np.degrees(demo.joint_angles[:, a, j]), lw=1.0, color=colour)
        for axis, ax in enumerate(coordinate_axes):
            ax.plot(demo.vision_time_s, hand[:, axis], lw=1.0, color=colour)
        handles.append(Line2D([], [], color=colour, lw=1.0, label=f"demo {number}"))
    return handles


def _dot_names(dots: Sequence[Dot]) -> list[str]:
    return [dot.name for dot in dots]


def _draw_dots(ax: Axes, names: Sequence[str], positions_m: np.ndarray, *, present: bool) -> None:
    """Mark the dots (positions_m, shape (n_dots, 3), W, metres) seen from above.

    Filled in the dot's colour where present, a hollow ring in its colour where absent.
    """
    for name, p in zip(names, np.asarray(positions_m), strict=True):
        # the disc, not only its centre, inside the limits: no dot is clipped at an edge
        ax.update_datalim([p[:2] - DOT_MARGIN_M, p[:2] + DOT_MARGIN_M])
        colour = DOT_COLOURS.get(name, "black")
        if present:
            ax.plot(p[0], p[1], "o", ms=12, color=colour, alpha=0.7, zorder=1)
        else:  # a hollow ring in the dot's colour: which one, and that it was not there
            ax.plot(p[0], p[1], "o", ms=12, mfc="none", mew=1.5, color=colour, alpha=0.6,
                    zorder=1)  # fmt: skip


def _top_view(ax: Axes, title: str, *, adjustable: str = "datalim") -> None:
    ax.set(xlabel="x [m] (towards the demonstrator)", ylabel="y [m]", title=title)
    ax.set_aspect("equal", adjustable=adjustable)
    ax.set_facecolor(_TABLE_TOP)


def _chosen(pref: PreferenceOutcome) -> CandidateOutcome:
    return pref.candidates[pref.chosen]


JOINT_ROWS = len(ANATOMICAL_JOINTS)
"""Fig. 6's rows: the joint angles, then the hand's x, y, z against time, then the top view."""
HAND_ROWS = 3
_TOP_ROW = JOINT_ROWS + HAND_ROWS


def robot_limits(robot: BodySpec) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Each robot arm's anatomical joint limits: arm -> (lower (4,), upper (4,)), radians."""
    from drake_imit.experiment import robot_setup

    return {arm: (lim.lower, lim.upper) for arm, lim in robot_setup(robot).limits.items()}


def plot_condition(
    outcome: ConditionOutcome,
    dots: Sequence[Dot],
    *,
    limits: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> Figure:
    """Figure 6 analogue for one condition: demonstrations | generalisation | reproduction.

    Rows 1-4 are the anatomical joint angles (degrees against seconds), on one
    y-range per row across the three columns; rows 5-7 the hand's x, y and z
    (metres, W, against seconds) as the paper plots them; row 8 the hand path
    seen from above (x, y in metres, W). Left column: the demonstrating arm in
    each demonstration. Middle: the HMM generalisation (:mod:`drake_imit.encoding.hmm`:
    the reconstruction through its keypoints, marked) over the demonstrations in
    grey. Right: the robot's chosen reproduction per goal preference (the chosen
    arm's angles, with that arm's joint limits dotted where they bound the motion;
    its hand path with the dots), with the robot-space references dashed grey;
    where the mirror candidate was not chosen, its hand path too (dotted). Path
    ends are hollow circles; absent dots hollow rings in their colour.

    Parameters
    ----------
    outcome : ConditionOutcome
    dots : sequence of Dot
        The scenario's dots (``Scenario.dots``), for their names and colours.
    limits : mapping arm -> (lower (4,), upper (4,)), optional
        The robot's anatomical joint limits, radians (:func:`robot_limits`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    encoded = outcome.encoded
    condition = encoded.condition
    figure, axes = _condition_axes()
    figure.suptitle(f"{condition_title(condition.id)}: demonstrations | HMM generalisation |"
                    " robot reproduction")  # fmt: skip
    hand_rows = axes[JOINT_ROWS:_TOP_ROW]
    demo_handles = _draw_demonstrations(axes[:JOINT_ROWS, 0], axes[_TOP_ROW, 0],
                                        encoded.demonstrations,
                                        coordinate_axes=hand_rows[:, 0])  # fmt: skip
    _draw_generalisation(axes[:, 1], encoded)
    robot_handles = _draw_reproductions(axes[:, 2], outcome, limits)
    for j in range(JOINT_ROWS):
        axes[j, 0].set_ylabel(f"{ANATOMICAL_JOINTS[j].replace('_', ' ')} [deg]")
    for k, name in enumerate("xyz"):
        hand_rows[k, 0].set_ylabel(f"hand {name} [m]")
    # The time axis spans the curves (demonstrations, generalisation, reproduction), not
    # the markers: a keypoint past the end of its curve does not stretch it.
    ends = [demo.joint_time_s[-1] for demo in encoded.demonstrations]
    ends += [v.generalised.time_base_s[-1] for v in encoded.joints]
    ends.append(outcome.reference.time_s[-1])
    t_end = float(max(ends))
    axes[0, 0].set_xlim(-0.02 * t_end, 1.02 * t_end)
    titles = ("demonstrations", "HMM generalisation", "robot, chosen arm")
    for col, title in enumerate(titles):
        axes[0, col].set_title(title)
        axes[_TOP_ROW - 1, col].set_xlabel("time [s]")
        _draw_dots(axes[_TOP_ROW, col], _dot_names(dots), encoded.dot_positions,
                   present=condition.dots)  # fmt: skip
    hand_rows[0, 2].set_title("robot hand (robot space)", fontsize="medium")
    _top_view(axes[_TOP_ROW, 0], "demonstrated hand paths")
    _top_view(axes[_TOP_ROW, 1], "generalised hand path (keypoints)")
    _top_view(axes[_TOP_ROW, 2], "robot hand path")
    dot_handles = _dot_handles(_dot_names(dots), present=condition.dots)
    # One legend per column, under the figure: none covers a curve.
    columns = ((demo_handles + dot_handles, 3), (_model_handles(), 1), (robot_handles, 1))
    for col, (handles, ncol) in enumerate(columns):
        box = axes[_TOP_ROW, col].get_position()
        figure.legend(handles=handles, loc="upper center", ncol=ncol, fontsize="small",
                      bbox_to_anchor=((box.x0 + box.x1) / 2, 0.062), frameon=False)  # fmt: skip
    return figure


def _condition_axes() -> tuple[Figure, np.ndarray]:
    """Fig. 6's figure and its (8, 3) axes: four joint rows and three hand rows sharing
    time, then the top views. Each joint row shares its angle range across the columns;
    each hand row between the demonstrations and the generalisation (the robot's hand
    moves in its own space)."""
    # a fixed layout: constrained layout costs three times the render on 24 axes
    figure = _new_figure(12.0, 19.0, layout=None)
    figure.subplots_adjust(left=0.07, right=0.98, bottom=0.095, top=0.955, hspace=0.5,
                           wspace=0.28)  # fmt: skip
    axes = figure.subplots(_TOP_ROW + 1, 3)
    for row in range(_TOP_ROW):
        for col in range(3):
            if (row, col) != (0, 0):
                axes[row, col].sharex(axes[0, 0])
            axes[row, col].tick_params(labelbottom=row == _TOP_ROW - 1)
        axes[row, 1].sharey(axes[row, 0])
        if row < JOINT_ROWS:
            axes[row, 2].sharey(axes[row, 0])
    return figure, axes


def _model_handles() -> list:
    """Legend entries of Fig. 6's middle column."""
    from matplotlib.lines import Line2D

    return [
        Line2D([], [], color="0.75", lw=0.8, label="demonstrations"),
        Line2D([], [], color="black", lw=1.8, label="generalised"),
        Line2D([], [], ls="", marker="o", color="tab:red", ms=6, label="keypoints"),
    ]


def _draw_generalisation(column: Sequence[Axes], encoded: EncodedCondition) -> None:
    """Fig. 6's middle column: the HMM generalisation and its keypoints over the
    demonstrations in grey (joint rows: degrees; hand rows: x, y, z in metres against
    time; last row: hand path, top view)."""
    for demo in encoded.demonstrations:
        a = demo.arm_index
        hand = demo.hand_positions[:, a]
        column[_TOP_ROW].plot(hand[:, 0], hand[:, 1], color="0.75", lw=0.8)
        for k in range(HAND_ROWS):
            column[JOINT_ROWS + k].plot(demo.vision_time_s, hand[:, k], color="0.75", lw=0.8)
        for j in range(JOINT_ROWS):
            angle_deg = np.degrees(demo.joint_angles[:, a, j])
            column[j].plot(demo.joint_time_s, angle_deg, color="0.75", lw=0.8)
    for j, variable in enumerate(encoded.joints):
        g = variable.generalised
        column[j].plot(g.time_base_s, np.degrees(g.values[:, 0]), color="black", lw=1.8)
        column[j].plot(g.keypoints.time_s, np.degrees(g.keypoints.values[:, 0]), "o",
                       color="tab:red", ms=6)  # fmt: skip
    hand_g = encoded.hand.generalised
    for k in range(HAND_ROWS):
        ax = column[JOINT_ROWS + k]
        ax.plot(hand_g.time_base_s, hand_g.values[:, k], color="black", lw=1.8)
        ax.plot(hand_g.keypoints.time_s, hand_g.keypoints.values[:, k], "o", color="tab:red",
                ms=6)  # fmt: skip
    top = column[_TOP_ROW]
    top.plot(hand_g.values[:, 0], hand_g.values[:, 1], color="black", lw=1.8)
    top.plot(hand_g.keypoints.values[:, 0], hand_g.keypoints.values[:, 1], "o",
             color="tab:red", ms=6)  # fmt: skip


LIMIT_MARGIN_DEG = 5.0
"""A joint limit is drawn when it lies this close (or a quarter of the motion's range) to
the motion shown, degrees."""


def _draw_limits(
    column: Sequence[Axes], limits: tuple[np.ndarray, np.ndarray], span: np.ndarray, colour: str
) -> bool:
    """Dotted lines at joint limits (lower (4,), upper (4,), rad) on the joint rows where a
    limit lies near the motion (``span`` (4, 2), degrees; :data:`LIMIT_MARGIN_DEG`); whether
    any was drawn."""
    drawn = False
    for j in range(JOINT_ROWS):
        low, high = span[j]
        margin = max(0.25 * (high - low), LIMIT_MARGIN_DEG)
        for bound in (limits[0][j], limits[1][j]):
            value = float(np.degrees(bound))
            if low - margin <= value <= high + margin:
                column[j].axhline(value, color=colour, ls=":", lw=1.4)
                drawn = True
    return drawn


def _draw_reproductions(
    column: Sequence[Axes],
    outcome: ConditionOutcome,
    limits: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None,
) -> list:
    """Fig. 6's right column: the robot-space references (dashed grey) and the chosen
    reproduction per setting, with the joint limits that bound it; where the mirror
    candidate was not chosen, its hand path dotted. Returns the column's legend entries."""
    from matplotlib.lines import Line2D

    reference = outcome.reference
    for j in range(JOINT_ROWS):
        column[j].plot(reference.time_s, np.degrees(reference.joint_reference[:, j]),
                       color="0.5", ls="--", lw=1.0)  # fmt: skip
    styles = ("-", "--", "-.", ":")
    handles = [Line2D([], [], color="0.5", ls="--", lw=1.0, label="reference (robot space)")]
    arms = []
    for k, (name, pref) in enumerate(outcome.preferences.items()):
        best = _chosen(pref)
        arm = best.candidate.arm
        arms.append(arm)
        style = {"ls": styles[k % len(styles)], "color": ARM_COLOURS[arm], "lw": 1.8}
        for j in range(JOINT_ROWS):
            column[j].plot(reference.time_s, np.degrees(best.joint_angles[:, j]), **style)
        path = best.hand_path
        for axis in range(HAND_ROWS):
            column[JOINT_ROWS + axis].plot(reference.time_s, path[:, axis], **style)
        top = column[_TOP_ROW]
        top.plot(path[:, 0], path[:, 1], **style)
        top.plot(path[-1, 0], path[-1, 1], "o", ms=6, mfc="white", mew=1.2,
                 color=ARM_COLOURS[arm], zorder=4)  # fmt: skip
        handles.append(Line2D([], [], label=f"{setting_title(name)}: {arm} arm,"
                              f" {best.candidate.gesture}", **style))  # fmt: skip
        mirror = pref.candidates[0]  # the mirror candidate: its attempt, where not chosen
        if mirror is not best:
            attempt = {"ls": ":", "color": ARM_COLOURS[mirror.candidate.arm], "lw": 1.2}
            top.plot(mirror.hand_path[:, 0], mirror.hand_path[:, 1], **attempt)
            top.plot(*mirror.hand_path[-1, :2], "o", ms=4, mfc="white",
                     color=ARM_COLOURS[mirror.candidate.arm], zorder=4)  # fmt: skip
            label = (f"{setting_title(name)}: {mirror.candidate.arm} arm,"
                     f" {mirror.candidate.gesture} (not chosen)")  # fmt: skip
            handles.append(Line2D([], [], label=label, **attempt))
    if limits:
        moved = np.degrees(
            np.vstack([_chosen(p).joint_angles for p in outcome.preferences.values()])
        )
        span = np.column_stack([moved.min(axis=0), moved.max(axis=0)])
        shown = list(dict.fromkeys(arms))
        same = all(np.array_equal(limits[a], limits[shown[0]]) for a in shown)
        groups = [(shown, "0.2")] if same else [([a], ARM_COLOURS[a]) for a in shown]
        for group, colour in groups:
            if _draw_limits(column, limits[group[0]], span, colour):
                whose = " and ".join(group) + (" arm's" if len(group) == 1 else " arms'")
                handles.append(Line2D([], [], color=colour, ls=":", lw=1.4,
                                      label=f"joint limit ({whose})"))  # fmt: skip
    return handles


def _dot_handles(names: Sequence[str], *, present: bool) -> list:
    """Legend entries of the dots, drawn as :func:`_draw_dots` draws them."""
    from matplotlib.lines import Line2D

    handles = []
    for name in names:
        if present:
            colour = DOT_COLOURS.get(name, "black")
            handles.append(Line2D([], [], ls="", marker="o", ms=9, color=colour, alpha=0.7,
                                  label=f"{name} dot"))  # fmt: skip
        else:
            colour = DOT_COLOURS.get(name, "black")
            handles.append(Line2D([], [], ls="", marker="o", ms=9, mfc="none", mew=1.5,
                                  color=colour, alpha=0.6,
                                  label=f"{name} dot's place (absent)"))  # fmt: skip
    return handles


def _layout(conditions: Sequence[ConditionOutcome]) -> tuple[list[str], list[bool]]:
    """Rows (demonstration arm-gesture, in order) and dot columns (present first)."""
    prefixes, dots = [], []
    for c in conditions:
        prefix = f"{c.encoded.condition.arm}-{c.encoded.condition.gesture}"
        if prefix not in prefixes:
            prefixes.append(prefix)
        if c.encoded.condition.dots not in dots:
            dots.append(c.encoded.condition.dots)
    return prefixes, sorted(dots, reverse=True)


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
    prefixes, dots = _layout(conditions)
    names = list(conditions[0].preferences)
    n_cols = len(dots) * len(names)
    # a fixed layout: constrained layout triples the render time of 16 panels
    figure = _new_figure(3.0 * n_cols, 3.0 * len(prefixes) + 1.8, layout=None)
    height = figure.get_figheight()  # inches: 0.85 above for the titles, 0.95 below for the legend
    figure.subplots_adjust(left=0.06, right=0.98, bottom=0.95 / height, top=1 - 0.85 / height,
                           hspace=0.35, wspace=0.12)  # fmt: skip
    axes = figure.subplots(len(prefixes), n_cols, squeeze=False, sharex=True, sharey=True)
    arm_at_end = _arm_outline(experiment)
    view = _hand_path_view(conditions, arm_at_end)
    dot_names = _dot_names(experiment.scenario.dots)
    figure.suptitle("Robot hand paths of every candidate, top view (x towards the demonstrator;"
                    " \u2713/\u2717: the chosen motion makes its gesture or not)")  # fmt: skip
    for ax in axes.flat:
        ax.set_visible(False)
    for outcome in conditions:
        condition = outcome.encoded.condition
        row = prefixes.index(f"{condition.arm}-{condition.gesture}")
        for k, name in enumerate(names):
            ax = axes[row, dots.index(condition.dots) * len(names) + k]
            _hand_path_panel(ax, outcome, name, dot_names, view)
            best = _chosen(outcome.preferences[name])
            outline = arm_at_end(best.candidate.arm, best.joint_angles[-1])
            ax.plot(outline[:, 0], outline[:, 1], ls="-", marker=".", color="0.15", lw=1.2, ms=6,
                    zorder=4.5)  # fmt: skip
    for ax in axes[-1]:
        ax.set_xlabel("x [m]")
    for ax in axes[:, 0]:
        ax.set_ylabel("y [m]")
    _hand_path_legend(figure, dot_names, absent=False in dots)
    return figure


def _arm_outline(experiment: Experiment) -> Callable[[str, np.ndarray], np.ndarray]:
    """``outline(arm, q)``: the robot arm's shoulder, elbow and hand (3, 3) in W, metres, at
    anatomical angles q (4,) rad: the arm drawn at its end pose."""
    from drake_imit.experiment import robot_setup

    kinematics = robot_setup(experiment.scenario.robot).kinematics

    def outline(arm: str, q: np.ndarray) -> np.ndarray:
        return np.array([kinematics.shoulder_position(arm), kinematics.elbow_position(arm, q),
                         kinematics.hand_position(arm, q)])  # fmt: skip

    return outline


def _hand_path_view(
    conditions: Sequence[ConditionOutcome], arm_at_end: Callable | None = None
) -> tuple[np.ndarray, float]:
    """The square every hand-path panel shows: centre (2,) and half width, metres, around
    the dots (with a margin), every candidate's path and the chosen arms at their end."""
    points = [conditions[0].encoded.dot_positions[:, :2] + s * DOT_MARGIN_M for s in (-1, 1)]
    points += [r.hand_path[:, :2] for c in conditions for p in c.preferences.values()
               for r in p.candidates]  # fmt: skip
    if arm_at_end is not None:
        chosen = [_chosen(p) for c in conditions for p in c.preferences.values()]
        points += [arm_at_end(r.candidate.arm, r.joint_angles[-1])[:, :2] for r in chosen]
    low, high = np.min(np.vstack(points), axis=0), np.max(np.vstack(points), axis=0)
    return (low + high) / 2, 0.56 * float(np.max(high - low))


SETTING_TITLES = {"no_preference": "no preference", "goal_directed": "goal-directed"}
"""How a preference setting is named in a figure's text (others: underscores as spaces)."""

MADE_COLOURS = {True: "#1a7f37", False: "#c0392b"}
"""The colour of a "gesture made" (True) or "not made" (False) mark."""

_NOTE_BOX = {"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none", "alpha": 0.8}


def condition_title(condition_id: str) -> str:
    """A condition id in words: ``"right-contralateral-dots"`` -> "right hand, contralateral,
    dots"."""
    arm, gesture, dots = [*condition_id.split("-"), "", "", ""][:3]
    dots_text = {"dots": "dots", "nodots": "no dots"}.get(dots, dots)
    return ", ".join(part for part in (f"{arm} hand", gesture, dots_text) if part.strip())


def setting_title(name: str) -> str:
    """A preference setting's name in words (:data:`SETTING_TITLES`)."""
    return SETTING_TITLES.get(name, name.replace("_", " "))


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
    at the right edge, with the distance from the target).
    """
    condition = outcome.encoded.condition
    centre, half = view
    ax.set_visible(True)
    pref = outcome.preferences[name]
    _draw_dots(ax, dot_names, outcome.encoded.dot_positions, present=condition.dots)
    best = _chosen(pref)
    target = best.candidate.hand_path
    ax.plot(target[:, 0], target[:, 1], ls=":", lw=1.5, color="0.35", zorder=2)
    for index, result in enumerate(pref.candidates):
        chosen = index == pref.chosen
        path = result.hand_path
        ax.plot(path[:, 0], path[:, 1], color=ARM_COLOURS[result.candidate.arm],
                lw=2.5 if chosen else 1.0, ls="-" if chosen else "--", zorder=3)  # fmt: skip
        ax.plot(path[-1, 0], path[-1, 1], "o", ms=5 if chosen else 3, mfc="white", mew=1.2,
                color=ARM_COLOURS[result.candidate.arm], zorder=4)  # fmt: skip
    ax.plot(*best.candidate.target_m[:2], "+", ms=10, mew=2.0, color="black", zorder=5)
    check = best.gesture_check
    made = bool(check.made) if check is not None else None
    if made is not None:
        to_target = 100 * float(check.final_to_target_m)
        # at the right, half way up: between the two dots' sides, where no path runs
        ax.text(0.97, 0.5, ("\u2713 gesture made" if made else "\u2717 not made")
                + f"\n{to_target:.0f} cm from target", transform=ax.transAxes,
                fontsize="small", color=MADE_COLOURS[made], ha="right", va="center", zorder=6,
                bbox=_NOTE_BOX)  # fmt: skip
    title = (f"{condition_title(condition.id)}\n{setting_title(name)}: "
             f"{best.candidate.arm} arm, {best.candidate.gesture}")  # fmt: skip
    ax.set(title=title, aspect="equal", facecolor=_TABLE_TOP)
    ax.title.set_fontsize("small")
    ax.set(xlim=(centre[0] - half, centre[0] + half),
           ylim=(centre[1] - half, centre[1] + half))  # fmt: skip
    ax.tick_params(labelsize="small")


def _hand_path_legend(figure: Figure, dot_names: Sequence[str], *, absent: bool) -> None:
    """The legend under :func:`plot_hand_paths`: arms chosen and not, the mirrored
    demonstration, path ends, the target, dots (and, if some panels are without dots,
    ``absent``, the hollow marks of where they would be)."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=ARM_COLOURS[arm], lw=2.5, label=f"{arm} arm, chosen")
               for arm in ARM_COLOURS]  # fmt: skip
    handles += [Line2D([], [], color=ARM_COLOURS[arm], lw=1.0, ls="--",
                       label=f"{arm} arm, not chosen") for arm in ARM_COLOURS]  # fmt: skip
    handles.append(Line2D([], [], color="0.35", lw=1.5, ls=":",
                          label="demonstration, mirrored to the chosen arm"))  # fmt: skip
    handles.append(Line2D([], [], ls="", marker="o", ms=5, mfc="white", color="0.3",
                          label="end of the path"))  # fmt: skip
    handles.append(Line2D([], [], ls="", marker="+", ms=10, mew=2.0, color="black",
                          label="the chosen arm's target"))  # fmt: skip
    handles.append(Line2D([], [], ls="-", marker=".", ms=6, lw=1.2, color="0.15",
                          label="the chosen arm at its end: shoulder, elbow, hand"))  # fmt: skip
    handles += _dot_handles(dot_names, present=True)
    if absent:
        handles += _dot_handles(dot_names, present=False)
    rows = math.ceil(len(handles) / LEGEND_ROW)  # a row of entries is as wide as 4 panels
    if rows > 1:  # room for the rows under the x labels
        figure.subplots_adjust(bottom=(0.75 + 0.2 * rows) / figure.get_figheight())
    figure.legend(handles=handles, loc="lower center", ncol=math.ceil(len(handles) / rows),
                  fontsize="small", bbox_to_anchor=(0.5, 0.01), frameon=False)  # fmt: skip


LEGEND_ROW = 5
"""Entries the hand-path legend fits in one row under four panels."""


def table2_matrix(
    experiment: Experiment,
) -> tuple[np.ndarray, np.ndarray, list[tuple], list[tuple], list[list[str]]]:
    """Table II in the paper's layout: per demonstration (arm, gesture) two rows, the
    mirror arm's candidate and the other arm's; columns (preference setting, dots present
    or absent), as the paper's Table II gives one demonstration.

    Returns
    -------
    J_tot : array, shape (2 * n_demonstrations, n_preferences * n_dots)
        NaN where a condition lacks that candidate or column.
    chosen : array of bool, same shape
        The chosen candidate of each (demonstration, column): one of its two rows.
    rows : list of (demonstrated arm, gesture, "mirror" | "other")
    columns : list of (preference name, dots present)
    gestures : list of list of str
        The candidate's gesture in each cell ("" where missing).
    """
    conditions = [outcome.encoded.condition for outcome in experiment.conditions]
    names = list(experiment.conditions[0].preferences) if experiment.conditions else []
    dots = sorted({c.dots for c in conditions}, reverse=True)  # present first
    columns = [(name, present) for name in names for present in dots]
    demonstrations = list(dict.fromkeys((c.arm, c.gesture) for c in conditions))
    rows = [(arm, gesture, role) for arm, gesture in demonstrations for role in ("mirror", "other")]
    shape = (len(rows), len(columns))
    values, chosen = np.full(shape, np.nan), np.zeros(shape, dtype=bool)
    gestures = [["" for _ in columns] for _ in rows]
    for outcome, condition in zip(experiment.conditions, conditions, strict=True):
        first = 2 * demonstrations.index((condition.arm, condition.gesture))
        for name, pref in outcome.preferences.items():
            j = columns.index((name, condition.dots))
            for index, result in enumerate(pref.candidates):
                i = first + (0 if result.candidate.is_mirror else 1)
                values[i, j] = result.J_tot
                chosen[i, j] = index == pref.chosen
                gestures[i][j] = result.candidate.gesture
    return values, chosen, rows, columns, gestures


def _table2_row_title(row: tuple) -> str:
    """A row of :func:`table2_matrix` in words: the demonstration, then the robot arm."""
    from drake_imit.io.scenario import other_arm

    arm, gesture, role = row
    robot = other_arm(arm) if role == "mirror" else arm
    return f"{arm} hand, {gesture}:\n{role} arm ({robot})"


CHOSEN_FRAME_COLOUR = "#e4002b"
"""Frame of the chosen cells of the Table II heat map (red: not in the viridis map)."""

CHOSEN_FRAME_INSET = 0.07
"""How far inside its cell a chosen cell's frame is drawn, in cells."""


def _text_colour(rgba: Sequence[float]) -> str:
    """Black or white, whichever reads on a cell of colour ``rgba`` (its luminance)."""
    r, g, b = rgba[:3]
    return "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white"


def plot_table2_heatmap(experiment: Experiment) -> Figure:
    """Table II as a heat map: J_tot (eq. 4) of each candidate, the chosen one boxed.

    The paper's layout (:func:`table2_matrix`): per demonstration its two candidates
    (the mirror arm, the other arm) in rows, the settings with and without dots in
    columns. Each cell gives J_tot and the candidate's gesture, in black or white by the
    cell's luminance; the colour scale is logarithmic (J_tot spans two orders of
    magnitude: 0.002 and 0.1 differ in colour). The chosen (lowest J_tot) cell of each
    demonstration and column is framed (a thick frame in :data:`CHOSEN_FRAME_COLOUR`, a
    colour the colour map does not use, inside a white cell border) and its number bold.
    """
    from matplotlib.colors import LogNorm
    from matplotlib.patches import Rectangle

    values, chosen, rows, columns, gestures = table2_matrix(experiment)
    figure = _new_figure(1.6 * len(columns) + 3.6, 0.55 * len(rows) + 2.0)
    ax = figure.add_subplot()
    positive = values[np.isfinite(values) & (values > 0)]
    low = float(positive.min()) if positive.size else 1e-6
    high = float(np.nanmax(values)) if np.isfinite(values).any() else low
    norm = LogNorm(vmin=low, vmax=high if high > low else 10 * low)
    image = ax.imshow(np.clip(values, low, None), cmap="viridis_r", aspect="auto", norm=norm)
    figure.colorbar(image, ax=ax, label="J_tot (log scale)")
    for (i, j), v in np.ndenumerate(values):
        if not np.isfinite(v):
            continue
        text = f"{v:.3g}\n{_SHORT_GESTURE.get(gestures[i][j], gestures[i][j])}"
        colour = _text_colour(image.cmap(norm(max(v, low))))
        ax.text(j, i, text, ha="center", va="center", fontsize=8, color=colour,
                fontweight="bold" if chosen[i, j] else "normal")  # fmt: skip
    # white borders between the cells, so a frame belongs to one cell only (and wider
    # between two preference settings, and between two demonstrations)
    n_dots = len({present for _, present in columns}) or 1
    for x in np.arange(-0.5, len(columns) + 0.5):
        ax.axvline(x, color="white", lw=5.0 if (x + 0.5) % n_dots == 0 else 2.0)
    for y in np.arange(-0.5, len(rows) + 0.5):
        ax.axhline(y, color="white", lw=5.0 if (y + 0.5) % 2 == 0 else 2.0)
    for i, j in zip(*np.nonzero(chosen), strict=True):
        inset = CHOSEN_FRAME_INSET
        ax.add_patch(Rectangle((j - 0.5 + inset, i - 0.5 + inset), 1 - 2 * inset, 1 - 2 * inset,
                               fill=False, lw=3.0, ec=CHOSEN_FRAME_COLOUR,
                               label="chosen"))  # fmt: skip
    names = [f"{setting_title(name)}\n{'dots' if present else 'no dots'}"
             for name, present in columns]  # fmt: skip
    ax.set_xticks(range(len(columns)), names, fontsize=8)
    ax.set_yticks(range(len(rows)), [_table2_row_title(r) for r in rows], fontsize=8)
    ax.tick_params(length=0)
    ax.set_title("Table II: J_tot of each candidate (chosen: red frame, bold)")
    return figure


def plot_table1_weights(results: dict) -> Figure:
    """Table I as bars: our mean weights with and without dots beside the paper's.

    Parameters
    ----------
    results : dict
        The ``results.json`` dict (``Experiment.results``).
    """
    from drake_imit.encoding.weights import PAPER_TABLE_I, TABLE_I_ROWS, mean_weights

    labels = [name for _, names in TABLE_I_ROWS for name in names]
    paper = [v for kind, _ in TABLE_I_ROWS for v in PAPER_TABLE_I[kind]]
    series = [("paper (dots)", paper, "0.55")]
    for dots, colour in ((True, "tab:green"), (False, "tab:purple")):
        ours = mean_weights(results["conditions"], dots)
        if ours:
            flat = [v for kind, _ in TABLE_I_ROWS for v in ours[kind]]
            series.append((f"ours, {'dots' if dots else 'no dots'}", flat, colour))
    figure = _new_figure(11.0, 4.6)
    ax = figure.add_subplot()
    x = np.arange(len(labels))
    width = 0.8 / len(series)
    for k, (name, heights, colour) in enumerate(series):
        offset = (k - (len(series) - 1) / 2) * width
        ax.bar(x + offset, heights, width, label=name, color=colour)
        if name == "ours, no dots":  # w3 is 0 without dots by design: say so, not a gap
            for i in np.flatnonzero(np.asarray(heights) == 0.0):
                ax.text(x[i] + offset, 0.02, "0: no dots", rotation=90, ha="center",
                        va="bottom", fontsize=7, color=colour)  # fmt: skip
    ax.set_xticks(x, [_weight_label(label) for label in labels], fontsize=7)
    ax.set(ylabel="weight w (eq. 3)", ylim=(0.0, 1.08),
           title="Table I: weights of the cost function, ours against the paper's")  # fmt: skip
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the bars
    return figure


def _weight_label(label: str) -> str:
    """A Table I row name as a tick label: ``"w1_1 shoulder flexion"`` -> "w1,1\\nshoulder\\n
    flexion" (the weight's indices, then the variable in words, a word a line)."""
    code, _, words = label.partition(" ")
    name = code.replace("_", ",", 1)
    if words.startswith(("hand ", "dot ")):  # short: one line
        return f"{name}\n{words}"
    return "\n".join([name, *words.split()])


def preference_map_conditions(experiment: Experiment) -> list[ConditionOutcome]:
    """The conditions whose preference map is drawn: contralateral with dots (Table II's)."""
    return [
        c
        for c in experiment.conditions
        if c.encoded.condition.gesture == "contralateral" and c.encoded.condition.dots
    ]


def plot_preference_maps(outcome: ConditionOutcome) -> Figure:
    """The goal-preference map of one condition (:func:`preference.plot_preference_rows`).

    The candidates' goal costs differ per setting (each reproduction is
    optimised for its alpha), so there is one row of ternary slices per setting,
    drawn from the goal costs of that setting's reproductions; every row marks
    all the settings, each with its margin and ΔJ in its own row.
    """
    from drake_imit.analysis.preference import plot_preference_rows, slice_values

    prefs = outcome.preferences
    rows = [(name, pref.alpha, np.array([r.goal_costs for r in pref.candidates]))
            for name, pref in prefs.items()]  # fmt: skip
    first = next(iter(prefs.values()))
    labels = [f"{r.candidate.arm} arm ({r.candidate.gesture})" for r in first.candidates]
    slices = slice_values(pref.alpha for pref in prefs.values())
    figure = _new_figure(4.2 * len(slices) + 0.4, 3.6 * len(rows) + 1.0)
    return plot_preference_rows(rows, labels, condition_title(outcome.encoded.condition.id),
                                figure=figure)  # fmt: skip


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
        Rows of ``compare_solvers.csv`` (strings) or of :func:`bench.compare_solvers`:
        ``solver``, ``start``, ``ratio_to_baseline``, ``time_s``, ``success``.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.lines import Line2D

    if not rows:
        raise InputError.at(None, "rows", [], "at least one compare-solvers row")
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    figure = _new_figure(11.0, 1.4 + 0.45 * len(solvers), layout="constrained")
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
                    ax.plot([np.median(values[ok])] * 2, [y0 + dy - 0.14, y0 + dy + 0.14],
                            color="black", lw=2.0)  # fmt: skip
    cost_ax.axvline(1.0, color="0.3", lw=1.0, ls="--")
    cost_ax.set(xlabel="exact J_tot / baseline's J_tot (below 1: better than the baseline)",
                title="cost")  # fmt: skip
    time_ax.set(xlabel="time [ms]", xscale="log", title="time")
    cost_ax.set_yticks(range(len(solvers)), solvers[::-1], fontsize="small")
    cost_ax.set_ylim(-0.6, len(solvers) - 0.4)
    for ax in (cost_ax, time_ax):
        ax.grid(axis="x", color="0.9")
    handles = [Line2D([], [], ls="", marker="o", color=c, label=f"{s} start, success")
               for s, c in START_COLOURS.items()]  # fmt: skip
    handles += [Line2D([], [], ls="", marker="x", mew=1.8, color=c, label=f"{s} start, failed")
                for s, c in START_COLOURS.items()]  # fmt: skip
    handles.append(Line2D([], [], color="black", lw=2.0, label="median of the successes"))
    figure.legend(handles=handles, loc="outside lower center", ncol=5, fontsize="small",
                  frameon=False)  # fmt: skip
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
    figure = _new_figure(11.0, 4.6)
    time_ax, iter_ax = figure.subplots(1, 2)
    for solver in solvers:
        for start, ls in (("cold", "-"), ("warm", "--")):
            mine = sorted((r for r in rows if r["solver"] == solver and r["start"] == start),
                          key=lambda r: r["knots"])  # fmt: skip
            if not mine:
                continue
            K = np.array([r["knots"] for r in mine], dtype=float)
            ok = np.array([_truthy(r["success"]) for r in mine])
            for ax, values in ((time_ax, [r["median_s"] for r in mine]),
                               (iter_ax, [r.get("iterations") for r in mine])):  # fmt: skip
                v = np.array([np.nan if x is None else float(x) for x in values])
                ax.plot(K, v, ls=ls, color=colours[solver], lw=1.4)
                ax.plot(K[ok], v[ok], "o", ms=5, color=colours[solver])
                ax.plot(K[~ok], v[~ok], "o", ms=6, mfc="white", color=colours[solver])
    time_ax.set(xscale="log", yscale="log", xlabel="knots K", ylabel="median time [s]",
                title="solve time against K (log-log)")  # fmt: skip
    iter_ax.set(xscale="log", xlabel="knots K", ylabel="iterations (last run)",
                title="iterations against K")  # fmt: skip
    knots = sorted({int(r["knots"]) for r in rows})
    for ax in (time_ax, iter_ax):
        ax.grid(color="0.9", which="both")
        ax.set_xticks(knots, [str(K) for K in knots])  # the K benched, not powers of ten
        ax.xaxis.set_minor_formatter("")
    handles = [Line2D([], [], color=colours[s], lw=1.4, label=s) for s in solvers]
    handles += [Line2D([], [], color="0.3", ls="-", label="cold start"),
                Line2D([], [], color="0.3", ls="--", label="warm start"),
                Line2D([], [], ls="", marker="o", mfc="white", color="0.3",
                       label="did not succeed")]  # fmt: skip
    figure.legend(handles=handles, loc="outside lower center", ncol=min(len(handles), 6),
                  fontsize="small", frameon=False)  # fmt: skip
    return figure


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
        Rows of :func:`bench.compare_solvers` (or ``compare_solvers.csv``): ``case``,
        ``arm``, ``solver``, ``start``, ``gap``.
    """
    from matplotlib.lines import Line2D

    if not rows:
        raise InputError.at(None, "rows", [], "at least one compare-solvers row")
    candidates = list(dict.fromkeys((r["case"], r["arm"]) for r in rows))
    solvers = list(dict.fromkeys(r["solver"] for r in rows))
    colours = _solver_styles(solvers)
    figure = _new_figure(11.0, 1.8 + 0.26 * len(candidates), layout="constrained")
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
    handles += [Line2D([], [], ls="", marker="o", color="0.3", label="cold start"),
                Line2D([], [], ls="", marker="s", color="0.3", label="warm start")]  # fmt: skip
    figure.legend(handles=handles, loc="outside lower center", ncol=3, fontsize="small",
                  frameon=False)  # fmt: skip
    return figure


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
    # The slowest figure first, so that the two workers finish together.
    jobs: list[tuple[str, Callable[[], Figure]]] = [
        ("fig45_hand_paths.png", partial(plot_hand_paths, experiment))
    ]
    limits = robot_limits(experiment.scenario.robot)
    for outcome in experiment.conditions:
        jobs.append((f"fig6_{outcome.encoded.condition.id}.png",
                     partial(plot_condition, outcome, experiment.scenario.dots,
                             limits=limits)))  # fmt: skip
    jobs += [
        ("table2_heatmap.png", partial(plot_table2_heatmap, experiment)),
        ("table1_weights.png", partial(plot_table1_weights, experiment.results)),
    ]
    for outcome in preference_map_conditions(experiment):
        jobs.append((f"preference_map_{outcome.encoded.condition.id}.png",
                     partial(plot_preference_maps, outcome)))  # fmt: skip
    return _render(jobs, folder)


def _render(jobs: list[tuple[str, Callable[[], Figure]]], folder: Path) -> list[Path]:
    """Render and save the jobs on the machine's cores (:func:`parallel.fork_map`).

    Each file is written atomically by the process that renders it.
    """
    with bar(len(jobs), "figures", unit="figures") as done:
        return fork_map(
            [partial(_render_and_save, make, folder / name) for name, make in jobs],
            stage="figures",
            on_done=done,
        )


def _render_and_save(make: Callable[[], Figure], out: Path) -> Path:
    return _save(make(), out)
