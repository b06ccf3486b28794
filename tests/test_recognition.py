"""Recognition with the forward algorithm on the synthetic demonstrator (issue 4)."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.encoding.demonstration import Demonstration
from drake_imit.encoding.demonstrations import synthesise_demonstrations
from drake_imit.encoding.hmm import encode_variable, recognise
from drake_imit.encoding.keypoints import find_keypoints
from drake_imit.encoding.left_right_hmm import LeftRightHMM
from drake_imit.io.scenario import ARMS
from drake_imit.io.scenario_files import load_scenario, scenario_from_dict

JOINT_VARIABLES = [(a, i) for a in range(2) for i in range(4)]


def with_dots_only(seed: int):
    base = load_scenario()
    data = dict(base.raw)
    data["seed"] = seed
    data["demonstrations"] = {**data["demonstrations"], "dots": [True]}
    return scenario_from_dict(data, source=base.source)


def gesture_class(demo: Demonstration) -> str:
    return f"{demo.arm}-{demo.gesture}"


def sequences_of(demo: Demonstration, noise: float) -> dict[str, np.ndarray]:
    t = demo.joint_time_s
    return {
        f"{ARMS[a]}_{i}": find_keypoints(
            t, demo.joint_angles[:, a, i : i + 1], noise_std=noise
        ).as_sequence()
        for a, i in JOINT_VARIABLES
    }


@pytest.fixture(scope="module")
def models() -> dict[str, dict[str, LeftRightHMM]]:
    scenario = with_dots_only(7)
    noise = scenario.sensors.joint_noise
    demos = synthesise_demonstrations(scenario)
    classes: dict[str, dict[str, LeftRightHMM]] = {}
    for name in sorted({gesture_class(d) for d in demos}):
        group = [d for d in demos if gesture_class(d) == name]
        classes[name] = {
            f"{ARMS[a]}_{i}": encode_variable(
                [(d.joint_time_s, d.joint_angles[:, a, i : i + 1]) for d in group],
                kind="joint",
                noise_std=noise,
                random_state=0,
            ).model
            for a, i in JOINT_VARIABLES
        }
    return classes


def test_fresh_demonstrations_are_recognised_as_their_arm_and_gesture(models) -> None:
    fresh = []
    for seed in range(100, 105):  # 5 seeds x 4 classes x 5 demonstrations = 100
        fresh.extend(synthesise_demonstrations(with_dots_only(seed)))
    assert len(fresh) == 100
    noise = load_scenario().sensors.joint_noise
    right = sum(recognise(models, sequences_of(d, noise)) == gesture_class(d) for d in fresh)
    print(f"recognised {right}/100 fresh demonstrations")
    assert right >= 95
