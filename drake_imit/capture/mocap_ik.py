"""The demonstrator's arm model scaled to a subject, and inverse kinematics on it.

:func:`scaled_arm_model` writes the demonstrator's URDF (``human_arms.urdf``)
with the subject's segment lengths (shoulder breadth, upper arm, forearm,
hand), measured from the markers, and welds its torso where the subject's
shoulders are. :func:`solve_arm_angles` turns marker positions into the four
anatomical angles of one arm, frame by frame:

- Every marker is a point fixed on the model's forearm (the elbow's flexion
  axis is the forearm frame's y axis; the styloids lie across the forearm at
  the wrist, the fingertip at the hand frame), so 4 angles are fitted to up to
  5 points: ``min sum |p_i(q) - m_i|^2 + lambda |q - q_guess|^2`` within the
  joint limits.
- The first frame is solved by Drake's ``InverseKinematics`` (a
  ``PositionCost`` per marker, the model's joint limits; starts tried until
  the markers fit within :data:`FIRST_FRAME_RMS_M`). Frames every
  1 / :data:`WARM_START_HZ` are then solved in turn by damped Gauss-Newton
  steps on the same cost, each warm started at the last; every frame starts
  from those (interpolated) and all are refined together, batched
  (``clearance.PointKinematics``: the plant's own chain in numpy, tested
  against Drake's FK and Jacobians). A frame whose markers are all missing
  gets NaN angles (bridged later by the resampling spline). The import rate,
  measured, is in ``docs/mocap.md``.

Lengths in metres, angles in radians (anatomical convention of
``docs/internals.md``).
"""

from __future__ import annotations

import math
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from pydrake.multibody.inverse_kinematics import InverseKinematics
from pydrake.solvers import Solve

from drake_imit.robot.robot_model import ArmKinematics, model_path
from drake_imit.util.errors import InputError

if TYPE_CHECKING:
    from drake_imit.robot.clearance import PointKinematics
from drake_imit.io.scenario import ARMS

__all__ = [
    "ArmPoints",
    "SegmentLengths",
    "scaled_arm_model",
    "solve_arm_angles",
    "torso_pose",
]

WARM_START_HZ = 10.0
"""Frames this far apart are solved in turn, each warm started at the last, Hz."""
FIRST_FRAME_RMS_M = 0.01
"""The first frame's IK stops trying starts once the markers fit this well (RMS), metres."""
GAUSS_NEWTON_STEPS = 8
"""At most this many damped Gauss-Newton steps per frame."""
KEY_FRAME_STEPS = 8
"""At most this many steps per key frame of the warm-start chain: a key frame is only a
start for the batched refinement, which then takes its full steps (the chain is most of
the import's time, one small solve per key frame)."""
STEP_TOLERANCE_RAD = 1e-7
"""A frame is done when the step is below this, radians."""
SMOOTHING_WEIGHT = 1e-4
"""lambda: pull towards the previous frame's angles, m^2/rad^2 (resolves a lone fingertip)."""
LATERAL = {"left": 1.0, "right": -1.0}
"""The side of the forearm frame's y axis that is lateral, per arm (at anatomical zero,
the arm hangs and y points to the person's left)."""


@dataclass(frozen=True)
class SegmentLengths:
    """One arm's segments, metres.

    Attributes
    ----------
    upper_arm_m : float
        Shoulder joint centre to elbow centre.
    forearm_m : float
        Elbow centre to wrist centre.
    hand_m : float
        Wrist centre to fingertip.
    elbow_width_m, wrist_width_m : float
        Epicondyle to epicondyle, styloid to styloid.
    """

    upper_arm_m: float
    forearm_m: float
    hand_m: float
    elbow_width_m: float
    wrist_width_m: float


