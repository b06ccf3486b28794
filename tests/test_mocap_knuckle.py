"""Plug-in Gait's knuckle marker (issue 35): the hand path is where the hand touches.

The files carry Plug-in Gait's names and its arm markers only: ``LFIN`` / ``RFIN``
on the head of the second metacarpal (45 % along the hand, 2 cm radial, 1.5 cm
off the axis), no fingertip, no medial epicondyle; thorax markers; a demonstrator
whose girdle protracts and whose trunk leans; 2 mm noise, 5 % dropouts, a 0.3 s
gap of the knuckle.
"""

from __future__ import annotations

import numpy as np
import pytest
from mocap_files import (
    LAB_TOML,
    label_of,
    labels_toml,
    marker_motion,
    moving_body_demonstrations,
    noise_free_scenario,
    rms_angle_deg,
    rms_distance_m,
    spoil,
    write_c3d,
)

from drake_imit.capture.hand_contact import DEFAULT_HAND_LENGTH_M
from drake_imit.capture.import_report import reach_end
from drake_imit.capture.mocap_import import read_recordings, session_trials
from drake_imit.capture.mocap_markers import PRESETS
from drake_imit.capture.mocap_trials import load_labels

RATE_HZ = 150.0
WITH_DOTS = (0, 1, 5, 6, 10, 11, 15, 16)  # two of each arm x gesture, dots on the table
WITHOUT_DOTS = (20, 30)
PIG = LAB_TOML + "[markers]\npreset = 'plug-in-gait'\n"


@pytest.fixture(scope="module")
def moving():
    scenario = noise_free_scenario()
    return scenario, moving_body_demonstrations(scenario)


def pig_session(folder, scenario, pairs, picked, *, seed=0):
    """Plug-in Gait files of knuckle-only arms; the labels; the trials imported."""
    rng = np.random.default_rng(seed)
    names = {k: v for k, v in PRESETS["plug-in-gait"].items() if v is not None}
    files, entries = [], []
    for i in picked:
        demo, body = pairs[i]
        t, markers = marker_motion(
            scenario, demo, RATE_HZ, body=body, trunk=True, with_knuckle=True
        )
        for name in ("L_FINGERTIP", "R_FINGERTIP", "L_ELBOW_MED", "R_ELBOW_MED"):
            del markers[name]
        markers = spoil(t, markers, rng, gap=(f"{demo.arm[0].upper()}_KNUCKLE", 0.6, 0.3))
        files.append(write_c3d(folder / f"trial{i:02d}.c3d", markers, RATE_HZ, names=names))
        entries.append(label_of(f"trial{i:02d}", demo))
    (folder / "labels.toml").write_text(labels_toml(entries, PIG))
    labels = load_labels(folder / "labels.toml")
    recordings = read_recordings("c3d", files, labels, ["red", "green"])
    return recordings, session_trials(recordings, labels, scenario)


def test_knuckle_only_reaches_with_dots_end_within_1_5_cm_of_their_dot(tmp_path, moving) -> None:
    scenario, pairs = moving
    picked = (*WITH_DOTS, *WITHOUT_DOTS)
    recordings, (demos, contacts) = pig_session(tmp_path, scenario, pairs, picked)
    assert {c.method for c in contacts.values()} == {"dot contact"}
    assert all(c.reaches == 4 for c in contacts.values())
    for demo, i in zip(demos, picked, strict=True):
        true = pairs[i][0]
        a = true.arm_index
        hand = rms_distance_m(demo.hand_positions[:, a], true.hand_positions[:, a])
        angle = rms_angle_deg(demo.joint_angles[:, a], true.joint_angles[:, a])
        end = reach_end(demo)
        shown = "-" if end is None else f"{1e3 * end[1]:.1f} mm"
        print(f"demo {i}: angles {angle:.2f} deg, hand {1e3 * hand:.1f} mm, end {shown}")
        assert angle < 1.0 and hand < 0.01
        if demo.dots_present:
            assert end is not None and end[1] < 0.015
    # the control: the knuckle marker itself ends far from the dot
    demo, recording = demos[0], recordings[0]
    knuckle_end = np.nanmean(recording.markers[f"{demo.arm[0].upper()}_KNUCKLE"][-20:], axis=0)
    assert min(np.linalg.norm(knuckle_end - np.array(d.position_m)) for d in scenario.dots) > 0.05


