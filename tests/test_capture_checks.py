"""Capture files a careless or hostile user might import (issue 37), each in the ledger.

Each case was imported at ``ac711b5`` with exit 0 and a wrong set (labels that collide,
a labelling slip, a BVH whose channels or frames disagree with its hierarchy), crashed,
blew up, or was refused only later by the loader, naming the set instead of the capture
file. Each is now exit 2 with one line naming the capture file.
"""

from __future__ import annotations

import numpy as np
import pytest
from mocap_files import label_of, labels_toml, marker_motion, write_c3d
from reliability import LEDGER, bounded, classify_exit
from test_mocap_c3d import PICKED, RATE_HZ, cli_import, truth  # noqa: F401 (a fixture)

from drake_imit.capture import mocap_bvh
from drake_imit.cli import main
from drake_imit.util.errors import InputError

pytest.importorskip("ezc3d")


def _import(kind: str, folder, file, entries, capsys) -> str:
    """``import c3d`` of one file: exit 2 with one line naming it; the line."""
    (folder / "labels.toml").write_text(labels_toml(entries))
    with bounded(120):
        status = main(cli_import(folder, [file]))
    err = capsys.readouterr().err.strip()
    outcome = classify_exit(status, err)
    LEDGER.attack(kind, outcome)
    assert outcome == "rejected" and len(err.splitlines()) == 1 and str(file) in err, err
    assert not (folder / "out").exists()
    return err


def _one(tmp_path, truth, *, names=None, edit=None, rate=RATE_HZ, dots=None):  # noqa: F811
    scenario, demos = truth
    demo = demos[PICKED[0]]
    _t, markers = marker_motion(scenario, demo, RATE_HZ)
    if edit is not None:
        markers = edit(markers)
    file = write_c3d(tmp_path / "trial.c3d", markers, rate, names=names)
    entry = label_of("trial", demo)
    if dots is not None:
        entry["dots"] = dots
    return file, [entry]


def test_two_points_with_one_label_are_refused(tmp_path, truth, capsys) -> None:  # noqa: F811
    file, entries = _one(tmp_path, truth, names={"R_FINGERTIP": "L_FINGERTIP"})
    err = _import("C3D duplicate label", tmp_path, file, entries, capsys)
    assert "'L_FINGERTIP' labels 2 points" in err


def test_two_markers_mapped_to_one_label_are_refused(tmp_path, truth, capsys) -> None:  # noqa: F811
    file, entries = _one(tmp_path, truth)
    labels = labels_toml(entries) + '[markers]\nL_FINGERTIP = "R_FINGERTIP"\n'
    (tmp_path / "labels.toml").write_text(labels)
    with bounded(120):
        status = main(cli_import(tmp_path, [file]))
    err = capsys.readouterr().err.strip()
    LEDGER.attack("labels map: two markers to one label", classify_exit(status, err))
    assert status == 2 and "both mapped to the label 'R_FINGERTIP'" in err, err


SLIPS = {
    "lateral <-> medial epicondyle": (("L_ELBOW_LAT", "L_ELBOW_MED"), "marker L_ELBOW_"),
    "radial <-> ulnar styloid": (("L_WRIST_RAD", "L_WRIST_ULN"), "marker L_WRIST_"),
    "lateral epicondyle <-> radial styloid": (("L_ELBOW_LAT", "L_WRIST_RAD"), "forearm_m"),
}
"""Labelling slips: (the two labels swapped, what the refusal names)."""


@pytest.mark.parametrize("slip", sorted(SLIPS))
def test_a_labelling_slip_is_refused_naming_the_marker_and_its_misfit(
    tmp_path,
    truth,  # noqa: F811
    capsys,
    slip,
) -> None:
    (a, b), needle = SLIPS[slip]
    file, entries = _one(tmp_path, truth, names={a: b, b: a})
    err = _import(f"C3D labelling slip ({slip})", tmp_path, file, entries, capsys)
    assert needle in err, err
    if "marker" in needle:  # the misfit, against the stated bound, in the trial
        assert "mm from its place on the fitted arm" in err and "(trial)" in err


