"""Layout checks of a matplotlib figure, as a reader would look at it.

:func:`layout_problems` draws the figure and compares the tight bounding boxes
(display pixels) of what is on it:

- every text (titles, labels, tick labels, legend entries, annotations) lies
  on the canvas and overlaps no other text;
- no text lies over the data area of an axes it does not belong to;
- no legend covers another text, the start or the end of a data line, a
  single-point marker (a dot, a keypoint, a line's end marker) or the top of a bar;
- every marker whose centre is inside its axes is drawn whole (not clipped at
  the axes' edge), and nothing else of an axes pokes out of the canvas.

It returns one line per problem, empty when the layout is clean.
"""

from __future__ import annotations

import itertools

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.lines import Line2D
from matplotlib.text import Text
from matplotlib.transforms import Bbox

TOLERANCE_PX = 1.0
"""Overlaps up to this many pixels (anti-aliasing, touching edges) are not counted."""


def _overlap(a: Bbox, b: Bbox, tolerance: float = TOLERANCE_PX) -> bool:
    width = min(a.x1, b.x1) - max(a.x0, b.x0)
    height = min(a.y1, b.y1) - max(a.y0, b.y0)
    return width > tolerance and height > tolerance


def _inside(inner: Bbox, outer: Bbox, tolerance: float = TOLERANCE_PX) -> bool:
    return (
        inner.x0 >= outer.x0 - tolerance
        and inner.y0 >= outer.y0 - tolerance
        and inner.x1 <= outer.x1 + tolerance
        and inner.y1 <= outer.y1 + tolerance
    )


def _legend_of(artist, legends: list[Legend]) -> Legend | None:
    for legend in legends:
        if artist in legend.get_texts() or artist is legend.get_title():
            return legend
    return None


def _undrawn_tick_labels(figure: Figure) -> set[int]:
    """Tick labels matplotlib keeps but does not draw (their tick is outside the view)."""
    hidden = set()
    for ax in figure.get_axes():
        for axis in (ax.xaxis, ax.yaxis):
            low, high = sorted(axis.get_view_interval())
            span = high - low
            drawn = ax.axison and axis.get_visible()
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                loc = tick.get_loc()
                if not drawn or loc is None or not (low - 1e-9 * span <= loc <= high + 1e-9 * span):
                    hidden.update({id(tick.label1), id(tick.label2)})
            if not drawn:
                hidden.update({id(axis.label), id(axis.get_offset_text())})
    return hidden


def _texts(figure: Figure, renderer) -> list[tuple[str, Text, Bbox]]:
    found = []
    hidden = _undrawn_tick_labels(figure)
    for text in figure.findobj(Text):
        if not text.get_visible() or not text.get_text().strip() or id(text) in hidden:
            continue
        if text.axes is not None and not text.axes.get_visible():
            continue
        found.append((repr(text.get_text()[:40]), text, text.get_window_extent(renderer)))
    return found


def _data_lines(ax: Axes) -> list[Line2D]:
    return [line for line in ax.get_lines() if line.get_visible() and len(line.get_xdata()) > 0]


def layout_problems(figure: Figure) -> list[str]:
    """Everything on ``figure`` that clips or overlaps, one line each (empty: clean)."""
    if figure.canvas is None or not hasattr(figure.canvas, "get_renderer"):
        FigureCanvasAgg(figure)
    figure.canvas.draw()
    renderer = figure.canvas.get_renderer()
    canvas = figure.bbox
    problems = []
    axes = [ax for ax in figure.get_axes() if ax.get_visible()]
    legends = [lg for lg in figure.findobj(Legend) if lg.get_visible()]
    texts = _texts(figure, renderer)

    for name, _, box in texts:
        if not _inside(box, canvas):
            problems.append(f"text {name} is outside the canvas ({box} vs {canvas})")
    for (name_a, _, box_a), (name_b, _, box_b) in itertools.combinations(texts, 2):
        if _overlap(box_a, box_b):
            problems.append(f"texts {name_a} and {name_b} overlap")
    for name, text, box in texts:
        if _legend_of(text, legends) is not None:
            continue
        for ax in axes:
            if ax is text.axes or not ax.axison:
                continue
            if _overlap(box, ax.bbox, 2.0):
                problems.append(f"text {name} lies over the data area of another axes")

    for legend in legends:
        box = legend.get_window_extent(renderer)
        if not _inside(box, canvas):
            problems.append(f"a legend is outside the canvas ({box})")
        for name, text, text_box in texts:
            if _legend_of(text, legends) is legend:
                continue
            if _overlap(box, text_box):
                problems.append(f"a legend covers the text {name}")
        for ax in axes:
            for line in _data_lines(ax):
                xy = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
                xy = xy[np.all(np.isfinite(xy), axis=1)]
                if not len(xy):
                    continue
                few_markers = line.get_marker() not in (None, "None", "", " ") and len(xy) <= 2
                ends = xy if few_markers else xy[[0, -1]]
                for x, y in ends:
                    if (
                        box.x0 < x < box.x1
                        and box.y0 < y < box.y1
                        and _inside(Bbox.from_bounds(x, y, 0, 0), ax.bbox)
                    ):
                        problems.append(
                            f"a legend covers the end of the line {line.get_label()!r} in "
                            f"{ax.get_title()!r}"
                        )
                        break

        for ax in axes:
            for container in ax.containers:
                for bar in getattr(container, "patches", ()):
                    top = bar.get_window_extent(renderer)
                    x, y = (top.x0 + top.x1) / 2, top.y1
                    if box.x0 < x < box.x1 and box.y0 < y < box.y1:
                        problems.append(f"a legend covers the top of a bar in {ax.get_title()!r}")
                        break

    for ax in axes:
        tight = ax.get_tightbbox(renderer)
        if tight is not None and not _inside(tight, canvas, 2.0):
            problems.append(f"axes {ax.get_title()!r} pokes out of the canvas ({tight})")
        for line in _data_lines(ax):
            marker = line.get_marker()
            if marker in (None, "None", "", " ") or not line.get_clip_on():
                continue
            radius = 0.5 * line.get_markersize() * figure.dpi / 72.0
            xy = ax.transData.transform(np.column_stack([line.get_xdata(), line.get_ydata()]))
            for x, y in xy[np.all(np.isfinite(xy), axis=1)]:
                if not _inside(Bbox.from_bounds(x, y, 0, 0), ax.bbox, 0.0):
                    continue  # off the axes on purpose (an outlier beyond the limits)
                disc = Bbox.from_extents(x - radius, y - radius, x + radius, y + radius)
                if not _inside(disc, ax.bbox):
                    problems.append(
                        f"marker of {line.get_label()!r} at ({x:.0f}, {y:.0f}) px is clipped by "
                        f"the edge of {ax.get_title()!r}"
                    )
    return problems
