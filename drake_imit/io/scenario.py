"""Scenario files: one TOML file is one complete experiment.

``load_scenario`` reads a file from ``problems/`` (or any path) and loads it
into a frozen :class:`Scenario` with the typed loader of :mod:`drake_imit.util.schema`:
each field below states its type, its unit, its range and its default, unknown
keys are refused, and the few rules that span fields (the dots lie on the table,
one each side of the robot) are small named checks. Nothing downstream
re-validates. Every error is an :class:`~drake_imit.util.errors.InputError` whose
one-line message names the file, the field and the value, e.g.::

    bekkering.toml: dots[1].position_m = [0.0, 2.0, 0.0]: expected a point on the table ...

Units: fields named ``*_deg`` are degrees and ``*_m`` metres in the file; the
dataclasses hold radians and metres (the ``_deg`` suffix is dropped). The
ranges below are in the file's units.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from drake_imit.util.errors import InputError
from drake_imit.util.goal_layout import N_GOALS
from drake_imit.util.input_limits import (
    MAX_CALIBRATION_SAMPLES,
    MAX_DEMONSTRATION_SAMPLES,
    MAX_KNOTS,
    MAX_RATE_HZ,
    MIN_RATE_HZ,
)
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
    Text,
    TextPairs,
    Texts,
    Vector,
    Whole,
    display_key,
)

ARMS = ("left", "right")


GESTURES = ("ipsilateral", "contralateral")


SOLVER_NAMES = ("gauss_newton", "snopt", "ipopt", "nlopt", "scipy")


DEFAULT_ORDER = ("gauss_newton", "scipy", "snopt", "ipopt", "nlopt")
"""The solver order of ``problems/bekkering.toml`` (a scenario without ``[solver]`` gets it):
scipy (milliseconds) before the NLP solvers (seconds) as fallbacks."""


MAX_SCENARIO_BYTES = 1_000_000


ALPHA_SUM_TOLERANCE = 1e-6


WORLD_M = 10.0
"""Every position in a scenario lies within +-10 m of W's origin."""


ANATOMICAL_ANGLES: tuple[str, str, str, str] = (
    "shoulder_flexion",
    "shoulder_abduction",
    "humeral_rotation",
    "elbow_flexion",
)
"""The demonstrator's four anatomical joint angles, in the order of every ``(..., 4)`` array."""


HELD = "held"
"""The ``drive`` of an arm joint that no anatomical angle drives (held at its ``angle``)."""


def other_arm(arm: str) -> str:
    """``"left"`` <-> ``"right"``."""
    return ARMS[1 - ARMS.index(arm)]


def _above_table(base_m: tuple[float, ...], scope: Scope) -> None:
    # the table top is z = 0: a torso (the packaged models' root) under it has no arm
    # above the table; a described humanoid's root may be its pelvis, below the table top
    # (its rest hands are checked against the table once the model is built)
    if base_m[2] <= 0.0 and scope.here.get("arms") is None:
        raise Invalid(list(base_m), "a base above the table top (z > 0)")


def _existing_model(model: str, scope: Scope) -> None:
    # a package:// URI needs Drake's package map: it is resolved when the model is built
    if model.startswith("package://") or model_file(model) is not None:
        return
    if Path(model).name == model:
        where = f"not in {packaged_models_folder()}, nor in the working folder"
    else:
        where = "no such file" + ("" if Path(model).is_absolute() else " from the working folder")
    raise Invalid(model, f"an existing model file ({where})")


def _positive_sizes(size_m: tuple[float, ...], scope: Scope) -> None:
    if min(size_m) <= 0.0:
        raise Invalid(list(size_m), "two positive sizes")


def _on_table(dot: Dot, scope: Scope) -> None:
    x, y, z = dot.position_m
    if not scope.root["table"].contains(x, y) or abs(z) > 1e-9:
        raise Invalid(
            list(dot.position_m), "a point on the table top (inside it, z = 0)", "position_m"
        )


def _one_each_side(dots: tuple[Dot, ...], scope: Scope) -> None:
    if dots[0].name == dots[1].name:
        raise Invalid(dots[1].name, "a name different from dots[0]", "[1].name")
    robot = scope.root["robot"]
    if side_of_robot(robot, dots[0].position_m) * side_of_robot(robot, dots[1].position_m) >= 0:
        far = list(dots[1].position_m)
        raise Invalid(far, "one dot on each side of the robot's mid-line", "[1].position_m")


