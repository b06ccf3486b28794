"""Matplotlib figures of the experiment (analogues of the paper's Figures 4-6).

Every function returns the ``Figure`` and, given ``out``, saves it as a PNG
atomically. ``matplotlib.pyplot`` is imported inside the functions, so importing
this module is cheap and the backend can be chosen first (``MPLBACKEND=Agg`` in
tests and on servers).
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.atomic_io import write_bytes
from drake_imit.errors import InputError
from drake_imit.robot_model import ANATOMICAL_JOINTS

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from drake_imit.demonstrations import Demonstration

__all__ = ["plot_demonstrations", "save_figure"]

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

    Top: the joint angle ``joint_index`` of the demonstrating arm (degrees)
    against time (seconds), one line per demonstration. Bottom: the
    demonstrating hand's path seen by the camera, top view (x, y in metres, W),
    with the mean detected position of each dot marked.

    Parameters
    ----------
    demos : sequence of Demonstration
        Usually the ``per_condition`` demonstrations of one condition.
    joint_index : int
        0..3 in :data:`drake_imit.robot_model.ANATOMICAL_JOINTS` order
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
    ids = sorted({demo.condition_id for demo in demos})
    for number, demo in enumerate(demos, start=1):
        arm = demo.arm_index
        angle_deg = np.degrees(demo.joint_angles[:, arm, joint_index])
        (line,) = top.plot(demo.joint_time_s, angle_deg, lw=1.2, label=f"demo {number}")
        hand = demo.hand_positions[:, arm]
        bottom.plot(hand[:, 0], hand[:, 1], "-o", ms=2.5, lw=1.0, color=line.get_color())
        for k, name in enumerate(demo.dot_names):
            bottom.plot(*demo.dot_positions[:, k, :2].T, ".", ms=2, color="0.6")
            centre = np.nanmean(demo.dot_positions[:, k, :2], axis=0)
            if number == 1:
                colour = DOT_COLOURS.get(name, "black")
                bottom.plot(*centre, "o", ms=12, mfc="none", mew=2, color=colour, label=name)
    joint = ANATOMICAL_JOINTS[joint_index].replace("_", " ")
    top.set(xlabel="time [s]", ylabel=f"{joint} [deg]", title=", ".join(ids))
    top.legend(fontsize="small")
    bottom.set(xlabel="x [m] (towards the demonstrator)", ylabel="y [m]", title="hand paths")
    bottom.set_aspect("equal", adjustable="datalim")
    if any(demo.dots_present for demo in demos):
        bottom.legend(fontsize="small")
    figure.tight_layout()
    if out is not None:
        save_figure(figure, out)
    return figure
