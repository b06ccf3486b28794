"""The goal-preference map drawn, and its report.

:func:`plot_preference_map` draws a condition's ternary slices of the alpha simplex,
coloured by the candidate chosen, with the paper's two settings and their flip margins;
:func:`write_preference_report` writes the figure with its Markdown summary.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from drake_imit.analysis.preference_geometry import (
    GOAL_NAMES,
    PAPER_SETTINGS,
    FlipMargin,
    as_alpha,
    as_goal_costs,
    check_slice,
    flip_margin,
    slice_polygons,
    slice_values,
    ternary_xy,
)
from drake_imit.util.errors import InputError


def _region_colours(n: int) -> list[str]:
    """The fill colour of each candidate's region."""
    return [f"C{c % 10}" for c in range(n)]


def candidate_handles(labels: Sequence[str]) -> list:
    """Legend entries of the candidates' regions, as :func:`_draw_regions` fills them."""
    from matplotlib.patches import Patch

    colours = _region_colours(len(labels))
    return [
        Patch(facecolor=colour, edgecolor="black", alpha=0.55, label=label)
        for colour, label in zip(colours, labels, strict=True)
    ]


def _legend(ax: Any, labels: Sequence[str]) -> None:
    """The candidates' legend in one row above the slice's apex."""
    ax.legend(
        handles=candidate_handles(labels),
        loc="upper center",
        ncol=len(labels),
        fontsize=8,
        framealpha=0.8,
        borderaxespad=0.1,
        columnspacing=0.8,
    )


def _draw_regions(
    ax: Any,
    g: np.ndarray,
    fixed_index: int,
    value: float,
    colours: Sequence[str],
    labels: Sequence[str],
) -> None:
    """Fill each candidate's region of the slice ``alpha[fixed_index] = value``, black borders."""
    for c, poly in enumerate(slice_polygons(g, fixed_index, value)):
        if poly.shape[0]:
            ax.fill(
                *ternary_xy(poly).T,
                facecolor=colours[c],
                edgecolor="black",
                linewidth=1.2,
                alpha=0.55,
                label=labels[c],
            )


def _draw_corners(ax: Any, free: Sequence[int]) -> None:
    """The slice's triangle and its corners, each named by the free goal it stands for."""
    corners = np.eye(3)
    tri = ternary_xy(np.vstack([corners, corners[:1]]))
    ax.plot(*tri.T, color="0.3", linewidth=0.8)
    for k, (x, y) in enumerate(ternary_xy(corners)):
        ax.annotate(
            f"α{free[k] + 1} ({GOAL_NAMES[free[k]]})",
            (x, y),
            ha="center",
            va="top" if y == 0 else "bottom",
            xytext=(0, -6 if y == 0 else 6),
            textcoords="offset points",
            fontsize=8,
        )


TICKS = (0.25, 0.5, 0.75)
"""Where each free goal's grid lines cross a slice (fractions of the free alpha, 1 - value)."""


def _draw_ticks(ax: Any, free: Sequence[int], value: float) -> None:
    """Light grid lines of each free goal's alpha at :data:`TICKS` of the slice (one line
    collection), each labelled with its alpha on the triangle's edge where it starts."""
    from matplotlib.collections import LineCollection

    segments = []
    for k in range(3):
        others = [m for m in range(3) if m != k]
        for t in TICKS:
            ends = np.zeros((2, 3))
            ends[:, k] = t
            ends[0, others[0]], ends[1, others[1]] = 1.0 - t, 1.0 - t
            xy = ternary_xy(ends)
            segments.append(xy)
            # the label at the edge from this goal's corner to the next (counter-clockwise)
            ax.annotate(
                f"{t * (1.0 - value):.2g}",
                xy[_TICK_END[k]],
                fontsize=7,
                color="0.35",
                ha="center",
                va="center",
                xytext=_TICK_OFFSETS[k],
                textcoords="offset points",
            )
    ax.add_collection(LineCollection(segments, colors="0.55", linewidths=0.5, alpha=0.6))


