"""Fig. 6 analogues: one condition's demonstrations, generalisation and reproductions.

:func:`plot_condition` draws a condition's joint angles and hand path against time (the
demonstrations, the HMM's generalisation, the reproduction of each goal preference, the
joint limits) and the table seen from above; :func:`plot_demonstrations` the raw
demonstrations of a set.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.analysis.figure_style import (
    ARM_COLOURS,
    TABLE_TOP,
    chosen_candidate,
    condition_title,
    dot_legend_handles,
    dot_names_of,
    draw_dots,
    fix_empty_labels,
    new_figure,
    save_figure,
    setting_title,
)
from drake_imit.robot.robot_model import ANATOMICAL_JOINTS
from drake_imit.util.errors import InputError

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D

    from drake_imit.encoding.condition import EncodedCondition
    from drake_imit.encoding.demonstration import Demonstration
    from drake_imit.io.scenario import BodySpec, Dot
    from drake_imit.outcomes import CandidateOutcome, ConditionOutcome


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
        draw_dots(bottom, shown[0].dot_names, centres_m, present=True)
        handles += dot_legend_handles(shown[0].dot_names, present=True)
    ids = sorted({demo.condition_id for demo in demos})
    joint = ANATOMICAL_JOINTS[joint_index].replace("_", " ")
    top.set(xlabel="time [s]", ylabel=f"{joint} [deg]", title=", ".join(ids))
    _top_view(bottom, "hand paths (end: square)")
    bottom.legend(handles=handles, fontsize="small")
    figure.tight_layout()
    if out is not None:
        save_figure(figure, out)
    return figure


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


def _top_view(ax: Axes, title: str, *, adjustable: str = "datalim") -> None:
    ax.set(xlabel="x [m] (towards the demonstrator)", ylabel="y [m]", title=title)
    ax.set_aspect("equal", adjustable=adjustable)
    ax.set_facecolor(TABLE_TOP)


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
    canvas: ConditionCanvas | None = None,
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
    canvas : ConditionCanvas, optional
        Draw on this figure (cleared of the condition drawn on it before) instead of a
        new one: the figures of several conditions share their axes and ticks.

    Returns
    -------
    matplotlib.figure.Figure
    """
    encoded = outcome.encoded
    condition = encoded.condition
    figure, axes = (canvas or ConditionCanvas()).fresh()
    figure.suptitle(
        f"{condition_title(condition.id)}: demonstrations | HMM generalisation | robot reproduction"
    )
    hand_rows = axes[JOINT_ROWS:_TOP_ROW]
    demo_handles = _draw_demonstrations(
        axes[:JOINT_ROWS, 0],
        axes[_TOP_ROW, 0],
        encoded.demonstrations,
        coordinate_axes=hand_rows[:, 0],
    )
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
        draw_dots(
            axes[_TOP_ROW, col], dot_names_of(dots), encoded.dot_positions, present=condition.dots
        )
    hand_rows[0, 2].set_title("robot hand (robot space)", fontsize="medium")
    _top_view(axes[_TOP_ROW, 0], "demonstrated hand paths")
    _top_view(axes[_TOP_ROW, 1], "generalised hand path (keypoints)")
    _top_view(axes[_TOP_ROW, 2], "robot hand path")
    dot_handles = dot_legend_handles(dot_names_of(dots), present=condition.dots)
    # One legend per column, under the figure: none covers a curve.
    columns = ((demo_handles + dot_handles, 3), (_model_handles(), 1), (robot_handles, 1))
    for col, (handles, ncol) in enumerate(columns):
        box = axes[_TOP_ROW, col].get_position()
        figure.legend(
            handles=handles,
            loc="upper center",
            ncol=ncol,
            fontsize="small",
            bbox_to_anchor=((box.x0 + box.x1) / 2, 0.062),
            frameon=False,
        )
    fix_empty_labels(axes)
    return figure


TICKS = 4
"""Fig. 6's ticks per axis, at most (``MaxNLocator`` bins)."""


class ConditionCanvas:
    """Fig. 6's figure and axes (:func:`_condition_axes`), drawn on again for the next
    condition.

    Making the 24 axes and their tick artists is about 40 % of drawing a Fig. 6; a canvas
    makes them once. :meth:`fresh` removes what a condition drew (its lines, the figure's
    legends) and resets each axes' data limits, autoscaling and colour cycle, so the next
    condition draws as on a new figure: the PNGs are byte-identical to those of new
    figures (``tests/test_figures.py``).
    """

    def __init__(self) -> None:
        self.figure, self.axes = _condition_axes()
        self._drawn = False

    def fresh(self) -> tuple[Figure, np.ndarray]:
        """The figure and its (8, 3) axes, cleared of the previous condition."""
        from matplotlib.transforms import Bbox

        if self._drawn:
            for legend in list(self.figure.legends):
                legend.remove()
            for ax in self.axes.flat:
                for artist in [*ax.lines, *ax.collections, *ax.patches, *ax.texts, *ax.images]:
                    artist.remove()
                ax.dataLim.set_points(Bbox.null().get_points())
                ax.ignore_existing_data_limits = True
                ax.set_prop_cycle(None)
                ax.set_autoscale_on(True)
        self._drawn = True
        return self.figure, self.axes