@dataclass(frozen=True)
class ArmPoints:
    """Where each marker of one arm sits on the model's forearm frame.

    ``points`` maps a canonical marker (``"ELBOW_LAT"``, ..., ``"FINGERTIP"``)
    to p_FQ, shape (3,), metres, in ``<arm>_forearm``.
    """

    arm: str
    points: Mapping[str, NDArray[np.float64]]

    @classmethod
    def of(cls, arm: str, lengths: SegmentLengths) -> ArmPoints:
        """The marker points of an arm of these lengths."""
        lat = LATERAL[arm]
        e, w = lengths.elbow_width_m / 2, lengths.wrist_width_m / 2
        f, h = lengths.forearm_m, lengths.hand_m
        points = {
            "ELBOW_LAT": np.array([0.0, lat * e, 0.0]),
            "ELBOW_MED": np.array([0.0, -lat * e, 0.0]),
            "WRIST_RAD": np.array([f, lat * w, 0.0]),
            "WRIST_ULN": np.array([f, -lat * w, 0.0]),
            "ELBOW": np.zeros(3),
            "WRIST": np.array([f, 0.0, 0.0]),
            "FINGERTIP": np.array([f + h, 0.0, 0.0]),
        }
        return cls(arm, points)


def torso_pose(shoulders_m: NDArray) -> tuple[NDArray[np.float64], float]:
    """The torso's position (3,) in W, metres, and yaw, radians, from both shoulder centres.

    Parameters
    ----------
    shoulders_m : array, shape (2, 3)
        Left and right shoulder joint centres in W, metres.

    Returns
    -------
    position : the mid-point (the model's torso origin)
    yaw : the rotation about z that turns the model's +y (its left) towards the left shoulder
    """
    left, right = np.asarray(shoulders_m, dtype=float)
    across = left - right
    yaw = math.atan2(across[1], across[0]) - math.pi / 2
    return 0.5 * (left + right), yaw


def scaled_arm_model(
    model: str | Path,
    lengths: Mapping[str, SegmentLengths],
    shoulder_breadth_m: float,
    folder: Path,
) -> Path:
    """Write the demonstrator's URDF scaled to a subject's segments into ``folder``.

    Parameters
    ----------
    model : str or Path
        The demonstrator's URDF (``human_arms.urdf``): joints ``<arm>_shoulder_pitch``
        (at ``(0, +-b/2, 0)``), ``<arm>_elbow``, ``<arm>_wrist``, ``<arm>_fingertip``
        along the link's x axis, as in ``models/human_arms.urdf``.
    lengths : mapping arm -> SegmentLengths
    shoulder_breadth_m : float
        Distance between the two shoulder joint centres, metres.
    folder : Path
        Where the scaled URDF is written.

    Returns
    -------
    Path
        The scaled URDF file.
    """
    path = model_path(model)
    tree = ET.parse(path)
    joints = {j.get("name"): j for j in tree.getroot().findall("joint")}
    for arm in ARMS:
        lat = LATERAL[arm]
        seg = lengths[arm]
        offsets = {
            f"{arm}_shoulder_pitch": (0.0, lat * shoulder_breadth_m / 2, 0.0),
            f"{arm}_elbow": (seg.upper_arm_m, 0.0, 0.0),
            f"{arm}_wrist": (seg.forearm_m, 0.0, 0.0),
            f"{arm}_fingertip": (seg.hand_m, 0.0, 0.0),
        }
        for name, xyz in offsets.items():
            if name not in joints or joints[name].find("origin") is None:
                raise InputError.at(path, "joint", name, "a joint with an <origin> (arm model)")
            joints[name].find("origin").set("xyz", " ".join(f"{v:.6f}" for v in xyz))
    out = folder / f"{path.stem}_scaled.urdf"
    tree.write(out, encoding="unicode")
    return out


class _Frames:
    """Marker targets of one arm over a trial, as arrays (built once)."""

    def __init__(self, arm: ArmPoints, markers: Mapping[str, NDArray]) -> None:
        self.names = [name for name in arm.points if name in markers]
        self.p_FQ = np.array([arm.points[name] for name in self.names])  # (k, 3)
        self.m_WQ = np.stack([np.asarray(markers[n], dtype=float) for n in self.names], axis=1)
        self.seen = np.all(np.isfinite(self.m_WQ), axis=2)  # (n, k)


