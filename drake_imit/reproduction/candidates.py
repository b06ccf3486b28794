"""Candidates: what each robot arm should do to reproduce one demonstrated condition.

Section IV of the paper. The generalised hand path of the demonstrator is
mirrored by the vertical symmetry between the two bodies (``p -> (-x, y, z)``,
so the default is mirror imitation: the demonstrator's right arm corresponds to
the robot's left arm) and mapped by a :class:`ReachMap` (one scale for every
length, the ratio of the two bodies' reaches, with the start and end heights
matched) that takes the
mirrored start of the hand path to the arm's rest hand position and its end to
the target: the dot the demonstrator reached when
dots are present, else the place on the table where its hand ended.

The reference every candidate is scored against (``ConditionReference``) is the
*mirror* candidate's map: the hand path generalised from the demonstrations,
mirrored and rescaled into the robot's space. Scoring the other arm against its
own rescaled path would let every candidate match "its own" path trivially
(``docs/method.md``, "What J2 compares against").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_imit.io.scenario import other_arm

MIRROR = np.array([-1.0, 1.0, 1.0])
"""The vertical symmetry x = 0 between demonstrator and robot, as a diagonal map."""


def mirror(points: np.ndarray) -> np.ndarray:
    """Reflect points (..., 3) through the plane x = 0 of W."""
    return np.asarray(points, dtype=float) * MIRROR


def mirror_arm(demonstrated_arm: str) -> str:
    """The robot arm that imitates the demonstrator's arm in mirror fashion."""
    return other_arm(demonstrated_arm)


def gesture_of(arm: str, target_m: np.ndarray, rest_hand_m: dict[str, np.ndarray]) -> str:
    """``"ipsilateral"`` if the target lies on the robot arm's own side, else contralateral.

    The sides are those of the robot's own mid-plane, halfway between its two
    rest hands (not of W's y = 0), so the label follows the robot wherever the
    scene stands.
    """
    middle = 0.5 * (rest_hand_m["left"] + rest_hand_m["right"])
    to_left = (rest_hand_m["left"] - rest_hand_m["right"])[:2]
    side = float(np.dot(np.asarray(target_m, dtype=float)[:2] - middle[:2], to_left))
    on_left = side > 0
    return "ipsilateral" if on_left == (arm == "left") else "contralateral"


