"""Sweep files: a base scenario and a grid of edits, every point a checked scenario.

A sweep file (TOML) names a base scenario and a grid of edits; every grid point
is one complete scenario, run in a worker process
(:func:`~drake_imit.analysis.sweep_runner.run_point`)::

    base = "bekkering"                  # a scenario name in problems/, or a path
                                        # (relative to the sweep file)
    preferences = ["no_preference", "goal_directed"]   # optional (default: all)
    simulate = false                    # optional (default: true)
    retries = 2                         # optional: re-runs of a failed task
    [grid]
    "dots.y_m" = [0.03, 0.05, 0.07]     # special: both dots' |y|, symmetrically
    seed = [7, 8]                       # any scenario field by dotted path
    "sensors.joint_noise_deg" = [1.0, 1.5]
    "robot.base_position_m" = [[-0.106, 0.0, 0.03], [-0.11, 0.0, 0.03]]
    "dots[0].name" = ["red"]            # list items by index

The grid is the Cartesian product of the value lists, in the file's key order.
Every point is validated before any work starts: as a scenario, its model files,
and the set-up checks the experiment makes before its own work (sensor noise,
the robot's rest posture and rest hands, each dot within an arm's reach;
:class:`PointChecks`), so a bad point is exit 2 naming the sweep file, not a
failed task in a worker.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import re
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from drake_imit.io.scenario import Scenario
from drake_imit.io.scenario_files import load_scenario, resolve_scenario_path, scenario_from_dict
from drake_imit.util.errors import InputError
from drake_imit.util.input_limits import MAX_GRID_POINTS
from drake_imit.util.toml_input import read_toml

DOTS_Y_KEY = "dots.y_m"
SWEEP_KEYS = ("name", "description", "base", "grid", "preferences", "simulate", "retries")
MAX_RETRIES = 10
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")


# ---------------------------------------------------------------- sweep file


@dataclass(frozen=True)
class SweepPoint:
    """One grid point: its id, the grid values and the complete scenario table.

    Attributes
    ----------
    id : str
        First 16 hex digits of the sha256 of the canonical JSON of the scenario
        table and the run options (not the base file's path): the same point
        always has the same id, and a changed base scenario or option gives new ids.
    values : dict
        Grid key -> value at this point, e.g. ``{"dots.y_m": 0.05, "seed": 7}``.
    scenario_data : dict
        The base scenario's TOML table with the edits applied (plain data).
    dot_y_m : float
        Mean |y| of the two dots at this point, metres.
    """

    id: str
    values: dict[str, Any]
    scenario_data: dict[str, Any]
    dot_y_m: float


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file: the points and the run options.

    ``options`` is what every task receives: ``simulate`` (bool),
    ``preferences`` (list of names or ``None`` = all) and ``source`` (the base
    scenario's path, as a string).
    """

    name: str
    source: Path | None
    base: Path
    points: tuple[SweepPoint, ...]
    options: dict[str, Any]
    retries: int
    description: str = ""


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no spaces: equal data gives equal text."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False)


def point_id(scenario_data: Mapping[str, Any], options: Mapping[str, Any], inputs: str = "") -> str:
    """Stable id of a sweep point: sha256 of its canonical JSON, first 16 hex digits.

    ``options["source"]`` is left out: the same scenario data is the same point
    wherever the base file lives (a moved checkout keeps its results). ``inputs``, the
    digest of the files the point reads (its models and their meshes), is in: a
    resumed sweep recomputes the points whose files changed.
    """
    hashed = {key: value for key, value in options.items() if key != "source"}
    data = {"scenario": scenario_data, "options": hashed}
    text = canonical_json({**data, "inputs": inputs} if inputs else data)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()[:16]


def _path_segments(key: str, source: Path | None, value: Any) -> list[str | int]:
    """``"dots[1].position_m"`` -> ``["dots", 1, "position_m"]``."""
    segments: list[str | int] = []
    for part in key.split("."):
        match = _SEGMENT.match(part)
        if match is None:
            raise InputError.at(
                source, f"grid.{key}", value, "a dotted path of scenario fields, e.g. 'sensors.x'"
            )
        segments.append(match.group(1))
        segments.extend(int(i) for i in re.findall(r"\[(\d+)\]", match.group(2)))
    return segments


def apply_edit(data: dict[str, Any], key: str, value: Any, source: Path | None = None) -> None:
    """Set one scenario field, named by a grid key, in a scenario table (in place).

    Parameters
    ----------
    data : dict
        A parsed scenario table (modified).
    key : str
        ``"dots.y_m"`` sets both dots' y to +-``value`` metres, keeping each
        dot's side; any other key is a dotted path (``"sensors.joint_noise_deg"``,
        ``"dots[0].position_m"``). Missing tables on the way are created, so the
        scenario validator reports a misspelt field as an unknown key.
    value : object
        The new value (TOML data).
    source : Path, optional
        The sweep file, for error messages.

    Raises
    ------
    InputError
        A path that does not lead to a field, or a bad ``dots.y_m``.
    """
    where = f"grid.{key}"
    if key == DOTS_Y_KEY:
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise InputError.at(source, where, value, "a positive distance in metres")
        dots = data.get("dots")
        if not isinstance(dots, list):
            raise InputError.at(source, where, value, "a base scenario with [[dots]]")
        for dot in dots:
            position = dot.get("position_m") if isinstance(dot, dict) else None
            if not isinstance(position, list) or len(position) != 3:
                raise InputError.at(source, where, value, "dots with a position_m [x, y, z]")
            side = -1.0 if position[1] < 0 else 1.0
            dot["position_m"] = [position[0], side * float(value), position[2]]
        return
    segments = _path_segments(key, source, value)
    node: Any = data
    for here, after in itertools.pairwise(segments):
        if isinstance(here, int):
            if not isinstance(node, list) or here >= len(node):
                raise InputError.at(source, where, value, f"a path whose index [{here}] exists")
            node = node[here]
            continue
        if not isinstance(node, dict):
            raise InputError.at(source, where, value, f"a path where {here!r} is in a table")
        if here not in node:
            node[here] = {} if isinstance(after, str) else []
        node = node[here]
    last = segments[-1]
    if isinstance(last, int):
        if not isinstance(node, list) or last >= len(node):
            raise InputError.at(source, where, value, f"a path whose index [{last}] exists")
    elif not isinstance(node, dict):
        raise InputError.at(source, where, value, f"a path where {last!r} is in a table")
    node[last] = copy.deepcopy(value)


def _dot_y_m(data: Mapping[str, Any]) -> float:
    """Mean |y| of the dots of a (validated) scenario table, metres."""
    ys = [abs(float(dot["position_m"][1])) for dot in data["dots"]]
    return sum(ys) / len(ys)


def _grid(raw: Any, source: Path | None) -> list[tuple[str, list[Any]]]:
    if not isinstance(raw, dict) or not raw:
        raise InputError.at(source, "grid", raw, "a non-empty [grid] table of value lists")
    grid = []
    n_points = 1
    for key, values in raw.items():
        if not isinstance(values, list) or not values:
            raise InputError.at(source, f"grid.{key}", values, "a non-empty list of values")
        try:
            texts = [canonical_json(v) for v in values]
        except ValueError:  # nan or inf: no scenario field takes them
            raise InputError.at(source, f"grid.{key}", values, "finite values") from None
        if len(set(texts)) != len(texts):
            raise InputError.at(source, f"grid.{key}", values, "a list without repeats")
        grid.append((key, values))
        n_points *= len(values)
    if n_points > MAX_GRID_POINTS:
        raise InputError.at(
            source,
            "grid",
            f"{n_points} points ({' x '.join(str(len(v)) for _, v in grid)})",
            f"at most {MAX_GRID_POINTS} points (split the sweep into several files)",
        )
    return grid


def _resolve_base(base: Any, source: Path | None) -> Path:
    if not isinstance(base, str) or not base.strip():
        raise InputError.at(source, "base", base, "a scenario name or a path")
    if source is not None:
        local = source.parent / base
        for candidate in (local, local.with_suffix(".toml")):
            if candidate.is_file():
                return candidate
    path = resolve_scenario_path(base)
    if not path.is_file():
        raise InputError.at(source, "base", base, "a scenario in problems/ or an existing file")
    return path


class PointChecks:
    """What is checked of every grid point besides its scenario table, each thing once.

    The model files a point names exist (``model_source.check_scenario_models``), and
    it passes the checks :func:`drake_imit.experiment.run_experiment` makes before any
    work (``check_sensors``, ``check_robot_setup``: the rest posture within the joint
    limits and clear of the torso, the rest hands above the table, each dot within an
    arm's reach, Drake IK), which would otherwise fail only in a worker. The robot's
    kinematics and its best reaches are kept per ``[robot]``.
    """

    def __init__(self) -> None:
        self.models: dict[tuple[str, str], str] = {}  # (robot, demonstrator) -> their digest
        self.robots: dict[Any, tuple[Any, Any]] = {}  # [robot] -> (its set-up, best reach)

    def __call__(self, scenario: Scenario) -> None:
        """Raise the experiment's own InputError for a point it would refuse."""
        from drake_imit.checks.setup_checks import check_sensors
        from drake_imit.robot.model_source import check_scenario_models, model_files_digest

        models = (scenario.robot.model, scenario.demonstrator.model)
        if models not in self.models:
            check_scenario_models(scenario)
            try:
                self.models[models] = model_files_digest(models)
            except InputError as exc:
                raise InputError(f"{scenario.source}: {exc}") from None
        check_sensors(scenario.sensors, scenario.source)
        from drake_imit.experiment import check_setup

        check_setup(scenario, *self._robot(scenario.robot))

    def _robot(self, robot: Any) -> tuple[Any, Any]:
        """The experiment's robot set-up and best-reach solver for ``robot`` (built once)."""
        from drake_imit import experiment

        if robot not in self.robots:
            setup = experiment.robot_setup(robot)
            best_reach = experiment.BestReach(setup.kinematics, setup.rest_posture)
            self.robots[robot] = (setup, best_reach)
        return self.robots[robot]


def _grid_point(
    base: Scenario,
    values: dict[str, Any],
    base_path: Path,
    source: Path | None,
    preferences: list[str] | None,
    options: dict[str, Any],
    checks: PointChecks,
) -> SweepPoint:
    """One grid point: the base scenario with ``values`` applied, checked as a scenario.

    Its preferences must exist, and it must pass ``checks`` (its model files, the
    experiment's set-up checks).

    Raises
    ------
    InputError
        Naming the sweep file, the point's values and the scenario's own error.
    """
    scenario_data = copy.deepcopy(dict(base.raw))
    for key, value in values.items():
        apply_edit(scenario_data, key, value, source)
    try:
        scenario = scenario_from_dict(scenario_data, source=base_path)
        for preference in preferences or ():
            scenario.preference(preference)
        checks(scenario)
    except InputError as exc:
        raise InputError(f"{source}: grid point {canonical_json(values)}: {exc}") from None
    inputs = checks.models[(scenario.robot.model, scenario.demonstrator.model)]
    return SweepPoint(
        id=point_id(scenario_data, options, inputs),
        values=values,
        scenario_data=scenario_data,
        dot_y_m=_dot_y_m(scenario_data),
    )


def sweep_from_dict(data: Mapping[str, Any], *, source: Path | None = None) -> Sweep:
    """Validate a parsed sweep table and expand its grid (see :func:`load_sweep`)."""
    unknown = sorted(set(data) - set(SWEEP_KEYS))
    if unknown:
        key = unknown[0]
        raise InputError.at(source, key, data[key], "no such key (typo?) in a sweep file")
    name = data.get("name", source.stem if source else "sweep")
    if not isinstance(name, str) or not name.strip():
        raise InputError.at(source, "name", name, "a non-empty string")
    description = data.get("description", "")
    if not isinstance(description, str):
        raise InputError.at(source, "description", description, "a string")
    base_path = _resolve_base(data.get("base", "bekkering"), source)
    base = load_scenario(base_path)
    simulate = data.get("simulate", True)
    if not isinstance(simulate, bool):
        raise InputError.at(source, "simulate", simulate, "true or false")
    retries = data.get("retries", 2)
    if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= MAX_RETRIES:
        raise InputError.at(source, "retries", retries, f"a whole number from 0 to {MAX_RETRIES}")
    preferences = data.get("preferences")
    if preferences is not None and (
        not isinstance(preferences, list)
        or not preferences
        or not all(isinstance(p, str) for p in preferences)
        or len(set(preferences)) != len(preferences)
    ):
        raise InputError.at(source, "preferences", preferences, "a list of distinct names")
    # the sweep's own field, named as such (a grid point may still drop a setting: then the
    # point is blamed)
    base.refuse_unknown_preferences(preferences or (), source, "preferences")
    grid = _grid(data.get("grid"), source)
    options = {"simulate": simulate, "preferences": preferences, "source": str(base_path)}

    checks = PointChecks()  # model files, robot set-ups and reaches: each checked once
    keys = [key for key, _ in grid]
    points = [
        _grid_point(
            base,
            dict(zip(keys, combination, strict=True)),
            base_path,
            source,
            preferences,
            options,
            checks,
        )
        for combination in itertools.product(*(values for _, values in grid))
    ]
    ids = [p.id for p in points]
    if len(set(ids)) != len(ids):
        raise InputError.at(source, "grid", dict(grid), "grid points that differ from each other")
    return Sweep(
        name=name,
        source=source,
        base=base_path,
        points=tuple(points),
        options=options,
        retries=retries,
        description=description,
    )


def default_sweep_path() -> Path:
    """The shipped dot-distance sweep, ``problems/sweeps/dot_distance.toml``."""
    root = Path(str(resources.files("drake_imit.problems")))
    return root / "sweeps" / "dot_distance.toml"


def load_sweep(path: str | Path | None = None) -> Sweep:
    """Load, validate and expand a sweep file.

    Parameters
    ----------
    path : str or Path or None
        A sweep TOML file; ``None`` is the shipped ``dot_distance`` sweep.

    Raises
    ------
    InputError
        Unreadable file, TOML syntax, an unknown key, a bad grid value or a grid
        point that is not a valid scenario (the message names file, field, value).
    """
    source = Path(path) if path is not None else default_sweep_path()
    data = read_toml(source, kind="sweep file")
    return sweep_from_dict(data, source=source)
