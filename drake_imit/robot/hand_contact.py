"""The contact surface of the hand: the one table-exemption rule of the program and the
simulation check.

A reach ends with the hand point on the dot, so something of the hand touches the
table. Which collision geometry may do so is decided here, once:

    The contact surface of an arm's hand is the collision geometry of the link the
    hand point is fixed to (the hand link) and of that link's parent (the palm, or
    the wrist the hand hangs on). It may touch the table; the hand point itself
    may press into it by ``clearance.FINGERTIP_TOUCH_M``. Every other collision
    shape of the arm (upper arm, forearm, and any finger or gripper link attached
    below the hand link) stays above the table.

The program (``clearance.table_clearance``) leaves these shapes out of its table rows;
the simulation check (``checks.simulation``) filters them against the table, so
only the fingertip sphere at the hand point touches it there. A coarse hull of a
hand that tapers to the fingers would otherwise hold the hand point above the dot.

The rule has a consequence that :func:`hand_point_warnings` tells before any solve:
where other collision geometry of the hand (a finger link below the hand link, say)
reaches beyond the hand point along the hand's direction, that geometry touches the
table first and the hand point stays above its dot. The fix is a hand point on the
lowest such geometry, or that link as the hand link.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from drake_imit.robot.robot_model import ARMS
from drake_imit.robot.scene import scene_of

HAND_OVERREACH_TOLERANCE_M = 0.001
"""Geometry of the hand that reaches less than this (m) beyond the hand point is not
reported: the fingertip sphere itself, and hulls flush with the hand point."""


def hand_contact_bodies(plant: Any, hand_frame: Any) -> frozenset[str]:
    """The names of the links whose collision geometry is the hand's contact surface.

    Parameters
    ----------
    plant : MultibodyPlant
        Holding the arm (finalized or not).
    hand_frame : Frame
        The arm's ``<arm>_hand`` frame.

    Returns
    -------
    frozenset of str
        The hand link (the body of ``hand_frame``) and its parent link.
    """
    hand = hand_frame.body()
    parents = {
        plant.get_joint(j).parent_body().name()
        for j in plant.GetJointIndices(hand.model_instance())
        if plant.get_joint(j).child_body().index() == hand.index()
    }
    return frozenset({hand.name(), *parents})


def hand_overreach(kinematics: Any, arm: str) -> list[tuple[str, float]]:
    """The links of ``arm``'s hand, outside its contact surface, whose collision geometry
    reaches beyond the hand point along the hand's direction, and by how much.

    The hand's direction is from the arm's last joint (the wrist, or the elbow on the
    HOAP-2) to the hand point: the direction in which the hand approaches a dot. The
    links checked are those rigidly attached to the hand link (fingers welded to it).

    Parameters
    ----------
    kinematics : robot_model.ArmKinematics
    arm : {"left", "right"}

    Returns
    -------
    list of (str, float)
        Link name and its farthest reach beyond the hand point, metres (> the
        tolerance :data:`HAND_OVERREACH_TOLERANCE_M`), farthest first.
    """
    plant = kinematics.plant
    hand = plant.GetFrameByName(f"{arm}_hand", kinematics.model_instance)
    contact = hand_contact_bodies(plant, hand)
    attached = {body.name() for body in plant.GetBodiesWeldedTo(hand.body())}
    context = plant.CreateDefaultContext()
    u_H = _hand_direction(kinematics, arm, context)
    X_HB = {  # pose of each attached link's frame in the hand frame (constant: welded)
        name: plant.GetBodyByName(name, kinematics.model_instance)
        .body_frame()
        .CalcPose(context, hand)
        .GetAsMatrix4()
        for name in attached - contact
    }
    beyond: dict[str, float] = {}
    for shape in scene_of(kinematics).shapes:
        if shape.body not in X_HB:
            continue
        p_BQ = shape.support_points()
        radius = float(shape.size_m[0]) if shape.kind == "sphere" else 0.0
        X = X_HB[shape.body]
        x_H = (p_BQ @ X[:3, :3].T + X[:3, 3]) @ u_H + radius
        beyond[shape.body] = max(beyond.get(shape.body, -np.inf), float(x_H.max()))
    found = [(name, x) for name, x in beyond.items() if x > HAND_OVERREACH_TOLERANCE_M]
    return sorted(found, key=lambda item: -item[1])


def _hand_direction(kinematics: Any, arm: str, context: Any) -> np.ndarray:
    """The unit vector (3,) in the hand frame from the arm's last joint to the hand point
    (the hand frame's x axis if the two coincide)."""
    plant = kinematics.plant
    hand = plant.GetFrameByName(f"{arm}_hand", kinematics.model_instance)
    last = plant.GetJointByName(kinematics.layout(arm).joints[-1], kinematics.model_instance)
    p_HJ = last.frame_on_child().CalcPose(context, hand).translation()
    norm = float(np.linalg.norm(p_HJ))
    return -p_HJ / norm if norm > 1e-9 else np.array([1.0, 0.0, 0.0])


def hand_point_warnings(kinematics: Any, field: str = "robot") -> list[str]:
    """One line per arm whose hand point lies where other geometry of the hand reaches
    farther (:func:`hand_overreach`), naming the link (empty when none does)."""
    lines = []
    for arm in ARMS:
        over = hand_overreach(kinematics, arm)
        if not over:
            continue
        plant = kinematics.plant
        hand = plant.GetFrameByName(f"{arm}_hand", kinematics.model_instance)
        (name, x), others = over[0], len(over) - 1
        also = f" (and {others} more link{'s' if others > 1 else ''})" if others else ""
        exempt = " and ".join(repr(n) for n in sorted(hand_contact_bodies(plant, hand)))
        lines.append(
            f"{field}.arms.{arm}_hand: the collision geometry of link {name!r}{also} reaches "
            f"{1000 * x:.1f} mm beyond the hand point along the hand, so it touches the table "
            f"first (only {exempt} may): put the hand point on its tip"
        )
    return lines
