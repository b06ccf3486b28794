"""The solver bench's Markdown report, and the table cells compare-solvers shares.

:func:`bench_markdown` writes :func:`~drake_imit.analysis.bench.run_bench`'s result as
Markdown (times in ms): the rows, the Hessian's conditioning, the fitted growth, the
answers of :func:`~drake_imit.analysis.bench.bench_summary` and the like-for-like
table; :func:`bench_command` is ``drake-imit bench``.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

from drake_imit.analysis.bench import run_bench, synthetic_case
from drake_imit.analysis.bench_stages import experiment_stages, stages_markdown
from drake_imit.analysis.figure_style import figure_png
from drake_imit.analysis.solver_figures import plot_bench
from drake_imit.util.atomic_io import ensure_writable_dir, write_bytes, write_json, write_text

STATUS_WIDTH = 72
"""Characters of a solver's status shown in a Markdown table (cut at a word, marked)."""


def short_status(status: str, width: int = STATUS_WIDTH) -> str:
    """A solver's status on one line, cut at a word boundary (``" ..."``) when too long; the
    ``|`` of a Markdown table escaped."""
    text = textwrap.shorten(" ".join(str(status).split()), width=width, placeholder=" ...")
    return text.replace("|", "\\|")


def count_text(value: int | None) -> str:
    """An optional count as a table cell (``"-"`` for None)."""
    return "-" if value is None else str(value)


def bench_markdown(bench: dict) -> str:
    """The bench result as a Markdown report (times in ms)."""
    lines = [
        f"# Solver bench: synthetic reach ({bench['condition']}), {bench['arm']} arm",
        "",
        _runs_text(bench),
        f"Baseline: {1e3 * bench['baseline_s']:.1f} ms, J_tot {bench['baseline_J_tot']:.4f}.",
        "",
        *_bench_table(bench["rows"]),
        *_conditioning_table(bench.get("conditioning")),
        *_scaling_lines(bench),
        *_bench_summary_lines(bench.get("summary", {})),
        *_like_for_like_lines(bench),
        *(stages_markdown(bench["experiment"]) if "experiment" in bench else []),
    ]
    return "\n".join(lines) + "\n"


def _runs_text(bench: dict) -> str:
    """How many runs each time is the median of, read from the rows themselves."""
    groups: dict[int, dict[str, list[int]]] = {}
    for r in bench["rows"]:
        knots = groups.setdefault(int(r["runs"]), {}).setdefault(r["solver"], [])
        if r["knots"] not in knots:
            knots.append(r["knots"])
    parts = []
    for runs, solvers in sorted(groups.items(), reverse=True):
        where = "; ".join(
            f"{solver} at K = {', '.join(map(str, ks))}" for solver, ks in solvers.items()
        )
        parts.append(f"{runs} run{'s' if runs != 1 else ''} ({where})")
    slow = bench.get("slow_solver_max_knots")
    return (
        "Each time is the median of " + ", ".join(parts) + f"; every run capped at"
        f" {bench['max_time_s']:g} s"
        + (f", SNOPT/IPOPT/NLopt none past K = {slow}." if slow else ".")
    )


def _like_for_like_lines(bench: dict) -> list[str]:
    """The ``BOUNDS_ONLY`` table and the default path's Gauss-Newton SQP against scipy on it."""
    like = bench.get("like_for_like")
    if not like or not like["rows"]:
        return []
    lines = [
        "",
        "## Like for like: the problem scipy solves",
        "",
        "scipy's `least_squares` holds the joint limits and the start only; on the full program"
        " its answer breaks the velocity, acceleration and table rows. Here every solver gets"
        " that problem (`bench.BOUNDS_ONLY`): the default path's Gauss-Newton SQP on scipy's"
        " objective (`gauss_newton_surrogate`) and on the exact cost (`gauss_newton`, 6"
        " re-weighted iterations), and scipy.",
        "",
        *_bench_table(like["rows"]),
        "",
        "Fitted growth (warm):",
        "",
        *(f"- {name}: K^{slope:.2f}" for name, slope in like["scaling"].items()),
    ]
    s = bench.get("summary", {}).get("like_for_like_at_50")
    if s and "gauss_newton_surrogate" in s:
        g = s["gauss_newton_surrogate"]
        lines += [
            "",
            f"At K = 50 (warm), on the same problem and objective: the Gauss-Newton SQP"
            f" {1e3 * g['median_s']:.1f} ms, scipy {1e3 * s['scipy_s']:.1f} ms: ratio"
            f" {g['ratio_to_scipy']:.2f}; their answers' surrogate differs by"
            f" {s.get('surrogate_difference', float('nan')):+.1e} (relative).",
        ]
    return lines


