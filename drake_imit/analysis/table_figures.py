"""The tables as figures: Table II's hand choices as a heat map, Table I's weights."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from drake_imit.analysis.figure_style import SHORT_GESTURE, new_figure, setting_title
from drake_imit.io.results import Results

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from drake_imit.experiment import Experiment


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

    values, chosen, rows, columns, gestures = table2_matrix(experiment)
    figure = new_figure(1.6 * len(columns) + 3.6, 0.55 * len(rows) + 2.0)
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
        text = f"{v:.3g}\n{SHORT_GESTURE.get(gestures[i][j], gestures[i][j])}"
        colour = _text_colour(image.cmap(norm(max(v, low))))
        ax.text(
            j,
            i,
            text,
            ha="center",
            va="center",
            fontsize=8,
            color=colour,
            fontweight="bold" if chosen[i, j] else "normal",
        )
    _draw_cell_borders(ax, len(rows), columns)
    _frame_chosen(ax, chosen)
    names = [
        f"{setting_title(name)}\n{'dots' if present else 'no dots'}" for name, present in columns
    ]
    ax.set_xticks(range(len(columns)), names, fontsize=8)
    ax.set_yticks(range(len(rows)), [_table2_row_title(r) for r in rows], fontsize=8)
    ax.tick_params(length=0)
    ax.set_title("Table II: J_tot of each candidate (chosen: red frame, bold)")
    return figure


def _draw_cell_borders(ax: Axes, n_rows: int, columns: list[tuple]) -> None:
    """White borders between the heat map's cells, so a frame belongs to one cell only:
    wider between two preference settings (``columns`` are (setting, dots) pairs) and
    between two demonstrations (two rows each)."""
    n_dots = len({present for _, present in columns}) or 1
    for x in np.arange(-0.5, len(columns) + 0.5):
        ax.axvline(x, color="white", lw=5.0 if (x + 0.5) % n_dots == 0 else 2.0)
    for y in np.arange(-0.5, n_rows + 0.5):
        ax.axhline(y, color="white", lw=5.0 if (y + 0.5) % 2 == 0 else 2.0)


def _frame_chosen(ax: Axes, chosen: np.ndarray) -> None:
    """A frame in :data:`CHOSEN_FRAME_COLOUR` inside each chosen cell (``chosen``, bool,
    (n_rows, n_columns))."""
    from matplotlib.patches import Rectangle

    for i, j in zip(*np.nonzero(chosen), strict=True):
        inset = CHOSEN_FRAME_INSET
        ax.add_patch(
            Rectangle(
                (j - 0.5 + inset, i - 0.5 + inset),
                1 - 2 * inset,
                1 - 2 * inset,
                fill=False,
                lw=3.0,
                ec=CHOSEN_FRAME_COLOUR,
                label="chosen",
            )
        )


def plot_table1_weights(results: Results) -> Figure:
    """Table I as bars: our mean weights with and without dots beside the paper's.

    Parameters
    ----------
    results : io.results.Results
        A run's results (``Experiment.results``).
    """
    from drake_imit.encoding.weights import PAPER_TABLE_I, TABLE_I_ROWS, mean_weights

    labels = [name for _, names in TABLE_I_ROWS for name in names]
    paper = [v for kind, _ in TABLE_I_ROWS for v in PAPER_TABLE_I[kind]]
    series = [("paper (dots)", paper, "0.55")]
    for dots, colour in ((True, "tab:green"), (False, "tab:purple")):
        ours = mean_weights(results.conditions, dots)
        if ours:
            flat = [v for kind, _ in TABLE_I_ROWS for v in ours[kind]]
            series.append((f"ours, {'dots' if dots else 'no dots'}", flat, colour))
    figure = new_figure(11.0, 4.6)
    ax = figure.add_subplot()
    x = np.arange(len(labels))
    width = 0.8 / len(series)
    for k, (name, heights, colour) in enumerate(series):
        offset = (k - (len(series) - 1) / 2) * width
        ax.bar(x + offset, heights, width, label=name, color=colour)
        if name == "ours, no dots":  # w3 is 0 without dots by design: say so, not a gap
            for i in np.flatnonzero(np.asarray(heights) == 0.0):
                ax.text(
                    x[i] + offset,
                    0.02,
                    "0: no dots",
                    rotation=90,
                    ha="center",
                    va="bottom",
                    fontsize=7,
                    color=colour,
                )
    ax.set_xticks(x, [_weight_label(label) for label in labels], fontsize=7)
    ax.set(
        ylabel="weight w (eq. 3)",
        ylim=(0.0, 1.08),
        title="Table I: weights of the cost function, ours against the paper's",
    )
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
