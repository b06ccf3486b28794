"""How robust the hand choices are: the experiment on demonstrators other than ours.

The default synthetic demonstrator is one body with one motion law. A draw here is
another demonstrator, from a family wider than the scenario's own:

- segment lengths (upper arm, forearm, hand) each within +-10 % of the model's
  (a scaled copy of the demonstrator's URDF);
- a shoulder girdle that protracts 0-5 cm towards the target during a reach, and a
  trunk that leans forward 0-8 deg, neither seen by the joint sensors
  (``demonstrations.BodyMotion``);
- the motion law: the mean phase of peak velocity (0.4-0.6), the arc's height
  (0.5-1.5 x), a sideways bow (+-3 cm) and the end-point scatter (2-8 mm);
- the sensors' noise (joint 1-2 deg, camera 7-13 mm), and the seed.

The ramp ([ramp]: the sensors' stated accuracy) and everything about the robot stay
the scenario's. Each draw runs the whole experiment (without the simulation check) on
a Dask worker; :func:`summarise` reports, for every cell of Table II (condition x
goal preference), the share of draws choosing each arm, the J_tot margin between the
two candidates (the other arm's minus the mirror arm's: positive where mirror
imitation wins), and the share of draws whose chosen motion makes its gesture.
"""

from __future__ import annotations

import copy
import math
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_imit.io.scenario import Scenario
from drake_imit.io.scenario_files import scenario_from_dict
from drake_imit.reproduction.candidates import mirror_arm
from drake_imit.util.errors import DrakeImitError, InputError

FAMILY: dict[str, tuple[float, float]] = {
    "upper_arm_scale": (0.9, 1.1),
    "forearm_scale": (0.9, 1.1),
    "hand_scale": (0.9, 1.1),
    "girdle_protraction_m": (0.0, 0.05),
    "trunk_lean_deg": (0.0, 8.0),
    "peak_phase": (0.4, 0.6),
    "arc_scale": (0.5, 1.5),
    "bow_m": (-0.03, 0.03),
    "end_point_spread_m": (0.002, 0.008),
    "joint_noise_deg": (1.0, 2.0),
    "vision_noise_m": (0.007, 0.013),
}
"""Each parameter of a draw and its range (uniform); the default demonstrator has scales
1, no girdle or trunk motion, peak phase 0.5, arc scale 1, no bow, 4 mm end scatter,
1.5 deg and 10 mm sensor noise."""

SEGMENT_JOINTS = {"upper_arm_scale": "elbow", "forearm_scale": "wrist", "hand_scale": "fingertip"}
"""Which URDF joint's origin a segment scale lengthens: the joint at the segment's far end
(``<arm>_<name>``, the packaged human model's layout)."""

MAX_DRAWS = 1000
"""The most draws one command runs."""

HOLDS_SHARE = 0.95
"""A cell holds when at least this share of the draws chooses the paper's hand and the
margin's 5-95 % range keeps one sign; otherwise it is a close call."""


@dataclass(frozen=True)
class Draw:
    """One demonstrator of the family: its index, its seed and its parameters
    (:data:`FAMILY`'s names)."""

    index: int
    seed: int
    parameters: dict[str, float]


def draw_demonstrators(n_draws: int, seed: int) -> list[Draw]:
    """``n_draws`` demonstrators from :data:`FAMILY`, reproducibly from ``seed``."""
    if not 1 <= n_draws <= MAX_DRAWS:
        raise InputError.at(None, "--draws", n_draws, f"a whole number from 1 to {MAX_DRAWS}")
    draws = []
    for index in range(n_draws):
        rng = np.random.default_rng(np.random.SeedSequence([seed, index]))
        parameters = {name: float(rng.uniform(low, high)) for name, (low, high) in FAMILY.items()}
        draws.append(Draw(index, int(rng.integers(0, 2**31 - 1)), parameters))
    return draws


def scaled_body(urdf_text: str, parameters: Mapping[str, float], source: str) -> str:
    """The demonstrator's URDF with its segments lengthened by the draw's scales."""
    root = ET.fromstring(urdf_text)
    joints = {j.get("name"): j for j in root.findall("joint")}  # (not transmissions')
    for key, suffix in SEGMENT_JOINTS.items():
        for arm in ("left", "right"):
            joint = joints.get(f"{arm}_{suffix}")
            origin = None if joint is None else joint.find("origin")
            if origin is None:
                raise InputError.at(
                    source,
                    "demonstrator.model",
                    f"no joint {arm}_{suffix} with an origin",
                    "the packaged human model's joint layout (robustness scales its segments)",
                )
            xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
            origin.set("xyz", " ".join(repr(float(v)) for v in parameters[key] * xyz))
    return ET.tostring(root, encoding="unicode")