def _few_enough_samples(settings: DemonstrationSettings, scope: Scope) -> None:
    n_demos = settings.per_condition * len(settings.arms) * len(settings.gestures)
    n_demos *= len(settings.dots)
    longest_s = settings.duration_s * (1.0 + 4.0 * settings.duration_spread) + settings.hold_s
    samples = n_demos * longest_s * scope.root["sensors"].joint_rate_hz
    if samples > MAX_DEMONSTRATION_SAMPLES:
        raise Invalid(
            settings.per_condition,
            f"at most {MAX_DEMONSTRATION_SAMPLES:,} joint samples over all demonstrations "
            f"(this set: about {samples:,.0f}; fewer demonstrations, shorter, or a lower rate)",
            "per_condition",
        )


def _short_calibration(ramp: Ramp, scope: Scope) -> None:
    sensors = scope.root["sensors"]
    rate_hz = max(sensors.joint_rate_hz, sensors.vision_rate_hz)
    if ramp.calibration_duration_s * rate_hz > MAX_CALIBRATION_SAMPLES:
        raise Invalid(
            ramp.calibration_duration_s,
            f"at most {MAX_CALIBRATION_SAMPLES:,} samples of random motion, i.e. "
            f"<= {MAX_CALIBRATION_SAMPLES / rate_hz:g} s at {rate_hz:g} Hz",
            "calibration_duration_s",
        )


def _sums_to_one(named: tuple[str, tuple[float, ...]], scope: Scope) -> None:
    if abs(sum(named[1]) - 1.0) > ALPHA_SUM_TOLERANCE:
        raise Invalid(list(named[1]), "non-negative alpha that sums to 1")


def _file_stem(scope: Scope) -> str:
    return scope.source.stem if scope.source else "scenario"


def _sensors_joint_noise_deg(scope: Scope) -> float:
    return math.degrees(scope.root["sensors"].joint_noise)


def _sensors_vision_noise_m(scope: Scope) -> float:
    return scope.root["sensors"].vision_noise_m


def _joint_sigma_min_deg(scope: Scope) -> float:
    return math.degrees(scope.here["joint_sigma_min"])


def _position_sigma_min_m(scope: Scope) -> float:
    return scope.here["position_sigma_min_m"]


def _conditions(scope: Scope) -> tuple[Condition, ...]:
    settings = scope.here["demonstrations"]
    return tuple(
        Condition(arm=arm, gesture=gesture, dots=present)
        for present in settings.dots
        for arm in settings.arms
        for gesture in settings.gestures
    )


def _plus_or_minus_one(sign: float, scope: Scope) -> None:
    if sign not in (-1.0, 1.0):
        raise Invalid(sign, "+1 or -1")


def _one_joint_per_angle(joints: tuple[JointSpec, ...], scope: Scope) -> None:
    names = [j.joint for j in joints]
    if len(set(names)) != len(names):
        raise Invalid(names, "a list of distinct joints")
    for angle in ANATOMICAL_ANGLES:
        driven = [j.joint for j in joints if j.drive == angle]
        if len(driven) != 1:
            raise Invalid(driven, f"exactly one joint driven by {angle}")


@dataclass(frozen=True)
class JointSpec:
    """One URDF joint of an arm and what drives it: ``q_urdf = sign * q_anat + angle``.

    Attributes
    ----------
    joint : str
        The URDF joint name.
    drive : str
        The anatomical angle that drives it (:data:`ANATOMICAL_ANGLES`), or
        ``"held"``: no angle drives it, it holds ``angle``.
    sign : float
        +1 or -1 (ignored for a held joint).
    angle : float
        The joint's URDF angle at anatomical zero, or its held angle; radians
        (the file gives ``angle_deg``).
    """

    joint: Annotated[str, Text()]
    drive: Annotated[str, Text(choices=(*ANATOMICAL_ANGLES, HELD))]
    sign: Annotated[float, Real(default=1.0, check=_plus_or_minus_one)]
    angle: Annotated[float, Real(low=-360.0, high=360.0, unit="deg", default=0.0)]


