"""The scenario loader: the default loads; every kind of bad field is one clear line."""

from __future__ import annotations

import math
import re
from pathlib import Path

import pytest

from drake_imit.io.scenario import default_scenario_path
from drake_imit.io.scenario_files import load_scenario
from drake_imit.util.errors import InputError

DEFAULT_TEXT = default_scenario_path().read_text()


def write_variant(tmp_path: Path, old: str, new: str) -> Path:
    assert old in DEFAULT_TEXT, f"test edit target {old!r} not in bekkering.toml"
    path = tmp_path / "variant.toml"
    path.write_text(DEFAULT_TEXT.replace(old, new, 1))
    return path


def test_default_scenario_is_the_papers_setup() -> None:
    scenario = load_scenario()
    assert scenario.name == "bekkering"
    assert len(scenario.conditions) == 8
    assert {c.id for c in scenario.conditions} >= {
        "right-contralateral-dots",
        "left-ipsilateral-nodots",
    }
    assert scenario.demonstrations.per_condition == 5
    assert math.isclose(math.degrees(scenario.sensors.joint_noise), 1.5)
    assert scenario.sensors.vision_noise_m == pytest.approx(0.010)
    a1, a2, a3, a4 = scenario.preference("goal_directed")
    assert a2 == pytest.approx(2 * a1) and a3 == pytest.approx(4 * a1) and a4 == 0.0
    assert scenario.preference("no_preference") == (0.25, 0.25, 0.25, 0.25)
    assert scenario.ramp.joint_sigma_max is None  # calibrated, as the paper does


def test_bare_name_finds_the_shipped_scenario() -> None:
    assert load_scenario("bekkering") == load_scenario(None)


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        ("seed = 7", "seed = 7\nsede = 3", "sede"),
        ("seed = 7", 'seed = "seven"', "seed"),
        ("per_condition = 5", "per_condition = 1", "demonstrations.per_condition"),
        ("per_condition = 5", "per_condition = 2.5", "demonstrations.per_condition"),
        (
            "no_preference = [0.25, 0.25, 0.25, 0.25]",
            "no_preference = [0.25, 0.25, 0.25, 0.3]",
            "preferences.no_preference",
        ),
        (
            "no_preference = [0.25, 0.25, 0.25, 0.25]",
            "no_preference = [0.75, 0.5, -0.25, 0.0]",
            "preferences.no_preference",
        ),
        ("position_m = [0.0, 0.07, 0.0]", "position_m = [0.0, 2.0, 0.0]", "dots[0].position_m"),
        ("position_m = [0.0, 0.07, 0.0]", "position_m = [0.0, 0.09, 0.1]", "dots[0].position_m"),
        ("joint_noise_deg = 1.5", "joint_noise_deg = nan", "sensors.joint_noise_deg"),
        ("joint_noise_deg = 1.5", "joint_noise_deg = inf", "sensors.joint_noise_deg"),
        ("base_yaw_deg = 0.0", "base_yaw_deg = [0.0]", "robot.base_yaw_deg"),
        ('arms = ["left", "right"]', 'arms = ["left", "middle"]', "demonstrations.arms"),
        ('solvers = ["gauss_newton"', 'solvers = ["gauss_newtn"', "solver.solvers"),
        ("knots = 25", "knots = 0", "solver.knots"),
    ],
)
def test_bad_field_gives_one_line_naming_file_field_and_value(
    tmp_path: Path, old: str, new: str, field: str
) -> None:
    path = write_variant(tmp_path, old, new)
    with pytest.raises(InputError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith(str(path))
    assert re.search(re.escape(field) + r"\b", message), message


def test_missing_file_and_syntax_error_are_one_line(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="not found"):
        load_scenario(tmp_path / "nope.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("seed = [1,\n")
    with pytest.raises(InputError, match="TOML syntax error") as info:
        load_scenario(broken)
    assert "\n" not in str(info.value)


def test_non_utf8_file_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "latin1.toml"
    path.write_bytes(DEFAULT_TEXT.replace("Two dots", "Deux pôles").encode("latin-1"))
    with pytest.raises(InputError, match="not UTF-8"):
        load_scenario(path)


def test_dots_on_one_side_are_rejected(tmp_path: Path) -> None:
    path = write_variant(tmp_path, "position_m = [0.0, -0.07, 0.0]", "position_m = [0.0, 0.2, 0.0]")
    with pytest.raises(InputError, match="each side"):
        load_scenario(path)


def test_unknown_preference_name_lists_the_known_ones() -> None:
    with pytest.raises(InputError, match="no_preference, goal_directed"):
        load_scenario().preference("goal_directd")


def test_a_variant_extends_the_default_and_changes_only_what_it_says(tmp_path: Path) -> None:
    variant = tmp_path / "variant.toml"
    variant.write_text(
        f'extends = "{default_scenario_path()}"\nname = "variant"\nseed = 11\n'
        "[sensors]\njoint_noise_deg = 0.5\n"
    )
    base, loaded = load_scenario(), load_scenario(variant)
    assert loaded.seed == 11 and loaded.name == "variant"
    assert math.isclose(math.degrees(loaded.sensors.joint_noise), 0.5)
    # The rest of [sensors] and every other table come from the base.
    assert loaded.sensors.vision_rate_hz == base.sensors.vision_rate_hz
    assert loaded.dots == base.dots and loaded.robot == base.robot


def test_extends_cycle_and_missing_base_are_one_line_errors(tmp_path: Path) -> None:
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    a.write_text('extends = "b.toml"\n')
    b.write_text('extends = "a.toml"\n')
    with pytest.raises(InputError, match="cycle"):
        load_scenario(a)
    c = tmp_path / "c.toml"
    c.write_text('extends = "nowhere.toml"\n')
    with pytest.raises(InputError, match="extends"):
        load_scenario(c)


def test_tables_left_out_of_a_scenario_take_the_papers_experiment() -> None:
    """A scenario holding only what has no default (seed, robot, demonstrator, table, dots)
    is ``problems/bekkering.toml``: the sensors, demonstrations, ramp, preferences and solver
    left out took other values (50 knots and a 10 s cap against 25 and 2 s, no
    start-posture spread against the one that drives Table I)."""
    import dataclasses
    import tomllib

    from drake_imit.io.scenario import default_scenario_path
    from drake_imit.io.scenario_files import load_scenario, scenario_from_dict

    full = tomllib.loads(default_scenario_path().read_text())
    minimal = {key: full[key] for key in ("seed", "robot", "demonstrator", "table", "dots")}
    bare, paper = scenario_from_dict(minimal, source=None), load_scenario()
    for f in dataclasses.fields(paper):
        if f.name in ("source", "raw", "name", "description"):
            continue
        ours, theirs = getattr(bare, f.name), getattr(paper, f.name)
        if not dataclasses.is_dataclass(ours):
            assert ours == theirs, f.name
            continue
        for g in dataclasses.fields(ours):
            a, b = getattr(ours, g.name), getattr(theirs, g.name)
            assert a == pytest.approx(b, rel=1e-12) if isinstance(a, float) else a == b, (
                f"{f.name}.{g.name}: {a!r} against {b!r}"
            )
