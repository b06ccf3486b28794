"""Every example of docs/mocap.md works as written (issue 35).

The page's code blocks are run as they stand: each ``python`` block is executed;
each ``toml`` block whose first line names a file (``# captures/s01.toml: ...``)
is written there, in a scratch folder; the capture files those labels name are
written from the synthetic demonstrator (each trial's arm, gesture and dots, the
labels' marker preset and lab frame; a ``stem:k`` file as a session with Start /
End events); then each ``console`` command is run, and its first line of output
must read as the page shows it (up to the timing). The page's reference labels
file is loaded, and each of its values checked against the code's defaults.
"""

from __future__ import annotations

import math
import re
import shlex
import tomllib
from dataclasses import fields
from pathlib import Path

import pytest
from mocap_files import marker_motion, noise_free_scenario, session_markers, write_c3d

from drake_imit.capture.mocap_bvh import DEFAULT_BVH_UNIT_M
from drake_imit.capture.mocap_markers import LabFrame, resolve_names
from drake_imit.capture.mocap_trials import CutRule, Subject, load_labels
from drake_imit.cli import main

PAGE = Path(__file__).resolve().parents[1] / "docs" / "mocap.md"
RATE_HZ = 150.0


def blocks(kind: str) -> list[str]:
    """The page's fenced code blocks of one kind, in order."""
    return re.findall(rf"```{kind}\n(.*?)```", PAGE.read_text(encoding="utf-8"), re.S)


def test_the_page_has_each_kind_of_example() -> None:
    assert len(blocks("python")) >= 1 and len(blocks("console")) >= 1
    assert len([b for b in blocks("toml") if b.startswith("# captures/")]) >= 2


@pytest.mark.parametrize("index", range(len(blocks("python"))))
def test_python_example_runs(index: int) -> None:
    exec(compile(blocks("python")[index], f"docs/mocap.md python block {index}", "exec"), {})


def test_the_reference_labels_file_gives_every_key_at_its_default(tmp_path) -> None:
    (reference,) = [b for b in blocks("toml") if b.startswith("# every key")]
    (tmp_path / "labels.toml").write_text(reference)
    labels = load_labels(tmp_path / "labels.toml")  # a valid labels file as it stands
    data = tomllib.loads(reference)
    for table, defaults in (("subject", Subject()), ("cut", CutRule())):
        shown = data[table]
        assert set(shown) == {f.name for f in fields(defaults)}, table
        for key, value in shown.items():
            assert value == getattr(defaults, key), f"{table}.{key}"
    assert labels.marker_preset == data["markers"]["preset"] == "drake-imit"
    lab = labels.lab_frame(default_up="z")
    assert data["lab"]["up"] == lab.up and lab.yaw == math.radians(data["lab"]["yaw_deg"])
    assert tuple(data["lab"]["origin_m"]) == lab.origin_m
    assert data["lab"]["bvh_unit_m"] == DEFAULT_BVH_UNIT_M


def _pick(demos, arm: str, gesture: str, dots: bool):
    return next(d for d in demos if (d.arm, d.gesture, d.dots_present) == (arm, gesture, dots))


def _write_files(folder: Path, labels_path: Path, scenario, demos) -> None:
    """The capture files a labels file of the page names (module docstring)."""
    labels = load_labels(labels_path)
    names = resolve_names(labels.marker_preset, labels.marker_names, labels_path)
    frame = labels.lab_frame(default_up="z")
    lab = LabFrame(up=frame.up, yaw=frame.yaw, origin_m=frame.origin_m, unit_m=1e-3)
    stems: dict[str, list] = {}
    for label in labels.trials:
        stems.setdefault(label.stem, []).append(label)
    for stem, trials in stems.items():
        chosen = [_pick(demos, t.arm, t.gesture, t.dots) for t in trials]
        motions = [marker_motion(scenario, d, RATE_HZ, with_knuckle=True)[1] for d in chosen]
        events = ()
        if trials[0].index is None:
            markers = motions[0]
        else:
            markers, spans = session_markers(motions, RATE_HZ)
            events = [("Start", a) for a, _ in spans] + [("End", b) for _, b in spans]
        kept = {k: v for k, v in markers.items() if k.startswith("DOT_") or names.get(k)}
        file_names = {k: names.get(k, k) for k in kept}
        path = folder / labels_path.parent.name / f"{stem}.c3d"
        write_c3d(path, kept, RATE_HZ, lab=lab, names=file_names, events=events)


def test_console_examples_run_as_written(tmp_path, monkeypatch, capsys) -> None:
    from drake_imit.encoding.demonstrations import synthesise_demonstrations

    scenario = noise_free_scenario()
    demos = synthesise_demonstrations(scenario)
    monkeypatch.chdir(tmp_path)
    written = []
    for block in blocks("toml"):
        first = block.splitlines()[0]
        if first.startswith("# captures/"):
            path = tmp_path / first[2:].split(":")[0]
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(block)
            written.append(path)
    for path in written:
        _write_files(tmp_path, path, scenario, demos)
    for block in blocks("console"):
        lines = block.splitlines()
        commands = [i for i, line in enumerate(lines) if line.startswith("$ ")]
        for k, i in enumerate(commands):
            argv = shlex.split(lines[i][2:])
            assert argv[0] == "drake-imit"
            assert main(argv[1:]) == 0, capsys.readouterr().err
            got = capsys.readouterr().out.splitlines()
            shown = lines[i + 1 : commands[k + 1] if k + 1 < len(commands) else len(lines)]
            print("\n".join(got))
            if shown:  # the first line as shown, up to its timing
                assert got[0].split(" in ")[0] == shown[0].split(" in ")[0]
                sessions = [line for line in shown if line.startswith("session ")]
                assert sessions == [line for line in got if line.startswith("session ")]
    assert (tmp_path / "demos").is_dir()
    ends = [line for line in got if "end" in line and "from their dot" in line]
    assert ends and all(int(re.search(r"max (\d+) mm", line)[1]) < 15 for line in ends)