@dataclass(frozen=True)
class HandSpec:
    """The hand point: ``point_m`` (metres) fixed on the link ``body``."""

    body: Annotated[str, Text()]
    point_m: Annotated[tuple[float, float, float], Vector(n=3, low=-1.0, high=1.0)]


@dataclass(frozen=True)
class ArmsSpec:
    """Which URDF joints make each arm, and how the anatomical angles drive them.

    Attributes
    ----------
    left, right : tuple of JointSpec
        The arm's joints in order from the shoulder to the hand.
    left_hand, right_hand : HandSpec
        The hand point of each arm.
    clearance_bodies : tuple of str
        The links outside the arms that keep their collision geometry: the
        moving arm clears them (and the other arm). The geometry of every other
        link outside the arms (legs, head) is dropped.
    hold : tuple of (str, (float,))
        Angles (rad; the file gives degrees) at which joints outside the arms
        are welded; every other one is welded at 0.
    ignore_collisions : tuple of (str, str)
        Pairs of links whose collision geometries overlap by construction (a
        coarse hull around a joint, e.g. an SRDF's "Adjacent" pairs): never
        checked against each other.
    root_yaw : float
        Yaw of the model's root link in the robot's own frame (x forward, y to its
        left), radians (the file gives ``root_yaw_deg``; default 0): the iCub's
        root link points its x axis backwards (180 deg). ``base_yaw_deg`` stays the
        direction the robot faces.
    """

    left: Annotated[
        tuple[JointSpec, ...],
        Sections(count=0, expected="a non-empty list of joint tables", check=_one_joint_per_angle),
    ]
    right: Annotated[
        tuple[JointSpec, ...],
        Sections(count=0, expected="a non-empty list of joint tables", check=_one_joint_per_angle),
    ]
    left_hand: Annotated[HandSpec, Section()]
    right_hand: Annotated[HandSpec, Section()]
    clearance_bodies: Annotated[tuple[str, ...], Texts(default=[])]
    hold: Annotated[
        tuple[tuple[str, tuple[float]], ...],
        NamedVectors(vector=Vector(n=1, low=-360.0, high=360.0, unit="deg"), default={}),
    ]
    ignore_collisions: Annotated[tuple[tuple[str, str], ...], TextPairs(default=[])]
    root_yaw: Annotated[float, Real(low=-360.0, high=360.0, unit="deg", default=0.0)] = 0.0

    def joints(self, arm: str) -> tuple[JointSpec, ...]:
        """The joints of ``arm``, shoulder to hand."""
        return self.left if arm == "left" else self.right

    def hand(self, arm: str) -> HandSpec:
        """The hand point of ``arm``."""
        return self.left_hand if arm == "left" else self.right_hand


@dataclass(frozen=True, kw_only=True)
class BodySpec:
    """A body with two 4-DOF arms welded to the world.

    Attributes
    ----------
    model : str
        URDF file name in ``models/`` or a path.
    base_position_m : tuple of 3 float
        Where the URDF root is welded in W, metres; z > 0 (above the table top).
    base_yaw : float
        Rotation of the root about W's z axis, radians (0: facing +x); the file
        gives ``base_yaw_deg``.
    rest_posture : tuple of 4 float
        Start posture of both arms, anatomical joint angles, radians; the file
        gives ``rest_posture_deg``.
    arms : ArmsSpec or None
        The arms' joints, drives and hands (``[robot.arms]``); None for the
        packaged models' own layout (``<arm>_shoulder_pitch``, ...).
    """

    model: Annotated[str, Text(check=_existing_model)]
    arms: Annotated[ArmsSpec | None, Section(default=None)] = None
    base_position_m: Annotated[
        tuple[float, float, float], Vector(n=3, low=-WORLD_M, high=WORLD_M, check=_above_table)
    ]
    base_yaw: Annotated[float, Real(low=-360.0, high=360.0, unit="deg", default=0.0)]
    rest_posture: Annotated[
        tuple[float, float, float, float], Vector(n=4, low=-180.0, high=180.0, unit="deg")
    ]


@dataclass(frozen=True)
class Dot:
    """A coloured dot on the table top; ``position_m`` in W, metres, z = 0."""

    name: Annotated[str, Text()]
    position_m: Annotated[tuple[float, float, float], Vector(n=3, low=-WORLD_M, high=WORLD_M)]