def _first_frame(
    kin: ArmKinematics, arm: str, p_FQ: NDArray, targets: NDArray, starts: Sequence[NDArray]
) -> NDArray[np.float64]:
    """Drake IK on the plant: PositionCost per marker within the joint limits, best of starts."""
    plant = kin.plant
    forearm = plant.GetFrameByName(f"{arm}_forearm", kin.model_instance)
    best_q, best_cost = np.asarray(starts[0], dtype=float), math.inf
    good_enough = len(p_FQ) * FIRST_FRAME_RMS_M**2
    for start in starts:
        if best_cost < good_enough:
            break
        ik = InverseKinematics(plant, with_joint_limits=True)
        q = ik.q()
        for p, m in zip(p_FQ, targets, strict=True):
            ik.AddPositionCost(plant.world_frame(), m, forearm, p, np.eye(3))
        other = next(a for a in ARMS if a != arm)
        guess = kin.to_plant_positions(
            *(start, np.zeros(4)) if arm == "left" else (np.zeros(4), start)
        )
        idle = [plant.GetJointByName(j).position_start() for j in kin.layout(other).joints]
        prog = ik.get_mutable_prog()
        prog.AddBoundingBoxConstraint(guess[idle], guess[idle], q[idle])
        result = Solve(prog, guess)
        left, right = kin.from_plant_positions(result.GetSolution(q))
        q_arm = left if arm == "left" else right
        cost = float(result.get_optimal_cost())
        if result.is_success() and cost < best_cost:
            best_q, best_cost = q_arm, cost
    return best_q


def _gauss_newton(
    points: PointKinematics,
    q: NDArray,
    targets: NDArray,
    seen: NDArray,
    anchor: NDArray,
    limits: tuple[NDArray, NDArray],
    steps: int = GAUSS_NEWTON_STEPS,
) -> NDArray[np.float64]:
    """Damped Gauss-Newton on K frames at once: q (K, 4), targets (K, k, 3), seen (K, k);
    at most ``steps`` steps."""
    lower, upper = limits
    mask = seen[..., None].astype(float)
    goal = np.where(seen[..., None], targets, 0.0)
    damping = SMOOTHING_WEIGHT * np.eye(4)
    for _ in range(steps):
        p, J = points.evaluate(q)
        r = ((p - goal) * mask).reshape(len(q), -1)
        A = (J * mask[..., None]).reshape(len(q), -1, 4)
        H = np.einsum("kni,knj->kij", A, A) + damping
        g = np.einsum("kni,kn->ki", A, r) + SMOOTHING_WEIGHT * (q - anchor)
        q_new = np.clip(q + np.linalg.solve(H, -g[..., None])[..., 0], lower, upper)
        done = float(np.max(np.abs(q_new - q))) < STEP_TOLERANCE_RAD
        q = q_new
        if done:
            break
    return q


