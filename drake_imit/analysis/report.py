"""The report stage: ``results.json``, Table I and Table II, written atomically.

``results.json`` follows the contract of ``docs/design.md``; the tables put the
computed numbers beside the paper's (Table I) or its stated outcome (Table II,
whose numbers did not survive the paper's text extraction).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drake_imit.encoding.weights import PAPER_TABLE_I, TABLE_I_ROWS, mean_weights
from drake_imit.io.results import CandidateResult, ConditionResult, Results
from drake_imit.outcomes import CPU_STAGES, process_cpu_s
from drake_imit.reproduction.candidates import mirror_arm
from drake_imit.reproduction.gesture_check import MADE_TOLERANCE_M
from drake_imit.util import atomic_io

PAPER_TABLE_II_CONDITION = "right-contralateral"
"""Table II of the paper: a right-arm contralateral demonstration."""


def table1_markdown(results: Results) -> str:
    """Table I: mean weights with and without dots, beside the paper's values."""
    with_dots = mean_weights(results.conditions, True)
    without = mean_weights(results.conditions, False)
    lines = [
        "# Table I: weights of the cost function",
        "",
        f"Scenario `{results.scenario}`, seed {results.seed}: the mean over the "
        "demonstrated conditions of each weight w (eq. 3), from the HMM spreads.",
        "",
        "| variable | paper (dots) | ours, dots | ours, no dots |",
        "|---|---|---|---|",
    ]
    for kind, names in TABLE_I_ROWS:
        for i, name in enumerate(names):
            paper = PAPER_TABLE_I[kind][i]
            ours = f"{with_dots[kind][i]:.2f}" if with_dots else "-"
            ours_no = f"{without[kind][i]:.2f}" if without else "-"
            lines.append(f"| {name} | {paper:.2f} | {ours} | {ours_no} |")
    return "\n".join(lines) + "\n"


def table2_rows(results: Results) -> list[dict[str, Any]]:
    """One row per condition, preference and candidate: J_tot, goal costs, chosen or not."""
    rows = []
    for condition in results.conditions:
        for name, pref in condition.preferences.items():
            chosen = pref.chosen
            for cand in pref.candidates:
                rows.append(
                    {
                        "condition": condition.id,
                        "preference": name,
                        "arm": cand.arm,
                        "gesture": cand.gesture,
                        "J_tot": cand.J_tot,
                        **{f"G{i + 1}": g for i, g in enumerate(cand.goal_costs)},
                        "baseline_J_tot": cand.baseline["J_tot"],
                        "chosen": cand.arm == chosen["arm"],
                    }
                )
    return rows


def table2_csv(results: Results) -> str:
    """Table II for every condition, as CSV."""
    rows = table2_rows(results)
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(rows[0]) if rows else ["condition"])
    writer.writeheader()
    for row in rows:
        writer.writerow({k: (f"{v:.6f}" if isinstance(v, float) else v) for k, v in row.items()})
    return buffer.getvalue()


def program_against_baseline(results: Results) -> dict[str, Any]:
    """How the program's exact J_tot compares with the baseline's, over every candidate.

    Returns a dict with ``candidates`` (count), ``mean_ratio`` (mean program /
    baseline J_tot), ``mean_ratio_mirror`` and ``mean_ratio_other`` (the same over
    the candidates whose arm imitates in mirror fashion (``candidates.mirror_arm``)
    and over the others; ``None`` without any), ``at_most_baseline``
    (candidates whose program is no worse), ``baseline_feasible`` (candidates
    whose baseline satisfies the program's constraints) and ``at_most_feasible_baseline``
    (those of them whose program is no worse) and ``program_feasible`` (candidates
    whose program answer met every constraint).
    """
    ratios, mirror, better, feasible, better_feasible, solved = [], [], 0, 0, 0, 0
    for condition in results.conditions:
        for pref in condition.preferences.values():
            for cand in pref.candidates:
                baseline = cand.baseline
                ratios.append(cand.J_tot / max(baseline["J_tot"], 1e-12))
                mirror.append(cand.arm == mirror_arm(condition.demonstrated_arm))
                no_worse = cand.J_tot <= baseline["J_tot"]
                better += no_worse
                solved += bool(cand.program["success"])
                if baseline.get("feasible", False):
                    feasible += 1
                    better_feasible += no_worse
    ratios_a, mirror_a = np.asarray(ratios), np.asarray(mirror, dtype=bool)

    def mean(values: np.ndarray) -> float | None:
        return float(np.mean(values)) if len(values) else None

    return {
        "candidates": len(ratios),
        "mean_ratio": mean(ratios_a),
        "mean_ratio_mirror": mean(ratios_a[mirror_a]),
        "mean_ratio_other": mean(ratios_a[~mirror_a]),
        "at_most_baseline": int(better),
        "baseline_feasible": int(feasible),
        "at_most_feasible_baseline": int(better_feasible),
        "program_feasible": int(solved),
    }


