"""C3D import (issue 22): round trips on files written here from the synthetic demonstrator."""

from __future__ import annotations

import numpy as np
import pytest
from mocap_files import (
    LAB_TOML,
    label_of,
    labels_toml,
    marker_motion,
    noise_free_scenario,
    rms_angle_deg,
    rms_distance_m,
    spoil,
    write_c3d,
)

from drake_imit.capture.mocap_import import import_recordings, read_recordings
from drake_imit.capture.mocap_markers import PRESETS
from drake_imit.capture.mocap_trials import load_labels
from drake_imit.cli import main
from drake_imit.encoding.recordings import load_demonstrations

RATE_HZ = 200.0
PICKED = (0, 7, 12, 19)  # one demonstration of each arm x gesture, with dots
DOTS = ["red", "green"]


@pytest.fixture(scope="module")
def truth():
    scenario = noise_free_scenario()
    from drake_imit.encoding.demonstrations import synthesise_demonstrations

    return scenario, synthesise_demonstrations(scenario)


def write_set(folder, scenario, demos, picked, *, spoilt: bool, seed: int = 0, names=None):
    rng = np.random.default_rng(seed)
    entries, files = [], []
    for i in picked:
        demo = demos[i]
        t, markers = marker_motion(scenario, demo, RATE_HZ)
        if spoilt:
            tip = f"{demo.arm[0].upper()}_FINGERTIP"
            markers = spoil(t, markers, rng, gap=(tip, 0.6, 0.3))
        if names is not None:
            markers = {k: v for k, v in markers.items() if names.get(k, k) is not None}
        files.append(write_c3d(folder / f"trial{i:02d}.c3d", markers, RATE_HZ, names=names))
        entries.append(label_of(f"trial{i:02d}", demo))
    return files, entries


def imported(folder, files, entries, scenario, extra=LAB_TOML):
    (folder / "labels.toml").write_text(labels_toml(entries, extra))
    labels = load_labels(folder / "labels.toml")
    return import_recordings(read_recordings("c3d", files, labels, DOTS), labels, scenario)


def errors(demos, truths):
    """(angles RMS deg of the moving arm, idle arm RMS deg, hand RMS m, missed frames)."""
    rows = []
    for demo, true in zip(demos, truths, strict=True):
        a = true.arm_index
        rows.append(
            (
                rms_angle_deg(demo.joint_angles[:, a], true.joint_angles[:, a]),
                rms_angle_deg(demo.joint_angles[:, 1 - a], true.joint_angles[:, 1 - a]),
                rms_distance_m(demo.hand_positions[:, a], true.hand_positions[:, a]),
                int(np.isnan(demo.hand_positions[:, a, 0]).sum()),
            )
        )
    return rows


@pytest.mark.parametrize("spoilt", [False, True], ids=["clean", "noise-dropouts-gap"])
def test_c3d_round_trip_recovers_angles_and_hand_paths(tmp_path, truth, spoilt) -> None:
    scenario, demos = truth
    files, entries = write_set(tmp_path, scenario, demos, PICKED, spoilt=spoilt)
    out = imported(tmp_path, files, entries, scenario)
    for (angle, idle, hand, missed), i in zip(
        errors(out, [demos[i] for i in PICKED]), PICKED, strict=True
    ):
        print(f"demo {i}: angles {angle:.2f} deg, idle {idle:.2f} deg, hand {hand * 1e3:.2f} mm")
        assert angle < 2.0 and idle < 2.0
        assert hand < 0.005
        # the 0.3 s fingertip gap (longer than 0.1 s) is a run of missed detections
        assert (missed >= 3) if spoilt else (missed == 0)
    assert [d.condition_id for d in out] == [demos[i].condition_id for i in PICKED]
    assert all(d.joint_time_s[1] == pytest.approx(0.01) for d in out)  # the scenario's 100 Hz
    assert all(d.vision_time_s[1] == pytest.approx(1 / 15) for d in out)


def test_c3d_dots_come_from_their_markers(tmp_path, truth) -> None:
    scenario, demos = truth
    files, entries = write_set(tmp_path, scenario, demos, PICKED[:1], spoilt=True)
    out = imported(tmp_path, files, entries, scenario)[0]
    for k, dot in enumerate(scenario.dots):
        seen = out.dot_positions[:, k]
        assert np.nanmax(np.abs(seen - dot.position_m)) < 0.01


