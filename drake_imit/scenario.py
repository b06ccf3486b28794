"""Scenario files: one TOML file is one complete experiment.

``load_scenario`` reads a file from ``problems/`` (or any path), checks every
field once, and returns a frozen :class:`Scenario`. Nothing downstream
re-validates. Every error is an :class:`~drake_imit.errors.InputError` whose
one-line message names the file, the field and the value, e.g.::

    bekkering.toml: dots[1].position_m = [0.0, 2.0, 0.0]: expected a point on the table ...

Units: fields named ``*_deg`` are degrees and ``*_m`` metres in the file; the
dataclasses hold radians and metres (the ``_deg`` suffix is dropped).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from drake_imit.errors import InputError
from drake_imit.input_limits import (
    MAX_CALIBRATION_SAMPLES,
    MAX_DEMONSTRATION_SAMPLES,
    MAX_KNOTS,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
)
from drake_imit.toml_input import read_toml

ARMS = ("left", "right")
GESTURES = ("ipsilateral", "contralateral")
N_GOALS = 4
MAX_SCENARIO_BYTES = 1_000_000
ALPHA_SUM_TOLERANCE = 1e-6
_PLAIN_FIELD = re.compile(r"[A-Za-z0-9_.\[\]-]+")


def display_key(key: str) -> str:
    """A key (or field path such as ``dots[1].name``) as an error message shows it.

    Plain names stay as they are; any other key is quoted, which escapes
    newlines and control characters, so a message stays one line.
    """
    return key if _PLAIN_FIELD.fullmatch(key) else json.dumps(key)


@dataclass(frozen=True)
class BodySpec:
    """A body with two 4-DOF arms welded to the world.

    Attributes
    ----------
    model : str
        URDF file name in ``models/`` or a path.
    base_position_m : tuple of 3 float
        Where the URDF root is welded in W, metres.
    base_yaw : float
        Rotation of the root about W's z axis, radians (0: facing +x).
    rest_posture : tuple of 4 float
        Start posture of both arms, anatomical joint angles, radians.
    """

    model: str
    base_position_m: tuple[float, float, float]
    base_yaw: float
    rest_posture: tuple[float, float, float, float]


@dataclass(frozen=True)
class Dot:
    """A coloured dot on the table top; ``position_m`` in W, metres, z = 0."""

    name: str
    position_m: tuple[float, float, float]


@dataclass(frozen=True)
class Table:
    """The table top (z = 0): centre (x, y) and size (x, y), metres."""

    centre_m: tuple[float, float]
    size_m: tuple[float, float]

    def contains(self, x: float, y: float) -> bool:
        """Whether the point (x, y) lies on the table top."""
        return (
            abs(x - self.centre_m[0]) <= self.size_m[0] / 2
            and abs(y - self.centre_m[1]) <= self.size_m[1] / 2
        )


@dataclass(frozen=True)
class Sensors:
    """Sensor rates and accuracy (the paper: 100 Hz at 1.5 deg, 15 Hz at 10 mm).

    ``joint_noise`` is in radians; ``missed_detection_probability`` is the chance
    that the camera misses a hand or a dot in one frame.
    """

    joint_rate_hz: float
    joint_noise: float
    vision_rate_hz: float
    vision_noise_m: float
    missed_detection_probability: float


@dataclass(frozen=True)
class DemonstrationSettings:
    """How many demonstrations, and how they vary from one to the next.

    Attributes
    ----------
    per_condition : int
        Demonstrations of each condition (the paper: 5).
    duration_s : float
        Mean duration of a reach, seconds.
    duration_spread : float
        Standard deviation of the duration, as a fraction of ``duration_s``.
    peak_time_spread : float
        Standard deviation of the time of peak velocity, fraction of the duration.
    end_point_spread_m : float
        Standard deviation of the reach's end point around the dot, metres.
    posture_spread : tuple of 4 float
        Standard deviation of each anatomical joint angle's deviation from the
        nominal reach, radians (the elbow and humeral rotation vary most).
    hold_s : float
        Time the hand rests at the end point after the reach, seconds.
    start_posture_spread : tuple of 4 float
        Standard deviation of each anatomical joint angle of the start posture
        around the rest posture, radians.
    """

    per_condition: int
    duration_s: float
    duration_spread: float
    peak_time_spread: float
    end_point_spread_m: float
    posture_spread: tuple[float, float, float, float]
    hold_s: float
    start_posture_spread: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Condition:
    """One demonstrated condition: the demonstrator's arm, gesture, dots or not."""

    arm: str
    gesture: str
    dots: bool

    @property
    def id(self) -> str:
        """The condition's id, e.g. ``"right-contralateral-dots"``."""
        return f"{self.arm}-{self.gesture}-{'dots' if self.dots else 'nodots'}"