def _ratio_text(value: float | None) -> str:
    return "-" if value is None else f"{value:.3f}"


def _cost_in_words(ratio: float | None) -> str:
    """A J_tot ratio (program / baseline) as "18% less" / "5% more" / "the same"."""
    if ratio is None:
        return "-"
    change = round(100.0 * (1.0 - ratio))
    if change == 0:
        return "about the same"
    return f"{abs(change)}% {'less' if change > 0 else 'more'}"


def _sentence(text: str) -> str:
    """``text`` with a capital first letter and a full stop."""
    return text[:1].upper() + text[1:] + "."


def program_against_baseline_text(results: Results) -> str:
    """One sentence (no final stop): :func:`program_against_baseline` in words."""
    c = program_against_baseline(results)
    if not c["candidates"]:
        return "program against baseline: no candidates"
    return (
        f"the program's reproductions meet every constraint on {c['program_feasible']} of"
        f" {c['candidates']} candidates, the baseline's on {c['baseline_feasible']}; they"
        f" cost {_cost_in_words(c['mean_ratio'])} than the"
        f" baseline's on average (J_tot ratio {_ratio_text(c['mean_ratio'])}; mirror arm"
        f" {_cost_in_words(c['mean_ratio_mirror'])}, other arm"
        f" {_cost_in_words(c['mean_ratio_other'])}); they cost no more than the baseline's on"
        f" {c['at_most_baseline']} of {c['candidates']} candidates, "
        + (
            f"and on {c['at_most_feasible_baseline']} of the {c['baseline_feasible']} whose"
            " baseline meets the program's constraints"
            if c["baseline_feasible"]
            else "and no baseline meets the program's constraints"
        )
    )


def _candidate_label(cand: CandidateResult) -> str:
    return f"{cand.arm} arm, {cand.gesture}"


def table2_markdown(results: Results) -> str:
    """Table II: J_tot of each candidate per setting, dots and no dots; chosen in bold."""
    names = list(results.conditions[0].preferences) if results.conditions else []
    lines = [
        "# Table II: J_tot of the candidate reproductions",
        "",
        "J_tot (eq. 4) of each robot candidate; the chosen one (lowest J_tot) in bold.",
        "The paper's Table II is the right-arm contralateral demonstration; its outcome:",
        "no preference -> mirror imitation (left arm, contralateral) with and without dots;",
        "goal-directed -> the closest hand (right arm, ipsilateral) with dots, mirror without.",
        "",
    ]
    by_prefix: dict[str, list[ConditionResult]] = {}
    for condition in results.conditions:
        prefix = condition.id.rsplit("-", 1)[0]
        by_prefix.setdefault(prefix, []).append(condition)
    ordered = sorted(by_prefix, key=lambda p: (p != PAPER_TABLE_II_CONDITION, p))
    for prefix in ordered:
        header = "| candidate | " + " | ".join(
            f"{n} ({'dots' if c.dots else 'no dots'})" for c in by_prefix[prefix] for n in names
        )
        lines += [f"## Demonstration: {prefix}", "", header + " |"]
        lines.append("|---" * (1 + len(names) * len(by_prefix[prefix])) + "|")
        first = by_prefix[prefix][0].preferences[names[0]].candidates
        for index, cand in enumerate(first):
            cells = []
            for condition in by_prefix[prefix]:
                for n in names:
                    pref = condition.preferences[n]
                    this = pref.candidates[index]
                    text = f"{this.J_tot:.3f}"
                    cells.append(f"**{text}**" if this.arm == pref.chosen["arm"] else text)
            lines.append(f"| {_candidate_label(cand)} | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "## The program against the baseline",
        "",
        "Exact J_tot of the program's reproduction over the baseline's (pseudo-inverse IK",
        "and gamma), every candidate of every condition and setting. The baseline ignores",
        "the table and the torso; the program may not, so where the baseline breaks those",
        "constraints a feasible motion can cost more.",
        "",
        _sentence(program_against_baseline_text(results)),
        "",
        *gesture_markdown(results),
    ]
    return "\n".join(lines)


