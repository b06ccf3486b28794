"""A sweep's summary: substitution rates, their table and their plot.

The summary is the robot's *substitution rate*, the measure Bekkering et al.
(2000) reported for children: of the contralateral demonstrations, the fraction
in which the robot did not imitate with the mirror arm (the demonstrator's
right arm maps to the robot's left arm) but with the arm on the dot's side, an
ipsilateral reach. It is tabulated per dot distance |y| and goal preference in
``substitution.md`` and plotted in ``substitution.png``.

"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping, Sequence
from typing import Any

from drake_imit.analysis.sweep_grid import Sweep

SUMMARY_FILE = "summary.json"
TABLE_FILE = "substitution.md"
PLOT_FILE = "substitution.png"


# ---------------------------------------------------------------- summary


def substitution_rates(
    records: Sequence[Mapping[str, Any]],
) -> list[dict[str, Any]]:
    """Substitution rate per dot distance, goal preference and dots present or not.

    Parameters
    ----------
    records : sequence of dict
        Result records (``dot_y_m`` and ``conditions`` as written by
        :func:`run_sweep`).

    Returns
    -------
    list of dict
        Sorted by ``dot_y_m``, ``preference``, ``dots``: ``n_contralateral``
        (contralateral conditions over all points at that distance, e.g. seeds),
        ``n_substitutions`` and ``rate`` = their ratio.
    """
    counts: dict[tuple[float, str, bool], list[int]] = {}
    for record in records:
        y = round(float(record["dot_y_m"]), 9)
        for condition in record["conditions"]:
            if condition["gesture"] != "contralateral":
                continue
            for name, pref in condition["preferences"].items():
                tally = counts.setdefault((y, name, bool(condition["dots"])), [0, 0])
                tally[0] += 1
                tally[1] += int(bool(pref["substitution"]))
    return [
        {
            "dot_y_m": y,
            "preference": name,
            "dots": dots,
            "n_contralateral": n,
            "n_substitutions": k,
            "rate": k / n,
        }
        for (y, name, dots), (n, k) in sorted(counts.items())
    ]


def substitution_table(rates: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table: one row per dot distance, one column per preference x dots."""
    columns = sorted({(r["preference"], r["dots"]) for r in rates}, key=lambda c: (c[0], not c[1]))
    cells = {(r["dot_y_m"], r["preference"], r["dots"]): r for r in rates}
    header = ["dot abs(y) (m)"] + [f"{p} ({'dots' if d else 'no dots'})" for p, d in columns]
    lines = [
        "# Substitution rate: contralateral demonstrations imitated with the ipsilateral arm",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for y in sorted({r["dot_y_m"] for r in rates}):
        row = [f"{y:.3f}"]
        for p, d in columns:
            cell = cells.get((y, p, d))
            row.append(
                f"{cell['rate']:.2f} ({cell['n_substitutions']}/{cell['n_contralateral']})"
                if cell
                else "-"
            )
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (low, high) of a rate of ``k`` in ``n`` (95 % by default):
    honest for the few demonstrations a sweep point has (2 of 2 is not certainty)."""
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(centre - half, 0.0), min(centre + half, 1.0)


SERIES_OFFSET_CM = 0.18
"""How far apart (cm) the series' marks are drawn at one distance, so equal rates (all zero,
say) do not hide each other."""


def substitution_figure(rates: Sequence[Mapping[str, Any]]) -> Any:
    """Substitution rate against dot distance: per (preference, dots present) one series of
    marks, set slightly apart, each with its 95 % Wilson interval; no lines join the
    measured distances (nothing was measured between them)."""
    import numpy as np
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8.0, 4.2), layout="constrained")
    axes = figure.add_subplot()
    series = [(p, d) for p in sorted({r["preference"] for r in rates}) for d in (True, False)]
    series = [
        (p, d) for p, d in series if any(r["preference"] == p and r["dots"] == d for r in rates)
    ]
    for index, (preference, dots) in enumerate(series):
        rows = [r for r in rates if r["preference"] == preference and r["dots"] == dots]
        shift = SERIES_OFFSET_CM * (index - (len(series) - 1) / 2)
        x = np.array([100 * r["dot_y_m"] for r in rows]) + shift
        y = np.array([r["rate"] for r in rows])
        bounds = np.array(
            [wilson_interval(r["n_substitutions"], r["n_contralateral"]) for r in rows]
        )
        label = f"{preference.replace('_', ' ')}, {'dots' if dots else 'no dots'}"
        axes.errorbar(
            x,
            y,
            yerr=np.abs(bounds.T - y),
            fmt="o" if dots else "s",
            ms=5,
            capsize=2,
            lw=0.8,
            ls="none",
            label=label,
        )
    counts = sorted({r["n_contralateral"] for r in rates})
    axes.set_xlabel("dot distance from the mid-line |y| (cm)")
    axes.set_ylabel("substitution rate (95 % interval)")
    axes.set_ylim(-0.05, 1.05)
    axes.set_title(
        "Contralateral demonstrations imitated with the other arm\n"
        f"(each rate from {', '.join(map(str, counts))} demonstrations)",
        fontsize=10,
    )
    axes.grid(alpha=0.3)
    if rates:  # beside the axes: no mark or interval under it
        axes.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return figure


def substitution_plot(rates: Sequence[Mapping[str, Any]]) -> bytes:
    """PNG of :func:`substitution_figure`."""
    buffer = io.BytesIO()
    substitution_figure(rates).savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def sweep_summary(
    sweep: Sweep, records: Sequence[Mapping[str, Any]], failures: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """The ``summary.json`` dict of a sweep's state on disk (only this sweep's points)."""
    ids = {p.id for p in sweep.points}
    done = {r["id"]: r for r in records if r["id"] in ids}
    failed = {f["id"]: f for f in failures if f["id"] in ids and f["id"] not in done}
    return {
        "sweep": sweep.name,
        "sweep_file": str(sweep.source) if sweep.source else None,
        "base": str(sweep.base),
        "n_points": len(ids),
        "n_done": len(done),
        "n_failed": len(failed),
        "n_pending": len(ids) - len(done) - len(failed),
        "complete": len(done) == len(ids),
        "failures": [
            {"id": f["id"], "values": f["values"], "error": f["error"]} for f in failed.values()
        ],
        "substitution": substitution_rates(list(done.values())),
    }