def _bench_table(rows: list[dict]) -> list[str]:
    """One row per solver, knot count and start."""
    lines = [
        "`iterations`: Gauss-Newton steps (scipy: Jacobian evaluations); `evaluations`: the"
        " objective with its gradient (SNOPT, IPOPT, NLopt: counted in the Drake program's"
        " cost; scipy: residual evaluations).",
        "",
        "| solver | K | start | time (ms) | exact J_tot | surrogate | success | iterations |"
        " evaluations | status |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['solver']} | {r['knots']} | {r['start']} | {1e3 * r['median_s']:.1f} | "
            f"{r['J_tot']:.5f} | {r['surrogate']:.7f} | {r['success']} |"
            f" {count_text(r.get('iterations'))} | {count_text(r.get('evaluations'))} |"
            f" {short_status(r['status'])} |"
        )
    return lines


def _conditioning_table(conditioning: dict | None) -> list[str]:
    """The Gauss-Newton Hessian's condition numbers per K (nothing when not measured)."""
    if not conditioning:
        return []
    return [
        "",
        "Condition number of the Gauss-Newton Hessian at the warm start, in the knots and"
        " in the Drake program's preconditioned variables:",
        "",
        "| K | knots | preconditioned |",
        "|---|---|---|",
        *(f"| {K} | {c['raw']:.2g} | {c['preconditioned']:.2g} |" for K, c in conditioning.items()),
    ]


def _scaling_lines(bench: dict) -> list[str]:
    """The fitted growth of each solver's warm time with K."""
    lines = ["", "Fitted growth (log-log slope of warm time vs K, runs under the cap):", ""]
    fitted = bench.get("scaling_knots", {})
    for name, slope in bench["scaling"].items():
        over = f" (K = {', '.join(map(str, fitted[name]))})" if name in fitted else ""
        lines.append(f"- {name}: K^{slope:.2f}{over}")
    unfitted = [name for name in bench.get("solvers", ()) if name not in bench["scaling"]]
    if unfitted:
        lines.append(f"- not fitted (under the cap at fewer than two K): {', '.join(unfitted)}")
    return lines


def _bench_summary_lines(summary: dict) -> list[str]:
    """The fastest Drake path and the default one against scipy, and the agreement."""
    lines = []
    if "ratio_to_scipy" in summary:
        best = summary["fastest_drake_at_50"]
        lines += [
            "",
            f"Fastest Drake-solved path at K = 50 (warm): {best['solver']}, "
            f"{1e3 * best['median_s']:.1f} ms; scipy least_squares "
            f"{1e3 * summary['scipy_at_50']['median_s']:.1f} ms (ratio "
            f"{summary['ratio_to_scipy']:.2f}; scipy bounds the joints only).",
        ]
    if "default_at_50" in summary:
        d = summary["default_at_50"]
        growth = f", growth K^{d['growth']:.2f}" if d.get("growth") is not None else ""
        lines += [
            "",
            f"Default path (gauss_newton, warm) at K = 50: {1e3 * d['median_s']:.1f} ms,"
            f" {d['ratio_to_scipy']:.2f}x scipy least_squares{growth}.",
        ]
    if summary.get("agreement"):
        lines += ["", "Agreement of the successful surrogate solvers (warm), exact J_tot:", ""]
        lines += [
            f"- K = {K}: {a['solvers']} solvers within {a['spread']:.1e}"
            for K, a in summary["agreement"].items()
        ]
    return lines


def bench_command(out_dir: str | Path, *, repeats: int = 5) -> int:
    """``drake-imit bench``: the bench on :func:`synthetic_case`, and the row of the whole
    experiment's stages (:func:`~drake_imit.analysis.bench_stages.experiment_stages`), into
    ``bench.json`` / ``.md``.

    Returns the exit code (0); the report is in the files.
    """
    out = ensure_writable_dir(out_dir)
    bench = run_bench(synthetic_case(), repeats=repeats)
    bench["experiment"] = experiment_stages()
    write_json(out / "bench.json", bench)
    write_text(out / "bench.md", bench_markdown(bench))
    write_bytes(out / "bench.png", figure_png(plot_bench(bench["rows"])))
    print(
        f"benched {len(bench['solvers'])} solvers at K = "
        f"{', '.join(str(K) for K in sorted({r['knots'] for r in bench['rows']}))};"
        f" wrote {out / 'bench.md'}, bench.json and bench.png (time and iterations"
        " against K)"
    )
    return 0