def test_without_reaches_with_dots_the_hand_length_line_is_the_path(tmp_path, moving) -> None:
    """No dot to calibrate on: the contact point lies ``hand_length_m`` from the wrist
    centre along the line through the knuckle (the default, 0.19 m)."""
    scenario, pairs = moving
    recordings, (demos, contacts) = pig_session(tmp_path, scenario, pairs, WITHOUT_DOTS)
    assert {c.method for c in contacts.values()} == {"hand length"}
    for demo, recording in zip(demos, recordings, strict=True):
        side = demo.arm[0].upper()
        m = recording.markers
        wrist = 0.5 * (m[f"{side}_WRIST_RAD"] + m[f"{side}_WRIST_ULN"])
        path = contacts[demo.arm].path(m, recording.time_s)
        length = np.linalg.norm(path - wrist, axis=1)
        assert np.nanmax(np.abs(length - DEFAULT_HAND_LENGTH_M)) < 1e-9


def _choices_and_ends(results: dict) -> tuple[dict, dict]:
    """Table II's hand choices {(condition, preference): arm}, and per goal-directed
    condition with dots the chosen reproduction's end distance to its target, m."""
    choices, ends = {}, {}
    for condition in results["conditions"]:
        for name, preference in condition["preferences"].items():
            arm = preference["chosen"]["arm"]
            choices[(condition["id"], name)] = arm
            if name == "goal_directed" and condition["dots"]:
                (chosen,) = [c for c in preference["candidates"] if c["arm"] == arm]
                ends[condition["id"]] = chosen["gesture_check"]["final_to_target_m"]
    return choices, ends


@pytest.mark.slow
def test_experiment_on_a_knuckle_only_session_reaches_the_dots_and_chooses_as_without_noise(
    tmp_path, moving, capsys
) -> None:
    """The 40 reaches as a Plug-in Gait session (knuckle-only, protracting girdle, leaning
    trunk), imported with 2 mm noise, 5 % dropouts and a 0.3 s knuckle gap, and without
    noise: the robot's goal-directed reproductions with dots end within 1.5 cm of their
    dot, and Table II's hand choices are those of the session without noise."""
    from drake_imit.encoding.recordings import load_demonstrations
    from drake_imit.experiment import run_experiment
    from drake_imit.io.scenario_files import load_scenario

    scenario, pairs = moving
    names = {k: v for k, v in PRESETS["plug-in-gait"].items() if v is not None}
    runs = {}
    for spoilt in (False, True):
        folder = tmp_path / ("spoilt" if spoilt else "clean")
        folder.mkdir()
        rng = np.random.default_rng(35)
        files, entries = [], []
        for i, (demo, body) in enumerate(pairs):
            t, markers = marker_motion(
                scenario, demo, RATE_HZ, body=body, trunk=True, with_knuckle=True
            )
            for name in ("L_FINGERTIP", "R_FINGERTIP", "L_ELBOW_MED", "R_ELBOW_MED"):
                del markers[name]
            if spoilt:
                gap = (f"{demo.arm[0].upper()}_KNUCKLE", 0.6, 0.3)
                markers = spoil(t, markers, rng, gap=gap)
            files.append(write_c3d(folder / f"t{i:02d}.c3d", markers, RATE_HZ, names=names))
            entries.append(label_of(f"t{i:02d}", demo))
        (folder / "labels.toml").write_text(labels_toml(entries, PIG))
        from drake_imit.cli import main

        args = ["import", "c3d", *map(str, files), "--labels", str(folder / "labels.toml")]
        assert main([*args, "--out", str(folder / "set")]) == 0
        print(capsys.readouterr().out)
        demos = load_demonstrations(folder / "set")
        result = run_experiment(load_scenario(), demonstrations=demos, simulate=False)
        runs[spoilt] = _choices_and_ends(result.results.to_dict())
    (clean, clean_ends), (noisy, noisy_ends) = runs[False], runs[True]
    print("choices:", noisy)
    print("ends (m):", noisy_ends, "without noise:", clean_ends)
    assert len(noisy) == 16 and noisy == clean
    assert len(noisy_ends) == 4 and max(noisy_ends.values()) < 0.015