def _draw_scenario(data: dict[str, Any], draw: Draw, model: Path) -> dict[str, Any]:
    """The scenario table of a draw: its seed, sensors, end scatter and scaled body."""
    data = copy.deepcopy(data)
    p = draw.parameters
    data["seed"] = draw.seed
    data.setdefault("sensors", {}).update(
        joint_noise_deg=p["joint_noise_deg"], vision_noise_m=p["vision_noise_m"]
    )
    data.setdefault("demonstrations", {})["end_point_spread_m"] = p["end_point_spread_m"]
    data.setdefault("demonstrator", {})["model"] = str(model)
    return data


def body_motion(parameters: Mapping[str, float]) -> Any:
    """The draw's ``demonstrations.BodyMotion``."""
    from drake_imit.encoding.demonstrations import BodyMotion

    return BodyMotion(
        girdle_protraction_m=parameters["girdle_protraction_m"],
        trunk_lean=math.radians(parameters["trunk_lean_deg"]),
        peak_phase=parameters["peak_phase"],
        arc_scale=parameters["arc_scale"],
        bow_m=parameters["bow_m"],
    )


def run_draw(scenario_data: dict[str, Any], source: str | None, draw: Draw) -> dict[str, Any]:
    """The experiment on one drawn demonstrator (in a worker): its cells (:func:`cells_of`)."""
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.experiment import run_experiment
    from drake_imit.robot.model_source import resolve_model

    base = scenario_from_dict(scenario_data, source=Path(source) if source else None)
    text = resolve_model(base.demonstrator.model).read_text()
    with tempfile.TemporaryDirectory(prefix="drake-imit-draw-") as folder:
        model = Path(folder) / "demonstrator.urdf"
        model.write_text(scaled_body(text, draw.parameters, str(base.source or base.name)))
        scenario = scenario_from_dict(
            _draw_scenario(scenario_data, draw, model), source=base.source
        )
        demonstrations = synthesise_demonstrations(scenario, motion=body_motion(draw.parameters))
        experiment = run_experiment(scenario, demonstrations=demonstrations, simulate=False)
        results = experiment.results.to_dict()
    return {"draw": asdict(draw), "cells": cells_of(results), "warnings": results["warnings"]}


def paper_arm(condition: Mapping[str, Any], setting: str) -> str:
    """Bekkering's children's hand: the demonstrated (closest) one for a goal-directed
    crossing with dots, the mirror arm otherwise."""
    arm = condition["demonstrated_arm"]
    crossing = condition["gesture"] == "contralateral"
    if setting == "goal_directed" and condition["dots"] and crossing:
        return arm
    return mirror_arm(arm)


