"""The typed loader (drake_imit.util.schema): types, ranges, lengths, units, unknown keys."""

from __future__ import annotations

import dataclasses
import math
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import pytest

from drake_imit.io import scenario
from drake_imit.util.errors import InputError
from drake_imit.util.schema import (
    Choices,
    Computed,
    Derived,
    Invalid,
    NamedVectors,
    Real,
    Scope,
    Section,
    Sections,
    Spec,
    Text,
    Vector,
    Whole,
    load_table,
)

SOURCE = Path("example.toml")


def _short_enough(leg: Leg, scope: Scope) -> None:
    if leg.length_m > scope.root["limit_m"]:
        raise Invalid(leg.length_m, f"at most {scope.root['limit_m']:g} m", "length_m")


@dataclass(frozen=True)
class Leg:
    length_m: Annotated[float, Real(low=0.0, high=2.0, low_open=True)]
    knee: Annotated[float, Real(low=-90.0, high=90.0, unit="deg", default=0.0)]


@dataclass(frozen=True)
class Robot:
    name: Annotated[str, Text()]
    limit_m: Annotated[float, Real(low=0.0, high=5.0, default=1.0)]
    legs: Annotated[tuple[Leg, ...], Sections(count=2, expected="two [[legs]]", each=_short_enough)]
    home: Annotated[tuple[float, float, float], Vector(n=3, low=-1.0, high=1.0, unit="deg")]
    steps: Annotated[int, Whole(low=1, high=10, default=3)]
    gait: Annotated[tuple[str, ...], Choices(options=("walk", "trot"), default=["walk"])]
    arm: Annotated[Leg, Section(default={}, defaults={"length_m": 0.5})]
    top_speed: Annotated[
        float | None,
        Real(
            low=Derived(lambda scope: scope.here["limit_m"]),
            low_open=True,
            word="auto",
            default="auto",
        ),
    ]
    poses: Annotated[
        tuple[tuple[str, tuple[float, float]], ...],
        NamedVectors(
            vector=Vector(n=2, low=0.0, high=1.0), defaults={"rest": [0.0, 0.0]}, default={}
        ),
    ]
    n_legs: Annotated[int, Computed(compute=lambda scope: len(scope.here["legs"]))]
    source: Path | None = None


GOOD = {
    "name": "spot",
    "legs": [{"length_m": 0.3}, {"length_m": 0.4, "knee_deg": 30.0}],
    "home_deg": [0.0, 0.5, -1.0],
}


def load(**changes: object) -> Robot:
    data = {**GOOD, **changes}
    return load_table(Robot, {k: v for k, v in data.items() if v is not None}, source=SOURCE)


def message(**changes: object) -> str:
    with pytest.raises(InputError) as info:
        load(**changes)
    return str(info.value)


def test_a_valid_table_loads_with_defaults_units_and_computed_fields() -> None:
    robot = load()
    assert robot.name == "spot" and robot.steps == 3 and robot.gait == ("walk",)
    assert robot.legs[1].knee == math.radians(30.0)  # knee_deg in the file, radians loaded
    assert robot.home == tuple(math.radians(v) for v in (0.0, 0.5, -1.0))
    assert robot.arm == Leg(length_m=0.5, knee=0.0)  # the table's own default for one field
    assert robot.top_speed is None  # the word "auto"
    assert robot.poses == (("rest", (0.0, 0.0)),)
    assert robot.n_legs == 2