_TICK_END = (0, 1, 0)
"""Which end of a goal's grid line lies on the edge from its corner to the next one."""

_TICK_OFFSETS = ((0, -22), (12, 4), (-12, 4))
"""Where a grid line's alpha label sits from its end (points): below the base (under the
corner labels) for the first free goal, right of the right edge and left of the left edge
for the others."""


def _mark_setting(
    ax: Any,
    name: str,
    alpha: np.ndarray,
    free: Sequence[int],
    value: float,
    margin: FlipMargin | None,
) -> None:
    """A star at the setting ``alpha`` (4,) in its slice; with its flip margin and J_tot gap
    when ``margin`` is given (the row's goal costs are this setting's own)."""
    xy = ternary_xy((alpha[list(free)] / (1.0 - value))[None])[0]
    ax.plot(*xy, marker="*", markersize=12, color="black")
    text = (
        name
        if margin is None
        else (f"{name}\nmargin {margin.distance:.3f}, ΔJ {margin.jtot_gap:.3f}")
    )
    ax.annotate(
        text,
        xy,
        xytext=(6, 6),
        textcoords="offset points",
        fontsize=8,
        bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7},
    )


def plot_preference_map(
    goal_costs: ArrayLike,
    candidate_labels: Sequence[str],
    *,
    settings: Mapping[str, ArrayLike] = PAPER_SETTINGS,
    fixed_index: int = 3,
    slices: Sequence[float] | None = None,
    axes: Sequence[Any] | None = None,
    out: str | Path | None = None,
    annotate: Sequence[str] | None = None,
    title: str | None = None,
) -> Any:
    """Draw ternary slices of the preference map, with the settings and their margins.

    Each panel is the slice ``alpha[fixed_index] = value`` of the simplex, its
    corners the other three goals; regions are filled per candidate, region
    borders (where the choice flips) drawn in black, and each setting lying in
    the slice is marked with its flip margin (:func:`flip_margin`, the distance
    in the full 3-D simplex, not within the slice) and its J_tot gap.

    Parameters
    ----------
    goal_costs : array, shape (n_candidates, 4)
    candidate_labels : sequence of str, length n_candidates
    settings : mapping name -> alpha (4,)
        Defaults to the paper's ``no_preference`` and ``goal_directed``.
    fixed_index : int
        The goal held fixed in each panel (default 3, laterality).
    slices : sequence of float, optional
        Values of ``alpha[fixed_index]``; default: those of the settings
        (``0`` and ``0.25`` for the paper's settings).
    axes : sequence of matplotlib Axes, optional
        One per slice; when omitted a new Figure is made (no pyplot state).
    out : path, optional
        Write the figure there (format from the suffix, e.g. PNG).
    annotate : sequence of str, optional
        The settings whose margin and J_tot gap ΔJ are written beside their star (the
        settings whose own reproductions ``goal_costs`` are: ΔJ is always a setting's
        gap on its own reproductions); default: every setting.
    title : str, optional
        The figure's title, when a new figure is made.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from drake_imit.util.atomic_io import write_bytes

    g = as_goal_costs(goal_costs)
    if len(candidate_labels) != g.shape[0]:
        raise InputError.at(
            None,
            "candidate_labels",
            list(candidate_labels),
            f"{g.shape[0]} labels, one per candidate",
        )
    setting_alphas = {k: as_alpha(v, on_simplex=True) for k, v in settings.items()}
    if slices is None:
        slices = slice_values(setting_alphas.values(), fixed_index)
    made = axes is None
    if axes is None:
        axes = _slice_axes(len(slices), title)
    elif len(axes) != len(slices):
        raise InputError.at(None, "axes", len(axes), f"{len(slices)} axes, one per slice")
    fig = axes[0].figure
    colours = _region_colours(g.shape[0])
    margins = {k: flip_margin(g, a) for k, a in setting_alphas.items()}
    for ax, value in zip(axes, slices, strict=True):
        free = check_slice(fixed_index, value)
        _draw_regions(ax, g, fixed_index, value, colours, candidate_labels)
        _draw_corners(ax, free)
        _draw_ticks(ax, free, value)
        for name, a in setting_alphas.items():
            if abs(a[fixed_index] - value) <= 1e-9:
                shown = annotate is None or name in annotate
                _mark_setting(ax, name, a, free, value, margins[name] if shown else None)
        ax.set_title(f"α{fixed_index + 1} ({GOAL_NAMES[fixed_index]}) = {value:g}", fontsize=10)
        # room inside the axes for the corner labels (so neither the title above nor the
        # figure's edge cuts them) and, top right, for the legend beside the apex
        ax.set_xlim(-0.25, 1.25)
        ax.set_ylim(-0.2, 1.14)
        ax.set_aspect("equal")
        ax.set_axis_off()
    if made:  # one legend, above the first slice (a caller's axes: the caller's)
        _legend(axes[0], candidate_labels)
    if out is not None:
        import io

        buf = io.BytesIO()
        fig.savefig(buf, format=Path(out).suffix.lstrip(".") or "png", dpi=120)
        write_bytes(out, buf.getvalue())
    return fig


def _slice_axes(n: int, title: str | None) -> list[Any]:
    """A new figure (no pyplot state) of ``n`` slices side by side, titled ``title``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.0 * n, 5.2), layout="constrained")
    if title:
        fig.suptitle(title)
    return [fig.add_subplot(1, n, k + 1) for k in range(n)]