@dataclass(frozen=True)
class ReachMap:
    """Demonstrator space -> robot space for a reach over the table (points in W, whose
    table top is z = 0).

    Every length of the reach is scaled by one factor ``scale``, the ratio of the
    robot's reach (rest hand to target, horizontally) to the demonstrator's: a
    similarity in the horizontal plane (scale, rotation about z, translation) that takes
    the start to the robot's rest hand and the end to the target, and heights above
    the table scaled alike, plus a vertical offset that goes linearly with the progress
    ``lam`` along the reach (0 at its start, 1 at its end) so that the start and end
    heights match too::

        p'_xy = target_xy + scale * R (p_xy - source_xy)
        p'_z  = scale * p_z + (1 - lam) * start_offset_z + lam * end_offset_z
        lam   = clip(((p_xy - source_xy) . u) / |u|^2, 0, 1),  u = source span

    So the straight line from start to end maps onto the robot's, and the arc above it
    is the demonstrator's arc times ``scale``, like every other length: "up" stays up,
    and a demonstrator whose hand starts close to the table does not stretch the
    robot's arc (a map of heights by the ratio of the two start heights, 4.6 cm over
    2.4 cm, scaled the arc 1.9x where the reach itself shrank 3x). A path at or above
    its own start and end heights stays at or above the robot's.

    Attributes
    ----------
    scale : float
        Robot length per demonstrator length.
    rotation : array, shape (2, 2)
        Rotation about z.
    source_origin, target_origin : array, shape (3,), metres
        The reach's start in each space.
    span : array, shape (2,), metres
        The demonstrator's horizontal span u (zero when it has none: ``lam`` is 0).
    start_offset_z, end_offset_z : float, metres
        The vertical offsets at the start and at the end.
    """

    scale: float
    rotation: np.ndarray
    source_origin: np.ndarray
    target_origin: np.ndarray
    span: np.ndarray
    start_offset_z: float
    end_offset_z: float

    def progress(self, source_xy: np.ndarray) -> np.ndarray:
        """``lam`` of points (..., 2) of the demonstrator's space: 0 at the start, 1 at the
        end, by their projection on the horizontal span."""
        squared = float(self.span @ self.span)
        if squared == 0.0:
            return np.zeros(np.shape(source_xy)[:-1])
        along = (np.asarray(source_xy) - self.source_origin[:2]) @ self.span / squared
        return np.clip(along, 0.0, 1.0)

    def _offset(self, source_xy: np.ndarray) -> np.ndarray:
        lam = self.progress(source_xy)
        return (1.0 - lam) * self.start_offset_z + lam * self.end_offset_z

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map points (..., 3) from the (mirrored) demonstrator's space into the robot's."""
        p = np.asarray(points, dtype=float)
        out = np.empty_like(p)
        out[..., :2] = self.target_origin[:2] + self.scale * (
            (p[..., :2] - self.source_origin[:2]) @ self.rotation.T
        )
        out[..., 2] = self.scale * p[..., 2] + self._offset(p[..., :2])
        return out

    def invert(self, points: np.ndarray) -> np.ndarray:
        """The inverse map (robot space -> mirrored demonstrator space)."""
        p = np.asarray(points, dtype=float)
        out = np.empty_like(p)
        out[..., :2] = (
            self.source_origin[:2]
            + ((p[..., :2] - self.target_origin[:2]) / self.scale) @ self.rotation
        )
        out[..., 2] = (p[..., 2] - self._offset(out[..., :2])) / self.scale
        return out


MIN_SPAN_M = 1e-3
"""Below this horizontal span a scale is undefined and taken as 1."""


def reach_map_between(
    source_start: np.ndarray,
    source_end: np.ndarray,
    target_start: np.ndarray,
    target_end: np.ndarray,
) -> ReachMap:
    """The :class:`ReachMap` taking ``source_start -> target_start``, ``source_end -> target_end``.

    The scale is the ratio of the horizontal spans and the rotation the one about z
    that aligns them. A span shorter than :data:`MIN_SPAN_M` (nothing to rescale)
    keeps scale 1 and the start's offset throughout, and the end point then maps only
    approximately.
    """
    a, b = np.asarray(source_start, float), np.asarray(source_end, float)
    c, d = np.asarray(target_start, float), np.asarray(target_end, float)
    u, v = (b - a)[:2], (d - c)[:2]
    nu, nv = np.linalg.norm(u), np.linalg.norm(v)
    if nu < MIN_SPAN_M or nv < MIN_SPAN_M:
        scale, rotation, span = 1.0, np.eye(2), np.zeros(2)
    else:
        angle = np.arctan2(v[1], v[0]) - np.arctan2(u[1], u[0])
        cos, sin = np.cos(angle), np.sin(angle)
        scale, rotation, span = nv / nu, np.array([[cos, -sin], [sin, cos]]), u
    return ReachMap(
        scale=float(scale),
        rotation=rotation,
        source_origin=a,
        target_origin=c,
        span=span,
        start_offset_z=float(c[2] - scale * a[2]),
        end_offset_z=float(d[2] - scale * b[2]),
    )


@dataclass(frozen=True)
class Candidate:
    """One robot arm's reproduction target for a condition.

    Attributes
    ----------
    arm : str
        The robot arm, ``"left"`` or ``"right"``.
    gesture : str
        ``"ipsilateral"`` if its target lies on that arm's side, else ``"contralateral"``.
    is_mirror : bool
        Whether this arm imitates the demonstrator's arm in mirror fashion.
    hand_path : array, shape (T, 3)
        The hand path this arm should follow (IK target), in W, metres.
    target_m : array, shape (3,)
        The end of ``hand_path``: the dot, or where the demonstrator's hand ended.
    path_map : ReachMap
        Mirrored demonstrator space -> this arm's space.
    """

    arm: str
    gesture: str
    is_mirror: bool
    hand_path: np.ndarray
    target_m: np.ndarray
    path_map: ReachMap


def target_location(
    hand_end_m: np.ndarray, dot_positions_m: np.ndarray | None
) -> tuple[np.ndarray, int | None]:
    """Where the robot should reach: the dot nearest the demonstrator's end point.

    Without dots, the end point itself projected on the table top (the goal is
    the place the demonstrator pointed at, a location shared by both bodies).

    Returns
    -------
    target : array, shape (3,), metres
    dot_index : int or None
    """
    end = np.asarray(hand_end_m, dtype=float)
    if dot_positions_m is not None and len(dot_positions_m):
        distances = np.linalg.norm(np.asarray(dot_positions_m) - end, axis=1)
        index = int(np.argmin(distances))
        return np.array(dot_positions_m[index], dtype=float), index
    return np.array([end[0], end[1], 0.0]), None


def make_candidates(
    hand_path_demo: np.ndarray,
    demonstrated_arm: str,
    rest_hand_m: dict[str, np.ndarray],
    target_m: np.ndarray,
) -> tuple[Candidate, ...]:
    """The candidates of one condition, one per robot arm, mirror candidate first.

    Parameters
    ----------
    hand_path_demo : array, shape (T, 3)
        The generalised hand path of the demonstrator, in W, metres.
    demonstrated_arm : str
        The demonstrator's arm.
    rest_hand_m : dict arm -> array (3,)
        The robot's hand positions at its rest posture, in W.
    target_m : array, shape (3,)
        The target location in W (see :func:`target_location`).
    """
    mirrored = mirror(hand_path_demo)
    first = mirror_arm(demonstrated_arm)
    candidates = []
    for arm in (first, other_arm(first)):
        path_map = reach_map_between(mirrored[0], mirrored[-1], rest_hand_m[arm], target_m)
        candidates.append(
            Candidate(
                arm=arm,
                gesture=gesture_of(arm, target_m, rest_hand_m),
                is_mirror=arm == first,
                hand_path=path_map.apply(mirrored),
                target_m=np.asarray(target_m, dtype=float),
                path_map=path_map,
            )
        )
    return tuple(candidates)
