"""The experiment's figures, and the report's output folder (figures, replay, results last)."""

from __future__ import annotations

import json
import os
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from layout import layout_problems

from drake_imit.analysis import (
    condition_figures,
    figures,
    hand_path_figures,
    report,
    solver_figures,
    table_figures,
)
from drake_imit.experiment import Experiment, run_experiment
from drake_imit.io.scenario import default_scenario_path
from drake_imit.io.scenario_files import scenario_from_dict

pytestmark = pytest.mark.slow  # one reduced experiment per module (~5 s)

MIN_PIXEL_STD = 0.03
"""A blank (single-colour) PNG has a grey-level standard deviation of 0; ours are far above."""


@pytest.fixture(scope="module")
def experiment() -> Experiment:
    """The right-arm contralateral demonstration, dots and no dots, without simulation."""
    data = tomllib.loads(default_scenario_path().read_text())
    data["demonstrations"]["arms"] = ["right"]
    data["demonstrations"]["gestures"] = ["contralateral"]
    data["solver"].update(knots=15, solvers=["gauss_newton"], max_time_s=2.0)
    return run_experiment(scenario_from_dict(data), simulate=False)


def _expected_names(experiment: Experiment) -> set[str]:
    ids = [c.encoded.condition.id for c in experiment.conditions]
    return {
        *(f"fig6_{i}.png" for i in ids),
        "fig45_hand_paths.png",
        "table2_heatmap.png",
        "table1_weights.png",
        *(f"preference_map_{i}.png" for i in ids if i.endswith("contralateral-dots")),
    }


def _grey_std(path: Path) -> float:
    from matplotlib.image import imread

    image = imread(path)
    return float(np.std(image[..., :3].mean(axis=-1)))


@pytest.fixture(scope="module")
def written(experiment, tmp_path_factory) -> tuple[list[Path], set[int]]:
    """The figures written once (and the pyplot figure numbers open before and after)."""
    import matplotlib.pyplot as plt

    before = set(plt.get_fignums())
    paths = figures.write_figures(experiment, tmp_path_factory.mktemp("run") / "figures")
    return paths, before ^ set(plt.get_fignums())


def test_write_figures_writes_every_figure_and_none_is_blank(experiment, written):
    paths, _ = written
    assert {p.name for p in paths} == _expected_names(experiment)
    assert {p.name for p in paths[0].parent.iterdir()} == _expected_names(experiment)
    for path in paths:
        assert _grey_std(path) > MIN_PIXEL_STD, path.name


def test_write_figures_leaves_no_pyplot_figure_open(written):
    _, opened_or_closed = written
    assert opened_or_closed == set()


def test_write_figures_regenerates_identical_files(experiment, written):
    first, _ = written
    content = {p.name: p.read_bytes() for p in first}
    for p in first:  # age the files, so a rewrite is seen whatever the clock's resolution
        os.utime(p, ns=(1_000_000_000, 1_000_000_000))
    second = figures.write_figures(experiment, first[0].parent)
    assert [p.name for p in second] == [p.name for p in first]
    for p in second:
        assert p.stat().st_mtime_ns > 1_000_000_000, p.name
        assert p.read_bytes() == content[p.name], p.name


def test_table2_matrix_is_the_papers_layout_and_frames_the_lowest_jtot(experiment):
    """Per demonstration (arm, gesture) its mirror and other candidate in two rows, the
    settings with and without dots in columns (the paper's Table II); in each cell the
    candidate's J_tot from results.json, and the chosen one of each pair framed."""
    values, chosen, rows, columns, _ = table_figures.table2_matrix(experiment)
    names = list(experiment.conditions[0].preferences)
    assert columns == [(name, dots) for name in names for dots in (True, False)]
    demonstrations = {(c.demonstrated_arm, c.gesture) for c in experiment.results.conditions}
    assert len(rows) == 2 * len(demonstrations)
    assert [role for *_, role in rows] == ["mirror", "other"] * len(demonstrations)
    for condition in experiment.results.conditions:
        pair = rows.index((condition.demonstrated_arm, condition.gesture, "mirror"))
        mirror = "left" if condition.demonstrated_arm == "right" else "right"
        for name in names:
            j = columns.index((name, condition.dots))
            by_arm = {c.arm: c.J_tot for c in condition.preferences[name].candidates}
            assert values[pair, j] == pytest.approx(by_arm[mirror])
            other = next(arm for arm in by_arm if arm != mirror)
            assert values[pair + 1, j] == pytest.approx(by_arm[other])
            block = chosen[pair : pair + 2, j]
            assert block.sum() == 1
            picked = condition.preferences[name].chosen["arm"]
            assert block[0] == (picked == mirror)


