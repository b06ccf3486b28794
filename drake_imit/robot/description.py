"""Arm descriptions: which joints of a model make each arm, and how the angles drive them.

The reproduction works in the demonstrator's four *anatomical* angles (zero =
arm hanging; flexion, abduction, humeral rotation, elbow flexion). A robot arm
is a serial chain of ``n`` revolute URDF joints from the torso to the hand.
Each anatomical angle drives exactly one of them; the others (wrists) hold a
stated angle. Per arm, with ``driven[k]`` the joint driven by angle ``k``::

    q_urdf[i]         = angle[i]                                (i held)
    q_urdf[driven[k]] = sign[k] * q_anat[k] + angle[driven[k]]

so the map is linear and its inverse exact. :class:`ArmLayout` is that map;
:class:`RobotDescription` is a model file with its two layouts, its hand points,
the links that keep their collision geometry and the angles the rest of the
body is welded at. :func:`describe` gives the packaged models' own layout
(``<arm>_shoulder_pitch``, ..., hand frame ``<arm>_hand``);
:func:`describe_body` reads a scenario's ``[robot.arms]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drake_imit.io.scenario import ANATOMICAL_ANGLES, ARMS, BodySpec
from drake_imit.robot.model_source import PreparedURDF, prepare_urdf, resolve_model


@dataclass(frozen=True)
class ArmLayout:
    """The joints of one arm and the linear map from the anatomical angles onto them.

    Attributes
    ----------
    joints : tuple of str
        URDF joint names, shoulder to hand (n).
    driven : tuple of 4 int
        Index into ``joints`` of the joint each anatomical angle drives.
    signs : tuple of 4 float
        d q_urdf / d q_anat of each driven joint (+1 or -1).
    angles : tuple of n float
        Each joint's URDF angle at anatomical zero (held joints: their held angle), rad.
    hand : (str, (float, float, float)) or None
        The hand point (link, point in the link frame in m); None: the model's
        own frame ``<arm>_hand``.
    """

    joints: tuple[str, ...]
    driven: tuple[int, int, int, int]
    signs: tuple[float, float, float, float]
    angles: tuple[float, ...]
    hand: tuple[str, tuple[float, float, float]] | None = None

    @property
    def n(self) -> int:
        """Number of joints of the arm."""
        return len(self.joints)

    @property
    def held(self) -> tuple[int, ...]:
        """Indices of the joints no anatomical angle drives."""
        return tuple(i for i in range(self.n) if i not in self.driven)

    @cached_property
    def _arrays(self) -> tuple[NDArray[np.float64], NDArray[np.intp], NDArray[np.float64]]:
        """``angles``, ``driven`` and ``signs`` as arrays (the maps run on every solver step)."""
        return (
            np.asarray(self.angles, dtype=float),
            np.asarray(self.driven, dtype=np.intp),
            np.asarray(self.signs, dtype=float),
        )

    def to_urdf(self, q_anat: ArrayLike) -> NDArray[np.float64]:
        """URDF angles (..., n) rad of anatomical angles (..., 4) rad."""
        angles, driven, signs = self._arrays
        q_anat = np.asarray(q_anat, dtype=float)
        out = np.broadcast_to(angles, (*q_anat.shape[:-1], self.n)).copy()
        out[..., driven] = signs * q_anat + out[..., driven]
        return out

    def to_anatomical(self, q_urdf: ArrayLike) -> NDArray[np.float64]:
        """Anatomical angles (..., 4) rad of URDF angles (..., n) rad (held joints ignored)."""
        angles, driven, signs = self._arrays
        q = np.asarray(q_urdf, dtype=float)[..., driven]
        return (q - angles[driven]) * signs


@dataclass(frozen=True)
class RobotDescription:
    """A model file with the layout of both arms (module docstring).

    Attributes
    ----------
    model : str
        The model as the scenario names it (a file in ``models/``, a path, or a
        ``package://`` URI).
    path : Path
        The resolved file.
    arms : tuple of 2 ArmLayout
        Left, right.
    clearance_bodies : tuple of str or None
        Links outside the arms that keep their collision geometry; None: all.
    hold : tuple of (str, float)
        Angles (rad) at which joints outside the arms are welded (others at 0).
    ignore_collisions : tuple of (str, str)
        Link pairs never checked against each other (overlapping by construction).
    field : str
        The scenario field the model came from, for messages (``"robot"``).
    root_yaw : float
        Yaw (rad) of the root link in the robot's own frame (x forward): the weld's
        yaw is the base yaw plus this.
    """

    model: str
    path: Path
    arms: tuple[ArmLayout, ArmLayout]
    clearance_bodies: tuple[str, ...] | None = None
    hold: tuple[tuple[str, float], ...] = ()
    ignore_collisions: tuple[tuple[str, str], ...] = ()
    field: str = "robot"
    root_yaw: float = 0.0

    def arm(self, arm: str) -> ArmLayout:
        """The layout of ``arm`` ("left" or "right")."""
        return self.arms[ARMS.index(arm)]

    @cached_property
    def prepared(self) -> PreparedURDF:
        """The model's URDF as every plant of this description parses it, with what
        preparing it repaired (``model_source.prepare_urdf``), prepared on first use and
        kept."""
        return prepare_urdf(self)

    @property
    def prepared_urdf(self) -> str:
        """The prepared URDF text (:attr:`prepared`)."""
        return self.prepared.text

    @property
    def is_packaged_layout(self) -> bool:
        """Whether the model is used as its file stands (nothing to weld, drop or add)."""
        return (
            self.clearance_bodies is None
            and not self.hold
            and not self.ignore_collisions
            and not self.root_yaw
            and all(a.hand is None for a in self.arms)
        )


def _packaged_layout(arm: str) -> ArmLayout:
    # The packaged URDFs (hoap2_arms, human_arms): zero = arm forward, horizontal.
    # - pitch about +y: +pi/2 turns the forward arm down (hanging), so flexion = pi/2 - q.
    # - roll about the pitched z axis (forward when hanging): + swings the arm to +y,
    #   outward for the left arm, inward for the right one.
    # - humeral rotation about the upper-arm axis (down when hanging): with the
    #   forearm forward, + turns the hand to -y, inward for the left arm.
    # - elbow about +y: negative bends the forearm forward/up (flexion).
    # (checked by FK in tests/test_robot_model.py)
    lateral = 1.0 if arm == "left" else -1.0
    return ArmLayout(
        joints=tuple(
            f"{arm}_{s}" for s in ("shoulder_pitch", "shoulder_roll", "humeral_rotation", "elbow")
        ),
        driven=(0, 1, 2, 3),
        signs=(-1.0, lateral, -lateral, -1.0),
        angles=(np.pi / 2, 0.0, 0.0, 0.0),
    )


PACKAGED_LAYOUT: tuple[ArmLayout, ArmLayout] = (_packaged_layout("left"), _packaged_layout("right"))
"""The arms of the packaged models, in :data:`ARMS` order."""


def describe(model: str | Path | RobotDescription, field: str = "robot") -> RobotDescription:
    """A model with the packaged layout (a :class:`RobotDescription` is returned as is)."""
    if isinstance(model, RobotDescription):
        return model
    return RobotDescription(
        str(model), resolve_model(model, f"{field}.model"), PACKAGED_LAYOUT, field=field
    )


def describe_body(body: BodySpec, field: str = "robot") -> RobotDescription:
    """The description of a scenario's ``[robot]`` or ``[demonstrator]`` table."""
    if body.arms is None:
        return describe(body.model, field)
    arms = body.arms
    layouts = []
    for arm in ARMS:
        joints = arms.joints(arm)
        names = [j.joint for j in joints]
        driven = tuple(
            next(i for i, j in enumerate(joints) if j.drive == angle) for angle in ANATOMICAL_ANGLES
        )
        hand = arms.hand(arm)
        layouts.append(
            ArmLayout(
                joints=tuple(names),
                driven=driven,  # type: ignore[arg-type]
                signs=tuple(float(joints[i].sign) for i in driven),  # type: ignore[arg-type]
                angles=tuple(float(j.angle) for j in joints),
                hand=(hand.body, tuple(float(v) for v in hand.point_m)),  # type: ignore[arg-type]
            )
        )
    return RobotDescription(
        model=body.model,
        path=resolve_model(body.model, f"{field}.model"),
        arms=(layouts[0], layouts[1]),
        clearance_bodies=tuple(arms.clearance_bodies),
        hold=tuple((name, float(v[0])) for name, v in arms.hold),
        ignore_collisions=arms.ignore_collisions,
        field=field,
        root_yaw=float(arms.root_yaw),
    )
