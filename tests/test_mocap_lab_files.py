"""Capture files as labs have them (issue 35): extra, ghost and unlabelled markers, analog
channels and events, several sessions of different subjects in one command, gaps of every
hand marker at once, and a trial in which nothing moves."""

from __future__ import annotations

import numpy as np
import pytest
from mocap_files import (
    HEAD_AND_BACK,
    LAB_TOML,
    PELVIS,
    label_of,
    labels_toml,
    marker_motion,
    noise_free_scenario,
    rms_angle_deg,
    session_markers,
    write_c3d,
)

from drake_imit.cli import main
from drake_imit.encoding.recordings import load_demonstrations

RATE_HZ = 150.0


@pytest.fixture(scope="module")
def truth():
    from drake_imit.encoding.demonstrations import synthesise_demonstrations

    scenario = noise_free_scenario()
    return scenario, synthesise_demonstrations(scenario)


def _import(folder, files, *labels) -> int:
    args = ["import", "c3d", *map(str, files)]
    for path in labels:
        args += ["--labels", str(path)]
    return main([*args, "--out", str(folder / "out")])


def test_extra_and_ghost_markers_are_ignored_and_listed_once(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    rng = np.random.default_rng(3)
    files, entries = [], []
    for i in (0, 7):
        _, markers = marker_motion(scenario, demos[i], RATE_HZ, trunk=True)
        markers["*12"] = markers["C7"] + rng.normal(0.0, 0.2, markers["C7"].shape)
        markers["Unlabeled 3"] = markers["T10"] + 0.3
        files.append(write_c3d(tmp_path / f"trial{i:02d}.c3d", markers, RATE_HZ))
        entries.append(label_of(f"trial{i:02d}", demos[i]))
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    assert _import(tmp_path, files, tmp_path / "labels.toml") == 0
    out = capsys.readouterr().out
    print(out)
    (extra,) = [line for line in out.splitlines() if "extra marker(s)" in line]
    (ghosts,) = [line for line in out.splitlines() if "ghost / unlabelled" in line]
    for name in (*PELVIS, *HEAD_AND_BACK):
        assert extra.count(name) == 1
    assert "'*12'" in ghosts and "'Unlabeled 3'" in ghosts and "C7" not in extra


def _session(scenario, demos, picked):
    motions = [marker_motion(scenario, demos[i], RATE_HZ)[1] for i in picked]
    return session_markers(motions, RATE_HZ)


def test_c3d_analogs_are_tolerated_and_its_events_cut_the_trials(tmp_path, truth) -> None:
    """A session with 4 EMG channels and Start / End events: with ``[cut] events`` the
    trials are the events' spans, to the frame; without, the speed rule cuts it the same
    way (the analogs and events are no obstacle)."""
    import shutil

    scenario, demos = truth
    picked = (0, 1, 2)
    markers, spans = _session(scenario, demos, picked)
    events = [("Start", start) for start, _ in spans] + [("End", end) for _, end in spans]
    files = [write_c3d(tmp_path / "session.c3d", markers, RATE_HZ, analogs=4, events=events)]
    entries = [label_of(f"session:{n + 1}", demos[i]) for n, i in enumerate(picked)]
    durations = {}
    for rule in ("events", "speed"):
        cut = "[cut]\nevents = true\n" if rule == "events" else ""
        (tmp_path / f"{rule}.toml").write_text(labels_toml(entries, LAB_TOML + cut))
        out = tmp_path / "out"
        assert _import(tmp_path, files, tmp_path / f"{rule}.toml") == 0
        durations[rule] = [d.duration_s for d in load_demonstrations(out)]
        shutil.rmtree(out)
    print(durations, [end - start for start, end in spans])
    for got, (start, end) in zip(durations["events"], spans, strict=True):
        # to a frame, and to the joint samples' 10 ms (the last sample falls at or before)
        assert abs(got - (end - start)) <= 1.0 / RATE_HZ + 0.01 + 1e-6
    for speed, demo_index in zip(durations["speed"], picked, strict=True):
        assert abs(speed - demos[demo_index].duration_s) < 0.2


def test_no_events_to_cut_by_is_one_line_naming_the_file(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    markers, _ = _session(scenario, demos, (0, 1))
    files = [write_c3d(tmp_path / "session.c3d", markers, RATE_HZ)]
    entries = [label_of("session:1", demos[0])]
    (tmp_path / "labels.toml").write_text(labels_toml(entries, LAB_TOML + "[cut]\nevents = true\n"))
    assert _import(tmp_path, files, tmp_path / "labels.toml") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "session:1" in err and "C3D events 'Start'" in err


def test_two_sessions_of_two_subjects_in_one_command(tmp_path, truth, capsys) -> None:
    """Subject B's shoulder joint centre is 6 cm below the acromion (A's the default 4 cm);
    each session's [subject] says so, and both import as accurately; B read with A's
    measure would misplace the shoulder by 2 cm."""
    scenario, demos = truth
    picked = {"a": (0, 12), "b": (7, 19)}
    files, labels = [], []
    for subject, ids in picked.items():
        entries = []
        for i in ids:
            _, markers = marker_motion(scenario, demos[i], RATE_HZ)
            if subject == "b":
                for side in "LR":
                    markers[f"{side}_ACROMION"] = markers[f"{side}_ACROMION"] + [0, 0, 0.02]
            files.append(write_c3d(tmp_path / f"{subject}{i:02d}.c3d", markers, RATE_HZ))
            entries.append(label_of(f"{subject}{i:02d}", demos[i]))
        extra = "[subject]\nacromion_drop_m = 0.06\n" if subject == "b" else ""
        labels.append(tmp_path / f"{subject}.toml")
        labels[-1].write_text(labels_toml(entries, LAB_TOML + extra))
    assert _import(tmp_path, files, *labels) == 0
    out = capsys.readouterr().out
    assert out.count("session ") == 2
    loaded = load_demonstrations(tmp_path / "out")
    order = [*picked["a"], *picked["b"]]
    assert [d.condition_id for d in loaded] == [demos[i].condition_id for i in order]
    for demo, i in zip(loaded, order, strict=True):
        a = demos[i].arm_index
        error = rms_angle_deg(demo.joint_angles[:, a], demos[i].joint_angles[:, a])
        print(f"demo {i}: {error:.3f} deg")
        assert error < 0.5


def test_a_file_claimed_by_two_sessions_is_one_line(tmp_path, truth, capsys) -> None:
    scenario, demos = truth
    _, markers = marker_motion(scenario, demos[0], RATE_HZ)
    files = [write_c3d(tmp_path / "trial00.c3d", markers, RATE_HZ)]
    for name in ("a", "b"):
        (tmp_path / f"{name}.toml").write_text(labels_toml([label_of("trial00", demos[0])]))
    assert _import(tmp_path, files, tmp_path / "a.toml", tmp_path / "b.toml") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "a file belongs to one session" in err


def test_hands_all_in_a_gap_warn_nothing_and_a_still_trial_is_named(
    tmp_path, truth, capsys
) -> None:
    """Both fingertips missing for 0.3 s in a session's rest (warnings are errors in the
    tests) import; a trial whose hand never moves is refused, naming it."""
    scenario, demos = truth
    markers, spans = _session(scenario, demos, (0, 1))
    t = np.arange(len(markers["L_FINGERTIP"])) / RATE_HZ
    gap = (t > spans[0][1] + 0.3) & (t < spans[0][1] + 0.6)
    for side in "LR":
        markers[f"{side}_FINGERTIP"][gap] = np.nan
    files = [write_c3d(tmp_path / "session.c3d", markers, RATE_HZ)]
    _, still = marker_motion(scenario, demos[2], RATE_HZ)
    still = {k: np.repeat(v[:1], len(v), axis=0) for k, v in still.items()}
    files.append(write_c3d(tmp_path / "still.c3d", still, RATE_HZ))
    entries = [label_of("session:1", demos[0]), label_of("session:2", demos[1])]
    entries.append(label_of("still", demos[2]))
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    assert _import(tmp_path, files, tmp_path / "labels.toml") == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "still.c3d: trial[2] (still): no motion" in err
    del entries[2]
    (tmp_path / "labels.toml").write_text(labels_toml(entries))
    assert _import(tmp_path, files[:1], tmp_path / "labels.toml") == 0


def test_a_trial_labelled_with_the_other_arm_is_refused_naming_the_file(
    tmp_path, truth, capsys
) -> None:
    """The labelled arm's hand does not move: one line naming the capture file and trial,
    asking whether the arm is right."""
    scenario, demos = truth
    _, markers = marker_motion(scenario, demos[0], RATE_HZ)
    files = [write_c3d(tmp_path / "trial00.c3d", markers, RATE_HZ)]
    entry = label_of("trial00", demos[0]) | {"arm": "right" if demos[0].arm == "left" else "left"}
    (tmp_path / "labels.toml").write_text(labels_toml([entry]))
    assert _import(tmp_path, files, tmp_path / "labels.toml") == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"drake-imit: error: {files[0]}: trial[0] (trial00): no motion")
    assert "is its arm right" in err and len(err.splitlines()) == 1
