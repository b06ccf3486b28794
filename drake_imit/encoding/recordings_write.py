"""Writing a demonstration set in the folder format of ``encoding.recordings``
(``docs/demonstrations.md``): the manifest and one joint and one vision CSV per
demonstration, degrees written to round-trip exactly.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drake_imit.encoding.demonstration import Demonstration
from drake_imit.encoding.recordings import (
    FORMAT,
    FORMAT_VERSION,
    MANIFEST,
    UNITS,
    _check_rate,
    _float_text,
    degree_text,
    joint_columns,
    vision_columns,
)
from drake_imit.io.scenario import Scenario, Sensors
from drake_imit.util.atomic_io import ensure_writable_dir, write_text
from drake_imit.util.errors import InputError


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # JSON string escapes are valid TOML basic strings
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(item) for item in value) + "]"
    raise TypeError(f"cannot write {value!r} to TOML")


def _rate_of(times: Sequence[NDArray], what: str) -> float:
    """Nominal rate (Hz, 6 significant digits) from the median time step of all demonstrations."""
    steps = np.concatenate([np.diff(t) for t in times if len(t) > 1])
    if steps.size == 0:
        raise InputError.at("<demonstrations>", what, "fewer than 2 samples", "a rate")
    return float(f"{1.0 / np.median(steps):.6g}")


def _joints_text(demo: Demonstration) -> str:
    lines = [",".join(joint_columns())]
    angles = demo.joint_angles.reshape(len(demo.joint_time_s), 8)
    for t, row in zip(demo.joint_time_s, angles, strict=True):
        lines.append(",".join([repr(float(t)), *(degree_text(float(a)) for a in row)]))
    return "\n".join(lines) + "\n"


def _vision_text(demo: Demonstration) -> str:
    lines = [",".join(vision_columns(demo.dot_names))]
    points = np.concatenate([demo.hand_positions, demo.dot_positions], axis=1)
    points = points.reshape(len(demo.vision_time_s), -1)
    for t, row in zip(demo.vision_time_s, points, strict=True):
        lines.append(",".join([repr(float(t)), *(_float_text(v) for v in row)]))
    return "\n".join(lines) + "\n"


def _checked_rates(demos: Sequence[Demonstration], sensors: Sensors | None) -> dict[str, float]:
    """The set's nominal rates (Hz): the sensors', or without them the median sample steps
    of ``demos``; every demonstration's time stamps checked against them."""
    if sensors is not None:
        rates = {"joints_hz": sensors.joint_rate_hz, "vision_hz": sensors.vision_rate_hz}
    else:
        rates = {
            "joints_hz": _rate_of([d.joint_time_s for d in demos], "joint_time_s"),
            "vision_hz": _rate_of([d.vision_time_s for d in demos], "vision_time_s"),
        }
    for index, demo in enumerate(demos):
        where = f"demonstrations[{index}]"
        _check_rate(demo.joint_time_s, rates["joints_hz"], where, "joint_time_s")
        _check_rate(demo.vision_time_s, rates["vision_hz"], where, "vision_time_s")
    return rates


def _manifest_header(
    dot_names: tuple[str, ...],
    rates: dict[str, float],
    sensors: Sensors | None,
    origin: tuple[str, int] | None,
) -> list[str]:
    """The manifest's lines before its ``[[demonstrations]]``: format, origin (scenario
    name and seed), dots, units, rates and the sensors' noise (the last two when given)."""
    lines = [
        "# drake-imit demonstration set (format: docs/demonstrations.md)",
        f"format = {_toml_value(FORMAT)}",
        f"format_version = {FORMAT_VERSION}",
    ]
    if origin is not None:
        lines += [f"scenario = {_toml_value(origin[0])}", f"seed = {origin[1]}"]
    lines += [f"dot_names = {_toml_value(list(dot_names))}", "", "[units]"]
    lines += [f"{key} = {_toml_value(value)}" for key, value in UNITS.items()]
    lines += ["", "[rates]"] + [f"{key} = {_toml_value(float(v))}" for key, v in rates.items()]
    if sensors is not None:
        noise = {
            "joint_deg": float(degree_text(sensors.joint_noise)),
            "vision_m": sensors.vision_noise_m,
            "missed_detection_probability": sensors.missed_detection_probability,
        }
        lines += ["", "[noise]"] + [f"{key} = {_toml_value(v)}" for key, v in noise.items()]
    return lines


def write_demonstrations(
    demos: Sequence[Demonstration], folder: str | Path, *, scenario: Scenario | None = None
) -> Path:
    """Write a demonstration set as a folder (format: see the module docstring).

    Parameters
    ----------
    demos : sequence of Demonstration
        At least one; those with dots must all name the same dots.
    folder : str or Path
        Created if needed. Existing files of the same names are replaced.
    scenario : Scenario, optional
        Gives the nominal rates, the noise, the scenario name and seed; without
        it the rates are the median sample steps of ``demos``.

    Returns
    -------
    Path
        The folder.

    Raises
    ------
    InputError
        No demonstrations, disagreeing dot names, time stamps off the rate, or
        an unwritable folder.
    """
    demos = tuple(demos)
    if not demos:
        raise InputError.at("<demonstrations>", "demos", [], "at least one demonstration")
    names = {demo.dot_names for demo in demos if demo.dots_present}
    if len(names) > 1:
        raise InputError.at("<demonstrations>", "dot_names", sorted(names), "the same dots")
    dot_names = next(iter(names)) if names else ()
    sensors = scenario.sensors if scenario is not None else None
    rates = _checked_rates(demos, sensors)
    out = ensure_writable_dir(folder)
    width = max(3, len(str(len(demos) - 1)))
    origin = (scenario.name, scenario.seed) if scenario is not None else None
    lines = _manifest_header(dot_names, rates, sensors, origin)
    for index, demo in enumerate(demos):
        stem = f"{index:0{width}d}"
        joints_file, vision_file = f"{stem}_joints.csv", f"{stem}_vision.csv"
        write_text(out / joints_file, _joints_text(demo))
        write_text(out / vision_file, _vision_text(demo))
        lines += ["", "[[demonstrations]]", f"id = {index}", f"arm = {_toml_value(demo.arm)}"]
        if demo.gesture is not None:
            lines.append(f"gesture = {_toml_value(demo.gesture)}")
        lines += [
            f"dots_present = {_toml_value(demo.dots_present)}",
            f"joints_file = {_toml_value(joints_file)}",
            f"vision_file = {_toml_value(vision_file)}",
        ]
    write_text(out / MANIFEST, "\n".join(lines) + "\n")
    return out
