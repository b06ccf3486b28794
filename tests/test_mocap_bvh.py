"""BVH import (issue 22): round trips on skeleton files written here with bvhio."""

from __future__ import annotations

import numpy as np
import pytest
from mocap_files import (
    label_of,
    labels_toml,
    noise_free_scenario,
    rms_angle_deg,
    rms_distance_m,
    write_bvh,
)

from drake_imit.capture.mocap_import import import_recordings, read_recordings
from drake_imit.capture.mocap_trials import load_labels
from drake_imit.cli import main
from drake_imit.util.errors import InputError

RATE_HZ = 120.0
PICKED = (0, 7, 12, 19)
DOTS_TOML = "[dots]\nred = [0.0, 0.07, 0.0]\ngreen = [0.0, -0.07, 0.0]\n"


@pytest.fixture(scope="module")
def truth():
    from drake_imit.encoding.demonstrations import synthesise_demonstrations

    scenario = noise_free_scenario()
    return scenario, synthesise_demonstrations(scenario)


def import_bvh(folder, scenario, demos, picked, extra=DOTS_TOML, **writer):
    files = [write_bvh(folder / f"take{i:02d}.bvh", scenario, demos[i], RATE_HZ, **writer)
             for i in picked]  # fmt: skip
    (folder / "labels.toml").write_text(
        labels_toml([label_of(f"take{i:02d}", demos[i]) for i in picked], extra)
    )
    labels = load_labels(folder / "labels.toml")
    return files, import_recordings(read_recordings("bvh", files, labels, ["red", "green"]),
                                    labels, scenario)  # fmt: skip


@pytest.mark.parametrize("skeleton", ["cmu", "mixamo"])
def test_bvh_round_trip_recovers_angles_and_hand_paths(tmp_path, truth, skeleton) -> None:
    scenario, demos = truth
    writer = {}
    if skeleton == "mixamo":  # Mixamo's names, prefixed; the fingertip is a joint of its own
        writer = {
            "prefix": "mixamorig:",
            "names": {"LeftHandIndex1": "LeftHandIndex3", "RightHandIndex1": "RightHandIndex3"},
        }
        extra = (
            DOTS_TOML
            + "[bvh]\npreset = 'mixamo'\n[bvh.joints]\n"
            + "".join(
                f"{arm}_fingertip = '{side}HandIndex3/end'\n"
                for arm, side in (("left", "Left"), ("right", "Right"))
            )
        )
    else:
        extra = DOTS_TOML
    _, out = import_bvh(tmp_path, scenario, demos, PICKED, extra, **writer)
    for demo, i in zip(out, PICKED, strict=True):
        true = demos[i]
        a = true.arm_index
        angle = rms_angle_deg(demo.joint_angles[:, a], true.joint_angles[:, a])
        idle = rms_angle_deg(demo.joint_angles[:, 1 - a], true.joint_angles[:, 1 - a])
        hand = rms_distance_m(demo.hand_positions[:, a], true.hand_positions[:, a])
        print(
            f"{skeleton} demo {i}: angles {angle:.3f} deg, idle {idle:.3f} deg, "
            f"hand {hand * 1e3:.2f} mm"
        )
        assert angle < 2.0 and idle < 2.0 and hand < 0.005
        assert demo.condition_id == true.condition_id
        assert np.allclose(demo.dot_positions[:, 0], scenario.dots[0].position_m)


def test_bvh_round_trip_with_jittered_rotations(tmp_path, truth) -> None:
    """0.2 deg of rotation jitter per arm joint and frame (about 3 mm at the fingertip)."""
    scenario, demos = truth
    _, out = import_bvh(tmp_path, scenario, demos, PICKED, rotation_noise_deg=0.2)
    for demo, i in zip(out, PICKED, strict=True):
        true = demos[i]
        a = true.arm_index
        angle = rms_angle_deg(demo.joint_angles[:, a], true.joint_angles[:, a])
        hand = rms_distance_m(demo.hand_positions[:, a], true.hand_positions[:, a])
        print(f"jittered demo {i}: angles {angle:.3f} deg, hand {hand * 1e3:.2f} mm")
        assert angle < 2.0 and hand < 0.005


def test_a_bvh_with_unknown_joints_exits_2(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    names = {"LeftForeArm": "L_Elbow"}
    file = write_bvh(tmp_path / "take00.bvh", scenario, demos[0], RATE_HZ, names=names)
    (tmp_path / "labels.toml").write_text(labels_toml([label_of("take00", demos[0])], DOTS_TOML))
    args = ["import", "bvh", str(file), "--labels", str(tmp_path / "labels.toml"),
            "--out", str(tmp_path / "out")]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1
    assert str(file) in err and "unknown joints" in err and "LeftForeArm" in err
    # the user's own map fixes it
    own_map = DOTS_TOML + "[bvh.joints]\nleft_forearm = 'L_Elbow'\n"
    (tmp_path / "labels.toml").write_text(labels_toml([label_of("take00", demos[0])], own_map))
    assert main(args) == 0


def test_truncated_bvh_exits_2(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    file = write_bvh(tmp_path / "take00.bvh", scenario, demos[0], RATE_HZ)
    lines = file.read_text().splitlines()
    file.write_text("\n".join(lines[: len(lines) - 20]) + "\n")
    (tmp_path / "labels.toml").write_text(labels_toml([label_of("take00", demos[0])], DOTS_TOML))
    args = ["import", "bvh", str(file), "--labels", str(tmp_path / "labels.toml"),
            "--out", str(tmp_path / "out")]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert str(file) in err and "truncated BVH file" in err and "present" in err


def test_bvh_files_of_different_frame_rates_are_rejected(tmp_path, truth) -> None:
    scenario, demos = truth
    files = [write_bvh(tmp_path / "take00.bvh", scenario, demos[0], 120.0),
             write_bvh(tmp_path / "take07.bvh", scenario, demos[7], 60.0)]  # fmt: skip
    (tmp_path / "labels.toml").write_text(
        labels_toml([label_of("take00", demos[0]), label_of("take07", demos[7])], DOTS_TOML)
    )
    labels = load_labels(tmp_path / "labels.toml")
    with pytest.raises(InputError, match=r"take07.bvh: inconsistent frame rates: 60 Hz"):
        import_recordings(read_recordings("bvh", files, labels, ["red", "green"]), labels,
                          scenario)  # fmt: skip