def _scaled(factor: float):
    return lambda markers: {k: v * factor for k, v in markers.items()}


def _spike(markers):
    markers = dict(markers)
    markers["L_FINGERTIP"] = markers["L_FINGERTIP"].copy()
    markers["L_FINGERTIP"][30] = 1e27  # 1e30 mm
    return markers


@pytest.mark.parametrize(
    ("kind", "edit", "rate", "needle"),
    [
        ("metres declared as mm", _scaled(1e-3), RATE_HZ, "for a human arm"),
        ("spike of 1e30 mm", _spike, RATE_HZ, "at frame 30"),
        ("5 frames", lambda m: {k: v[:5] for k, v in m.items()}, RATE_HZ, "at least 10 frames"),
        ("rate 0.5 Hz", None, 0.5, "POINT:RATE = 0.5"),
    ],
)
def test_implausible_capture_files_are_refused_naming_the_file(
    tmp_path,
    truth,  # noqa: F811
    capsys,
    kind,
    edit,
    rate,
    needle,
) -> None:
    file, entries = _one(tmp_path, truth, edit=edit, rate=rate)
    err = _import(f"C3D {kind}", tmp_path, file, entries, capsys)
    assert needle in err, err


def test_dot_markers_on_a_trial_labelled_without_dots_are_refused(
    tmp_path,
    truth,  # noqa: F811
    capsys,
) -> None:
    file, entries = _one(tmp_path, truth, dots=False)
    err = _import("C3D dots on a dots = false trial", tmp_path, file, entries, capsys)
    assert "dots = false" in err and "DOT_" in err


# ---------------------------------------------------------------- BVH


def _bvh(tmp_path, hierarchy: str, channels: int, frames: int, lines: int, value: str = "0.0"):
    path = tmp_path / "s.bvh"
    row = " ".join([value] * channels)
    path.write_text(
        f"HIERARCHY\n{hierarchy}\nMOTION\nFrames: {frames}\nFrame Time: 0.01\n"
        + "\n".join([row] * lines)
        + "\n"
    )
    return path


ROOT = (
    "ROOT Hips\n{\nOFFSET 0 0 0\n"
    "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
)
ROTATIONS = "OFFSET 1 0 0\nCHANNELS 3 Zrotation Xrotation Yrotation\n"
END = "End Site\n{\nOFFSET 1 0 0\n}\n"


def _siblings(n: int) -> str:
    return ROOT + "".join(f"JOINT J{i}\n{{\n{ROTATIONS}{END}}}\n" for i in range(n)) + "}"


def _chain(n: int) -> str:
    return ROOT + "".join(f"JOINT J{i}\n{{\n{ROTATIONS}" for i in range(n)) + END + "}\n" * (n + 1)


BAD_BVH = {
    "5000 sibling joints": (lambda p: _bvh(p, _siblings(5000), 15006, 2, 2), "at most 1000 joints"),
    "50000 sibling joints": (
        lambda p: _bvh(p, _siblings(50000), 150006, 2, 2),
        "at most 1000 joints",
    ),
    "hierarchy 3000 deep": (lambda p: _bvh(p, _chain(3000), 9006, 2, 2), "at most 100 levels"),
    "CHANNELS vs motion values": (lambda p: _bvh(p, _siblings(2), 15, 2, 2), "declare 12"),
    "Frames 100, 220 lines": (lambda p: _bvh(p, _siblings(2), 12, 100, 220), "220 frame lines"),
    "NaN channels": (lambda p: _bvh(p, _siblings(2), 12, 2, 2, "nan"), "finite numbers"),
    "duplicate joint names": (
        lambda p: _bvh(p, _siblings(2).replace("J1", "J0"), 12, 2, 2),
        "unique joint names",
    ),
}
"""Each BVH attack: (write it into a folder, what its refusal says)."""