def test_plug_in_gait_names_without_the_medial_epicondyle(tmp_path, truth) -> None:
    """Plug-in Gait's names, with a fingertip marker of the lab's own (``LIDX``) mapped."""
    scenario, demos = truth
    names = {k: v for k, v in PRESETS["plug-in-gait"].items()}
    names |= {"L_FINGERTIP": "LIDX", "R_FINGERTIP": "RIDX"}
    files, entries = write_set(tmp_path, scenario, demos, PICKED[:2], spoilt=False, names=names)
    extra = LAB_TOML + "[markers]\npreset = 'plug-in-gait'\nL_FINGERTIP = 'LIDX'\n"
    extra += "R_FINGERTIP = 'RIDX'\n"
    out = imported(tmp_path, files, entries, scenario, extra)
    for angle, idle, hand, _ in errors(out, [demos[i] for i in PICKED[:2]]):
        assert angle < 2.0 and idle < 2.0 and hand < 0.005


def test_a_file_is_cut_into_rest_motion_hold_trials(tmp_path, truth) -> None:
    scenario, demos = truth
    picked = (0, 1, 2)
    motions = [marker_motion(scenario, demos[i], RATE_HZ)[1] for i in picked]
    s = np.linspace(0, 1, int(0.8 * RATE_HZ))[:, None]
    s = s**3 * (10 - 15 * s + 6 * s**2)
    pieces = []
    for n, m in enumerate(motions):  # rest 0.5 s, the reach and hold, back to the next rest
        following = motions[min(n + 1, len(motions) - 1)]
        rest = {k: np.repeat(v[:1], int(0.5 * RATE_HZ), axis=0) for k, v in m.items()}
        back = {k: v[-1] + s * (following[k][0] - v[-1]) for k, v in m.items()}
        pieces.append({k: np.concatenate([rest[k], m[k], back[k]]) for k in m})
    markers = {k: np.concatenate([p[k] for p in pieces]) for k in pieces[0]}
    files = [write_c3d(tmp_path / "session.c3d", markers, RATE_HZ)]
    entries = [label_of(f"session:{n + 1}", demos[i]) for n, i in enumerate(picked)]
    out = imported(tmp_path, files, entries, scenario)
    assert len(out) == 3
    for demo, i in zip(out, picked, strict=True):
        true = demos[i]
        print(f"cut: {demo.duration_s:.3f} s, true {true.duration_s:.3f} s")
        assert abs(demo.duration_s - true.duration_s) < 0.2
        a = true.arm_index
        end = np.nanmean(demo.hand_positions[-3:, a], axis=0)
        assert np.linalg.norm(end - true.hand_positions[-1, a]) < 0.01  # ends in the hold

    entries.append(label_of("session:4", demos[3]))
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    labels = load_labels(tmp_path / "labels.toml")
    from drake_imit.util.errors import InputError

    with pytest.raises(InputError, match=r"session:4.*no such trial.*3 trial"):
        import_recordings(read_recordings("c3d", files, labels, DOTS), labels, scenario)


def test_a_missing_gesture_is_recognised_by_the_hmms(tmp_path, truth) -> None:
    scenario, demos = truth
    picked = (10, 11, 12, 13, 15, 16, 17, 18)  # right ipsilateral / contralateral, dots
    files, entries = write_set(tmp_path, scenario, demos, picked, spoilt=False)
    for k in (0, 4):
        del entries[k]["gesture"]
    out = imported(tmp_path, files, entries, scenario)
    assert [d.gesture for d in out] == [demos[i].gesture for i in picked]
    assert out[0].gesture == "ipsilateral" and out[4].gesture == "contralateral"


def run_cli(args, capsys) -> tuple[int, str]:
    status = main(args)
    err = capsys.readouterr().err.strip()
    return status, err


