"""End to end (issue 22): the experiment on an imported C3D set of the default demonstrations."""

from __future__ import annotations

import time

import numpy as np
import pytest
from mocap_files import label_of, labels_toml, marker_motion, noise_free_scenario, spoil, write_c3d

from drake_imit.cli import main
from drake_imit.encoding.recordings import load_demonstrations
from drake_imit.experiment import run_experiment
from drake_imit.io.scenario_files import load_scenario

RATE_HZ = 100.0


def choices(results: dict) -> dict[tuple[str, str], str]:
    return {
        (c["id"], name): p["chosen"]["arm"]
        for c in results["conditions"]
        for name, p in c["preferences"].items()
    }


@pytest.mark.slow
def test_experiment_on_imported_c3d_set_makes_the_same_16_hand_choices(tmp_path) -> None:
    truth_scenario = noise_free_scenario()
    from drake_imit.encoding.demonstrations import synthesise_demonstrations

    demos = synthesise_demonstrations(truth_scenario)  # the default set's reaches, noise-free
    rng = np.random.default_rng(22)
    files, entries = [], []
    for i, demo in enumerate(demos):  # captured with 2 mm marker noise and 5 % dropouts
        t, markers = marker_motion(truth_scenario, demo, RATE_HZ)
        markers = spoil(t, markers, rng)
        files.append(write_c3d(tmp_path / f"trial{i:02d}.c3d", markers, RATE_HZ))
        entries.append(label_of(f"trial{i:02d}", demo))
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    started = time.perf_counter()
    status = main(["import", "c3d", *map(str, files), "--labels", str(tmp_path / "labels.toml"),
                   "--out", str(tmp_path / "set")])  # fmt: skip
    print(f"imported {len(files)} C3D files in {time.perf_counter() - started:.1f} s")
    assert status == 0

    scenario = load_scenario()
    original = run_experiment(scenario, simulate=False).results.to_dict()
    imported = run_experiment(
        scenario, demonstrations=load_demonstrations(tmp_path / "set"), simulate=False
    ).results.to_dict()
    want, got = choices(original), choices(imported)
    print("original:", want)
    print("imported:", got)
    assert len(want) == 16
    assert got == want