@pytest.mark.parametrize(
    ("changes", "expected"),
    [
        ({"name": ""}, "name = '': expected a non-empty string"),
        ({"steps": 2.5}, "steps = 2.5: expected a whole number"),
        ({"steps": True}, "steps = True: expected a whole number"),
        ({"steps": 11}, "steps = 11: expected a whole number from 1 to 10"),
        ({"limit_m": "x"}, "limit_m = 'x': expected a number"),
        ({"limit_m": math.inf}, "limit_m = inf: expected a finite number"),
        ({"limit_m": 6}, "limit_m = 6.0: expected a number in [0, 5]"),
        ({"home_deg": [0.0, 0.0]}, "home_deg = [0.0, 0.0]: expected a list of 3 numbers"),
        (
            {"home_deg": [0.0, 0.0, math.nan]},
            "home_deg = [0.0, 0.0, nan]: expected a list of 3 finite numbers",
        ),
        (
            {"home_deg": [0.0, 0.0, 2.0]},
            "home_deg = [0.0, 0.0, 2.0]: expected a list of 3 numbers in [-1, 1]",
        ),
        ({"gait": []}, "gait = []: expected a non-empty list"),
        ({"gait": ["run"]}, "gait = ['run']: expected a list of 'walk', 'trot'"),
        (
            {"gait": ["walk", "walk"]},
            "gait = ['walk', 'walk']: expected a list without repeats",
        ),
        ({"legs": [{}]}, "legs = 1: expected two [[legs]]"),
        ({"legs": [{"length_m": 0.5}, 3]}, "legs[1] = 3: expected a table"),
        ({"legs": [{"length_m": 0.0}, {}]}, "legs[0].length_m = 0.0: expected a number in (0, 2]"),
        ({"legs": [{"length_m": 0.5}, {}]}, "legs[1].length_m is missing"),
        (
            {"legs": [{"length_m": 1.5}, {"length_m": 0.5}]},
            "legs[0].length_m = 1.5: expected at most 1 m",
        ),
        ({"arm": []}, "arm = []: expected a table"),
        ({"arm": {"knee": 1.0}}, "arm.knee = 1.0: expected no such key (typo?) in this table"),
        ({"top_speed": 1.0}, "top_speed = 1.0: expected a number in (1, inf]"),
        (
            {"poses": {"up": [0.0, 3.0]}},
            "poses.up = [0.0, 3.0]: expected a list of 2 numbers in [0, 1]",
        ),
        ({"home_deg": None}, "home_deg is missing"),
        (
            {"home": [0.0, 0.0, 0.0]},
            "home = [0.0, 0.0, 0.0]: expected no such key (typo?) in this table",
        ),
        ({"a\nb": 1}, '"a\\nb" = 1: expected no such key (typo?) in this table'),
    ],
)
def test_each_kind_of_bad_value_is_one_line_naming_file_field_and_value(
    changes: dict, expected: str
) -> None:
    assert message(**changes) == f"{SOURCE}: {expected}"


def test_fields_are_checked_in_order_and_unknown_keys_last() -> None:
    # the first bad field in the dataclass's order is reported, whatever the file's order
    assert message(steps=0, name="").startswith("example.toml: name = ''")
    assert message(zz=1, steps=0).startswith("example.toml: steps = 0")
    assert message(zz=1, yy=2).startswith("example.toml: yy = 2")  # unknown keys: sorted


def test_a_derived_bound_reads_the_field_loaded_before_it() -> None:
    assert load(limit_m=0.5, top_speed=0.75).top_speed == 0.75
    assert "expected a number in (0.5, inf]" in message(limit_m=0.5, top_speed=0.5)


SCHEMAS = [
    scenario.Scenario,
    scenario.BodySpec,
    scenario.Dot,
    scenario.Table,
    scenario.Sensors,
    scenario.DemonstrationSettings,
    scenario.Ramp,
    scenario.SolverSettings,
]


@pytest.mark.parametrize("schema", SCHEMAS, ids=lambda s: s.__name__)
def test_every_scenario_field_states_its_spec(schema: type) -> None:
    """Every field is read by the typed loader; only the file's path and table are not."""
    hints = typing.get_type_hints(schema, include_extras=True, globalns=vars(scenario))
    unread = {
        f.name
        for f in dataclasses.fields(schema)
        if not any(isinstance(m, Spec) for m in getattr(hints[f.name], "__metadata__", ()))
    }
    assert unread == ({"source", "raw"} if schema is scenario.Scenario else set())


def test_the_scenario_loader_keeps_the_units_of_the_file() -> None:
    from drake_imit.io.scenario_files import load_scenario

    loaded = load_scenario()
    raw = loaded.raw
    assert loaded.sensors.joint_noise == math.radians(raw["sensors"]["joint_noise_deg"])
    assert loaded.robot.rest_posture == tuple(
        math.radians(v) for v in raw["robot"]["rest_posture_deg"]
    )
    # sigma_min defaults to the sensors' noise
    assert loaded.ramp.position_sigma_min_m == raw["ramp"].get(
        "position_sigma_min_m", loaded.sensors.vision_noise_m
    )
    assert [c.id for c in loaded.conditions][:2] == [
        "left-ipsilateral-dots",
        "left-contralateral-dots",
    ]