def _condition_axes() -> tuple[Figure, np.ndarray]:
    """Fig. 6's figure and its (8, 3) axes: four joint rows and three hand rows sharing
    time, then the top views. Each joint row shares its angle range across the columns;
    each hand row between the demonstrations and the generalisation (the robot's hand
    moves in its own space)."""
    from matplotlib.ticker import MaxNLocator

    # a fixed layout: constrained layout costs three times the render on 24 axes
    figure = new_figure(12.0, 19.0, layout=None)
    figure.subplots_adjust(left=0.07, right=0.98, bottom=0.095, top=0.955, hspace=0.5, wspace=0.28)
    axes = figure.subplots(_TOP_ROW + 1, 3)
    for ax in axes.flat:  # few ticks: making and drawing them was half of the render
        ax.xaxis.set_major_locator(MaxNLocator(nbins=TICKS))
        ax.yaxis.set_major_locator(MaxNLocator(nbins=TICKS))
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
        column[j].plot(
            g.keypoints.time_s, np.degrees(g.keypoints.values[:, 0]), "o", color="tab:red", ms=6
        )
    hand_g = encoded.hand.generalised
    for k in range(HAND_ROWS):
        ax = column[JOINT_ROWS + k]
        ax.plot(hand_g.time_base_s, hand_g.values[:, k], color="black", lw=1.8)
        ax.plot(hand_g.keypoints.time_s, hand_g.keypoints.values[:, k], "o", color="tab:red", ms=6)
    top = column[_TOP_ROW]
    top.plot(hand_g.values[:, 0], hand_g.values[:, 1], color="black", lw=1.8)
    top.plot(
        hand_g.keypoints.values[:, 0], hand_g.keypoints.values[:, 1], "o", color="tab:red", ms=6
    )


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
        column[j].plot(
            reference.time_s,
            np.degrees(reference.joint_reference[:, j]),
            color="0.5",
            ls="--",
            lw=1.0,
        )
    styles = ("-", "--", "-.", ":")
    handles = [Line2D([], [], color="0.5", ls="--", lw=1.0, label="reference (robot space)")]
    arms = []
    for k, (name, pref) in enumerate(outcome.preferences.items()):
        best = chosen_candidate(pref)
        arms.append(best.candidate.arm)
        style = {"ls": styles[k % len(styles)], "color": ARM_COLOURS[best.candidate.arm], "lw": 1.8}
        handles.append(_draw_chosen(column, reference.time_s, name, best, style))
        mirror = pref.candidates[0]  # the mirror candidate: its attempt, where not chosen
        if mirror is not best:
            handles.append(_draw_unchosen(column[_TOP_ROW], name, mirror))
    if limits:
        handles += _limit_handles(column, outcome, arms, limits)
    return handles


def _draw_chosen(
    column: Sequence[Axes],
    time_s: np.ndarray,
    name: str,
    best: CandidateOutcome,
    style: dict,
) -> Line2D:
    """The chosen reproduction of setting ``name`` in Fig. 6's right column: its joint
    angles (deg) and hand x, y, z (m) against ``time_s`` (T,) s, its hand path from above
    ending in a hollow circle. Returns its legend entry."""
    from matplotlib.lines import Line2D

    for j in range(JOINT_ROWS):
        column[j].plot(time_s, np.degrees(best.joint_angles[:, j]), **style)
    path = best.hand_path
    for axis in range(HAND_ROWS):
        column[JOINT_ROWS + axis].plot(time_s, path[:, axis], **style)
    top = column[_TOP_ROW]
    top.plot(path[:, 0], path[:, 1], **style)
    top.plot(
        path[-1, 0],
        path[-1, 1],
        "o",
        ms=6,
        mfc="white",
        mew=1.2,
        color=style["color"],
        zorder=4,
    )
    label = f"{setting_title(name)}: {best.candidate.arm} arm, {best.candidate.gesture}"
    return Line2D([], [], label=label, **style)


def _draw_unchosen(top: Axes, name: str, mirror: CandidateOutcome) -> Line2D:
    """The mirror candidate's hand path under setting ``name``, not chosen, dotted in the top
    view (m) and ending in a small hollow circle. Returns its legend entry."""
    from matplotlib.lines import Line2D

    attempt = {"ls": ":", "color": ARM_COLOURS[mirror.candidate.arm], "lw": 1.2}
    top.plot(mirror.hand_path[:, 0], mirror.hand_path[:, 1], **attempt)
    top.plot(
        *mirror.hand_path[-1, :2],
        "o",
        ms=4,
        mfc="white",
        color=ARM_COLOURS[mirror.candidate.arm],
        zorder=4,
    )
    label = (
        f"{setting_title(name)}: {mirror.candidate.arm} arm,"
        f" {mirror.candidate.gesture} (not chosen)"
    )
    return Line2D([], [], label=label, **attempt)


def _limit_handles(
    column: Sequence[Axes],
    outcome: ConditionOutcome,
    arms: Sequence[str],
    limits: Mapping[str, tuple[np.ndarray, np.ndarray]],
) -> list[Line2D]:
    """The joint limits (rad) of the chosen ``arms`` that bound their motion, dotted in the
    joint rows (one grey set when the arms share them); their legend entries."""
    from matplotlib.lines import Line2D

    moved = np.degrees(
        np.vstack([chosen_candidate(p).joint_angles for p in outcome.preferences.values()])
    )
    span = np.column_stack([moved.min(axis=0), moved.max(axis=0)])
    shown = list(dict.fromkeys(arms))
    same = all(np.array_equal(limits[a], limits[shown[0]]) for a in shown)
    groups = [(shown, "0.2")] if same else [([a], ARM_COLOURS[a]) for a in shown]
    handles = []
    for group, colour in groups:
        if _draw_limits(column, limits[group[0]], span, colour):
            whose = " and ".join(group) + (" arm's" if len(group) == 1 else " arms'")
            handles.append(
                Line2D([], [], color=colour, ls=":", lw=1.4, label=f"joint limit ({whose})")
            )
    return handles