@dataclass(frozen=True)
class Ramp:
    """Limits of the ramp f (Section III) for joint angles (rad) and positions (m).

    ``sigma_min`` is the sensor accuracy. A ``None`` ``sigma_max`` means: calibrate
    it from ``calibration_duration_s`` of random arm motion, as the paper does,
    with the hand kept "around the set-up": within the box of the rest hands and
    the dots grown by ``calibration_margin`` times the arm's reach.
    """

    joint_sigma_min: float
    joint_sigma_max: float | None
    position_sigma_min_m: float
    position_sigma_max_m: float | None
    calibration_duration_s: float
    calibration_margin: float = 0.25


@dataclass(frozen=True)
class SolverSettings:
    """Settings of the reproduction program: knots, solver order, tolerance, time cap."""

    knots: int
    solvers: tuple[str, ...]
    tolerance: float
    max_time_s: float


SOLVER_NAMES = ("gauss_newton", "snopt", "ipopt", "nlopt", "scipy")


@dataclass(frozen=True)
class Scenario:
    """One complete experiment, validated. See ``problems/bekkering.toml``."""

    name: str
    source: Path | None
    seed: int
    robot: BodySpec
    demonstrator: BodySpec
    table: Table
    dots: tuple[Dot, ...]
    sensors: Sensors
    demonstrations: DemonstrationSettings
    conditions: tuple[Condition, ...]
    ramp: Ramp
    preferences: tuple[tuple[str, tuple[float, float, float, float]], ...]
    solver: SolverSettings
    description: str = ""
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    def preference(self, name: str) -> tuple[float, float, float, float]:
        """The goal preference alpha (4,) named ``name``.

        Raises
        ------
        InputError
            If no setting of that name exists.
        """
        for key, alpha in self.preferences:
            if key == name:
                return alpha
        names = ", ".join(display_key(key) for key, _ in self.preferences)
        raise InputError.at(self.source, "preferences", name, f"one of: {names}")

    def condition(self, condition_id: str) -> Condition:
        """The condition with this id (e.g. ``"right-contralateral-dots"``)."""
        for condition in self.conditions:
            if condition.id == condition_id:
                return condition
        ids = ", ".join(c.id for c in self.conditions)
        raise InputError.at(self.source, "conditions", condition_id, f"one of: {ids}")


def default_scenario_path() -> Path:
    """The shipped default scenario, ``problems/bekkering.toml`` (also when installed)."""
    return Path(str(resources.files("drake_imit.problems").joinpath("bekkering.toml")))


def resolve_scenario_path(name: str | Path | None) -> Path:
    """A scenario path: ``None`` is the default, a bare name looks in ``problems/``."""
    if name is None:
        return default_scenario_path()
    path = Path(name)
    if not path.exists() and path.parent == Path("."):
        shipped = Path(str(resources.files("drake_imit.problems").joinpath(path.name)))
        for candidate in (shipped, shipped.with_suffix(".toml")):
            if candidate.exists():
                return candidate
    return path


_REQUIRED = object()