def preference_summary(results: Mapping[str, Any]) -> dict[str, Any]:
    """Per condition: each setting's choice, its J_tot gap and its flip margin.

    Returns the plain dict written as ``preference_map.json``: per condition, each
    setting's margins with the goal costs they come from (the setting's own
    reproductions), and the goal costs the map is drawn from (``map_setting``'s).
    """
    summary: dict[str, Any] = {"scenario": results.get("scenario"), "conditions": []}
    for condition in results["conditions"]:
        entry: dict[str, Any] = {"id": condition["id"], "settings": {}}
        for name, pref in condition["preferences"].items():
            costs = np.array([c["goal_costs"] for c in pref["candidates"]], dtype=float)
            margin = flip_margin(costs, np.asarray(pref["alpha"], dtype=float))
            entry["settings"][name] = {
                "alpha": pref["alpha"],
                "chosen": pref["candidates"][margin.chosen]["arm"],
                "J_tot_gap": margin.jtot_gap,
                "flip_margin": margin.distance,
                "nearest_flip_alpha": (
                    None if margin.nearest is None else [float(a) for a in margin.nearest]
                ),
                "goal_costs": costs.tolist(),  # this setting's reproductions': its margins
            }
            # the map is drawn from the last setting's reproductions (each setting's differ)
            entry["map_setting"] = name
            entry["goal_costs"] = costs.tolist()
            entry["candidates"] = [f"{c['arm']} {c['gesture']}" for c in pref["candidates"]]
        summary["conditions"].append(entry)
    return summary


def preference_markdown(summary: Mapping[str, Any]) -> str:
    """The margins table: how far each paper setting lies from a change of hand."""
    lines = [
        "# Goal-preference map: margins to a change of hand",
        "",
        "Distance in the alpha simplex from each setting to the nearest alpha where the",
        "choice flips (exact, from that setting's reproductions' goal costs, stored with it in",
        "preference_map.json), and the J_tot gap to the runner-up.",
        "",
        "| condition | setting | chosen | J_tot gap | flip margin |",
        "|---|---|---|---|---|",
    ]
    for condition in summary["conditions"]:
        for name, s in condition["settings"].items():
            lines.append(
                f"| {condition['id']} | {name} | {s['chosen']} | {s['J_tot_gap']:.4f} "
                f"| {s['flip_margin']:.4f} |"
            )
    return "\n".join(lines) + "\n"