def cells_of(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per condition and setting of a ``results.json``: the chosen arm, the mirror arm, both
    candidates' J_tot, the margin (other minus mirror) and whether the chosen motion makes
    its gesture (``gesture_check.made``) and how far it ends from its target."""
    cells = []
    for condition in results["conditions"]:
        mirror = mirror_arm(condition["demonstrated_arm"])
        for setting, pref in condition["preferences"].items():
            by_arm = {c["arm"]: c for c in pref["candidates"]}
            chosen = by_arm[pref["chosen"]["arm"]]
            other = next(arm for arm in by_arm if arm != mirror)
            cells.append(
                {
                    "condition": condition["id"],
                    "setting": setting,
                    "mirror_arm": mirror,
                    "paper_arm": paper_arm(condition, setting),
                    "chosen_arm": chosen["arm"],
                    "J_mirror": float(by_arm[mirror]["J_tot"]),
                    "J_other": float(by_arm[other]["J_tot"]),
                    "margin": float(by_arm[other]["J_tot"] - by_arm[mirror]["J_tot"]),
                    "made": bool(chosen["gesture_check"]["made"]),
                    "final_to_target_m": float(chosen["gesture_check"]["final_to_target_m"]),
                }
            )
    return cells


def summarise(records: Sequence[Mapping[str, Any]]) -> list[dict[str, Any]]:
    """Per cell over the draws: shares of the mirror arm, of the paper's arm and of the
    gesture made; the margin's median and 5-95 % range; whether it is a close call."""
    by_cell: dict[tuple[str, str], list[Mapping[str, Any]]] = {}
    for record in records:
        for cell in record["cells"]:
            by_cell.setdefault((cell["condition"], cell["setting"]), []).append(cell)
    summary = []
    for (condition, setting), cells in by_cell.items():
        margins = np.array([c["margin"] for c in cells])
        p5, p95 = (float(v) for v in np.percentile(margins, [5, 95]))
        paper_share = float(np.mean([c["chosen_arm"] == c["paper_arm"] for c in cells]))
        summary.append(
            {
                "condition": condition,
                "setting": setting,
                "paper_arm": cells[0]["paper_arm"],
                "draws": len(cells),
                "mirror_share": float(np.mean([c["chosen_arm"] == c["mirror_arm"] for c in cells])),
                "paper_share": paper_share,
                "made_share": float(np.mean([c["made"] for c in cells])),
                "margin_median": float(np.median(margins)),
                "margin_p5": p5,
                "margin_p95": p95,
                "close": bool(paper_share < HOLDS_SHARE or p5 <= 0.0 <= p95),
            }
        )
    return summary


def robustness_markdown(summary: Sequence[Mapping[str, Any]], n_draws: int, failed: int) -> str:
    """The summary as a Markdown table, with how to read it."""
    lines = [
        f"# Robustness of Table II over {n_draws} drawn demonstrators",
        "",
        "Margin = J_tot(other arm) - J_tot(mirror arm): positive where mirror imitation wins.",
        "'paper' = the share choosing Bekkering's children's hand (the closest one for a",
        "goal-directed crossing with dots, the mirror arm otherwise); 'made' = the share whose",
        "chosen motion makes its gesture. A cell holds when at least "
        f"{HOLDS_SHARE:.0%} of the draws choose the paper's hand and the margin's 5-95 %",
        "range keeps one sign; else it is a close call.",
        "",
        "| condition | setting | paper's arm | paper | mirror | made "
        "| margin median [5 %, 95 %] | |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in summary:
        lines.append(
            f"| {row['condition']} | {row['setting']} | {row['paper_arm']} "
            f"| {row['paper_share']:.0%} | {row['mirror_share']:.0%} | {row['made_share']:.0%} "
            f"| {row['margin_median']:+.4f} [{row['margin_p5']:+.4f}, {row['margin_p95']:+.4f}] "
            f"| {'close call' if row['close'] else 'holds'} |"
        )
    if failed:
        lines += ["", f"{failed} draw(s) failed and are left out (robustness.json: failures)."]
    return "\n".join(lines) + "\n"


def robustness_plot(summary: Sequence[Mapping[str, Any]], records: Sequence[Mapping]) -> bytes:
    """Each cell's margins over the draws, one dot per draw: blue where the paper's hand is
    the mirror arm (it wins right of 0), orange where it is the other arm (left of 0); the
    share of draws choosing the paper's hand on the right."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from drake_imit.analysis.figure_style import figure_png

    fig, ax = plt.subplots(figsize=(9.5, 0.32 * len(summary) + 1.4))
    widest = max(max(abs(r["margin_p5"]), abs(r["margin_p95"])) for r in summary)
    ax.set_xlim(-1.6 * widest, 1.6 * widest)
    for i, row in enumerate(summary):
        key = (row["condition"], row["setting"])
        cells = [c for r in records for c in r["cells"] if (c["condition"], c["setting"]) == key]
        mirror_expected = cells[0]["paper_arm"] == cells[0]["mirror_arm"]
        colour = "tab:blue" if mirror_expected else "tab:orange"
        margins = [c["margin"] for c in cells]
        ax.scatter(margins, np.full(len(margins), i), s=14, color=colour, alpha=0.7, lw=0)
        ax.text(
            1.01,
            i,
            f"{row['paper_share']:.0%}",
            transform=ax.get_yaxis_transform(),
            va="center",
            fontsize=8,
        )
    ax.axvline(0.0, color="black", lw=0.8)
    labels = [f"{row['condition']} / {row['setting'].replace('_', ' ')}" for row in summary]
    ax.set_yticks(range(len(summary)), labels, fontsize=8)
    ax.invert_yaxis()
    ax.set_xscale("symlog", linthresh=0.01)
    ax.set_xlabel(
        "J_tot(other arm) - J_tot(mirror arm):   < 0 the other arm wins  |  > 0 the mirror arm wins"
    )
    ax.set_title(
        "Hand-choice margins over the drawn demonstrators; right: share choosing the paper's hand",
        fontsize=9,
    )
    fig.tight_layout()
    png = figure_png(fig)
    plt.close(fig)
    return png


def run_robustness(
    scenario: Scenario,
    n_draws: int,
    *,
    seed: int = 0,
    n_workers: int = 2,
    progress: Callable[[str], None] = lambda _: None,
) -> dict[str, Any]:
    """The experiment on ``n_draws`` drawn demonstrators, on a local Dask cluster.

    Returns
    -------
    dict
        ``scenario``, ``seed``, ``family`` (:data:`FAMILY`), ``records`` (one per
        successful draw: ``draw`` and ``cells``), ``failures`` (``draw`` and ``error``)
        and ``summary`` (:func:`summarise`), in draw order whatever the workers.
    """
    if n_workers < 1:
        raise InputError.at(None, "--workers", n_workers, "at least 1 worker")
    draws = draw_demonstrators(n_draws, seed)
    source = str(scenario.source) if scenario.source else None
    outcomes = _on_dask(draws, dict(scenario.raw), source, n_workers, progress)
    records = [o for o in outcomes if "cells" in o]
    failures = [o for o in outcomes if "cells" not in o]
    if not records:
        raise DrakeImitError(f"every draw failed; the first: {failures[0]['error']}")
    return {
        "scenario": scenario.name,
        "seed": seed,
        "family": {name: list(bounds) for name, bounds in FAMILY.items()},
        "records": records,
        "failures": failures,
        "summary": summarise(records),
    }


def _on_dask(
    draws: Sequence[Draw],
    data: dict[str, Any],
    source: str | None,
    n_workers: int,
    progress: Callable[[str], None],
) -> list[dict[str, Any]]:
    """Each draw's :func:`run_draw` on a local cluster of ``n_workers`` (one thread each);
    a draw that fails is a record ``{"draw", "error"}``."""
    import logging

    from distributed import Client, LocalCluster, as_completed

    from drake_imit.util.progress import bar

    with (
        LocalCluster(
            n_workers=n_workers,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            silence_logs=logging.CRITICAL,
        ) as cluster,
        Client(cluster) as client,
        bar(len(draws), "robustness draws", unit="draw") as advance,
    ):
        futures = {client.submit(run_draw, data, source, d, pure=False): d for d in draws}
        outcomes: dict[int, dict[str, Any]] = {}
        for future in as_completed(futures):
            draw = futures[future]
            if future.status == "finished":
                outcomes[draw.index] = future.result()
            else:
                error = future.exception()
                text = f"{type(error).__name__}: {error}".splitlines()[0]
                outcomes[draw.index] = {"draw": asdict(draw), "error": text}
            advance()
            progress(f"draw {draw.index} done ({len(outcomes)} of {len(draws)})")
    return [outcomes[d.index] for d in draws]


def robustness_command(
    scenario_path: str | Path | None, n_draws: int, out: Path, *, workers: int, seed: int
) -> int:
    """``drake-imit robustness``: run the draws, print the table, write ``robustness.json``,
    ``robustness.md`` and ``robustness.png`` into ``out`` (staged and swapped in whole)."""
    import sys

    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.robot.model_source import check_scenario_models
    from drake_imit.util import atomic_io
    from drake_imit.util.output_folder import refuse_input_inside, staged_output

    if not 0 <= seed < 2**32:
        raise InputError.at(None, "--seed", seed, "a whole number from 0 to 2**32 - 1")
    draw_demonstrators(n_draws, seed)  # checks --draws before any work
    scenario = load_scenario(scenario_path)
    inputs = [("scenario", scenario.source)]
    refuse_input_inside(out, inputs)
    check_scenario_models(scenario)
    with staged_output(out, kind="robustness results", inputs=inputs) as staging:
        report = run_robustness(scenario, n_draws, seed=seed, n_workers=workers)
        table = robustness_markdown(report["summary"], n_draws, len(report["failures"]))
        atomic_io.write_json(staging / "robustness.json", report)
        atomic_io.write_text(staging / "robustness.md", table)
        atomic_io.write_bytes(
            staging / "robustness.png", robustness_plot(report["summary"], report["records"])
        )
    print(table)
    for failure in report["failures"]:
        print(
            f"drake-imit: warning: draw {failure['draw']['index']} failed: {failure['error']}",
            file=sys.stderr,
        )
    print(f"wrote robustness.json, robustness.md, robustness.png into {out}/")
    return 1 if report["failures"] else 0
