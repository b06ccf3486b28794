"""Sweeps: many scenarios through the full pipeline, on Dask distributed.

A sweep file (TOML) names a base scenario and a grid of edits; every grid point
is one complete scenario, run by :func:`run_point` in a worker process::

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

Execution (:func:`run_sweep`) ships plain scenario data to the workers and gets
plain dicts back (no Drake object crosses a process). Each finished point is
appended as one JSON line to ``results.jsonl`` (flushed and fsynced: a line is
complete or absent) and ``summary.json`` is rewritten atomically, so a crash
loses nothing already computed, and a rerun skips the points already done.
A point that still fails after ``retries`` re-runs (or kills its worker more
often than Dask's ``distributed.scheduler.allowed-failures``) goes to
``failures.jsonl`` and into the summary, and makes the exit status 1.

The summary is the robot's *substitution rate*, the measure Bekkering et al.
(2000) reported for children: of the contralateral demonstrations, the fraction
in which the robot did not imitate with the mirror arm (the demonstrator's
right arm maps to the robot's left arm) but with the arm on the dot's side, an
ipsilateral reach. It is tabulated per dot distance |y| and goal preference in
``substitution.md`` and plotted in ``substitution.png``.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import io
import itertools
import json
import logging
import math
import os
import re
import sys
import time
import uuid
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from drake_imit.io.scenario import (
    Scenario,
    load_scenario,
    resolve_scenario_path,
    scenario_from_dict,
)
from drake_imit.reproduction.candidates import mirror_arm
from drake_imit.util import atomic_io
from drake_imit.util.errors import DrakeImitError, InputError
from drake_imit.util.input_limits import MAX_GRID_POINTS, MAX_JSONL_BYTES, read_regular
from drake_imit.util.output_folder import check_output_folder, locked
from drake_imit.util.progress import bar
from drake_imit.util.progress import write as write_line
from drake_imit.util.toml_input import read_toml

DOTS_Y_KEY = "dots.y_m"
SWEEP_KEYS = ("name", "description", "base", "grid", "preferences", "simulate", "retries")
MAX_RETRIES = 10
LOCK_FILE = ".sweep.lock"
RECORD_KEYS = ("values", "dot_y_m", "conditions")
FAILURE_KEYS = ("values", "error")
RESULTS_FILE = "results.jsonl"
FAILURES_FILE = "failures.jsonl"
SUMMARY_FILE = "summary.json"
TABLE_FILE = "substitution.md"
PLOT_FILE = "substitution.png"
_SEGMENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)$")

Task = Callable[[str, dict[str, Any], dict[str, Any]], dict[str, Any]]
Progress = Callable[[str], None]


def _quiet(_: str) -> None:
    pass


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
        from drake_imit.checks.setup_checks import check_robot_setup, check_sensors
        from drake_imit.robot.model_source import check_scenario_models, model_files_digest

        models = (scenario.robot.model, scenario.demonstrator.model)
        if models not in self.models:
            check_scenario_models(scenario)
            try:
                self.models[models] = model_files_digest(models)
            except InputError as exc:
                raise InputError(f"{scenario.source}: {exc}") from None
        check_sensors(scenario.sensors, scenario.source)
        setup, best_reach = self._robot(scenario.robot)
        check_robot_setup(
            scenario.robot,
            scenario.scene,
            setup.rest_hand_m,
            setup.limits,
            best_reach,
            best_reach.rest_clearance,
            source=scenario.source,
        )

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
        _grid_point(base, dict(zip(keys, combination, strict=True)), base_path, source,
                    preferences, options, checks)
        for combination in itertools.product(*(values for _, values in grid))
    ]  # fmt: skip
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


# ---------------------------------------------------------------- the task


def compact_results(results: Mapping[str, Any]) -> list[dict[str, Any]]:
    """Per condition and preference, the choice and each candidate's J_tot.

    Parameters
    ----------
    results : dict
        The ``results.json`` dict of :func:`drake_imit.experiment.run_experiment`.

    Returns
    -------
    list of dict
        One per condition: ``id``, ``demonstrated_arm``, ``gesture``, ``dots``,
        ``mirror_arm`` and ``preferences`` = {name: {``chosen_arm``,
        ``chosen_gesture``, ``substitution`` (chosen arm != mirror arm),
        ``candidates`` [{``arm``, ``gesture``, ``J_tot``}], ``simulation``}}.
    """
    conditions = []
    for condition in results["conditions"]:
        mirror = mirror_arm(condition["demonstrated_arm"])
        preferences = {}
        for name, pref in condition["preferences"].items():
            chosen = pref["chosen"]
            preferences[name] = {
                "chosen_arm": chosen["arm"],
                "chosen_gesture": chosen["gesture"],
                "substitution": chosen["arm"] != mirror,
                "candidates": [
                    {"arm": c["arm"], "gesture": c["gesture"], "J_tot": float(c["J_tot"])}
                    for c in pref["candidates"]
                ],
                "simulation": pref.get("simulation"),
            }
        conditions.append(
            {
                "id": condition["id"],
                "demonstrated_arm": condition["demonstrated_arm"],
                "gesture": condition["gesture"],
                "dots": condition["dots"],
                "mirror_arm": mirror,
                "preferences": preferences,
            }
        )
    return conditions


def run_point(point_id: str, scenario_data: dict[str, Any], options: dict[str, Any]) -> dict:
    """Run one sweep point through the whole pipeline (in a worker process).

    Parameters
    ----------
    point_id : str
        The point's id (returned, so that a result names its point).
    scenario_data : dict
        A complete scenario table (plain TOML data).
    options : dict
        ``simulate`` (bool), ``preferences`` (list of names or None), ``source``
        (the base scenario's path, for relative model paths and messages).

    Returns
    -------
    dict
        Plain data: ``point_id``, ``conditions`` (see :func:`compact_results`),
        ``timings_s`` (the experiment's stage times, seconds) and ``worker``
        (host and process id).
    """
    from threadpoolctl import threadpool_limits

    from drake_imit.checks.setup_checks import naming_the_scenario
    from drake_imit.experiment import run_experiment

    source = Path(options["source"]) if options.get("source") else None
    scenario = scenario_from_dict(scenario_data, source=source)
    # One point per worker fills the cores: the point's own stages run serially
    # (parallel.fork_map in a worker) and BLAS on one thread.
    with threadpool_limits(limits=1), naming_the_scenario(scenario.source):
        experiment = run_experiment(
            scenario, preferences=options.get("preferences"), simulate=bool(options["simulate"])
        )
    return {
        "point_id": point_id,
        "conditions": compact_results(experiment.results),
        "timings_s": experiment.results["timings_s"],
        "warnings": experiment.results["warnings"],
        "worker": {"host": os.uname().nodename, "pid": os.getpid()},
    }


# ---------------------------------------------------------------- streaming to disk


def append_line(path: Path, record: Mapping[str, Any]) -> None:
    """Append one JSON line, flushed and fsynced: the line is complete or absent."""
    line = (canonical_json(atomic_io.finite_or_none(record)) + "\n").encode("utf-8")
    with open(path, "ab") as handle:
        handle.write(line)
        handle.flush()
        os.fsync(handle.fileno())


def read_lines(path: Path, required: Sequence[str] = ()) -> list[dict[str, Any]]:
    """The complete JSON lines of a ``.jsonl`` file; a truncated last line is cut off.

    A crash mid-append can leave a last line without its newline; it is removed
    from the file (so the next append starts a fresh line) and not returned.

    ``required``: keys every record must have (besides ``id``).

    Raises
    ------
    InputError
        If a complete line is not a JSON object with an id and the required
        keys (the file is not ours, or damaged), or the file is not a regular
        file or over :data:`~drake_imit.util.input_limits.MAX_JSONL_BYTES`.
    """
    if not path.exists() and not path.is_symlink():
        return []
    blob = read_regular(path, kind="sweep record file", limit=MAX_JSONL_BYTES)
    end = blob.rfind(b"\n") + 1
    if end < len(blob):
        os.truncate(path, end)
    records = []
    for number, line in enumerate(blob[:end].splitlines(), start=1):
        try:
            record = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            record = None
        if not isinstance(record, dict) or not isinstance(record.get("id"), str):
            raise InputError.at(path, f"line {number}", line[:60], "a JSON record with an id")
        missing = [key for key in required if key not in record]
        if missing:
            raise InputError.at(
                path, f"line {number}", line[:60], f"a record with {', '.join(required)}"
            )
        records.append(record)
    return records


# ---------------------------------------------------------------- summary


def substitution_rates(
    records: Sequence[Mapping[str, Any]],
) -> list[dict[str, Any]]:
    """Substitution rate per dot distance, goal preference and dots present or not.

    Parameters
    ----------
    records : sequence of dict
        Result records (``dot_y_m`` and ``conditions`` as written by
        :func:`run_sweep`).

    Returns
    -------
    list of dict
        Sorted by ``dot_y_m``, ``preference``, ``dots``: ``n_contralateral``
        (contralateral conditions over all points at that distance, e.g. seeds),
        ``n_substitutions`` and ``rate`` = their ratio.
    """
    counts: dict[tuple[float, str, bool], list[int]] = {}
    for record in records:
        y = round(float(record["dot_y_m"]), 9)
        for condition in record["conditions"]:
            if condition["gesture"] != "contralateral":
                continue
            for name, pref in condition["preferences"].items():
                tally = counts.setdefault((y, name, bool(condition["dots"])), [0, 0])
                tally[0] += 1
                tally[1] += int(bool(pref["substitution"]))
    return [
        {
            "dot_y_m": y,
            "preference": name,
            "dots": dots,
            "n_contralateral": n,
            "n_substitutions": k,
            "rate": k / n,
        }
        for (y, name, dots), (n, k) in sorted(counts.items())
    ]


def substitution_table(rates: Sequence[Mapping[str, Any]]) -> str:
    """Markdown table: one row per dot distance, one column per preference x dots."""
    columns = sorted({(r["preference"], r["dots"]) for r in rates}, key=lambda c: (c[0], not c[1]))
    cells = {(r["dot_y_m"], r["preference"], r["dots"]): r for r in rates}
    header = ["dot abs(y) (m)"] + [f"{p} ({'dots' if d else 'no dots'})" for p, d in columns]
    lines = [
        "# Substitution rate: contralateral demonstrations imitated with the ipsilateral arm",
        "",
        "| " + " | ".join(header) + " |",
        "|" + "---|" * len(header),
    ]
    for y in sorted({r["dot_y_m"] for r in rates}):
        row = [f"{y:.3f}"]
        for p, d in columns:
            cell = cells.get((y, p, d))
            row.append(
                f"{cell['rate']:.2f} ({cell['n_substitutions']}/{cell['n_contralateral']})"
                if cell
                else "-"
            )
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def wilson_interval(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The Wilson score interval (low, high) of a rate of ``k`` in ``n`` (95 % by default):
    honest for the few demonstrations a sweep point has (2 of 2 is not certainty)."""
    p, z2 = k / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    return max(centre - half, 0.0), min(centre + half, 1.0)


SERIES_OFFSET_CM = 0.18
"""How far apart (cm) the series' marks are drawn at one distance, so equal rates (all zero,
say) do not hide each other."""


def substitution_figure(rates: Sequence[Mapping[str, Any]]) -> Any:
    """Substitution rate against dot distance: per (preference, dots present) one series of
    marks, set slightly apart, each with its 95 % Wilson interval; no lines join the
    measured distances (nothing was measured between them)."""
    import numpy as np
    from matplotlib.figure import Figure

    figure = Figure(figsize=(8.0, 4.2), layout="constrained")
    axes = figure.add_subplot()
    series = [(p, d) for p in sorted({r["preference"] for r in rates}) for d in (True, False)]
    series = [(p, d) for p, d in series if any(r["preference"] == p and r["dots"] == d
                                               for r in rates)]  # fmt: skip
    for index, (preference, dots) in enumerate(series):
        rows = [r for r in rates if r["preference"] == preference and r["dots"] == dots]
        shift = SERIES_OFFSET_CM * (index - (len(series) - 1) / 2)
        x = np.array([100 * r["dot_y_m"] for r in rows]) + shift
        y = np.array([r["rate"] for r in rows])
        bounds = np.array([wilson_interval(r["n_substitutions"], r["n_contralateral"])
                           for r in rows])  # fmt: skip
        label = f"{preference.replace('_', ' ')}, {'dots' if dots else 'no dots'}"
        axes.errorbar(x, y, yerr=np.abs(bounds.T - y), fmt="o" if dots else "s", ms=5,
                      capsize=2, lw=0.8, ls="none", label=label)  # fmt: skip
    counts = sorted({r["n_contralateral"] for r in rates})
    axes.set_xlabel("dot distance from the mid-line |y| (cm)")
    axes.set_ylabel("substitution rate (95 % interval)")
    axes.set_ylim(-0.05, 1.05)
    axes.set_title("Contralateral demonstrations imitated with the other arm\n"
                   f"(each rate from {', '.join(map(str, counts))} demonstrations)",
                   fontsize=10)  # fmt: skip
    axes.grid(alpha=0.3)
    if rates:  # beside the axes: no mark or interval under it
        axes.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    return figure


def substitution_plot(rates: Sequence[Mapping[str, Any]]) -> bytes:
    """PNG of :func:`substitution_figure`."""
    buffer = io.BytesIO()
    substitution_figure(rates).savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def sweep_summary(
    sweep: Sweep, records: Sequence[Mapping[str, Any]], failures: Sequence[Mapping[str, Any]]
) -> dict[str, Any]:
    """The ``summary.json`` dict of a sweep's state on disk (only this sweep's points)."""
    ids = {p.id for p in sweep.points}
    done = {r["id"]: r for r in records if r["id"] in ids}
    failed = {f["id"]: f for f in failures if f["id"] in ids and f["id"] not in done}
    return {
        "sweep": sweep.name,
        "sweep_file": str(sweep.source) if sweep.source else None,
        "base": str(sweep.base),
        "n_points": len(ids),
        "n_done": len(done),
        "n_failed": len(failed),
        "n_pending": len(ids) - len(done) - len(failed),
        "complete": len(done) == len(ids),
        "failures": [
            {"id": f["id"], "values": f["values"], "error": f["error"]} for f in failed.values()
        ],
        "substitution": substitution_rates(list(done.values())),
    }


# ---------------------------------------------------------------- execution


@dataclass(frozen=True)
class SweepReport:
    """What one :func:`run_sweep` call did, and the sweep's state on disk after it.

    ``n_skipped`` points were already in ``results.jsonl``; ``n_computed`` ran
    and succeeded now; ``failures`` failed now after their retries.
    """

    out_dir: Path
    n_points: int
    n_skipped: int
    n_computed: int
    failures: tuple[dict[str, Any], ...]
    summary: dict[str, Any]
    elapsed_s: float
    computed_ids: tuple[str, ...] = field(default=())

    @property
    def complete(self) -> bool:
        """Whether every point of the sweep has a result on disk."""
        return bool(self.summary["complete"])

    @property
    def exit_status(self) -> int:
        """0 when every point is done, 1 otherwise (failures or an early stop)."""
        return 0 if self.complete else 1


@contextlib.contextmanager
def _dask_quietly() -> Iterator[None]:
    """Silence distributed's start-up, shutdown and worker-restart chatter, here only."""
    with warnings.catch_warnings():
        for module in ("distributed", "dask", "tornado", "bokeh"):
            warnings.filterwarnings("ignore", module=module)
        warnings.filterwarnings("ignore", category=ResourceWarning)
        yield


def _error_text(exc: BaseException) -> str:
    text = f"{type(exc).__name__}: {exc}"
    return text.splitlines()[0] if text else type(exc).__name__


def _run_serial(
    todo: Sequence[SweepPoint],
    sweep: Sweep,
    task: Task,
    on_result: Callable[[SweepPoint, dict], bool],
    on_failure: Callable[[SweepPoint, BaseException], bool],
) -> None:
    """In-process, one point after the other, with the same retry rule as Dask."""
    for point in todo:
        error: Exception | None = None
        for _ in range(sweep.retries + 1):
            try:
                result = task(point.id, point.scenario_data, dict(sweep.options))
            except Exception as exc:
                error = exc
            else:
                error = None
                break
        stop = on_failure(point, error) if error is not None else on_result(point, result)
        if stop:
            return


def _run_dask(
    todo: Sequence[SweepPoint],
    sweep: Sweep,
    task: Task,
    on_result: Callable[[SweepPoint, dict], bool],
    on_failure: Callable[[SweepPoint, BaseException], bool],
    *,
    scheduler: str | None,
    n_workers: int,
) -> None:
    """On a Dask cluster: a new local one, or the scheduler at ``scheduler``."""
    from distributed import Client, LocalCluster

    with _dask_quietly(), contextlib.ExitStack() as stack:
        if scheduler is None:
            cluster = stack.enter_context(
                LocalCluster(
                    n_workers=n_workers,
                    threads_per_worker=1,
                    processes=True,
                    dashboard_address=None,
                    silence_logs=logging.CRITICAL,  # each failure: one line, ours
                )
            )
            client = stack.enter_context(Client(cluster))
        else:
            try:
                client = stack.enter_context(Client(scheduler, timeout="10s"))
            except (OSError, TimeoutError, ValueError) as exc:
                raise InputError.at(
                    None, "--scheduler", scheduler, f"a reachable Dask scheduler ({exc})"
                ) from None
        run = uuid.uuid4().hex[:8]
        futures = {
            client.submit(
                task,
                point.id,
                point.scenario_data,
                dict(sweep.options),
                key=f"sweep-point-{point.id}-{run}",
                retries=sweep.retries,
                pure=False,
            ): point
            for point in todo
        }
        try:
            for future in _as_completed(client, futures, scheduler or "local"):
                point = futures[future]
                if future.status == "finished":
                    stop = on_result(point, future.result())
                else:
                    stop = on_failure(point, _failure_of(future))
                future.release()
                if stop:
                    break
        finally:
            client.cancel(list(futures))


WORKER_WAIT_S = 60.0
"""How long a sweep on Dask waits without a worker (none joined yet, or the last one left)
before it ends, exit 1, saying so; the points not run stay pending for a rerun."""
POLL_S = 1.0
"""How often a sweep waiting for its points looks at the scheduler's workers, seconds."""


def _as_completed(client: Any, futures: Iterable[Any], address: str) -> Iterator[Any]:
    """The futures as they finish; a DrakeImitError once the scheduler has had no worker
    for :data:`WORKER_WAIT_S` (a queue that would otherwise wait forever, saying nothing)."""
    from distributed import wait

    pending, idle_since = set(futures), None
    while pending:
        try:
            done, pending = wait(pending, timeout=POLL_S, return_when="FIRST_COMPLETED")
        except TimeoutError:  # none finished in this poll
            done = set()
        yield from done
        if done or _n_workers(client):
            idle_since = None
            continue
        idle_since = idle_since if idle_since is not None else time.monotonic()
        if time.monotonic() - idle_since >= WORKER_WAIT_S:
            raise DrakeImitError(
                f"the Dask scheduler {address} has had no worker for {WORKER_WAIT_S:g} s; "
                f"{len(pending)} point(s) not run (start workers, e.g. `dask worker "
                f"{address}`; a rerun resumes)"
            )


def _n_workers(client: Any) -> int:
    """Workers the scheduler has now (0 if it cannot be asked: it died)."""
    try:
        return len(client.scheduler_info(n_workers=-1).get("workers", {}))
    except Exception:  # a scheduler gone: distributed raises several types
        return 0


def _failure_of(future: Any) -> BaseException:
    """The error of a future that did not finish: its exception, or, for one the scheduler
    lost or cancelled (it died), an error saying so (distributed gives None)."""
    try:
        error = future.exception(timeout=POLL_S)
    except Exception as exc:  # a cancelled or lost future raises instead
        error = exc
    if error is None or not str(error):
        return RuntimeError(
            f"the point was lost: its Dask future is {future.status!r} (the scheduler "
            f"died or cancelled it{f', {type(error).__name__}' if error is not None else ''})"
        )
    return error


def run_sweep(
    sweep: Sweep,
    out_dir: str | Path,
    *,
    scheduler: str | None = None,
    n_workers: int = 2,
    task: Task = run_point,
    serial: bool = False,
    limit: int | None = None,
    progress: Progress = _quiet,
) -> SweepReport:
    """Run the points of a sweep not yet done, streaming results to ``out_dir``.

    Parameters
    ----------
    sweep : Sweep
    out_dir : str or Path
        Gets ``results.jsonl`` (one line per finished point), ``failures.jsonl``,
        ``summary.json``, ``substitution.md`` and ``substitution.png``.
    scheduler : str, optional
        Address of a running Dask scheduler; default: a new local cluster.
    n_workers : int
        Worker processes of the local cluster (one thread each).
    task : callable
        ``task(point_id, scenario_data, options) -> dict``, top-level and
        picklable; default :func:`run_point`. The dict must hold ``conditions``
        as :func:`compact_results` gives them.
    serial : bool
        Run in this process instead (same results; for checks and debugging).
    limit : int, optional
        Stop after this many points have finished (succeeded or failed) in this
        call; the rest stays pending for the next run.
    progress : callable
        Receives one line per finished point.

    Returns
    -------
    SweepReport
    """
    begin = time.perf_counter()
    if n_workers < 1:
        raise InputError.at(None, "--workers", n_workers, "at least 1 worker")
    out = _sweep_folder(out_dir)
    with locked(out / LOCK_FILE, out):  # a second sweep into this folder fails at once
        state = _SweepState(sweep, out, limit, progress)
        state.records = _verified(state.records, sweep, progress)
        done = {r["id"] for r in state.records}
        todo = [p for p in sweep.points if p.id not in done]
        n_skipped = len(sweep.points) - len(todo)
        if n_skipped:
            progress(
                f"{n_skipped} of {len(sweep.points)} points already done in {state.results_path}"
            )
        state.finished()
        if todo:
            with bar(len(todo), "sweep points", unit="points") as advance:
                on_result, on_failure = state.callbacks(advance)
                if serial:
                    _run_serial(todo, sweep, task, on_result, on_failure)
                else:
                    _run_dask(todo, sweep, task, on_result, on_failure,
                              scheduler=scheduler, n_workers=n_workers)  # fmt: skip
        summary = sweep_summary(sweep, state.records, state.failures)
        atomic_io.write_json(out / SUMMARY_FILE, summary)
        atomic_io.write_text(out / TABLE_FILE, substitution_table(summary["substitution"]))
        atomic_io.write_bytes(out / PLOT_FILE, substitution_plot(summary["substitution"]))
        return SweepReport(
            out_dir=out,
            n_points=len(sweep.points),
            n_skipped=n_skipped,
            n_computed=len(state.computed),
            failures=tuple(state.failed_now),
            summary=summary,
            elapsed_s=time.perf_counter() - begin,
            computed_ids=tuple(state.computed),
        )


def _verified(records: list[dict], sweep: Sweep, progress: Progress) -> list[dict]:
    """The records that are what they claim: the result of a point of ``sweep`` with that
    point's values. Any other (edited, or left by a sweep of other points) is not reused."""
    points = {point.id: canonical_json(point.values) for point in sweep.points}
    kept = [r for r in records if points.get(r["id"]) == canonical_json(r["values"])]
    if len(kept) < len(records):
        progress(f"{len(records) - len(kept)} result line(s) not of this sweep's points: redone")
    return kept


def _sweep_folder(out_dir: str | Path) -> Path:
    """The sweep folder, created; an InputError saying why when it cannot be."""
    check_output_folder(out_dir)
    return atomic_io.ensure_writable_dir(out_dir)


class _SweepState:
    """What a running sweep has on disk and has done in this call.

    Each finished point is appended to ``results.jsonl`` (or ``failures.jsonl``)
    at once and the summary rewritten, so a crash loses nothing already computed.
    """

    def __init__(self, sweep: Sweep, out: Path, limit: int | None, progress: Progress) -> None:
        self.sweep, self.out, self.limit, self.progress = sweep, out, limit, progress
        self.results_path, self.failures_path = out / RESULTS_FILE, out / FAILURES_FILE
        self.records = read_lines(self.results_path, RECORD_KEYS)
        self.failures = read_lines(self.failures_path, FAILURE_KEYS)
        self.computed: list[str] = []
        self.failed_now: list[dict[str, Any]] = []

    def finished(self) -> bool:
        """Rewrite the summary; whether this call has reached its ``limit`` of points."""
        summary = sweep_summary(self.sweep, self.records, self.failures)
        atomic_io.write_json(self.out / SUMMARY_FILE, summary)
        return self.limit is not None and len(self.computed) + len(self.failed_now) >= self.limit

    def on_result(self, point: SweepPoint, result: dict[str, Any]) -> bool:
        record = {**result, "id": point.id, "values": point.values, "dot_y_m": point.dot_y_m}
        append_line(self.results_path, record)
        self.records.append(json.loads(canonical_json(atomic_io.finite_or_none(record))))
        self.computed.append(point.id)
        n = len(self.sweep.points)
        self.progress(f"[{len(self.records)}/{n}] {canonical_json(point.values)} done")
        return self.finished()

    def on_failure(self, point: SweepPoint, exc: BaseException) -> bool:
        failure = {"id": point.id, "values": point.values, "error": _error_text(exc)}
        append_line(self.failures_path, failure)
        self.failures.append(failure)
        self.failed_now.append(failure)
        self.progress(f"FAILED {canonical_json(point.values)}: {failure['error']}")
        return self.finished()

    def callbacks(
        self, advance: Callable[[], None]
    ) -> tuple[
        Callable[[SweepPoint, dict[str, Any]], bool], Callable[[SweepPoint, BaseException], bool]
    ]:
        """``on_result`` and ``on_failure`` that also advance a progress bar."""

        def result_shown(point: SweepPoint, result: dict[str, Any]) -> bool:
            advance()
            return self.on_result(point, result)

        def failure_shown(point: SweepPoint, exc: BaseException) -> bool:
            advance()
            return self.on_failure(point, exc)

        return result_shown, failure_shown

    # ---------------------------------------------------------------- command and benchmark


def check_scheduler_address(address: str) -> None:
    """Refuse a ``--scheduler`` address Dask cannot connect to (a scheme it does not know)."""
    from distributed.comm import parse_address
    from distributed.comm.registry import get_backend

    try:
        scheme, location = parse_address(address)
        get_backend(scheme)
    except ValueError as exc:
        raise InputError.at(None, "--scheduler", address, f"a Dask address ({exc})") from None
    if not location:
        raise InputError.at(None, "--scheduler", address, "a Dask address, e.g. tcp://host:8786")


def sweep_command(
    sweep_path: str | Path | None, out: str | Path, scheduler: str | None, workers: int
) -> int:
    """``drake-imit sweep SWEEP.toml --out DIR [--scheduler ADDRESS] [--workers N]``.

    Prints the substitution table; returns 0 when every point is done, 1 when
    some failed (they are listed on stderr and in ``summary.json``).
    """
    if scheduler is not None:
        check_scheduler_address(scheduler)
    if workers < 1:  # before anything is announced
        raise InputError.at(None, "--workers", workers, "at least 1 worker")
    sweep = load_sweep(sweep_path)
    todo = len(sweep.points)
    where = scheduler or f"a local Dask cluster of {workers} workers"
    print(f"sweep {sweep.name}: {todo} points on {where}", file=sys.stderr, flush=True)

    def progress(line: str) -> None:
        write_line(f"  {line}")  # above the bar, if one is drawn

    report = run_sweep(sweep, out, scheduler=scheduler, n_workers=workers, progress=progress)
    print(substitution_table(report.summary["substitution"]), end="")
    print(
        f"\n{report.n_computed} computed, {report.n_skipped} skipped (done before), "
        f"{len(report.failures)} failed in {report.elapsed_s:.1f} s; wrote {report.out_dir}/"
    )
    for failure in report.summary["failures"]:
        print(
            f"drake-imit: point {canonical_json(failure['values'])} failed: {failure['error']}",
            file=sys.stderr,
        )
    return report.exit_status


class SweepBenchError(DrakeImitError):
    """A sweep benchmark in which points failed: it has no throughput to report."""


def bench_sweep(
    sweep: Sweep,
    n_workers_list: Sequence[int] = (1, 2),
    *,
    task: Task = run_point,
    max_points: int | None = None,
) -> dict[str, Any]:
    """Throughput of a sweep on local clusters of 1, 2, ... workers.

    Each run starts from an empty folder (nothing skipped) and includes the
    cluster's start-up. Reports numbers; it does not judge them. A run in which
    a point failed measures nothing (the throughput of failures), so it ends the
    benchmark with a :class:`SweepBenchError` naming the first failure.

    Parameters
    ----------
    sweep : Sweep
    n_workers_list : sequence of int
    task : callable
        The task (default :func:`run_point`, the full pipeline).
    max_points : int, optional
        Only the first points of the grid (a shorter benchmark).

    Returns
    -------
    dict
        ``{"sweep", "n_points", "cpu_count", "runs": [{"n_workers", "elapsed_s",
        "scenarios_per_minute", "n_failed"}], "speed_up", "substitution"}``;
        ``speed_up`` is the last run's throughput over the first's,
        ``substitution`` the last run's substitution rates (as in ``summary.json``).

    Raises
    ------
    SweepBenchError
        If a point of any run failed.
    """
    import tempfile

    if max_points is not None and max_points < 1:
        raise InputError.at(None, "max_points", max_points, "at least 1 point (or None: all)")
    points = sweep.points[:max_points] if max_points is not None else sweep.points
    bench = Sweep(
        name=sweep.name,
        source=sweep.source,
        base=sweep.base,
        points=points,
        options=sweep.options,
        retries=sweep.retries,
    )
    runs = []
    for n_workers in n_workers_list:
        with tempfile.TemporaryDirectory(prefix="drake-imit-bench-") as folder:
            report = run_sweep(bench, folder, n_workers=n_workers, task=task)
        if report.failures or report.n_computed != len(points):
            errors = [f["error"] for f in report.failures] or ["stopped early"]
            raise SweepBenchError(
                f"sweep bench on {n_workers} worker(s): {len(points) - report.n_computed} of "
                f"{len(points)} points did not finish; first error: {errors[0]}"
            )
        runs.append(
            {
                "n_workers": n_workers,
                "elapsed_s": report.elapsed_s,
                "scenarios_per_minute": 60.0 * report.n_computed / report.elapsed_s,
                "n_failed": len(report.failures),
            }
        )
    first, last = runs[0]["scenarios_per_minute"], runs[-1]["scenarios_per_minute"]
    return {
        "sweep": sweep.name,
        "n_points": len(points),
        "cpu_count": os.cpu_count(),
        "runs": runs,
        "speed_up": last / first if first > 0 else math.nan,
        "substitution": report.summary["substitution"],
    }
