"""The experiment's figures, and the report's output folder (figures, replay, results last)."""

from __future__ import annotations

import json
import os
import tomllib
from pathlib import Path

import numpy as np
import pytest

from drake_imit import figures, report
from drake_imit.experiment import Experiment, run_experiment
from drake_imit.scenario import default_scenario_path, scenario_from_dict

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


def test_table2_matrix_frames_the_lowest_jtot_of_each_setting(experiment):
    values, chosen, rows, columns, _ = figures.table2_matrix(experiment)
    assert rows == [c["id"] for c in experiment.results["conditions"]]
    names = list(experiment.conditions[0].preferences)
    assert len(columns) == 2 * len(names)
    for i, condition in enumerate(experiment.results["conditions"]):
        for k, name in enumerate(names):
            block = values[i, 2 * k : 2 * k + 2]
            candidates = condition["preferences"][name]["candidates"]
            assert sorted(block) == pytest.approx(sorted(c["J_tot"] for c in candidates))
            assert chosen[i, 2 * k : 2 * k + 2].sum() == 1
            assert block[chosen[i, 2 * k : 2 * k + 2]][0] == pytest.approx(block.min())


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
    # baseline, program and optimisation are CPU seconds summed over the workers ("reproduction" is
    # their wall time), so only the wall-time stages add up to at most the total.
    cpu = {"baseline", "program", "optimisation"}
    stages = sum(v for k, v in timings.items() if k != "total" and k not in cpu)
    assert timings["total"] >= stages - 1e-9
    assert {p.name for p in (tmp_path / "figures").iterdir()} == _expected_names(experiment)