@dataclass(frozen=True)
class Table:
    """The table top (z = 0): centre (x, y) and size (x, y), metres."""

    centre_m: Annotated[
        tuple[float, float], Vector(n=2, low=-WORLD_M, high=WORLD_M, default=[0.0, 0.0])
    ]
    size_m: Annotated[tuple[float, float], Vector(n=2, low=0.0, high=20.0, check=_positive_sizes)]

    def contains(self, x: float, y: float) -> bool:
        """Whether the point (x, y) lies on the table top."""
        return (
            abs(x - self.centre_m[0]) <= self.size_m[0] / 2
            and abs(y - self.centre_m[1]) <= self.size_m[1] / 2
        )


@dataclass(frozen=True)
class TableScene:
    """The table top and the dots on it (``dots`` in W, metres): the set-up both bodies share.

    Not a section of the file: :attr:`Scenario.scene` gathers its ``table`` and ``dots``
    for the stages that build or draw the set-up (the simulation, the replay, the
    robot's set-up check).
    """

    table: Table
    dots: tuple[Dot, ...]


@dataclass(frozen=True)
class Sensors:
    """Sensor rates and accuracy (the paper: 100 Hz at 1.5 deg, 15 Hz at 10 mm).

    ``joint_noise`` is in radians (the file: ``joint_noise_deg``);
    ``missed_detection_probability`` is the chance that the camera misses a hand
    or a dot in one frame.
    """

    joint_rate_hz: Annotated[float, Real(low=MIN_RATE_HZ, high=MAX_RATE_HZ, default=100.0)]
    joint_noise: Annotated[float, Real(low=0.0, high=45.0, unit="deg", default=1.5)]
    vision_rate_hz: Annotated[float, Real(low=MIN_RATE_HZ, high=MAX_RATE_HZ, default=15.0)]
    vision_noise_m: Annotated[float, Real(low=0.0, high=0.5, default=0.010)]
    missed_detection_probability: Annotated[float, Real(low=0.0, high=0.5, default=0.0)]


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
    arms, gestures : tuple of str
        The demonstrator's arms and the gestures demonstrated.
    dots : tuple of bool
        With the dots present, absent, or both.
    """

    per_condition: Annotated[int, Whole(low=2, high=1000, default=5)]
    duration_s: Annotated[float, Real(low=0.2, high=60.0, default=1.5)]
    duration_spread: Annotated[float, Real(low=0.0, high=0.5, default=0.08)]
    peak_time_spread: Annotated[float, Real(low=0.0, high=0.2, default=0.04)]
    end_point_spread_m: Annotated[float, Real(low=0.0, high=0.2, default=0.004)]
    posture_spread: Annotated[
        tuple[float, float, float, float],
        Vector(n=4, low=0.0, high=90.0, unit="deg", default=[2.0, 1.5, 6.0, 10.0]),
    ]
    hold_s: Annotated[float, Real(low=0.0, high=10.0, default=0.4)]
    start_posture_spread: Annotated[
        tuple[float, float, float, float],
        Vector(n=4, low=0.0, high=90.0, unit="deg", default=[5.0, 3.0, 10.0, 26.0]),
    ] = (0.0, 0.0, 0.0, 0.0)
    arms: Annotated[tuple[str, ...], Choices(options=ARMS, default=list(ARMS))] = ARMS
    gestures: Annotated[tuple[str, ...], Choices(options=GESTURES, default=list(GESTURES))] = (
        GESTURES
    )
    dots: Annotated[tuple[bool, ...], Choices(options=(True, False), default=[True, False])] = (
        True,
        False,
    )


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

    ``sigma_min`` is the sensor accuracy (by default the sensors' noise); it
    divides the ramp, so it must be > 0 (with noise-free sensors, give it
    here). A ``None`` ``sigma_max`` (the file: ``"calibrate"``) means: calibrate
    it from ``calibration_duration_s`` of random arm motion, as the paper does,
    with the hand kept "around the set-up": within the box of the rest hands and
    the dots grown by ``calibration_margin`` times the arm's reach. A given
    ``sigma_max`` is above ``sigma_min``.
    """

    joint_sigma_min: Annotated[
        float,
        Real(
            low=0.0,
            high=90.0,
            low_open=True,
            unit="deg",
            default=Derived(_sensors_joint_noise_deg),
        ),
    ]
    joint_sigma_max: Annotated[
        float | None,
        Real(
            low=Derived(_joint_sigma_min_deg),
            low_open=True,
            unit="deg",
            word="calibrate",
            default="calibrate",
        ),
    ]
    position_sigma_min_m: Annotated[
        float,
        Real(
            low=0.0,
            high=1.0,
            low_open=True,
            default=Derived(_sensors_vision_noise_m),
        ),
    ]
    position_sigma_max_m: Annotated[
        float | None,
        Real(
            low=Derived(_position_sigma_min_m),
            low_open=True,
            word="calibrate",
            default="calibrate",
        ),
    ]
    calibration_duration_s: Annotated[float, Real(low=1.0, high=3600.0, default=60.0)]
    calibration_margin: Annotated[float, Real(low=0.0, high=2.0, default=0.15)] = 0.15