def test_write_outputs_writes_figures_and_replay_then_results_last(experiment, tmp_path):
    written = report.write_outputs(experiment, tmp_path)
    results_path = tmp_path / "results.json"
    assert written[-1] == results_path
    replay = tmp_path / "replay.html"
    assert replay in written
    page = replay.read_text()
    for outcome in experiment.conditions:  # a clip per condition and setting, with the demonstrator
        for name, pref in outcome.preferences.items():
            chosen = pref.candidates[pref.chosen].candidate
            condition = outcome.encoded.condition
            assert json.dumps(f"{condition.id} \u00b7 {name}") in page
            arms = f"robot: {chosen.arm} arm, {chosen.gesture}; demonstrator: {condition.arm} arm"
            assert json.dumps(arms) in page
    last = results_path.stat().st_mtime_ns
    assert all(p.stat().st_mtime_ns <= last for p in written)
    results = json.loads(results_path.read_text())
    timings = results["timings_s"]
    assert timings["figures"] > 0 and timings["replay"] > 0
    # the solve stages are CPU seconds summed over the workers ("reproduction" is their wall
    # time), so only the wall-time stages add up to at most the total
    from drake_imit.outcomes import CPU_STAGES

    wall = {k: v for k, v in timings.items() if k not in {"total", "cpu_total", *CPU_STAGES}}
    assert timings["total"] >= sum(wall.values()) - 1e-9
    assert timings["cpu_total"] > 0
    assert {p.name for p in (tmp_path / "figures").iterdir()} == _expected_names(experiment)


# -- layout: what a reader sees (tests/layout.py) ----------------------------------------


