"""A demonstrator whose shoulder girdle protracts and whose trunk leans (issue 35).

The files are written from ``BodyMotion(girdle_protraction_m=0.04, trunk_lean=6 deg)``
reaches: the moving arm's shoulder slides 4 cm towards the target, the trunk leans
about the hip, and the demonstration's joint angles are relative to the moving trunk
(what joint sensors on a person measure). The importer must give those angles back,
and the hand path in W.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mocap_files import (
    MOVING_BODY,
    label_of,
    labels_toml,
    marker_motion,
    moving_body_demonstrations,
    noise_free_scenario,
    rms_angle_deg,
    rms_distance_m,
    spoil,
    write_bvh,
    write_c3d,
)

from drake_imit.capture.mocap_import import import_recordings, read_recordings
from drake_imit.capture.mocap_trials import load_labels

PICKED = (0, 7, 12, 19)  # one demonstration of each arm x gesture, with dots
C3D_RATE_HZ, BVH_RATE_HZ = 150.0, 120.0
DOTS_TOML = "[dots]\nred = [0.0, 0.07, 0.0]\ngreen = [0.0, -0.07, 0.0]\n"


@pytest.fixture(scope="module")
def moving():
    scenario = noise_free_scenario()
    return scenario, moving_body_demonstrations(scenario)


def errors(out, pairs) -> list[tuple[float, float, float]]:
    """Per trial: (moving arm's angles RMS deg, idle arm's, hand path RMS m)."""
    rows = []
    for demo, i in zip(out, PICKED, strict=True):
        true = pairs[i][0]
        a = true.arm_index
        rows.append(
            (
                rms_angle_deg(demo.joint_angles[:, a], true.joint_angles[:, a]),
                rms_angle_deg(demo.joint_angles[:, 1 - a], true.joint_angles[:, 1 - a]),
                rms_distance_m(demo.hand_positions[:, a], true.hand_positions[:, a]),
            )
        )
        print(
            f"demo {i}: angles {rows[-1][0]:.3f} deg, idle {rows[-1][1]:.3f} deg, "
            f"hand {1e3 * rows[-1][2]:.2f} mm"
        )
    return rows


def test_the_body_really_moves(moving) -> None:
    """The files' body moves as the issue asks: the girdle 3-5 cm towards the target, the
    trunk leaning, so a fixed shoulder would misread the arm."""
    assert 0.03 <= MOVING_BODY.girdle_protraction_m <= 0.05
    assert MOVING_BODY.trunk_lean >= math.radians(3.0)
    scenario, pairs = moving
    demo, body = pairs[PICKED[0]]
    _, markers = marker_motion(scenario, demo, C3D_RATE_HZ, body=body, trunk=True)
    side = demo.arm[0].upper()
    acromion = markers[f"{side}_ACROMION"]
    assert np.linalg.norm(acromion[-1] - acromion[0]) > 0.04  # slid and leant
    c7 = markers["C7"]
    assert np.linalg.norm(c7[-1] - c7[0]) > 0.03  # the trunk leans


def _imported(tmp_path, kind: str, files: list, labels_text: str, scenario) -> tuple:
    """The demonstrations ``drake-imit import`` makes of ``files`` (``kind``: c3d or bvh)
    with the labels file ``labels_text``, read back as the experiment reads them."""
    (tmp_path / "labels.toml").write_text(labels_text)
    labels = load_labels(tmp_path / "labels.toml")
    return import_recordings(
        read_recordings(kind, files, labels, ["red", "green"]), labels, scenario
    )


@pytest.mark.parametrize("spoilt", [False, True], ids=["clean", "noise-dropouts-gap"])
def test_c3d_round_trip_with_a_moving_girdle_and_trunk(tmp_path, moving, spoilt) -> None:
    """With 2 mm noise, 5 % dropouts and a 0.3 s fingertip gap: angles within 1 deg RMS
    and hand paths within 5 mm RMS (Plug-in Gait's thorax markers give the trunk)."""
    scenario, pairs = moving
    rng = np.random.default_rng(35)
    files, entries = [], []
    for i in PICKED:
        demo, body = pairs[i]
        t, markers = marker_motion(scenario, demo, C3D_RATE_HZ, body=body, trunk=True)
        if spoilt:
            markers = spoil(t, markers, rng, gap=(f"{demo.arm[0].upper()}_FINGERTIP", 0.6, 0.3))
        files.append(write_c3d(tmp_path / f"trial{i:02d}.c3d", markers, C3D_RATE_HZ))
        entries.append(label_of(f"trial{i:02d}", demo))
    out = _imported(tmp_path, "c3d", files, labels_toml(entries), scenario)
    for angle, idle, hand in errors(out, pairs):
        assert angle < 1.0 and idle < 1.0
        assert hand < 0.005


def test_without_thorax_markers_the_trunk_is_held_still_and_the_lean_shows(
    tmp_path, moving
) -> None:
    """The control: the same files without thorax markers read the lean as arm rotation
    (the idle arm, at rest on the leaning trunk, seems to move by about the lean)."""
    scenario, pairs = moving
    i = PICKED[0]
    demo, body = pairs[i]
    _, markers = marker_motion(scenario, demo, C3D_RATE_HZ, body=body, trunk=False)
    files = [write_c3d(tmp_path / f"trial{i:02d}.c3d", markers, C3D_RATE_HZ)]
    labels = labels_toml([label_of(f"trial{i:02d}", demo)])
    (out,) = _imported(tmp_path, "c3d", files, labels, scenario)
    a = demo.arm_index
    idle = rms_angle_deg(out.joint_angles[:, 1 - a], demo.joint_angles[:, 1 - a])
    assert idle > 1.0


@pytest.mark.parametrize("jitter_deg", [0.0, 0.2], ids=["exact", "jittered"])
def test_bvh_round_trip_with_a_moving_girdle_and_trunk(tmp_path, moving, jitter_deg) -> None:
    """The skeleton's trunk joint (the one both arms hang from) gives the trunk; its
    clavicle carries the girdle's shift. 0.2 deg of rotation jitter per joint and frame
    is about 3 mm at the fingertip."""
    scenario, pairs = moving
    files, entries = [], []
    for i in PICKED:
        demo, body = pairs[i]
        files.append(
            write_bvh(
                tmp_path / f"take{i:02d}.bvh",
                scenario,
                demo,
                BVH_RATE_HZ,
                body=body,
                rotation_noise_deg=jitter_deg,
                seed=i,
            )
        )
        entries.append(label_of(f"take{i:02d}", demo))
    out = _imported(tmp_path, "bvh", files, labels_toml(entries, DOTS_TOML), scenario)
    for angle, idle, hand in errors(out, pairs):
        assert angle < 1.0 and idle < 1.0
        assert hand < 0.005


@pytest.mark.parametrize("window", [5, 31])
def test_the_smoothing_is_scipys_savitzky_golay(window) -> None:
    from scipy.signal import savgol_filter

    from drake_imit.capture.mocap_trunk import savgol_quadratic

    rng = np.random.default_rng(window)
    values = np.cumsum(rng.normal(size=(200, 3)), axis=0)
    expected = savgol_filter(values, window, 2, axis=0, mode="interp")
    assert np.allclose(savgol_quadratic(values, window), expected, atol=1e-9)