@dataclass(frozen=True)
class SolverSettings:
    """Settings of the reproduction program: solver order, knots, tolerance, and the
    wall-clock safety net (s) of each solve: iteration caps and tolerances decide where a
    solve stops; a solve the clock stops is reported as a warning."""

    solvers: Annotated[tuple[str, ...], Choices(options=SOLVER_NAMES, default=list(DEFAULT_ORDER))]
    knots: Annotated[int, Whole(low=5, high=MAX_KNOTS, default=25)]
    tolerance: Annotated[float, Real(low=0.0, high=1.0, low_open=True, default=1e-6)]
    max_time_s: Annotated[float, Real(low=0.0, high=3600.0, low_open=True, default=60.0)]


@dataclass(frozen=True)
class BenchReach:
    """The solver bench's reach (``[bench]``, read by ``drake-imit bench``).

    A reach that needs no HMM encoding, so that the bench times the solvers alone: the
    robot's arm that mirrors ``condition``'s demonstrator arm goes from rest to the dot
    ``target_dot`` along a cosine-interpolated joint path, whose hand path is lifted by
    ``lift_m`` half-way and whose demonstrated joint angles end ``posture_offset`` away,
    so that no goal can be met exactly.

    Attributes
    ----------
    condition : str
        The condition id the reference is named after, e.g. ``"right-ipsilateral-dots"``
        (one of the scenario's conditions).
    target_dot : str
        Name of the dot reached (one of the scenario's ``[[dots]]``).
    preference : str
        Name of the goal preference alpha the bench solves under.
    duration_s : float
        Length of the reach, seconds.
    samples : int
        T, samples of the reference time base.
    lift_m : float
        Height of the bump added to the hand path half-way, metres.
    posture_offset : tuple of 4 float
        Added to the demonstrated joint angles at the end of the reach, radians; the file
        gives ``posture_offset_deg``.
    """

    condition: Annotated[str, Text()]
    target_dot: Annotated[str, Text()]
    preference: Annotated[str, Text(default="goal_directed")]
    duration_s: Annotated[float, Real(low=0.0, high=60.0, low_open=True)]
    samples: Annotated[int, Whole(low=2, high=MAX_DEMONSTRATION_SAMPLES)]
    lift_m: Annotated[float, Real(low=-1.0, high=1.0, default=0.0)]
    posture_offset: Annotated[
        tuple[float, float, float, float],
        Vector(n=4, low=-180.0, high=180.0, unit="deg", default=[0.0, 0.0, 0.0, 0.0]),
    ]