def gesture_markdown(results: Results) -> list[str]:
    """What each chosen reproduction does at its end (``gesture_check``), as Markdown lines."""
    lines = [
        "## What the robot does",
        "",
        "Where each chosen reproduction ends: its distance to its target (the dot, or the",
        "place pointed at without dots), the closest the arm can come to it (Drake IK), and",
        f"whether it makes its gesture (ends within {MADE_CM:g} cm of that best reach). A",
        "gesture not made is an outcome of eq. 4, not a failure: the last column gives the",
        "chosen motion's J_tot and, after the slash, the J_tot of the closest motion that",
        "ends at the best reach (the higher cost that eq. 4 avoids).",
        "",
        "| demonstration | setting | chosen | to target [cm] | best reach [cm]"
        " | to other dot [cm] | gesture made | J_tot / ending there |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for condition in results.conditions:
        for name, pref in condition.preferences.items():
            chosen = pref.chosen_candidate
            g = chosen.gesture_check
            other = g["final_to_other_dot_m"]
            lines.append(
                f"| {condition.id} | {name} | {_candidate_label(chosen)} |"
                f" {100 * g['final_to_target_m']:.1f} | {100 * g['best_reach_m']:.1f} |"
                f" {'-' if other is None else f'{100 * other:.1f}'} |"
                f" {'yes' if g['made'] else 'no'} | {_two_costs(chosen)} |"
            )
    return [*lines, ""]


def _two_costs(chosen: CandidateResult) -> str:
    """A chosen candidate's J_tot and that of its closest motion ending at its best reach
    (``gesture_check``), for a gesture not made; ``-`` for one made."""
    g = chosen.gesture_check
    if g["made"]:
        return "-"
    other = g["closest_reach_J_tot"]
    return f"{chosen.J_tot:.3g} / {'none found' if other is None else f'{other:.3g}'}"


def gesture_summary(results: Results) -> str | None:
    """One line about the gestures eq. 4 does not make (``results.json``'s
    ``gesture_notes``), or None when every chosen reproduction makes its gesture."""
    notes = results.gesture_notes
    if not notes:
        return None
    chosen = sum(len(c.preferences) for c in results.conditions)
    return (
        f"gestures: {len(notes)} of {chosen} chosen reproductions stop short of their gesture,"
        " where eq. 4 costs less (both costs in table2.md, 'What the robot does')"
    )


def summary_text(results: Results) -> str:
    """The short summary the command prints: hand choices and timings."""
    lines = [f"scenario {results.scenario} (seed {results.seed})", ""]
    names = list(results.conditions[0].preferences) if results.conditions else []
    width = max((len(c.id) for c in results.conditions), default=10)
    lines.append(f"{'demonstration':<{width}}  " + "  ".join(f"{n:<28}" for n in names))
    for condition in results.conditions:
        cells = []
        for n in names:
            pref = condition.preferences[n]
            chosen = pref.chosen
            j = min(c.J_tot for c in pref.candidates)
            cells.append(f"{chosen['arm']:>5} {chosen['gesture']:<13} J={j:.3f}")
        lines.append(f"{condition.id:<{width}}  " + "  ".join(f"{c:<28}" for c in cells))
    timings = results.timings_s
    cpu = CPU_STAGES if "reproduction" in timings else set()
    stages = ", ".join(
        f"{k} {v:.2f}" + (" cpu" if k in cpu else "")
        for k, v in timings.items()
        if k not in ("total", "cpu_total")
    )
    lines += ["", f"Program against baseline: {program_against_baseline_text(results)}."]
    if (gestures := gesture_summary(results)) is not None:
        lines += ["", gestures[:1].upper() + gestures[1:] + "."]
    cpu_total = timings.get("cpu_total")
    spent = f"{timings['total']:.2f} s wall" + (
        f", {cpu_total:.2f} s cpu" if cpu_total is not None else ""
    )
    lines += ["", f"time {spent}; stages in s, wall unless marked cpu: {stages}"]
    return "\n".join(lines)


def write_tables(results: Results, out: Path) -> list[Path]:
    """Write ``results.json``, ``table1.md``, ``table2.md`` and ``table2.csv`` atomically.

    ``results.json`` is written last, so its presence means the set is complete.
    """
    out = Path(out)
    written = [
        atomic_io.write_text(out / "table1.md", table1_markdown(results)),
        atomic_io.write_text(out / "table2.md", table2_markdown(results)),
        atomic_io.write_text(out / "table2.csv", table2_csv(results)),
    ]
    written.append(atomic_io.write_json(out / "results.json", results.to_dict()))
    return written


MADE_CM = 100 * MADE_TOLERANCE_M
"""The gesture check's tolerance, cm (for table2.md)."""


def write_reproductions(experiment: Any, out: Path) -> list[Path]:
    """Every candidate's trajectory under every setting, as the CSV of ``trajectory`` at
    the ``trajectory_file`` that ``results.json`` names, and beside it as the
    ``JointTrajectory``-shaped JSON (both arms) at its ``joint_trajectory_file``: the
    samples the simulation check runs (``trajectory.exported_trajectory``)."""
    from drake_imit.reproduction.trajectory import (
        exported_trajectory,
        write_joint_trajectory,
        write_trajectory,
    )
    from drake_imit.robot.description import describe_body

    spec = experiment.scenario.robot
    robot = describe_body(spec)
    written = []
    for outcome in experiment.conditions:
        entry = experiment.results.condition(outcome.encoded.condition.id)
        for name, pref in outcome.preferences.items():
            for result, row in zip(
                pref.candidates, entry.preferences[name].candidates, strict=True
            ):
                path = Path(out) / row.trajectory_file
                path.parent.mkdir(parents=True, exist_ok=True)
                arm = result.candidate.arm
                written.append(write_trajectory(path, robot.arm(arm), *result.trajectory))
                exported = exported_trajectory(spec, arm, *result.trajectory)
                written.append(
                    write_joint_trajectory(Path(out) / row.joint_trajectory_file, exported)
                )
    return written


def write_outputs(experiment: Any, out: Path) -> list[Path]:
    """Write every output of an experiment into ``out``; ``results.json`` last.

    Figures and the replay go first; the stage timings of this report are
    added to ``results.timings_s`` before ``results.json`` is written, so a
    complete ``results.json`` always describes a complete output folder.
    The replay (``replay.html``) plays the chosen reproduction of every
    condition under every preference setting, in that order, each beside the
    demonstrator performing the condition's generalised demonstration.
    """
    import time

    from drake_imit.analysis import figures, replay

    out = Path(out)
    results = experiment.results
    timings = results.timings_s
    cpu_begin, begin = process_cpu_s(), time.perf_counter()
    written = figures.write_figures(experiment, out / "figures")
    timings["figures"] = time.perf_counter() - begin
    begin = time.perf_counter()
    clips = []  # the chosen reproduction of every condition and setting, with the demonstration
    for outcome in experiment.conditions:
        encoded = outcome.encoded
        for name, pref in outcome.preferences.items():
            best = pref.candidates[pref.chosen]
            clips.append(
                replay.ReplayClip(
                    condition=encoded.condition.id,
                    setting=name,
                    robot_arm=best.candidate.arm,
                    robot_gesture=best.candidate.gesture,
                    time_s=outcome.reference.time_s,
                    robot_angles=best.joint_angles,
                    demonstrator_arm=encoded.condition.arm,
                    demonstrator_time_s=encoded.time_s,
                    demonstrator_angles=encoded.joint_angles,
                    dots=encoded.condition.dots,
                )
            )
    scenario = experiment.scenario
    set_up = (scenario.robot, scenario.demonstrator, scenario.scene)
    path = replay.write_replay(*set_up, clips, out / "replay.html", name=scenario.name)
    written.append(path)
    timings["replay"] = time.perf_counter() - begin
    written += write_reproductions(experiment, out)
    timings["total"] += timings["figures"] + timings["replay"]
    if "cpu_total" in timings:
        timings["cpu_total"] += process_cpu_s() - cpu_begin
    return written + write_tables(results, out)


OUTPUT_GUIDE = (
    (
        "table2.md",
        "Table II: J_tot of every candidate, the hand chosen (look here first)",
    ),
    ("table1.md", "Table I: the weights w beside the paper's"),
    ("table2.csv", "Table II as CSV"),
    ("figures/", "Fig. 4-6 analogues, the tables as pictures, the preference maps (PNG)"),
    (
        "reproductions/",
        "every candidate's joint trajectory, 10 ms rows (CSV, and ROS JointTrajectory JSON)",
    ),
    (
        "replay.html",
        "3D replay: the chosen reproductions and the demonstrator (a browser)",
    ),
    ("results.json", "everything above as numbers, for scripts and notebooks"),
)
"""What each output of ``drake-imit experiment`` is, in the order to read them."""


def outputs_text(written: Sequence[Path], out: Path) -> str:
    """The list of what an experiment wrote into ``out`` and where to look first.

    Parameters
    ----------
    written : sequence of Path
        The files :func:`write_outputs` returned.
    out : Path
        The output folder.
    """
    out = Path(out)
    names = {
        str(Path(p).relative_to(out)) if Path(p).is_relative_to(out) else str(p) for p in written
    }
    lines = [f"wrote {len(names)} files into {out}/:"]
    width = max(len(name) for name, _ in OUTPUT_GUIDE)
    listed = set()
    for name, what in OUTPUT_GUIDE:
        if name.endswith("/"):
            inside = sorted(n for n in names if n.startswith(name))
            if inside:
                lines.append(f"  {name:<{width}}  {what}: {len(inside)} files")
                listed.update(inside)
        elif name in names:
            lines.append(f"  {name:<{width}}  {what}")
            listed.add(name)
    lines += [f"  {name}" for name in sorted(names - listed)]
    first = [
        f"{out}/{n}"
        for n in ("table2.md", "figures/fig45_hand_paths.png", "replay.html")
        if n in names
    ]
    if first:
        lines.append("look first at " + ", then ".join(first))
    return "\n".join(lines)
