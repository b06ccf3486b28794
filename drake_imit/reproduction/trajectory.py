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

Beside each CSV, the same samples for robot software
(``reproductions/<file>.joint_trajectory.json``), shaped as a ROS
``trajectory_msgs/JointTrajectory``: every URDF joint of both arms (left, then
right, shoulder to hand; the idle arm at rest) with positions (rad), velocities
(rad/s) and ``time_from_start`` as ``{sec, nanosec}``::

    {"joint_names": ["left_shoulder_pitch", ...],
     "points": [{"positions": [...], "velocities": [...],
                 "time_from_start": {"sec": 0, "nanosec": 10000000}}, ...]}

The velocities are those of the curve the simulation check tracks: the cubic
spline through the positions with continuous second derivatives and zero
velocity at both ends (:func:`clamped_velocities`); a cubic Hermite curve through
the exported positions and velocities is that spline. The simulation check is
run on this object itself (``checks.simulation.simulate_exported``).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from drake_imit.io.scenario import ARMS, BodySpec
from drake_imit.robot.description import ArmLayout, describe_body
from drake_imit.util import atomic_io
from drake_imit.util.errors import InputError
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


ROS_SUFFIX = ".joint_trajectory.json"
"""The ``JointTrajectory``-shaped export's name ends so, beside the CSV of the same stem."""


def ros_file_name(csv_name: str) -> str:
    """The ``JointTrajectory`` export beside the CSV ``csv_name`` (same folder and stem)."""
    return str(Path(csv_name).with_suffix(ROS_SUFFIX))


def clamped_velocities(time_s: np.ndarray, samples: np.ndarray) -> np.ndarray:
    """Velocities (n, m) of the C2 cubic spline through samples (n, m) at ``time_s`` (n,) s
    with zero velocity at both ends (Drake's ``CubicWithContinuousSecondDerivatives``)."""
    from scipy.interpolate import CubicSpline

    samples = np.asarray(samples, dtype=float)
    zero = np.zeros(samples.shape[1])
    spline = CubicSpline(time_s, samples, axis=0, bc_type=((1, zero), (1, zero)))
    return spline(time_s, 1)


@dataclass(frozen=True, eq=False)
class JointTrajectory:
    """Both arms' URDF joints sampled in time: what is exported and what is simulated.

    Attributes
    ----------
    joint_names : tuple of str
        URDF joint names (m,): the left arm's, then the right arm's, shoulder to hand.
    time_s : array, shape (n,)
        Strictly increasing, from 0, seconds.
    positions : array, shape (n, m)
        URDF joint angles, radians.
    velocities : array, shape (n, m)
        Joint velocities, rad/s (:func:`clamped_velocities` of ``positions``).
    """

    joint_names: tuple[str, ...]
    time_s: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray

    def columns(self, names: Sequence[str]) -> np.ndarray:
        """The positions (n, len(names)) of the joints ``names``, radians."""
        index = [self.joint_names.index(name) for name in names]
        return self.positions[:, index]

    def as_ros(self) -> dict[str, Any]:
        """The ``trajectory_msgs/JointTrajectory`` fields (module docstring) as plain data."""
        points = []
        for t, q, v in zip(self.time_s, self.positions, self.velocities, strict=True):
            nanoseconds = round(float(t) * 1e9)
            points.append(
                {
                    "positions": [float(x) for x in q],
                    "velocities": [float(x) for x in v],
                    "time_from_start": {
                        "sec": nanoseconds // 10**9,
                        "nanosec": nanoseconds % 10**9,
                    },
                }
            )
        return {"joint_names": list(self.joint_names), "points": points}

    @classmethod
    def from_ros(cls, data: Any, source: Path | None = None) -> JointTrajectory:
        """Read back :meth:`as_ros` (``source``: the file, for messages).

        Raises
        ------
        InputError
            A field missing, of the wrong length, not finite, or times not increasing.
        """
        names = data.get("joint_names") if isinstance(data, dict) else None
        if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
            raise InputError.at(source, "joint_names", names, "a list of joint names")
        points = data.get("points")
        if not isinstance(points, list) or len(points) < 2:
            raise InputError.at(source, "points", type(points).__name__, ">= 2 points")
        rows = []
        for i, point in enumerate(points):
            try:
                stamp = point["time_from_start"]
                q = np.asarray(point["positions"], dtype=float)
                v = np.asarray(point["velocities"], dtype=float)
                t = int(stamp["sec"]) + int(stamp["nanosec"]) * 1e-9
            except (KeyError, TypeError, ValueError):
                raise InputError.at(
                    source,
                    f"points[{i}]",
                    point,
                    "positions, velocities and time_from_start {sec, nanosec}",
                ) from None
            if q.shape != (len(names),) or v.shape != q.shape or not np.all(np.isfinite([*q, *v])):
                raise InputError.at(source, f"points[{i}]", point, f"{len(names)} finite values")
            rows.append((t, q, v))
        time_s = np.array([r[0] for r in rows])
        if np.any(np.diff(time_s) <= 0):
            raise InputError.at(source, "points.time_from_start", "not increasing", "increasing")
        return cls(
            tuple(names), time_s, np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
        )


def joint_trajectory(
    layouts: Mapping[str, ArmLayout],
    arm: str,
    time_s: np.ndarray,
    joint_angles: np.ndarray,
    rest_posture: np.ndarray,
) -> JointTrajectory:
    """Both arms' URDF joints of a one-arm reproduction.

    Parameters
    ----------
    layouts : mapping arm -> ArmLayout
        Both arms' URDF joints.
    arm : {"left", "right"}
        The moving arm; the other holds ``rest_posture``.
    time_s : array, shape (n,)
        Sample times, seconds (shifted to start at 0).
    joint_angles : array, shape (n, 4)
        Anatomical angles of the moving arm, radians.
    rest_posture : array, shape (4,)
        Anatomical rest posture, radians.
    """
    t = np.asarray(time_s, dtype=float)
    Q = np.asarray(joint_angles, dtype=float)
    rest = np.broadcast_to(np.asarray(rest_posture, dtype=float), Q.shape)
    parts = [layouts[a].to_urdf(Q if a == arm else rest) for a in ARMS]
    positions = np.concatenate(parts, axis=1)
    names = tuple(name for a in ARMS for name in layouts[a].joints)
    return JointTrajectory(names, t - t[0], positions, clamped_velocities(t - t[0], positions))


def exported_trajectory(
    robot: BodySpec, arm: str, time_s: np.ndarray, joint_angles: np.ndarray
) -> JointTrajectory:
    """:func:`joint_trajectory` of the scenario's robot (``[robot]``, its URDF joints and rest
    posture): the ``JointTrajectory`` export, and what the simulation check runs."""
    description = describe_body(robot)
    layouts = {a: description.arm(a) for a in ARMS}
    return joint_trajectory(layouts, arm, time_s, joint_angles, np.asarray(robot.rest_posture))


def write_joint_trajectory(path: Path, trajectory: JointTrajectory) -> Path:
    """Write :meth:`JointTrajectory.as_ros` as compact JSON, atomically."""
    text = json.dumps(trajectory.as_ros(), separators=(",", ":"), allow_nan=False)
    return atomic_io.write_text(path, text + "\n")


def read_joint_trajectory(path: Path) -> JointTrajectory:
    """A ``JointTrajectory`` export read back (for scripts and tests)."""
    path = Path(path)
    return JointTrajectory.from_ros(json.loads(path.read_text(encoding="utf-8")), path)
