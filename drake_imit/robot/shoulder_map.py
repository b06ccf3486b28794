"""A suggested anatomical map for a new arm: which angle each joint drives best, from its
axis at the rest posture.

The four anatomical angles are rotations about axes of the body (x forward, y to its
left, z up; :mod:`~drake_imit.robot.robot_model`), and, for the last two, of the arm:

- shoulder flexion about -y (it raises the hanging arm forward);
- shoulder abduction about +x for the left arm, -x for the right one (outwards);
- humeral rotation about the upper arm, -u for the left arm and +u for the right one,
  with ``u`` from the shoulder to the elbow (external rotation turns the bent forearm
  outwards);
- elbow flexion about ``u x f``, with ``f`` from the elbow to the hand (it closes the
  elbow), or -y while the arm is straight.

A joint of the arm drives the angle whose axis its own axis (in W, at the rest
posture) is most nearly parallel to; the sign of the dot product is the ``sign`` of
the description (``q_urdf = sign * q_anatomical + angle``). The four angles go to the
four joints that match them best, each joint used once; the others are held. A
shoulder that does not start with flexion (Baxter's yaw s0 below its pitch s1, a
z-x-z shoulder) gets its order from its axes, whatever the URDF's joint order.

This is a suggestion at one posture: where two axes of the shoulder are both near one
anatomical axis (a shoulder at a singularity), the rest posture decides, and the
set-up check (``checks.setup_checks.check_arm_drives``) confirms the choice.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_imit.io.scenario import ANATOMICAL_ANGLES
from drake_imit.robot.robot_model import ARMS


@dataclass(frozen=True)
class DriveSuggestion:
    """One joint of an arm and the anatomical angle its axis matches best.

    Attributes
    ----------
    joint : str
        The URDF joint.
    drive : str
        An anatomical angle, or ``"held"``.
    sign : int
        +1 or -1: the sign of the axis along the anatomical one (0 for a held joint).
    alignment : float
        |cos| of the angle between the two axes (1: parallel).
    """

    joint: str
    drive: str
    sign: int
    alignment: float


def anatomical_axes(kinematics: Any, arm: str, q_rest: np.ndarray) -> np.ndarray:
    """The four anatomical rotation axes of ``arm`` at anatomical ``q_rest`` (4,) rad,
    unit vectors in W, shape (4, 3) (module docstring)."""
    yaw = kinematics.base_yaw_rad
    forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    side = 1.0 if arm == "left" else -1.0
    shoulder = kinematics.shoulder_position(arm)
    elbow = kinematics.elbow_position(arm, q_rest)
    hand = kinematics.hand_position(arm, q_rest)
    upper = elbow - shoulder
    length = float(np.linalg.norm(upper))
    u = upper / length if length > 1e-9 else np.array([0.0, 0.0, -1.0])  # an elbow at the shoulder
    bend = np.cross(u, hand - elbow)
    elbow_axis = bend / np.linalg.norm(bend) if np.linalg.norm(bend) > 1e-6 else -left
    return np.array([-left, side * forward, -side * u, elbow_axis])


PLACES = ((0.0, 0.3), (0.0, 0.3), (0.0, 0.7), (0.25, 0.75))
"""Where along the arm (the fraction of the path through the joint centres from the
first joint to the hand point) each anatomical angle's joint may sit: flexion and
abduction at the shoulder, humeral rotation on the upper arm (at the shoulder, as
the HOAP-2's, or at the elbow, as Romeo's elbow roll), elbow flexion at the elbow,
after the first two. Joints beyond (the wrist) are held."""


def _path_fractions(kinematics: Any, arm: str, names: tuple[str, ...], context: Any) -> np.ndarray:
    """Fraction (n,) of the path through the joint centres (first joint to hand point)
    at which each joint sits; independent of the posture (consecutive centres are fixed
    on one link)."""
    plant = kinematics.plant
    points = [
        plant.GetJointByName(name, kinematics.model_instance)
        .frame_on_child()
        .CalcPoseInWorld(context)
        .translation()
        for name in names
    ]
    hand = plant.GetFrameByName(f"{arm}_hand", kinematics.model_instance)
    points.append(hand.CalcPoseInWorld(context).translation())
    steps = np.linalg.norm(np.diff(np.array(points), axis=0), axis=1)
    path = np.concatenate([[0.0], np.cumsum(steps)])
    return path[:-1] / path[-1] if path[-1] > 1e-9 else np.zeros(len(names))


def suggest_drives(kinematics: Any, arm: str, q_rest: np.ndarray) -> list[DriveSuggestion]:
    """For each joint of ``arm``, the anatomical angle it drives best at ``q_rest``.

    Parameters
    ----------
    kinematics : robot_model.ArmKinematics
        The arm as described (its joints; the elbow and hand of the description give
        the upper arm and forearm directions at rest).
    arm : {"left", "right"}
    q_rest : array, shape (4,)
        The rest posture, anatomical angles in radians.

    Returns
    -------
    list of DriveSuggestion
        In the arm's joint order, shoulder to hand.
    """
    axes = anatomical_axes(kinematics, arm, np.asarray(q_rest, dtype=float))
    kinematics.hand_position(arm, q_rest)  # sets the arm's joints at rest
    plant, context = kinematics.plant, kinematics._context
    names = kinematics.layout(arm).joints
    joint_axes = []
    for name in names:
        joint = plant.GetJointByName(name, kinematics.model_instance)
        R_WF = joint.frame_on_child().CalcPoseInWorld(context).rotation().matrix()
        joint_axes.append(R_WF @ np.asarray(joint.revolute_axis()))
    cosines = np.array(joint_axes) @ axes.T  # (n joints, 4 angles)
    along = _path_fractions(kinematics, arm, names, context)
    allowed = [
        tuple(j for j in range(len(names)) if low <= along[j] <= high) for low, high in PLACES
    ]
    choices = [
        chosen
        for chosen in itertools.product(*allowed)
        if len(set(chosen)) == 4 and chosen[3] > max(chosen[0], chosen[1])
    ]
    if not choices:  # a chain unlike an arm: the axes alone decide
        choices = list(itertools.permutations(range(len(names)), 4))
    best = max(choices, key=lambda chosen: sum(abs(cosines[j, k]) for k, j in enumerate(chosen)))
    out = []
    for j, name in enumerate(names):
        if j in best:
            k = best.index(j)
            c = float(cosines[j, k])
            out.append(DriveSuggestion(name, ANATOMICAL_ANGLES[k], 1 if c >= 0 else -1, abs(c)))
        else:
            out.append(DriveSuggestion(name, "held", 0, 0.0))
    return out


def suggestion_lines(kinematics: Any, q_rest: np.ndarray) -> list[str]:
    """``drake-imit kinematics``'s lines: each arm joint's suggested drive and sign."""
    lines = []
    for arm in ARMS:
        lines.append(f"{arm:5s} arm, suggested drives at rest (from the joint axes):")
        for s in suggest_drives(kinematics, arm, q_rest):
            how = "held" if s.drive == "held" else f"{s.drive}, sign {s.sign:+d}"
            fit = f" (axis |cos| {s.alignment:.2f})" if s.drive != "held" else ""
            lines.append(f"    {s.joint:28s} {how}{fit}")
    return lines
