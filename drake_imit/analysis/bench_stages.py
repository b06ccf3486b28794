"""The bench's row for the whole experiment: every stage of ``drake-imit experiment`` on
the default scenario, timed in one run, with the ratios a regression shows in.

:func:`experiment_stages` runs the experiment (simulation, figures and replay included,
written into a temporary folder) and keeps its ``timings_s``; :func:`stage_row` reads the
row from any ``timings_s`` (a ``results.json``'s too), :func:`stages_markdown` writes it.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from drake_imit.outcomes import CPU_STAGES

RATIO_STAGES = ("program", "optimisation", "gesture_check")
"""The CPU stages given as a ratio to the baseline's CPU on the same candidates (the
paper's pseudo-inverse/gamma method is the yardstick: the ratio does not move with the
machine's speed, as a time does)."""


def stage_row(timings: dict[str, float]) -> dict:
    """The bench row of one experiment's ``timings_s``: each stage's seconds and whether
    they are wall or CPU time, the wall and CPU totals, and the ``RATIO_STAGES`` over
    the baseline's CPU."""
    stages = {
        name: {"s": float(value), "clock": "cpu" if name in CPU_STAGES else "wall"}
        for name, value in timings.items()
        if name not in ("total", "cpu_total")
    }
    baseline = float(timings.get("baseline", 0.0))
    ratios = {
        name: float(timings[name]) / baseline
        for name in RATIO_STAGES
        if name in timings and baseline > 0.0
    }
    return {
        "wall_s": float(timings["total"]),
        "cpu_s": float(timings.get("cpu_total", float("nan"))),
        "stages": stages,
        "ratio_to_baseline_cpu": ratios,
    }


def experiment_stages(scenario_name: str | None = None) -> dict:
    """Run ``drake-imit experiment`` on ``scenario_name`` (default: the shipped default
    scenario) with every output written into a temporary folder, and return its
    :func:`stage_row` with the scenario's name."""
    from drake_imit.analysis.report import write_outputs
    from drake_imit.experiment import run_experiment
    from drake_imit.io.scenario_files import load_scenario

    scenario = load_scenario(scenario_name)
    experiment = run_experiment(scenario)
    with tempfile.TemporaryDirectory(prefix="drake-imit-bench-") as folder:
        write_outputs(experiment, Path(folder))
    row = stage_row(experiment.results.timings_s)
    row["scenario"] = scenario.name
    return row


def stages_markdown(row: dict) -> list[str]:
    """The experiment's row as Markdown lines (a table of its stages)."""
    lines = [
        "",
        f"## The experiment's stages ({row.get('scenario', 'default scenario')})",
        "",
        f"One run of `drake-imit experiment`: {row['wall_s']:.2f} s wall, {row['cpu_s']:.2f} s"
        " CPU (the process and its workers). CPU stages are summed over the workers.",
        "",
        "| stage | s | clock | / baseline CPU |",
        "|---|---|---|---|",
    ]
    ratios = row["ratio_to_baseline_cpu"]
    for name, stage in row["stages"].items():
        ratio = f"{ratios[name]:.2f}" if name in ratios else ""
        lines.append(f"| {name} | {stage['s']:.2f} | {stage['clock']} | {ratio} |")
    return lines