@pytest.mark.parametrize("kind", sorted(BAD_BVH))
def test_bvh_files_that_disagree_with_themselves_are_refused_at_once(tmp_path, kind: str) -> None:
    make, needle = BAD_BVH[kind]
    path = make(tmp_path)
    with bounded(10), pytest.raises(InputError) as error:
        mocap_bvh._check_text(path)
    LEDGER.attack(f"BVH {kind}", "rejected")
    assert str(path) in str(error.value) and needle in str(error.value), str(error.value)


def test_a_well_formed_bvh_passes_the_checks_with_its_channel_count(tmp_path) -> None:
    path = _bvh(tmp_path, _siblings(3), 15, 4, 4)
    mocap_bvh._check_text(path)  # no error
    head = path.read_text().partition("\nMOTION")[0]
    assert mocap_bvh._check_hierarchy(path, head) == 15


def test_a_trial_too_short_for_the_set_is_refused_naming_the_capture_file(
    tmp_path,
    truth,  # noqa: F811
    capsys,
) -> None:
    file, entries = _one(tmp_path, truth, edit=lambda m: {k: v[:12] for k, v in m.items()})
    err = _import("C3D of 12 frames (a set the loader refuses)", tmp_path, file, entries, capsys)
    # 0.06 s of a reach's slow start: refused as a trial without motion, before the loader
    assert err.startswith(f"drake-imit: error: {file}: trial[0] (trial): no motion")
    assert "drake-imit-check-" not in err


# ---------------------------------------------------------------- C3D headers and parameters


@pytest.fixture
def small_c3d(tmp_path):
    import ezc3d

    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = ["A", "B", "C"]
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    c3d["data"]["points"] = np.ones((4, 3, 20))
    c3d.write(str(tmp_path / "ok.c3d"))
    return bytearray((tmp_path / "ok.c3d").read_bytes())


def _parameters_at(blob) -> int:
    return (blob[0] - 1) * 512


def _processor(kind: int):
    def edit(blob):
        blob[_parameters_at(blob) + 3] = kind
        return blob

    return edit


def _ungrouped(blob):
    """The first parameter record after the POINT group's USED made to name group 50."""
    import re

    hits = list(re.finditer(rb"\x04(.)USED", bytes(blob), re.S))
    blob[hits[-1].start() + 1] = 50
    return blob


def _used(n: int):
    """POINT:USED (a locked int16 parameter named USED with the value 3) set to ``n``."""

    def edit(blob):
        import re
        import struct

        for hit in re.finditer(rb"USED", bytes(blob)):
            k = hit.start()
            value = k + 4 + 2 + 2  # after the name, the offset, the type and the 0 dimensions
            if blob[k - 2] in (4, 252) and struct.unpack_from("<h", blob, value)[0] == 3:
                struct.pack_into("<h", blob, value, n)
                return blob
        raise AssertionError("no POINT:USED = 3 in the file")

    return edit


@pytest.mark.parametrize(
    ("kind", "edit", "needle"),
    [
        ("POINT:USED below the labels", _used(2), "names 3 points, the file holds 2"),
        ("processor DEC on an Intel file", _processor(85), "POINT:RATE"),
        ("processor type 99", _processor(99), "processor type = 99"),
        ("a parameter naming no group", _ungrouped, "malformed C3D file"),
    ],
)
def test_c3d_headers_that_lie_are_refused_not_crashed_on(
    tmp_path, small_c3d, kind, edit, needle
) -> None:
    from drake_imit.capture.mocap_c3d import read_c3d
    from drake_imit.capture.mocap_markers import LabFrame

    path = tmp_path / "bad.c3d"
    path.write_bytes(bytes(edit(bytearray(small_c3d))))
    lab = LabFrame(up="z", yaw=0.0, origin_m=(0.0, 0.0, 0.0), unit_m=1e-3)
    with bounded(30), pytest.raises(InputError) as error:
        read_c3d(path, {"X": "C"}, lab)  # the last point's label
    LEDGER.attack(f"C3D {kind}", "rejected")
    assert str(path) in str(error.value) and needle in str(error.value), str(error.value)