def test_import_command_writes_a_set_the_experiment_reads(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    files, entries = write_set(tmp_path, scenario, demos, PICKED, spoilt=False)
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    out = tmp_path / "set"
    status = main(["import", "c3d", *map(str, files), "--labels", str(tmp_path / "labels.toml"),
                   "--out", str(out)])  # fmt: skip
    assert status == 0
    loaded = load_demonstrations(out)
    assert [d.condition_id for d in loaded] == [demos[i].condition_id for i in PICKED]
    assert "imported 4 trials" in capsys.readouterr().out


@pytest.fixture()
def one_file(tmp_path, truth):
    scenario, demos = truth
    files, entries = write_set(tmp_path, scenario, demos, PICKED[:1], spoilt=False)
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    return tmp_path, files[0], entries


def cli_import(folder, files):
    return ["import", "c3d", *map(str, files), "--labels", str(folder / "labels.toml"),
            "--out", str(folder / "out")]  # fmt: skip


def test_truncated_c3d_exits_2_naming_the_file(one_file, capsys) -> None:
    folder, file, _ = one_file
    data = file.read_bytes()
    file.write_bytes(data[: len(data) // 2])
    status, err = run_cli(cli_import(folder, [file]), capsys)
    assert status == 2
    assert len(err.splitlines()) == 1 and str(file) in err and "truncated" in err


def test_not_a_c3d_exits_2(one_file, capsys) -> None:
    folder, file, _ = one_file
    file.write_bytes(b"HIERARCHY\n" * 100)
    status, err = run_cli(cli_import(folder, [file]), capsys)
    assert status == 2 and str(file) in err and "not a C3D file" in err


def test_missing_markers_exit_2_naming_them(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    _, markers = marker_motion(scenario, demos[0], RATE_HZ)
    del markers["L_WRIST_RAD"], markers["L_WRIST_ULN"]
    file = write_c3d(tmp_path / "trial00.c3d", markers, RATE_HZ)
    (tmp_path / "labels.toml").write_text(labels_toml([label_of("trial00", demos[0])]))
    status, err = run_cli(cli_import(tmp_path, [file]), capsys)
    assert status == 2 and len(err.splitlines()) == 1
    assert str(file) in err and "missing markers" in err and "L_WRIST_RAD" in err


def test_inconsistent_frame_rates_exit_2(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    files, entries = [], []
    for i, rate in ((0, 200.0), (7, 120.0)):
        _, markers = marker_motion(scenario, demos[i], rate)
        files.append(write_c3d(tmp_path / f"trial{i:02d}.c3d", markers, rate))
        entries.append(label_of(f"trial{i:02d}", demos[i]))
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    status, err = run_cli(cli_import(tmp_path, files), capsys)
    assert status == 2 and len(err.splitlines()) == 1
    assert str(files[1]) in err and "inconsistent frame rates" in err and "120 Hz" in err


def test_header_rate_against_point_rate_exits_2(one_file, capsys) -> None:
    folder, file, _ = one_file
    data = bytearray(file.read_bytes())
    data[20:24] = np.float32(50.0).tobytes()  # the header's rate; POINT:RATE says 200
    file.write_bytes(bytes(data))
    status, err = run_cli(cli_import(folder, [file]), capsys)
    assert status == 2 and "inconsistent frame rates" in err and "50 Hz" in err


def test_a_label_for_a_trial_that_does_not_exist_exits_2(one_file, truth, capsys) -> None:
    folder, file, entries = one_file
    entries = [*entries, label_of("trial99", truth[1][3])]
    (folder / "labels.toml").write_text(labels_toml(entries))
    status, err = run_cli(cli_import(folder, [file]), capsys)
    assert status == 2 and len(err.splitlines()) == 1
    assert "labels.toml" in err and "trial[1].trial = 'trial99'" in err and "no such trial" in err


def test_a_missing_gesture_without_models_exits_2(one_file, capsys) -> None:
    folder, file, entries = one_file
    del entries[0]["gesture"]
    (folder / "labels.toml").write_text(labels_toml(entries))
    status, err = run_cli(cli_import(folder, [file]), capsys)
    assert status == 2 and "gesture is missing" in err and "trial00" in err


def test_labels_file_errors_name_the_field(one_file, capsys) -> None:
    folder, file, entries = one_file
    (folder / "labels.toml").write_text(labels_toml(entries).replace('arm = "left"', 'arm = "up"'))
    status, err = run_cli(cli_import(folder, [file]), capsys)
    assert status == 2 and "trial[0].arm = 'up'" in err


def test_reference_set_models_recognise_an_unlabelled_trial(tmp_path, truth, capsys) -> None:
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.encoding.recordings_write import write_demonstrations
    from drake_imit.io.scenario_files import load_scenario

    scenario, demos = truth
    reference = write_demonstrations(
        synthesise_demonstrations(load_scenario()), tmp_path / "reference"
    )
    picked = (12, 17)  # right arm with dots: ipsilateral, contralateral
    files, entries = write_set(tmp_path, scenario, demos, picked, spoilt=True)
    for entry in entries:
        del entry["gesture"]
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    args = [*cli_import(tmp_path, files), "--reference", str(reference)]
    assert main(args) == 0
    assert "2 gesture(s) recognised" in capsys.readouterr().out
    loaded = load_demonstrations(tmp_path / "out")
    assert [d.gesture for d in loaded] == [demos[i].gesture for i in picked]
