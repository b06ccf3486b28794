"""Candidates: what each robot arm should do to reproduce one demonstrated condition.

Section IV of the paper. The generalised hand path of the demonstrator is
mirrored by the vertical symmetry between the two bodies (``p -> (-x, y, z)``,
so the default is mirror imitation: the demonstrator's right arm corresponds to
the robot's left arm) and mapped by a similarity (uniform scale + rotation +
translation) that takes the mirrored start of the hand path to the arm's rest
hand position and its end to the target: the dot the demonstrator reached when
dots are present, else the place on the table where its hand ended.

The reference every candidate is scored against (``ConditionReference``) is the
*mirror* candidate's map: the hand path generalised from the demonstrations,
mirrored and rescaled into the robot's space. Scoring the other arm against its
own rescaled path would let every candidate match "its own" path trivially
(``method.md``, "What J2 compares against").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_imit.scenario import ARMS

MIRROR = np.array([-1.0, 1.0, 1.0])
"""The vertical symmetry x = 0 between demonstrator and robot, as a diagonal map."""


def mirror(points: np.ndarray) -> np.ndarray:
    """Reflect points (..., 3) through the plane x = 0 of W."""
    return np.asarray(points, dtype=float) * MIRROR


def other_arm(arm: str) -> str:
    """``"left"`` <-> ``"right"``."""
    return ARMS[1 - ARMS.index(arm)]


def mirror_arm(demonstrated_arm: str) -> str:
    """The robot arm that imitates the demonstrator's arm in mirror fashion."""
    return other_arm(demonstrated_arm)


def arm_side(arm: str) -> float:
    """+1 for the robot's left arm (at +y in W), -1 for its right arm."""
    return 1.0 if arm == "left" else -1.0


def gesture_of(arm: str, target_m: np.ndarray) -> str:
    """``"ipsilateral"`` if the target lies on the robot arm's own side of x-z plane."""
    return "ipsilateral" if arm_side(arm) * float(target_m[1]) > 0 else "contralateral"


@dataclass(frozen=True)
class SimilarityMap:
    """``p -> target_origin + scale * rotation @ (p - source_origin)`` for points in W.

    Attributes
    ----------
    scale : float
        Uniform scale, robot length per demonstrator length (about 0.4 here).
    rotation : array, shape (3, 3)
    source_origin, target_origin : array, shape (3,), metres
    """

    scale: float
    rotation: np.ndarray
    source_origin: np.ndarray
    target_origin: np.ndarray

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map points (..., 3) from the (mirrored) demonstrator's space into the robot's."""
        p = np.asarray(points, dtype=float) - self.source_origin
        return self.target_origin + self.scale * p @ self.rotation.T

    def invert(self, points: np.ndarray) -> np.ndarray:
        """The inverse map (robot space -> mirrored demonstrator space)."""
        p = (np.asarray(points, dtype=float) - self.target_origin) / self.scale
        return self.source_origin + p @ self.rotation


def _minimal_rotation(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The rotation (3, 3) of least angle that turns unit vector ``u`` into ``v``."""
    axis = np.cross(u, v)
    s, c = np.linalg.norm(axis), float(np.dot(u, v))
    if s < 1e-12:
        if c > 0:
            return np.eye(3)
        # Opposite directions: half a turn about any axis normal to u (z-up first).
        normal = np.cross(u, [0.0, 0.0, 1.0])
        if np.linalg.norm(normal) < 1e-9:
            normal = np.cross(u, [1.0, 0.0, 0.0])
        normal /= np.linalg.norm(normal)
        return 2.0 * np.outer(normal, normal) - np.eye(3)
    k = axis / s
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + s * K + (1 - c) * K @ K


def similarity_between(
    source_start: np.ndarray,
    source_end: np.ndarray,
    target_start: np.ndarray,
    target_end: np.ndarray,
) -> SimilarityMap:
    """The similarity that maps ``source_start -> target_start`` and ``source_end -> target_end``.

    Scale is the ratio of the two segment lengths; the rotation is the smallest
    one that aligns the segments (so "up" stays nearly up for reaches on a table).
    """
    a, b = np.asarray(source_start, float), np.asarray(source_end, float)
    c, d = np.asarray(target_start, float), np.asarray(target_end, float)
    source, target = b - a, d - c
    n_source, n_target = np.linalg.norm(source), np.linalg.norm(target)
    if n_source < 1e-9 or n_target < 1e-9:
        # No motion to rescale: translate only (a degenerate, documented fallback).
        return SimilarityMap(1.0, np.eye(3), a, c)
    rotation = _minimal_rotation(source / n_source, target / n_target)
    return SimilarityMap(n_target / n_source, rotation, a, c)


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
    path_map : SimilarityMap
        Mirrored demonstrator space -> this arm's space.
    """

    arm: str
    gesture: str
    is_mirror: bool
    hand_path: np.ndarray
    target_m: np.ndarray
    path_map: SimilarityMap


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
        path_map = similarity_between(mirrored[0], mirrored[-1], rest_hand_m[arm], target_m)
        candidates.append(
            Candidate(
                arm=arm,
                gesture=gesture_of(arm, target_m),
                is_mirror=arm == first,
                hand_path=path_map.apply(mirrored),
                target_m=np.asarray(target_m, dtype=float),
                path_map=path_map,
            )
        )
    return tuple(candidates)
