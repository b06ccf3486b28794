"""The reproduction as a robot trajectory: dense samples, motion checks, the CSV export.

A reproduction is scored, simulated and exported as one curve: the PCHIP
interpolation of the program's knots (``pchip.densify``), sampled every
``EXPORT_STEP_S`` from 0 and held at its final posture past the end of the
motion (it ends at rest). A reproduction that is the baseline's own (the warm
start, kept when every solver failed) is its dense roll-out, interpolated the
same way.

CSV (``reproductions/<file>.csv``, one per candidate per setting)::

    time_s,left_shoulder_pitch_rad,left_shoulder_roll_rad,left_humeral_rotation_rad,left_elbow_rad
    0.00,-0.349066,0.174533,0.000000,1.919862
    0.01,...

``time_s`` from 0 every 10 ms, then each URDF joint of the moving arm in radians
(``<urdf joint name>_rad``), from shoulder to hand; the idle arm stays at rest.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from drake_imit.robot.description import ArmLayout
from drake_imit.util import atomic_io
from drake_imit.util.pchip import densify

EXPORT_STEP_S = 0.01
"""Sample period of an exported (and simulated) trajectory, seconds."""


def sample_times(duration_s: float) -> np.ndarray:
    """Times (n,) s every ``EXPORT_STEP_S`` from 0 through the end of the motion."""
    n = math.ceil(float(duration_s) / EXPORT_STEP_S - 1e-9) + 1
    return EXPORT_STEP_S * np.arange(n)


def dense_motion(
    knot_times: np.ndarray, knots: np.ndarray, time_s: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The trajectory through knots (K, 4) rad at ``knot_times`` (K,) s, every 10 ms.

    Returns
    -------
    time_s : array, shape (n,), seconds
    joint_angles : array, shape (n, 4), anatomical, radians (held past the last knot)
    """
    knot_times = np.asarray(knot_times, dtype=float)
    t = sample_times(knot_times[-1]) if time_s is None else np.asarray(time_s, dtype=float)
    return t, densify(knot_times, np.asarray(knots, dtype=float), np.minimum(t, knot_times[-1]))


@dataclass(frozen=True)
class MotionCheck:
    """How a trajectory ends and how hard it accelerates (finite differences, 10 ms).

    Attributes
    ----------
    final_speed_rad_s : float
        Largest joint speed over the last sample interval.
    max_acceleration_rad_s2 : float
        Largest |joint acceleration| anywhere (second differences).
    """

    final_speed_rad_s: float
    max_acceleration_rad_s2: float

    def as_dict(self) -> dict:
        return {
            "final_speed_rad_s": self.final_speed_rad_s,
            "max_acceleration_rad_s2": self.max_acceleration_rad_s2,
        }


def motion_check(time_s: np.ndarray, joint_angles: np.ndarray) -> MotionCheck:
    """The :class:`MotionCheck` of samples (n,) s, (n, 4) rad (uniform, n >= 3)."""
    t = np.asarray(time_s, dtype=float)
    Q = np.asarray(joint_angles, dtype=float)
    dt = float(np.mean(np.diff(t)))
    speed = np.abs(Q[-1] - Q[-2]) / dt
    accel = np.abs(np.diff(Q, n=2, axis=0)) / dt**2
    return MotionCheck(float(np.max(speed)), float(np.max(accel, initial=0.0)))


def joint_columns(layout: ArmLayout) -> list[str]:
    """The CSV's joint columns of the moving arm: ``<URDF joint>_rad``, shoulder to hand."""
    return [f"{joint}_rad" for joint in layout.joints]


def file_name(condition_id: str, setting: str, arm: str, gesture: str) -> str:
    """``reproductions/<condition>__<setting>__<arm>-<gesture>.csv``, every part reduced to
    letters, digits, ``-``, ``_`` and ``.`` (setting names come from scenario files)."""
    parts = [re.sub(r"[^A-Za-z0-9_.-]", "_", p) for p in (condition_id, setting)]
    return f"reproductions/{parts[0]}__{parts[1]}__{arm}-{gesture}.csv"


def write_trajectory(
    path: Path, layout: ArmLayout, time_s: np.ndarray, joint_angles: np.ndarray
) -> Path:
    """Write the CSV (module docstring) of anatomical samples (n, 4) rad of the arm of
    ``layout``, atomically (every joint of the arm; held ones at their angle)."""
    Q = layout.to_urdf(np.asarray(joint_angles, dtype=float))
    lines = [",".join(["time_s", *joint_columns(layout)])]
    lines += [
        ",".join([f"{t:.2f}", *(f"{v:.6f}" for v in row)]) for t, row in zip(time_s, Q, strict=True)
    ]
    atomic_io.write_text(path, "\n".join(lines) + "\n")
    return path


def read_trajectory(path: Path) -> tuple[list[str], np.ndarray]:
    """The columns and the (n, 1 + joints) values of an exported CSV (for scripts and tests)."""
    with open(path, encoding="utf-8") as stream:
        header = stream.readline().strip().split(",")
        data = np.loadtxt(stream, delimiter=",", ndmin=2)
    return header, data
