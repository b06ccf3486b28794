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