class _Section:
    """Typed, checked access to one table of the TOML file.

    Each getter checks type and range and records the key as known; ``done()``
    rejects keys nobody asked for (a typo must not be ignored silently).
    """

    def __init__(self, data: Any, source: Path | None, prefix: str) -> None:
        if not isinstance(data, dict):
            raise InputError.at(source, prefix or "<top>", data, "a table")
        self.data = data
        self.source = source
        self.prefix = prefix
        self.known: set[str] = set()

    def _name(self, key: str) -> str:
        key = display_key(key)
        return f"{self.prefix}.{key}" if self.prefix else key

    def error(self, key: str, value: Any, expected: str) -> InputError:
        return InputError.at(self.source, self._name(key), value, expected)

    def _get(self, key: str, default: Any) -> Any:
        self.known.add(key)
        if key in self.data:
            return self.data[key]
        if default is _REQUIRED:
            raise InputError(f"{self.source}: {self._name(key)} is missing")
        return default

    def number(
        self,
        key: str,
        default: Any = None,
        *,
        low: float = -math.inf,
        high: float = math.inf,
        low_open: bool = False,
    ) -> float:
        value = self._get(key, default)
        return self._check_number(key, value, low, high, low_open)

    def _check_number(self, key: str, value: Any, low: float, high: float, low_open: bool) -> float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise self.error(key, value, "a number")
        value = float(value)
        bracket = "(" if low_open else "["
        if not math.isfinite(value):
            raise self.error(key, value, "a finite number")
        if value < low or (low_open and value == low) or value > high:
            raise self.error(key, value, f"a number in {bracket}{low:g}, {high:g}]")
        return value

    def integer(self, key: str, default: Any = None, *, low: int, high: int) -> int:
        value = self._get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(key, value, "a whole number")
        if not low <= value <= high:
            raise self.error(key, value, f"a whole number from {low} to {high}")
        return int(value)

    def string(self, key: str, default: Any = None, *, choices: Iterable[str] = ()) -> str:
        value = self._get(key, default)
        choices = tuple(choices)
        if not isinstance(value, str) or not value.strip():
            raise self.error(key, value, "a non-empty string")
        if choices and value not in choices:
            raise self.error(key, value, "one of " + ", ".join(choices))
        return value

    def vector(
        self,
        key: str,
        n: int,
        default: Any = None,
        *,
        low: float = -math.inf,
        high: float = math.inf,
    ) -> tuple[float, ...]:
        value = self._get(key, default)
        if not isinstance(value, list | tuple) or len(value) != n:
            raise self.error(key, value, f"a list of {n} numbers")
        for item in value:
            if isinstance(item, bool) or not isinstance(item, int | float):
                raise self.error(key, value, f"a list of {n} numbers")
            if not math.isfinite(float(item)):
                raise self.error(key, value, f"a list of {n} finite numbers")
            if not low <= float(item) <= high:
                raise self.error(key, value, f"a list of {n} numbers in [{low:g}, {high:g}]")
        return tuple(float(item) for item in value)

    def choice_list(self, key: str, default: Any, choices: tuple[Any, ...]) -> tuple[Any, ...]:
        value = self._get(key, default)
        if not isinstance(value, list | tuple) or not value:
            raise self.error(key, value, "a non-empty list")
        for item in value:
            if type(item) is not type(choices[0]) or item not in choices:
                raise self.error(key, value, "a list of " + ", ".join(map(repr, choices)))
        if len(set(value)) != len(value):
            raise self.error(key, value, "a list without repeats")
        return tuple(value)

    def section(self, key: str, default: Any = None) -> _Section:
        """A sub-table; required unless a default (e.g. ``{}``) is given."""
        value = self._get(key, _REQUIRED if default is None else default)
        return _Section(value, self.source, self._name(key))

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.known)
        if unknown:
            key = unknown[0]
            raise self.error(key, self.data[key], "no such key (typo?) in this table")


MAX_EXTENDS_DEPTH = 5