def plot_preference_rows(
    rows: Sequence[tuple[str, ArrayLike, ArrayLike]],
    candidate_labels: Sequence[str],
    title: str,
    figure: Any = None,
) -> Any:
    """The preference map of one condition: a row of slices (:func:`plot_preference_map`)
    per setting, drawn from that setting's own reproductions' goal costs.

    Every row marks every setting; a setting's margin and ΔJ are written in its own row
    only, so ΔJ has one meaning everywhere: the setting's J_tot gap on its own
    reproductions (``preference_map.md``'s).

    Parameters
    ----------
    rows : sequence of (name, alpha (4,), goal costs (n_candidates, 4))
    candidate_labels : sequence of str
    title : str
        What the map is of (a condition), for the figure's title.
    figure : matplotlib Figure, optional
        Draw into this (empty, constrained-layout) figure; a new one when None.
    """
    from matplotlib.figure import Figure

    settings = {name: np.asarray(alpha, dtype=float) for name, alpha, _ in rows}
    slices = slice_values(settings.values())
    if figure is None:
        figure = Figure(
            figsize=(4.2 * len(slices) + 0.4, 3.6 * len(rows) + 1.0), layout="constrained"
        )
    axes = figure.subplots(len(rows), len(slices), squeeze=False)
    for row, (name, alpha, goal_costs) in enumerate(rows):
        plot_preference_map(
            goal_costs,
            candidate_labels,
            settings=settings,
            slices=slices,
            axes=list(axes[row]),
            annotate=[name],
        )
        _row_title(axes[row, 0], name, alpha)
    figure.suptitle(f"{title}: which arm each goal preference α chooses")
    _legend(axes[0, 0], candidate_labels)
    figure.supxlabel(
        "Regions: the α (each panel a slice at fixed α4) where that arm's reproduction has the\n"
        "lowest J_tot = α·G, with G from the reproductions of that row.  ★: the settings; in\n"
        "its own row each gives its distance to the nearest change of choice (margin) and its\n"
        "J_tot gap to the other arm (ΔJ), as preference_map.md does.",
        fontsize=8,
    )
    return figure


def _row_title(ax: Any, name: str, alpha: ArrayLike) -> None:
    """What a row of :func:`plot_preference_rows` shows, left of its first slice: the
    reproductions optimised for the setting ``name`` and its alpha (4,)."""
    shown = ", ".join(f"{a:.2g}" for a in np.asarray(alpha, dtype=float))
    ax.annotate(
        f"reproductions optimised for\n{name} (α = {shown})",
        (0.0, 0.5),
        xycoords="axes fraction",
        xytext=(-4, 0),
        textcoords="offset points",
        rotation=90,
        ha="right",
        va="center",
        fontsize=9,
    )


def _png(figure: Any) -> bytes:
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=80)
    return buffer.getvalue()


def write_preference_report(results: Mapping[str, Any], out: str | Path) -> list[Path]:
    """Write ``preference_map.json``, ``preference_map.md`` and one PNG per condition."""
    from drake_imit.util import atomic_io
    from drake_imit.util.results_input import inside, safe_slug

    out = Path(out)
    summary = preference_summary(results)
    written = []
    for condition in summary["conditions"]:
        rows = [
            (name, np.asarray(s["alpha"]), np.asarray(s["goal_costs"]))
            for name, s in condition["settings"].items()
        ]
        # the id comes from a results.json that may be crafted: a slug, checked inside out/
        path = inside(out, f"preference_map_{safe_slug(str(condition['id']))}.png")
        figure = plot_preference_rows(rows, condition["candidates"], str(condition["id"]))
        atomic_io.write_bytes(path, _png(figure))
        written.append(path)
    written.append(atomic_io.write_text(out / "preference_map.md", preference_markdown(summary)))
    written.append(atomic_io.write_json(out / "preference_map.json", summary))
    return written