def test_layout_check_finds_overlaps_clipped_markers_and_covered_line_ends():
    """The checker is not vacuous: each kind of defect it looks for is reported."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(4.0, 3.0))
    ax = figure.add_subplot()
    ax.plot([0.0, 0.95], [0.0, 0.95], label="a line ending top right")
    ax.plot([1.0], [0.5], "o", ms=20, label="a dot on the edge")  # half outside the axes
    ax.set(xlim=(0.0, 1.0), ylim=(0.0, 1.0))
    ax.legend(loc="upper right")  # covers the line's end
    ax.text(0.2, 0.2, "one text")
    ax.text(0.21, 0.2, "one text too")  # on top of the first
    ax.set_title("a title far wider than this small figure can hold on its canvas")
    problems = "\n".join(layout_problems(figure))
    assert "covers the end of the line 'a line ending top right'" in problems
    assert "marker of 'a dot on the edge'" in problems
    assert "texts 'one text' and 'one text too' overlap" in problems
    assert "is outside the canvas" in problems


@pytest.mark.parametrize("index", range(2))  # a condition with dots and one without
def test_fig6_layout_is_clean(experiment, index):
    outcome = experiment.conditions[index]
    limits = condition_figures.robot_limits(experiment.scenario.robot)
    figure = condition_figures.plot_condition(outcome, experiment.scenario.dots, limits=limits)
    assert layout_problems(figure) == []


def test_fig6_shares_angle_ranges_draws_the_limits_and_plots_x_y_z_against_time(experiment):
    limits = condition_figures.robot_limits(experiment.scenario.robot)
    for outcome in experiment.conditions:
        figure = condition_figures.plot_condition(outcome, experiment.scenario.dots, limits=limits)
        axes = np.array(figure.axes).reshape(-1, 3)
        assert axes.shape == (8, 3)
        # one angle range per joint across the columns
        for row in axes[: condition_figures.JOINT_ROWS]:
            assert row[0].get_ylim() == row[1].get_ylim() == row[2].get_ylim()
        for k, name in enumerate("xyz"):
            assert axes[condition_figures.JOINT_ROWS + k, 0].get_ylabel() == f"hand {name} [m]"
        # the robot column's lines at a joint limit are at the robot's limits
        lower, upper = limits["left"]
        bounds = np.degrees(np.concatenate([lower, upper]))
        flat = [ln for ax in axes[: condition_figures.JOINT_ROWS, 2] for ln in ax.lines
                if ln.get_linestyle() == ":" and np.ptp(ln.get_ydata()) == 0]  # fmt: skip
        assert flat, outcome.encoded.condition.id  # the -1 deg abduction bound the arm reaches
        assert all(np.isclose(ln.get_ydata()[0], bounds).any() for ln in flat)
        # absent dots are rings in their own colours, not one grey for both
        top = axes[-1, 0]
        rings = [ln for ln in top.lines if ln.get_markersize() == 12]
        assert len({ln.get_color() for ln in rings}) == 2
        present = outcome.encoded.condition.dots
        assert all((ln.get_markerfacecolor() == "none") != present for ln in rings)


def test_fig6_on_a_shared_canvas_is_byte_identical_to_fig6_on_a_new_figure(experiment):
    """A canvas drawn on again (the experiment's Fig. 6 batches) leaves nothing of the
    condition before: each PNG is the one a new figure gives, in either order."""
    from drake_imit.analysis.figure_style import figure_png

    limits = condition_figures.robot_limits(experiment.scenario.robot)
    dots = experiment.scenario.dots
    outcomes = [experiment.conditions[0], experiment.conditions[-1], experiment.conditions[0]]
    new = [figure_png(condition_figures.plot_condition(o, dots, limits=limits)) for o in outcomes]
    canvas = condition_figures.ConditionCanvas()
    shared = [
        figure_png(condition_figures.plot_condition(o, dots, limits=limits, canvas=canvas))
        for o in outcomes
    ]
    assert new[0] != new[1]  # two different conditions: the comparison can fail
    assert shared == new


def test_fig6_with_its_empty_labels_placed_is_byte_identical(experiment, monkeypatch):
    """Fixing the place of the empty axis labels (``figure_style.fix_empty_labels``, which
    spares matplotlib a layout of their tick labels) changes no pixel; the labels that say
    something are still placed by matplotlib."""
    from drake_imit.analysis.figure_style import figure_png

    limits = condition_figures.robot_limits(experiment.scenario.robot)
    outcome, dots = experiment.conditions[0], experiment.scenario.dots
    figure = condition_figures.plot_condition(outcome, dots, limits=limits)
    placed = figure_png(figure)
    labelled = [a for ax in figure.axes for a in (ax.xaxis, ax.yaxis) if a.label.get_text()]
    assert labelled and all(a._autolabelpos for a in labelled)
    assert not any(
        a._autolabelpos for ax in figure.axes for a in (ax.xaxis, ax.yaxis) if a not in labelled
    )
    monkeypatch.setattr(condition_figures, "fix_empty_labels", lambda axes: None)
    assert figure_png(condition_figures.plot_condition(outcome, dots, limits=limits)) == placed


def test_fig6_time_axis_is_not_stretched_by_a_keypoint_past_the_curve(experiment):
    outcome = experiment.conditions[0]
    encoded = outcome.encoded
    variable = encoded.joints[0]
    g = variable.generalised
    late = np.array(g.keypoints.time_s, dtype=float)
    late[-1] = g.time_base_s[-1] + 1.5  # far past every curve's end
    shifted = replace(variable, generalised=replace(g, keypoints=replace(g.keypoints, time_s=late)))
    joints = (shifted, *encoded.joints[1:])
    outcome = replace(outcome, encoded=replace(encoded, joints=joints))
    figure = condition_figures.plot_condition(outcome, experiment.scenario.dots)
    t_end = max(
        [d.joint_time_s[-1] for d in encoded.demonstrations]
        + [v.generalised.time_base_s[-1] for v in encoded.joints]
        + [outcome.reference.time_s[-1]]
    )
    assert figure.axes[0].get_xlim()[1] == pytest.approx(1.02 * t_end)
    assert layout_problems(figure) == []


def test_fig6_dots_lie_inside_the_top_views(experiment):
    """No dot's disc is cut by a panel's edge (the left-ipsilateral red dot was)."""
    for outcome in experiment.conditions:
        figure = condition_figures.plot_condition(outcome, experiment.scenario.dots)
        clipped = [p for p in layout_problems(figure) if p.startswith("marker")]
        assert clipped == []


def test_fig45_layout_is_clean_and_marks_targets_gestures_and_the_demonstration(experiment):
    figure = hand_path_figures.plot_hand_paths(experiment)
    assert layout_problems(figure) == []
    panels = [ax for ax in figure.axes if ax.get_visible()]
    for ax, (outcome, name) in zip(
        panels, [(o, n) for o in experiment.conditions for n in o.preferences], strict=True
    ):
        best = outcome.preferences[name].candidates[outcome.preferences[name].chosen]
        # the chosen arm's target, a plus at it
        plus = [ln for ln in ax.lines if ln.get_marker() == "+"]
        assert len(plus) == 1
        np.testing.assert_allclose(np.ravel(plus[0].get_xydata()), best.candidate.target_m[:2])
        # the made / not-made mark says what results.json says
        mark = "gesture made" if best.gesture_check.made else "not made"
        assert any(mark in t.get_text() for t in ax.texts), ax.get_title()
        # the mirrored demonstration is drawn, and the path ends do not hide the dots
        assert any(np.allclose(ln.get_xydata(), best.candidate.hand_path[:, :2]) for ln in ax.lines)
        dots = [ln for ln in ax.lines if ln.get_marker() == "o" and ln.get_markersize() >= 12]
        ends = [ln for ln in ax.lines if ln.get_marker() == "o" and ln.get_markersize() < 12]
        assert ends and all(ln.get_markerfacecolor() == "white" for ln in ends)
        assert len(dots) == 2
        # the chosen arm at its end pose: from its shoulder to where its hand path ends
        (outline,) = [ln for ln in ax.lines if ln.get_marker() == "."]
        assert np.allclose(outline.get_xydata()[-1], best.hand_path[-1, :2], atol=1e-9)
        # titles in words, not code names
        assert "_" not in ax.get_title() and "nodots" not in ax.get_title()
    # the gesture note covers no drawn point (a path, the arm, a dot): it goes on the side
    # where none lies (the dashed crossing path ran under it at the right edge)
    renderer = figure.canvas.get_renderer()
    for ax in panels:
        (note,) = [t for t in ax.texts if "made" in t.get_text()]
        box = note.get_bbox_patch().get_window_extent(renderer)
        for line in ax.lines:
            xy = ax.transData.transform(hand_path_figures._along(line.get_xydata(), 1e-4))
            assert box.count_contains(xy) == 0, ax.get_title()


def test_table2_heatmap_layout_is_clean_and_frames_stand_out(experiment):
    from matplotlib.colors import to_rgb
    from matplotlib.patches import Rectangle

    figure = table_figures.plot_table2_heatmap(experiment)
    assert layout_problems(figure) == []
    # a log scale: the smallest and the largest J_tot are the two ends of the colour map
    values = table_figures.table2_matrix(experiment)[0]
    norm = figure.axes[0].images[0].norm
    assert norm.vmin == pytest.approx(np.nanmin(values)) and norm(np.nanmax(values)) == 1.0
    assert 0.3 < norm(np.sqrt(np.nanmin(values) * np.nanmax(values))) < 0.7
    # every number in the colour that reads on its cell
    cmap = figure.axes[0].images[0].get_cmap()
    for text in figure.axes[0].texts:
        v = float(text.get_text().split("\n")[0])
        r, g, b, _ = cmap(norm(v))
        luminance = 0.299 * r + 0.587 * g + 0.114 * b
        assert text.get_color() == ("black" if luminance > 0.5 else "white"), text.get_text()
    _, chosen, _, _, _ = table_figures.table2_matrix(experiment)
    ax = figure.axes[0]
    frames = [p for p in ax.patches if isinstance(p, Rectangle) and p.get_label() == "chosen"]
    assert len(frames) == chosen.sum()
    cmap = ax.images[0].get_cmap()
    palette = cmap(np.linspace(0.0, 1.0, 256))[:, :3]
    for frame in frames:
        assert frame.get_linewidth() >= 3.0
        # the frame's colour is far from every colour of the map (it shows on any cell)
        distance = np.min(np.linalg.norm(palette - np.array(to_rgb(frame.get_edgecolor())), axis=1))
        assert distance > 0.5
        x, y = frame.get_xy()
        j, i = round(x + 0.5), round(y + 0.5)  # the cell it frames, inside it
        assert chosen[i, j]
        assert j - 0.5 < x and x + frame.get_width() < j + 0.5


def test_table1_weights_layout_is_clean_and_the_no_dots_zeros_say_so(experiment):
    figure = table_figures.plot_table1_weights(experiment.results)
    assert layout_problems(figure) == []
    ax = figure.axes[0]
    labels = [t.get_text() for t in ax.get_xticklabels()]
    assert labels[0] == "w1,1\nshoulder\nflexion" and "dot 1 x" in labels[7]
    # without dots w3 is 0 by design: each of its six bars is labelled so
    assert sum(t.get_text() == "0: no dots" for t in ax.texts) == 6


def test_preference_map_layout_is_clean_and_rows_say_what_they_are(experiment):
    outcome = figures.preference_map_conditions(experiment)[0]
    figure = figures.plot_preference_maps(outcome)
    assert layout_problems(figure) == []
    texts = [t.get_text() for t in figure.findobj(lambda a: hasattr(a, "get_text"))]
    for name in outcome.preferences:
        assert any(t.startswith(f"reproductions optimised for\n{name} (α = ") for t in texts)
    assert not any(t.startswith("G of the") for t in texts)


def test_standalone_preference_map_layout_is_clean(experiment):
    from drake_imit.analysis.preference_plots import plot_preference_map

    pref = figures.preference_map_conditions(experiment)[0].preferences["goal_directed"]
    goal_costs = np.array([r.goal_costs for r in pref.candidates])
    labels = [f"{r.candidate.arm} arm ({r.candidate.gesture})" for r in pref.candidates]
    assert layout_problems(plot_preference_map(goal_costs, labels)) == []


def test_plot_demonstrations_layout_is_clean(experiment):
    import matplotlib.pyplot as plt

    figure = condition_figures.plot_demonstrations(experiment.conditions[0].encoded.demonstrations)
    try:
        assert layout_problems(figure) == []
    finally:
        plt.close(figure)


def _compare_rows() -> list[dict]:
    """compare_solvers.csv-like rows (strings): two solvers, one failing warm run."""
    rows = []
    for solver in ("gauss_newton", "gauss_newton, default starts, baseline's constraints"):
        for case, ratio in (("a", 0.8), ("b", 0.9)):
            for start in ("cold", "warm"):
                failed = solver == "gauss_newton" and case == "b" and start == "warm"
                rows.append({"case": case, "solver": solver, "start": start,
                             "ratio_to_baseline": str(ratio), "time_s": "0.05",
                             "success": str(not failed)})  # fmt: skip
    return rows


def test_solver_comparison_layout_is_clean_and_failures_are_crosses():
    figure = solver_figures.plot_solver_comparison(_compare_rows())
    assert layout_problems(figure) == []
    cost_ax = figure.axes[0]
    assert [t.get_text() for t in cost_ax.get_yticklabels()] == [
        "gauss_newton, default starts, baseline's constraints",  # in full, bottom row
        "gauss_newton",
    ]
    crosses = [line for line in cost_ax.get_lines() if line.get_marker() == "x"]
    discs = [line for line in cost_ax.get_lines() if line.get_marker() == "o"]
    assert sum(len(line.get_xdata()) for line in crosses) == 1  # the one failed run
    assert sum(len(line.get_xdata()) for line in discs) == 7


def _bench_rows() -> list[dict]:
    """bench.json-like rows: two solvers at three K, one warm run that did not succeed."""
    rows = []
    for solver, scale in (("gauss_newton", 0.01), ("ipopt", 0.2)):
        for start in ("cold", "warm"):
            for K in (15, 25, 50):
                failed = solver == "ipopt" and start == "warm" and K == 50
                rows.append({"solver": solver, "knots": K, "start": start,
                             "median_s": scale * (K / 15) ** 1.5, "iterations": K // 3,
                             "success": not failed})  # fmt: skip
    rows[-1]["iterations"] = None  # a solver that does not count its iterations
    return rows


def test_bench_plot_has_time_against_k_on_log_axes_and_iterations():
    figure = solver_figures.plot_bench(_bench_rows())
    assert layout_problems(figure) == []
    time_ax, iter_ax = figure.axes
    assert time_ax.get_xscale() == time_ax.get_yscale() == "log"
    assert iter_ax.get_xscale() == "log" and "iterations" in iter_ax.get_ylabel()
    hollow = [ln for ln in time_ax.lines if ln.get_markerfacecolor() == "white"]
    assert sum(len(ln.get_xdata()) for ln in hollow) == 1  # the run that did not succeed
    # one curve per (solver, start), through its medians
    curves = [ln for ln in time_ax.lines if ln.get_marker() in ("None", "", None)]
    assert len(curves) == 4
    np.testing.assert_allclose(curves[0].get_ydata(), 0.01 * (np.array([15, 25, 50]) / 15) ** 1.5)


def test_optimality_gap_plot_has_a_row_per_candidate_and_skips_runs_without_a_gap():
    rows = []
    for case, arm in (("a/goal_directed", "left"), ("a/goal_directed", "right"), ("b/x", "left")):
        for solver, gap in (("gauss_newton", 0.0), ("snopt", 0.05), ("scipy", float("nan"))):
            rows.append({"case": case, "arm": arm, "solver": solver, "start": "warm", "gap": gap})
    figure = solver_figures.plot_optimality_gaps(rows)
    assert layout_problems(figure) == []
    ax = figure.axes[0]
    assert [t.get_text() for t in ax.get_yticklabels()][-1] == "a, goal_directed: left arm"
    points = [ln for ln in ax.lines if len(ln.get_xdata()) == 1]
    assert len(points) == 6 and sorted({float(ln.get_xdata()[0]) for ln in points}) == [0.0, 5.0]
    assert "3 runs without a gap" in ax.get_title()
