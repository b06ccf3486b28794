"""The demonstration folder format: exact round trips and one-line errors for bad input."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from drake_imit.encoding.demonstration import Demonstration
from drake_imit.encoding.demonstrations import synthesise_demonstrations
from drake_imit.encoding.recordings import (
    MANIFEST,
    degree_text,
    joint_columns,
    load_demonstrations,
    radians_from_degree_text,
    vision_columns,
)
from drake_imit.encoding.recordings_write import write_demonstrations
from drake_imit.io.scenario import Scenario
from drake_imit.io.scenario_files import load_scenario
from drake_imit.util.errors import InputError


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario()


@pytest.fixture(scope="module")
def synthetic(scenario: Scenario) -> tuple[Demonstration, ...]:
    return synthesise_demonstrations(scenario)


def small_demo(*, dots: bool = True, missed: bool = False, seed: int = 0) -> Demonstration:
    """A hand-made demonstration (no kinematics): 100 Hz joints, 15 Hz camera; the right arm
    swings (up to 1 rad), the left one is still, the hands drift by centimetres."""
    rng = np.random.default_rng(seed)
    joint_t = np.arange(31) / 100.0
    vision_t = np.arange(5) / 15.0
    hands = rng.normal(0.0, 0.2, size=(1, 2, 3)) + rng.normal(0.0, 0.02, size=(5, 2, 3))
    swing = np.sin(np.pi * joint_t / joint_t[-1])[:, None] * rng.uniform(0.5, 1.0, size=4)
    angles = np.repeat(rng.uniform(-2.0, 2.0, size=(1, 2, 4)), len(joint_t), axis=0)
    angles[:, 1] += swing
    dot_points = rng.normal(0.0, 0.1, size=(5, 2, 3)) if dots else np.empty((5, 0, 3))
    if missed:
        hands[1, 0] = np.nan
        if dots:
            dot_points[3, 1] = np.nan
    return Demonstration(
        arm="right",
        gesture="contralateral" if seed % 2 else None,
        dots_present=dots,
        joint_time_s=joint_t,
        joint_angles=angles,
        vision_time_s=vision_t,
        hand_positions=hands,
        dot_positions=dot_points,
        dot_names=("red", "green") if dots else (),
    )


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    demos = [small_demo(missed=True), small_demo(dots=False, seed=1)]
    return write_demonstrations(demos, tmp_path / "set")


def edit(path: Path, old: str, new: str, count: int = 1) -> None:
    text = path.read_text()
    assert old in text, f"test edit target {old!r} not in {path.name}"
    path.write_text(text.replace(old, new, count))


def load_error(folder: Path) -> str:
    with pytest.raises(InputError) as info:
        load_demonstrations(folder)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_round_trip_of_the_synthetic_set_is_bit_identical(
    synthetic: tuple[Demonstration, ...], scenario: Scenario, tmp_path: Path
) -> None:
    folder = write_demonstrations(synthetic, tmp_path / "demos", scenario=scenario)
    back = load_demonstrations(folder)
    assert len(back) == len(synthetic)
    for original, loaded in zip(synthetic, back, strict=True):
        assert loaded.same_as(original)
        assert loaded.condition_id == original.condition_id
        assert loaded.dot_positions.shape == original.dot_positions.shape
    manifest = tomllib.loads((folder / MANIFEST).read_text())
    assert manifest["rates"] == {"joints_hz": 100.0, "vision_hz": 15.0}
    assert manifest["noise"]["joint_deg"] == 1.5
    assert manifest["scenario"] == "bekkering" and manifest["seed"] == scenario.seed


def test_round_trip_keeps_missed_detections_unknown_gesture_and_no_dots(folder: Path) -> None:
    originals = [small_demo(missed=True), small_demo(dots=False, seed=1)]
    back = load_demonstrations(folder)
    for original, loaded in zip(originals, back, strict=True):
        assert loaded.same_as(original)
    assert back[0].gesture is None and back[1].gesture == "contralateral"
    assert np.isnan(back[0].hand_positions[1, 0]).all()
    assert back[1].dot_positions.shape == (5, 0, 3) and back[1].dot_names == ()
    # Missed detections are empty cells in the file.
    row = (folder / "000_vision.csv").read_text().splitlines()[2].split(",")
    assert row[1:4] == ["", "", ""]


def test_files_hold_degrees_and_the_documented_headers(folder: Path) -> None:
    lines = (folder / "000_joints.csv").read_text().splitlines()
    assert tuple(lines[0].split(",")) == joint_columns()
    assert len(joint_columns()) == 9 and joint_columns()[1] == "left_shoulder_flexion_deg"
    first = [float(v) for v in lines[1].split(",")]
    demo = small_demo(missed=True)
    assert first[0] == 0.0
    np.testing.assert_allclose(first[1:], np.degrees(demo.joint_angles[0].ravel()), rtol=1e-14)
    header = (folder / "000_vision.csv").read_text().splitlines()[0]
    assert tuple(header.split(",")) == vision_columns(("red", "green"))
    assert header.endswith("green_x_m,green_y_m,green_z_m")
    assert (folder / "001_vision.csv").read_text().splitlines()[0].endswith("right_hand_z_m")


@pytest.mark.parametrize("value", [0.0, 1e-17, -2.5, np.pi, 1.0 / 3.0, 2.0**-40, 123456.789])
def test_degree_text_converts_back_to_the_same_radians(value: float) -> None:
    text = degree_text(value)
    assert radians_from_degree_text(text) == value
    assert float(text) == pytest.approx(np.degrees(value), rel=1e-15, abs=1e-300)


def test_degree_text_is_exact_for_many_random_angles() -> None:
    values = np.random.default_rng(5).uniform(-4.0, 4.0, size=3000)
    assert all(radians_from_degree_text(degree_text(float(v))) == v for v in values)


def test_missing_file_is_named(folder: Path) -> None:
    (folder / "001_vision.csv").unlink()
    message = load_error(folder)
    assert "001_vision.csv" in message and "not found" in message


def test_missing_manifest_and_missing_folder_are_named(tmp_path: Path, folder: Path) -> None:
    assert "not found" in load_error(tmp_path / "nowhere")
    (folder / MANIFEST).unlink()
    assert MANIFEST in load_error(folder)


def test_decreasing_time_stamps_are_rejected(folder: Path) -> None:
    edit(folder / "000_joints.csv", "\n0.05,", "\n0.03,")
    message = load_error(folder)
    assert "000_joints.csv: row 7, time_s = '0.03'" in message and "decreasing" in message


def test_duplicated_time_stamps_are_rejected(folder: Path) -> None:
    edit(folder / "000_vision.csv", "\n0.13333333333333333,", "\n0.06666666666666667,")
    message = load_error(folder)
    assert "000_vision.csv: row 4, time_s" in message and "duplicated" in message


def test_wrong_column_count_is_rejected(folder: Path) -> None:
    lines = (folder / "000_joints.csv").read_text().splitlines()
    lines[5] = lines[5].rsplit(",", 1)[0]
    (folder / "000_joints.csv").write_text("\n".join(lines) + "\n")
    message = load_error(folder)
    assert "000_joints.csv: row 6 = '8 columns': expected 9 columns" in message


def test_wrong_header_column_is_named(folder: Path) -> None:
    edit(folder / "000_joints.csv", "left_elbow_flexion_deg", "left_elbow_flexion_rad")
    message = load_error(folder)
    assert "header column 5 = 'left_elbow_flexion_rad'" in message


@pytest.mark.parametrize("bad", ["nan", "", "inf", "abc"])
def test_nan_or_missing_joint_angles_are_rejected(folder: Path, bad: str) -> None:
    lines = (folder / "000_joints.csv").read_text().splitlines()
    cells = lines[3].split(",")
    cells[4] = bad
    lines[3] = ",".join(cells)
    (folder / "000_joints.csv").write_text("\n".join(lines) + "\n")
    message = load_error(folder)
    assert f"000_joints.csv: row 4, left_elbow_flexion_deg = {bad!r}" in message


def test_time_stamps_inconsistent_with_the_manifest_rate_are_rejected(folder: Path) -> None:
    edit(folder / MANIFEST, "joints_hz = 100.0", "joints_hz = 50.0")
    message = load_error(folder)
    assert "000_joints.csv: row 3, time_s step = 0.01: expected about 1/50 Hz" in message


def test_joint_samples_must_start_at_zero(folder: Path) -> None:
    text = (folder / "000_joints.csv").read_text().splitlines()
    shifted = [text[0]] + [
        f"{float(r.split(',')[0]) + 1.0!r}," + r.split(",", 1)[1] for r in text[1:]
    ]
    (folder / "000_joints.csv").write_text("\n".join(shifted) + "\n")
    assert "000_joints.csv: row 2, time_s = '1.0'" in load_error(folder)


def test_arm_name_must_be_left_or_right(folder: Path) -> None:
    edit(folder / MANIFEST, 'arm = "right"', 'arm = "middle"')
    message = load_error(folder)
    assert "manifest.toml: demonstrations[0].arm = 'middle': expected 'left' or 'right'" in message


def test_gesture_must_be_known(folder: Path) -> None:
    edit(folder / MANIFEST, 'gesture = "contralateral"', 'gesture = "crossing"')
    assert "demonstrations[1].gesture = 'crossing'" in load_error(folder)


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("format_version = 1", "format_version = 1\ncolour = 3", "colour"),
        ('arm = "right"', 'arm = "right"\narmm = "left"', "demonstrations[0].armm"),
        ("joints_hz = 100.0", "joints_hz = 100.0\ncamera_hz = 30.0", "rates.camera_hz"),
    ],
)
def test_unknown_manifest_keys_are_rejected(folder: Path, old: str, new: str, field: str) -> None:
    edit(folder / MANIFEST, old, new)
    message = load_error(folder)
    assert f"manifest.toml: {field} = " in message and "no such key" in message


@pytest.mark.parametrize(
    ("old", "new", "field", "value"),
    [
        ('joint_angles = "deg"', 'joint_angles = "rad"', "units.joint_angles", "'rad'"),
        ('positions = "m"', 'positions = "mm"', "units.positions", "'mm'"),
        ('time = "s"', 'time = "ms"', "units.time", "'ms'"),
    ],
)
def test_wrong_units_are_rejected(folder: Path, old: str, new: str, field: str, value: str) -> None:
    edit(folder / MANIFEST, old, new)
    assert f"manifest.toml: {field} = {value}: expected" in load_error(folder)


def test_partly_missing_point_is_rejected(folder: Path) -> None:
    lines = (folder / "000_vision.csv").read_text().splitlines()
    cells = lines[3].split(",")
    cells[5] = ""  # right_hand_y_m only
    lines[3] = ",".join(cells)
    (folder / "000_vision.csv").write_text("\n".join(lines) + "\n")
    assert "000_vision.csv: row 4, right_hand = " in load_error(folder)


def test_file_names_cannot_leave_the_folder(folder: Path) -> None:
    edit(folder / MANIFEST, 'joints_file = "000_joints.csv"', 'joints_file = "../000_joints.csv"')
    assert "demonstrations[0].joints_file = '../000_joints.csv'" in load_error(folder)


def test_dot_columns_follow_dots_present(folder: Path) -> None:
    # Claiming dots for a file without dot columns is a header error.
    edit(folder / MANIFEST, "dots_present = false", "dots_present = true")
    assert "001_vision.csv: header = '7 columns': expected 13 columns" in load_error(folder)


def test_writer_rejects_time_stamps_off_the_scenario_rate(
    scenario: Scenario, tmp_path: Path
) -> None:
    demo = small_demo()
    slow = Demonstration(
        **{**demo.__dict__, "joint_time_s": demo.joint_time_s * 2.0}  # 50 Hz
    )
    with pytest.raises(InputError, match=r"demonstrations\[0\]: joint_time_s\[1\] step = 0.02"):
        write_demonstrations([slow], tmp_path / "x", scenario=scenario)
    assert not (tmp_path / "x" / MANIFEST).exists()


def test_writer_replaces_an_older_set_manifest_last(tmp_path: Path) -> None:
    out = tmp_path / "set"
    write_demonstrations([small_demo(), small_demo(seed=1)], out)
    write_demonstrations([small_demo(seed=2)], out)
    back = load_demonstrations(out)
    assert len(back) == 1 and back[0].same_as(small_demo(seed=2))


def test_radians_in_the_degree_columns_are_refused_naming_the_file(
    synthetic: tuple[Demonstration, ...], tmp_path: Path
) -> None:
    """A joints file whose ``_deg`` columns hold radians (a reach's angles 57 times too small
    for the hand's travel the camera saw) is refused; the same file in degrees loads."""
    folder = write_demonstrations(synthetic[:2], tmp_path / "set")
    load_demonstrations(folder)
    path = folder / "001_joints.csv"
    header, *rows = path.read_text().splitlines()
    as_radians = [
        ",".join([cells[0], *(repr(float(np.radians(float(c)))) for c in cells[1:])])
        for cells in (row.split(",") for row in rows)
    ]
    path.write_text("\n".join([header, *as_radians]) + "\n")
    message = load_error(folder)
    assert "001_joints.csv" in message and "_deg columns" in message
    assert "angles in radians?" in message and "001_vision.csv" in message


def test_a_gesture_label_the_hand_does_not_make_is_refused(
    synthetic: tuple[Demonstration, ...], scenario: Scenario
) -> None:
    """A demonstration labelled with the other gesture (its hand ends at the other dot) is
    refused naming the field and both distances; the true labels of the synthetic sets
    (seeds 1-3 too) pass, and so does any label where the dots are too close to tell."""
    import dataclasses

    from drake_imit.checks.setup_checks import check_demonstrations

    flip = {"ipsilateral": "contralateral", "contralateral": "ipsilateral"}
    for seed in (1, 2, 3):
        demos = synthesise_demonstrations(dataclasses.replace(scenario, seed=seed))
        check_demonstrations(scenario.dots, demos, "set/manifest.toml")
    check_demonstrations(scenario.dots, synthetic, "set/manifest.toml")
    for index in (0, len(synthetic) - 1):  # a dots-present and a dots-absent demonstration
        demo = synthetic[index]
        wrong = list(synthetic)
        wrong[index] = dataclasses.replace(demo, gesture=flip[demo.gesture])
        with pytest.raises(InputError) as info:
            check_demonstrations(scenario.dots, wrong, "set/manifest.toml")
        message = str(info.value)
        assert message.startswith(
            f"set/manifest.toml: demonstrations[{index}].gesture = {flip[demo.gesture]!r}: "
            f"expected {demo.gesture!r} (the {demo.arm} hand ends "
        )
    close = load_scenario("dots_close")
    demos = synthesise_demonstrations(close)
    mislabelled = [dataclasses.replace(d, gesture=flip[d.gesture]) for d in demos]
    check_demonstrations(close.dots, mislabelled, "set/manifest.toml")


def test_a_condition_with_one_demonstration_is_refused_naming_the_set(
    synthetic: tuple[Demonstration, ...], scenario: Scenario
) -> None:
    """``check_demonstrations`` with the scenario's conditions (the CLI and the library's
    ``run_experiment`` both pass them) names the set, not the scenario, for a condition the
    encoder could not use."""
    from drake_imit.checks.setup_checks import check_demonstrations

    check_demonstrations(
        scenario.dots, synthetic, "set/manifest.toml", conditions=scenario.conditions
    )
    first = scenario.conditions[0]
    kept = [d for d in synthetic if d.condition_id != first.id]
    kept += [next(d for d in synthetic if d.condition_id == first.id)]
    with pytest.raises(InputError) as info:
        check_demonstrations(
            scenario.dots, kept, "set/manifest.toml", conditions=scenario.conditions
        )
    assert str(info.value).startswith(
        f"set/manifest.toml: demonstrations[{first.id}] = 1: expected at least 2 demonstrations"
    )


def test_a_set_recorded_with_the_dots_elsewhere_is_refused(
    synthetic: tuple[Demonstration, ...], scenario: Scenario
) -> None:
    """The default set (dots 7 cm either side) under ``dots_close`` (1 cm either side) ran as
    if recorded there, reaching for the recorded dots; now refused naming the dot and both
    places. Each scenario's own synthetic set passes (also with its dots 1 cm apart)."""
    from drake_imit.checks.setup_checks import check_demonstrations

    close = load_scenario("dots_close")
    check_demonstrations(close.dots, synthesise_demonstrations(close), "set/manifest.toml")
    with pytest.raises(InputError) as info:
        check_demonstrations(close.dots, synthetic, "set/manifest.toml")
    message = str(info.value)
    assert message.startswith("set/manifest.toml: demonstrations[0] dot ")
    assert "dots_close" not in message or "the place of" in message
    assert "recorded on another set-up?" in message


def _edit_csv(path: Path, row: int, column: int, value: str) -> None:
    lines = path.read_text().splitlines()
    cells = lines[row].split(",")
    cells[column] = value
    lines[row] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")


def test_recordings_that_cannot_be_the_labelled_motion_are_refused(
    synthetic: tuple[Demonstration, ...], tmp_path: Path
) -> None:
    """Each of these loaded and ran before: the arm label naming the arm that stays still, two
    demonstrations naming one file, a joint spiking 300 deg in 10 ms, a hand point 9 m off
    for one frame, a joints file of two samples beside 1.9 s of camera frames."""
    import shutil

    good = write_demonstrations(synthetic[:2], tmp_path / "good")
    load_demonstrations(good)

    def broken(name: str, edit) -> str:
        folder = tmp_path / name
        shutil.copytree(good, folder)
        edit(folder)
        return load_error(folder)

    def swap_arm(folder: Path) -> None:
        manifest = folder / MANIFEST
        arm = synthetic[0].arm
        other = "right" if arm == "left" else "left"
        manifest.write_text(manifest.read_text().replace(f'arm = "{arm}"', f'arm = "{other}"', 1))

    message = broken("swap", swap_arm)
    assert (
        "demonstrations[0].arm" in message and "the labelled arm is the one that moves" in message
    )

    def same_file(folder: Path) -> None:
        manifest = folder / MANIFEST
        text = manifest.read_text()
        manifest.write_text(text.replace('"001_joints.csv"', '"000_joints.csv"'))

    message = broken("dup", same_file)
    assert "demonstrations[1].joints_file = '000_joints.csv'" in message
    assert "(demonstrations[0].joints_file does)" in message

    message = broken("spike", lambda f: _edit_csv(f / "000_joints.csv", 50, 1, "300.0"))
    assert message.startswith(f"{tmp_path / 'spike' / '000_joints.csv'}: row 51, ")
    assert "(a spike?)" in message

    message = broken("outlier", lambda f: _edit_csv(f / "000_vision.csv", 10, 1, "9.0"))
    assert "000_vision.csv: row 11, left_hand_x_m = '9 m after" in message

    def two_samples(folder: Path) -> None:
        path = folder / "000_joints.csv"
        path.write_text("\n".join(path.read_text().splitlines()[:3]) + "\n")

    def hand_never_seen(folder: Path) -> None:
        path = folder / "000_vision.csv"
        header, *rows = path.read_text().splitlines()
        arm = 3 * ("left", "right").index(synthetic[0].arm)
        emptied = []
        for row in rows:
            cells = row.split(",")
            cells[1 + arm : 4 + arm] = ["", "", ""]
            emptied.append(",".join(cells))
        path.write_text("\n".join([header, *emptied]) + "\n")

    message = broken("unseen", hand_never_seen)
    assert f"000_vision.csv: {synthetic[0].arm}_hand_* columns = '0 frames with" in message

    message = broken("short", two_samples)
    assert "000_joints.csv: time_s = '0.01 s of samples'" in message
    assert "000_vision.csv covers" in message


def test_a_file_is_not_a_demonstration_folder(tmp_path: Path) -> None:
    path = tmp_path / "README.md"
    path.write_text("# not a set\n")
    assert (
        load_error(path)
        == f"{path}: not a folder (a demonstration set is a folder holding {MANIFEST})"
    )


def test_a_file_name_holding_a_nul_is_refused_not_a_crash(
    synthetic: tuple[Demonstration, ...], tmp_path: Path
) -> None:
    """Found by the fuzzer: a manifest naming the file ``"\\u0000"`` crashed the loader
    (ValueError from the file system call)."""
    folder = write_demonstrations(synthetic[:1], tmp_path / "set")
    manifest = folder / MANIFEST
    manifest.write_text(manifest.read_text().replace('"000_joints.csv"', '"\\u0000"'))
    message = load_error(folder)
    field = "demonstrations[0].joints_file = '\\x00'"
    assert message == f"{manifest}: {field}: expected a file name inside the folder"