def _merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: tables merge key by key; any other value (arrays too) replaces."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _resolve_extends(
    data: dict[str, Any], source: Path, *, seen: tuple[Path, ...]
) -> dict[str, Any]:
    """Apply ``extends = "other.toml"``: this file's tables over the other's.

    The other file is looked up next to this one, then in the shipped
    ``problems/``. A variant then states only what it changes.
    """
    if "extends" not in data:
        return data
    parent = data.pop("extends")
    if not isinstance(parent, str) or not parent.strip():
        raise InputError.at(source, "extends", parent, "the name of a scenario file")
    candidate = source.parent / parent
    path = candidate if candidate.exists() else resolve_scenario_path(parent)
    try:
        real = path.resolve(strict=True)
    except (OSError, RuntimeError):  # missing, or a symbolic link loop
        raise InputError.at(
            source, "extends", parent, "an existing scenario file (no symbolic link loop)"
        ) from None
    if real in seen or len(seen) > MAX_EXTENDS_DEPTH:
        raise InputError.at(source, "extends", parent, "no cycle of extends (and at most 5)")
    base = read_toml(path, kind="extended scenario file", max_bytes=MAX_SCENARIO_BYTES)
    base = _resolve_extends(base, path, seen=(*seen, real))
    return _merge(base, data)


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path or None
        A TOML file; ``None`` loads ``problems/bekkering.toml``; a bare name such
        as ``"bekkering"`` is looked up in the shipped ``problems/``. A file may
        start with ``extends = "bekkering.toml"`` and give only what it changes.

    Raises
    ------
    InputError
        Missing, unreadable or undecodable file, a TOML syntax error, or any field
        with a wrong type, a value out of range or an unknown key.
    """
    source = resolve_scenario_path(path)
    data = read_toml(source, kind="scenario file", max_bytes=MAX_SCENARIO_BYTES)
    data = _resolve_extends(data, source, seen=(source.resolve(),))
    return scenario_from_dict(data, source=source)


def scenario_from_dict(data: Mapping[str, Any], *, source: Path | None = None) -> Scenario:
    """Validate an already parsed scenario table (see :func:`load_scenario`)."""
    top = _Section(dict(data), source, "")
    name = top.string("name", source.stem if source else "scenario")
    description = top._get("description", "")
    if not isinstance(description, str):
        raise top.error("description", description, "a string")
    seed = top.integer("seed", _REQUIRED, low=0, high=2**32 - 1)

    robot = _body(top.section("robot"), "hoap2_arms.urdf")
    demonstrator = _body(top.section("demonstrator"), "human_arms.urdf")
    table = _table(top.section("table"))
    dots = _dots(top, table, robot)
    sensors = _sensors(top.section("sensors", {}))
    demonstrations, conditions = _demonstrations(top.section("demonstrations", {}), sensors)
    ramp = _ramp(top.section("ramp", {}), sensors)
    preferences = _preferences(top.section("preferences", {}))
    solver = _solver(top.section("solver", {}))
    top.done()
    return Scenario(
        name=name,
        source=source,
        seed=seed,
        robot=robot,
        demonstrator=demonstrator,
        table=table,
        dots=dots,
        sensors=sensors,
        demonstrations=demonstrations,
        conditions=conditions,
        ramp=ramp,
        preferences=preferences,
        solver=solver,
        description=description,
        raw=dict(data),
    )


def _body(section: _Section, default_model: str) -> BodySpec:
    model = section.string("model", default_model)
    base = section.vector("base_position_m", 3, _REQUIRED, low=-10.0, high=10.0)
    if base[2] <= 0.0:  # the table top is z = 0: a base under it has no arm above the table
        raise section.error("base_position_m", list(base), "a base above the table top (z > 0)")
    yaw = math.radians(section.number("base_yaw_deg", 0.0, low=-360.0, high=360.0))
    rest = section.vector("rest_posture_deg", 4, _REQUIRED, low=-180.0, high=180.0)
    section.done()
    return BodySpec(
        model=model,
        base_position_m=base,  # type: ignore[arg-type]
        base_yaw=yaw,
        rest_posture=tuple(math.radians(v) for v in rest),  # type: ignore[arg-type]
    )


def _table(section: _Section) -> Table:
    centre = section.vector("centre_m", 2, [0.0, 0.0], low=-10.0, high=10.0)
    size = section.vector("size_m", 2, _REQUIRED, low=0.0, high=20.0)
    if min(size) <= 0.0:
        raise section.error("size_m", list(size), "two positive sizes")
    section.done()
    return Table(centre_m=centre, size_m=size)  # type: ignore[arg-type]


def side_of_robot(robot: BodySpec, point_m: Iterable[float]) -> float:
    """Signed distance (m) of a point from the robot's mid-plane, > 0 on the robot's left.

    The mid-plane is vertical, through the robot's base, along its facing
    direction; "each side of the mid-line" means each side of this plane, so a
    scene moved as a whole keeps its meaning.
    """
    x, y = (float(v) for v in list(point_m)[:2])
    left = (-math.sin(robot.base_yaw), math.cos(robot.base_yaw))
    return (x - robot.base_position_m[0]) * left[0] + (y - robot.base_position_m[1]) * left[1]


def _dots(top: _Section, table: Table, robot: BodySpec) -> tuple[Dot, ...]:
    raw = top._get("dots", _REQUIRED)
    if not isinstance(raw, list) or len(raw) != 2:
        count = len(raw) if isinstance(raw, list) else raw
        raise top.error("dots", count, "exactly two [[dots]] tables (the paper's set-up)")
    dots = []
    for index, item in enumerate(raw):
        section = _Section(item, top.source, f"dots[{index}]")
        name = section.string("name", _REQUIRED)
        position = section.vector("position_m", 3, _REQUIRED, low=-10.0, high=10.0)
        section.done()
        if not table.contains(position[0], position[1]) or abs(position[2]) > 1e-9:
            raise section.error(
                "position_m", list(position), "a point on the table top (inside it, z = 0)"
            )
        dots.append(Dot(name=name, position_m=position))  # type: ignore[arg-type]
    if dots[0].name == dots[1].name:
        raise top.error("dots[1].name", dots[1].name, "a name different from dots[0]")
    if side_of_robot(robot, dots[0].position_m) * side_of_robot(robot, dots[1].position_m) >= 0:
        raise top.error(
            "dots[1].position_m",
            list(dots[1].position_m),
            "one dot on each side of the robot's mid-line",
        )
    return tuple(dots)


def _sensors(section: _Section) -> Sensors:
    sensors = Sensors(
        joint_rate_hz=section.number("joint_rate_hz", 100.0, low=MIN_RATE_HZ, high=MAX_RATE_HZ),
        joint_noise=math.radians(section.number("joint_noise_deg", 1.5, low=0.0, high=45.0)),
        vision_rate_hz=section.number("vision_rate_hz", 15.0, low=MIN_RATE_HZ, high=MAX_RATE_HZ),
        vision_noise_m=section.number("vision_noise_m", 0.010, low=0.0, high=0.5),
        missed_detection_probability=section.number(
            "missed_detection_probability", 0.0, low=0.0, high=0.5
        ),
    )
    section.done()
    return sensors


def _demonstrations(
    section: _Section, sensors: Sensors
) -> tuple[DemonstrationSettings, tuple[Condition, ...]]:
    settings = DemonstrationSettings(
        per_condition=section.integer("per_condition", 5, low=2, high=1000),
        duration_s=section.number("duration_s", 1.5, low=0.2, high=60.0),
        duration_spread=section.number("duration_spread", 0.08, low=0.0, high=0.5),
        peak_time_spread=section.number("peak_time_spread", 0.04, low=0.0, high=0.2),
        end_point_spread_m=section.number("end_point_spread_m", 0.004, low=0.0, high=0.2),
        posture_spread=tuple(  # type: ignore[arg-type]
            math.radians(v)
            for v in section.vector(
                "posture_spread_deg", 4, [2.0, 1.5, 6.0, 10.0], low=0.0, high=90.0
            )
        ),
        hold_s=section.number("hold_s", 0.4, low=0.0, high=10.0),
        start_posture_spread=tuple(  # type: ignore[arg-type]
            math.radians(v)
            for v in section.vector(
                "start_posture_spread_deg", 4, [0.0, 0.0, 0.0, 0.0], low=0.0, high=90.0
            )
        ),
    )
    arms = section.choice_list("arms", ["left", "right"], ARMS)
    gestures = section.choice_list("gestures", list(GESTURES), GESTURES)
    dots = section.choice_list("dots", [True, False], (True, False))
    section.done()
    n_demos = settings.per_condition * len(arms) * len(gestures) * len(dots)
    longest_s = settings.duration_s * (1.0 + 4.0 * settings.duration_spread) + settings.hold_s
    samples = n_demos * longest_s * sensors.joint_rate_hz
    if samples > MAX_DEMONSTRATION_SAMPLES:
        raise section.error(
            "per_condition",
            settings.per_condition,
            f"at most {MAX_DEMONSTRATION_SAMPLES:,} joint samples over all demonstrations "
            f"(this set: about {samples:,.0f}; fewer demonstrations, shorter, or a lower rate)",
        )
    conditions = tuple(
        Condition(arm=arm, gesture=gesture, dots=present)
        for present in dots
        for arm in arms
        for gesture in gestures
    )
    return settings, conditions


def _ramp(section: _Section, sensors: Sensors) -> Ramp:
    # sigma_min divides the ramp: it must be > 0 (with noise-free sensors, give it here)
    joint_min = math.radians(
        section.number(
            "joint_sigma_min_deg",
            math.degrees(sensors.joint_noise),
            low=0.0,
            high=90.0,
            low_open=True,
        )
    )
    joint_max = section._get("joint_sigma_max_deg", "calibrate")
    position_min = section.number(
        "position_sigma_min_m", sensors.vision_noise_m, low=0.0, high=1.0, low_open=True
    )
    position_max = section._get("position_sigma_max_m", "calibrate")
    duration = section.number("calibration_duration_s", 60.0, low=1.0, high=3600.0)
    margin = section.number("calibration_margin", 0.25, low=0.0, high=2.0)
    section.done()
    rate_hz = max(sensors.joint_rate_hz, sensors.vision_rate_hz)
    if duration * rate_hz > MAX_CALIBRATION_SAMPLES:
        raise section.error(
            "calibration_duration_s",
            duration,
            f"at most {MAX_CALIBRATION_SAMPLES:,} samples of random motion, i.e. "
            f"<= {MAX_CALIBRATION_SAMPLES / rate_hz:g} s at {rate_hz:g} Hz",
        )

    def limit(key: str, value: Any, low: float, to_si: float) -> float | None:
        if value == "calibrate":
            return None
        number = section._check_number(key, value, low, math.inf, True)
        return number * to_si

    joint_max_rad = limit("joint_sigma_max_deg", joint_max, math.degrees(joint_min), math.pi / 180)
    position_max_m = limit("position_sigma_max_m", position_max, position_min, 1.0)
    return Ramp(
        joint_sigma_min=joint_min,
        joint_sigma_max=joint_max_rad,
        position_sigma_min_m=position_min,
        position_sigma_max_m=position_max_m,
        calibration_duration_s=duration,
        calibration_margin=margin,
    )


def _preferences(section: _Section) -> tuple[tuple[str, tuple[float, float, float, float]], ...]:
    defaults = {
        "no_preference": [0.25, 0.25, 0.25, 0.25],
        "goal_directed": [1 / 7, 2 / 7, 4 / 7, 0.0],
    }
    keys = list(section.data) if section.data else list(defaults)
    settings = []
    for key in keys:
        alpha = section.vector(key, N_GOALS, defaults.get(key, _REQUIRED), low=0.0, high=1.0)
        if abs(sum(alpha) - 1.0) > ALPHA_SUM_TOLERANCE:
            raise section.error(key, list(alpha), "non-negative alpha that sums to 1")
        settings.append((key, alpha))
    section.done()
    return tuple(settings)  # type: ignore[return-value]


def _solver(section: _Section) -> SolverSettings:
    names = section.choice_list("solvers", list(SOLVER_NAMES), SOLVER_NAMES)
    settings = SolverSettings(
        knots=section.integer("knots", 50, low=5, high=MAX_KNOTS),
        solvers=names,
        tolerance=section.number("tolerance", 1e-6, low=0.0, high=1.0, low_open=True),
        max_time_s=section.number("max_time_s", 10.0, low=0.0, high=3600.0, low_open=True),
    )
    section.done()
    return settings