DEFAULT_PREFERENCES = {
    "no_preference": [0.25, 0.25, 0.25, 0.25],
    "goal_directed": [1 / 7, 2 / 7, 4 / 7, 0.0],
}
"""The paper's two settings, used when a scenario names none: alpha (4,) each."""


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One complete experiment, validated. See ``problems/bekkering.toml``.

    ``source`` is the file it was loaded from and ``raw`` its parsed table
    (after ``extends``); neither is a key of the file. ``conditions`` are all
    combinations of the demonstrations' ``dots``, ``arms`` and ``gestures``.
    ``preferences`` are the named goal preferences alpha (4,), each summing to 1.
    """

    name: Annotated[str, Text(default=Derived(_file_stem))]
    description: Annotated[str, Text(may_be_empty=True, default="")] = ""
    source: Path | None
    seed: Annotated[int, Whole(low=0, high=2**32 - 1)]
    robot: Annotated[BodySpec, Section(defaults={"model": "hoap2_arms.urdf"})]
    demonstrator: Annotated[BodySpec, Section(defaults={"model": "human_arms.urdf"})]
    table: Annotated[Table, Section()]
    dots: Annotated[
        tuple[Dot, ...],
        Sections(
            count=2,
            expected="exactly two [[dots]] tables (the paper's set-up)",
            each=_on_table,
            check=_one_each_side,
        ),
    ]
    sensors: Annotated[Sensors, Section(default={})]
    demonstrations: Annotated[DemonstrationSettings, Section(default={}, check=_few_enough_samples)]
    conditions: Annotated[tuple[Condition, ...], Computed(compute=_conditions)]
    ramp: Annotated[Ramp, Section(default={}, check=_short_calibration)]
    preferences: Annotated[
        tuple[tuple[str, tuple[float, float, float, float]], ...],
        NamedVectors(
            vector=Vector(n=N_GOALS, low=0.0, high=1.0),
            defaults=DEFAULT_PREFERENCES,
            each=_sums_to_one,
            default={},
        ),
    ]
    solver: Annotated[SolverSettings, Section(default={})]
    bench: Annotated[BenchReach | None, Section(default=None)] = None
    raw: Mapping[str, Any] = field(default_factory=dict, compare=False, repr=False)

    @property
    def scene(self) -> TableScene:
        """The table and the dots, as one record (:class:`TableScene`)."""
        return TableScene(table=self.table, dots=self.dots)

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

    def refuse_unknown_preferences(
        self, names: Sequence[str], where: str | Path | None, field: str
    ) -> None:
        """Refuse a name among ``names`` that is none of this scenario's settings, as the
        value of ``field`` in ``where`` (a sweep file; None: a command-line option), not
        of the scenario's own ``preferences``.

        Raises
        ------
        InputError
            ``"<where>: <field> = <name>: expected one of the settings of <scenario>: ..."``.
        """
        known = [key for key, _ in self.preferences]
        for name in names:
            if name not in known:
                listed = ", ".join(display_key(key) for key in known)
                of = self.source.name if self.source else "the scenario"
                prefix = "" if where is None else f"{where}: "
                raise InputError(
                    f"{prefix}{field} = {name!r}: expected one of the settings of {of}: {listed}"
                )

    def condition(self, condition_id: str) -> Condition:
        """The condition with this id (e.g. ``"right-contralateral-dots"``)."""
        for condition in self.conditions:
            if condition.id == condition_id:
                return condition
        ids = ", ".join(c.id for c in self.conditions)
        raise InputError.at(self.source, "conditions", condition_id, f"one of: {ids}")


def side_of_robot(robot: BodySpec, point_m: Iterable[float]) -> float:
    """Signed distance (m) of a point from the robot's mid-plane, > 0 on the robot's left.

    The mid-plane is vertical, through the robot's base, along its facing
    direction; "each side of the mid-line" means each side of this plane, so a
    scene moved as a whole keeps its meaning.
    """
    x, y = (float(v) for v in list(point_m)[:2])
    left = (-math.sin(robot.base_yaw), math.cos(robot.base_yaw))
    return (x - robot.base_position_m[0]) * left[0] + (y - robot.base_position_m[1]) * left[1]


def default_scenario_path() -> Path:
    """The shipped default scenario, ``problems/bekkering.toml`` (also when installed)."""
    return Path(str(resources.files("drake_imit.problems").joinpath("bekkering.toml")))


def packaged_models_folder() -> Path:
    """The folder of the packaged model files (``drake_imit.models``)."""
    return Path(str(resources.files("drake_imit.models")))


def model_file(model: str | Path) -> Path | None:
    """The file a model name that is not a ``package://`` URI names; None if there is none.

    A bare file name (``"hoap2_arms.urdf"``) is looked up in the packaged models
    first; anything else is a path, relative to the working folder.
    """
    given = Path(model)
    packaged = packaged_models_folder() / given.name
    if given.name == str(model) and packaged.is_file():
        return packaged
    return given if given.is_file() else None


MAX_EXTENDS_DEPTH = 5
