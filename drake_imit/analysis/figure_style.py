"""The figures' shared look: colours, resolution, the PNG writer, dots and titles.

Every figure function of the package returns the ``Figure`` and, given ``out``, saves it
as a PNG atomically (:func:`save_figure`). ``matplotlib.pyplot`` is imported inside the
functions, so importing these modules is cheap and the backend can be chosen first
(``MPLBACKEND=Agg`` in tests and on servers). What several figure families draw alike
lives here: the arms' and dots' colours, the dots on the table, the chosen candidate, the
condition grid (rows of arm-gesture, columns of dots) and the titles of a condition and
of a goal preference.
"""

from __future__ import annotations

import io
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.util.atomic_io import write_bytes

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from drake_imit.io.scenario import Dot
    from drake_imit.outcomes import CandidateOutcome, ConditionOutcome, PreferenceOutcome

DOT_COLOURS = {"red": "tab:red", "green": "tab:green", "blue": "tab:blue", "yellow": "gold"}


def save_figure(figure: Figure, out: str | Path, *, dpi: int = 120) -> Path:
    """Save ``figure`` as a PNG at ``out`` atomically (rendered to memory first)."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, bbox_inches="tight")
    return write_bytes(out, buffer.getvalue())


# ---------------------------------------------------------------- the experiment's figures

ARM_COLOURS = {"left": "tab:blue", "right": "tab:orange"}
"""One colour per robot arm in every figure of an experiment."""

FIGURE_DPI = 80
"""Resolution of the experiment's PNGs (the whole set renders in a few seconds)."""


PNG_COMPRESSION = 1
"""zlib level of the experiment's PNGs: level 1 encodes several times faster than
Pillow's default 6, for files about a third larger (line art compresses well at either)."""

TABLE_TOP = "#f3ead8"
SHORT_GESTURE = {"ipsilateral": "ipsi.", "contralateral": "contra."}


def new_figure(width_in: float, height_in: float, *, layout: str | None = "constrained") -> Figure:
    """A pyplot-free figure: nothing leaks into pyplot's global state."""
    from matplotlib.figure import Figure

    return Figure(figsize=(width_in, height_in), layout=layout)


def figure_png(figure: Figure, *, dpi: int = FIGURE_DPI) -> bytes:
    """The PNG bytes of a figure (one render, no tight bbox); e.g. to show it in a notebook."""
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESSION})
    return buffer.getvalue()


def save_png(figure: Figure, out: str | Path) -> Path:
    """Save a figure as a PNG atomically."""
    return write_bytes(out, figure_png(figure))


def fix_empty_labels(axes) -> None:
    """Give every empty axis label of ``axes`` a fixed place (``Axis.set_label_coords``).

    At each draw matplotlib places an axis label beside the boxes of its tick labels,
    which it lays out a second time for that, also where the label is empty: about 10 %
    of a Fig. 6's render, whose 24 axes have 16 labels on their 48 axis objects. An empty
    label draws nothing wherever it is, so the PNG is the same (``tests/test_figures.py``).
    For a figure whose labels are final: a label given text later would stay at the fixed
    place (Fig. 6 sets the same labels for every condition it draws on a canvas).
    """
    for ax in np.asarray(axes).flat:
        for axis in (ax.xaxis, ax.yaxis):
            if not axis.label.get_text():
                axis.set_label_coords(0.5, 0.5)


DOT_MARGIN_M = 0.03
"""Room kept around a dot's centre in a top view (its marker is about 2 cm across), metres."""


def dot_names_of(dots: Sequence[Dot]) -> list[str]:
    """The dots' names, in order."""
    return [dot.name for dot in dots]


def draw_dots(ax: Axes, names: Sequence[str], positions_m: np.ndarray, *, present: bool) -> None:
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
            ax.plot(p[0], p[1], "o", ms=12, mfc="none", mew=1.5, color=colour, alpha=0.6, zorder=1)


def chosen_candidate(pref: PreferenceOutcome) -> CandidateOutcome:
    """The candidate chosen under a goal preference (``pref.chosen``)."""
    return pref.candidates[pref.chosen]


def dot_legend_handles(names: Sequence[str], *, present: bool) -> list:
    """Legend entries of the dots, drawn as :func:`draw_dots` draws them."""
    from matplotlib.lines import Line2D

    handles = []
    for name in names:
        if present:
            colour = DOT_COLOURS.get(name, "black")
            handles.append(
                Line2D(
                    [], [], ls="", marker="o", ms=9, color=colour, alpha=0.7, label=f"{name} dot"
                )
            )
        else:
            colour = DOT_COLOURS.get(name, "black")
            handles.append(
                Line2D(
                    [],
                    [],
                    ls="",
                    marker="o",
                    ms=9,
                    mfc="none",
                    mew=1.5,
                    color=colour,
                    alpha=0.6,
                    label=f"{name} dot's place (absent)",
                )
            )
    return handles


def condition_grid(conditions: Sequence[ConditionOutcome]) -> tuple[list[str], list[bool]]:
    """Rows (demonstration arm-gesture, in order) and dot columns (present first)."""
    prefixes, dots = [], []
    for c in conditions:
        prefix = f"{c.encoded.condition.arm}-{c.encoded.condition.gesture}"
        if prefix not in prefixes:
            prefixes.append(prefix)
        if c.encoded.condition.dots not in dots:
            dots.append(c.encoded.condition.dots)
    return prefixes, sorted(dots, reverse=True)


SETTING_TITLES = {"no_preference": "no preference", "goal_directed": "goal-directed"}
"""How a preference setting is named in a figure's text (others: underscores as spaces)."""


def condition_title(condition_id: str) -> str:
    """A condition id in words: ``"right-contralateral-dots"`` -> "right hand, contralateral,
    dots"."""
    arm, gesture, dots = [*condition_id.split("-"), "", "", ""][:3]
    dots_text = {"dots": "dots", "nodots": "no dots"}.get(dots, dots)
    return ", ".join(part for part in (f"{arm} hand", gesture, dots_text) if part.strip())


def setting_title(name: str) -> str:
    """A preference setting's name in words (:data:`SETTING_TITLES`)."""
    return SETTING_TITLES.get(name, name.replace("_", " "))