def solve_arm_angles(
    kin: ArmKinematics,
    arm: str,
    markers: Mapping[str, NDArray],
    lengths: SegmentLengths,
    *,
    start: NDArray | None = None,
    rate_hz: float = 100.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Anatomical angles of one arm over a trial from its markers (see the module docstring).

    The first seen frame is solved by Drake's ``InverseKinematics``; then frames
    every 1 / :data:`WARM_START_HZ` are solved in turn, each warm started at the
    last; every frame then starts from those (interpolated) and all are refined
    together by batched Gauss-Newton steps (``clearance.PointKinematics``: the
    plant's own kinematic chain, in numpy).

    Parameters
    ----------
    kin : ArmKinematics
        The scaled model, its torso welded at the subject's torso pose.
    arm : {"left", "right"}
    markers : mapping canonical marker -> array, shape (n, 3)
        Positions in W, metres, NaN where missing. Markers the set does not
        place on the forearm (``ACROMION``) are ignored.
    lengths : SegmentLengths
    start : array, shape (4,), optional
        A first guess for the first frame (radians); the middle of the limits
        is tried too.
    rate_hz : float
        The frame rate (sets the warm-start stride).

    Returns
    -------
    angles : array, shape (n, 4)
        Radians; NaN rows where no marker of the forearm was seen.
    residual_m : array, shape (n,)
        RMS marker misfit per frame, metres (NaN where no marker).
    misfit_m : dict marker -> array, shape (n,)
        Each marker's distance from its place on the fitted arm, metres (NaN where unseen).
    """
    from drake_imit.robot.clearance import PointKinematics

    frames = _Frames(ArmPoints.of(arm, lengths), markers)
    n = frames.m_WQ.shape[0]
    limits = kin.joint_limits(arm)
    lower, upper = limits
    points = PointKinematics(kin, arm, ((f"{arm}_forearm", frames.p_FQ),))
    angles = np.full((n, 4), np.nan)
    residual = np.full(n, np.nan)
    misfit = {name: np.full(n, np.nan) for name in frames.names}
    any_seen = frames.seen.any(axis=1)
    if not any_seen.any():
        return angles, residual, misfit
    first = int(np.argmax(any_seen))
    seen0 = frames.seen[first]
    starts = [] if start is None else [np.clip(start, lower, upper)]
    starts.append(0.5 * (lower + upper))
    q = _first_frame(kin, arm, frames.p_FQ[seen0], frames.m_WQ[first, seen0], starts)
    stride = max(1, round(rate_hz / WARM_START_HZ))
    keys = [i for i in range(first, n, stride) if any_seen[i]]
    key_q = []
    for i in keys:  # in turn, warm started
        q = _gauss_newton(
            points,
            q[None],
            frames.m_WQ[i : i + 1],
            frames.seen[i : i + 1],
            q[None],
            limits,
            steps=KEY_FRAME_STEPS,
        )[0]
        key_q.append(q)
    key_q = np.array(key_q)
    rows = np.flatnonzero(any_seen)
    guess = np.column_stack([np.interp(rows, keys, key_q[:, j]) for j in range(4)])
    q_all = _gauss_newton(points, guess, frames.m_WQ[rows], frames.seen[rows], guess, limits)
    q_all = _gauss_newton(points, q_all, frames.m_WQ[rows], frames.seen[rows], q_all, limits)
    p = points.evaluate(q_all, jacobian=False)[0]
    miss = np.where(
        frames.seen[rows], np.sum((p - np.nan_to_num(frames.m_WQ[rows])) ** 2, axis=2), 0
    )
    residual[rows] = np.sqrt(miss.sum(axis=1) / frames.seen[rows].sum(axis=1))
    for k, name in enumerate(frames.names):
        misfit[name][rows] = np.where(frames.seen[rows, k], np.sqrt(miss[:, k]), np.nan)
    angles[rows] = q_all
    return angles, residual, misfit


def make_kinematics(model_file: Path, shoulders_m: NDArray) -> ArmKinematics:
    """ArmKinematics of a (scaled) model with its torso at the subject's shoulders."""
    position, yaw = torso_pose(shoulders_m)
    return ArmKinematics(model_file, base_position_m=position, base_yaw_rad=yaw)


def scaled_kinematics(
    model: str | Path,
    lengths: Mapping[str, SegmentLengths],
    shoulders_m: NDArray,
) -> ArmKinematics:
    """The demonstrator model scaled to ``lengths`` and welded at ``shoulders_m`` (2, 3)."""
    shoulders = np.asarray(shoulders_m, dtype=float)
    breadth = float(np.linalg.norm(shoulders[0] - shoulders[1]))
    with tempfile.TemporaryDirectory(prefix="drake-imit-scaled-") as folder:
        urdf = scaled_arm_model(model, lengths, breadth, Path(folder))
        return make_kinematics(urdf, shoulders)
