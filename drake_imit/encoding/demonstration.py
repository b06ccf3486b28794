"""A demonstration as the encoding stage reads it: joint angles at the joint sensors' rate,
hand and dot positions at the vision rate (:class:`Demonstration`), and random motion
around the set-up for the ramp's calibration (:class:`RandomMotion`). Synthesised
(``encoding.demonstrations``), loaded from a folder (``encoding.recordings``) or
imported from motion capture (``capture``), they are the same type.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drake_imit.io.scenario import (
    ARMS,
    GESTURES,
)
from drake_imit.util.errors import InputError

_FLOAT = np.float64


def frozen_array(array: NDArray | Sequence, shape_tail: tuple[int, ...], field: str) -> NDArray:
    """A read-only float64 copy of ``array``, checked to end in ``shape_tail``."""
    out = np.array(array, dtype=_FLOAT)
    tail = out.shape[out.ndim - len(shape_tail) :] if out.ndim >= len(shape_tail) else ()
    if out.ndim != len(shape_tail) + 1 or tuple(tail) != shape_tail:
        expected = ", ".join(["n", *map(str, shape_tail)])
        raise InputError.at("<demonstration>", field, out.shape, f"shape ({expected})")
    out.flags.writeable = False
    return out


def check_sample_times(time_s: NDArray, field: str) -> None:
    if time_s.size and (not np.all(np.isfinite(time_s)) or np.any(np.diff(time_s) <= 0)):
        raise InputError.at("<demonstration>", field, "not strictly increasing", "increasing s")


@dataclass(frozen=True, eq=False)
class Demonstration:
    """One demonstration: both arms' joint angles and the camera's view.

    Attributes
    ----------
    arm : {"left", "right"}
        The demonstrator's arm that moves (its own point of view).
    gesture : {"ipsilateral", "contralateral"} or None
        Towards the dot on the arm's own side or the other one; None if unknown.
    dots_present : bool
        Whether the dots were in view.
    joint_time_s : array, shape (n,)
        Joint sample times, seconds, strictly increasing, from 0.
    joint_angles : array, shape (n, 2, 4)
        Anatomical joint angles, radians; ``[:, 0]`` left arm, ``[:, 1]`` right arm.
    vision_time_s : array, shape (m,)
        Camera frame times, seconds, strictly increasing.
    hand_positions : array, shape (m, 2, 3)
        p_WH of the left / right hand, metres; a NaN point is a missed detection.
    dot_positions : array, shape (m, n_dots, 3)
        Dot positions in W, metres, NaN = missed; ``(m, 0, 3)`` when no dots.
    dot_names : tuple of str
        The names of the ``n_dots`` dots (empty when no dots are in view).

    Arrays are stored as read-only float64 copies; two records are compared with
    :meth:`same_as` (``==`` is identity, as arrays have no single truth value).
    """

    arm: str
    gesture: str | None
    dots_present: bool
    joint_time_s: NDArray[np.float64]
    joint_angles: NDArray[np.float64]
    vision_time_s: NDArray[np.float64]
    hand_positions: NDArray[np.float64]
    dot_positions: NDArray[np.float64]
    dot_names: tuple[str, ...]

    def __post_init__(self) -> None:
        where = "<demonstration>"
        if self.arm not in ARMS:
            raise InputError.at(where, "arm", self.arm, "'left' or 'right'")
        if self.gesture is not None and self.gesture not in GESTURES:
            raise InputError.at(where, "gesture", self.gesture, "one of " + ", ".join(GESTURES))
        object.__setattr__(self, "dots_present", bool(self.dots_present))
        object.__setattr__(self, "dot_names", tuple(str(n) for n in self.dot_names))
        fields = {
            "joint_time_s": (),
            "joint_angles": (2, 4),
            "vision_time_s": (),
            "hand_positions": (2, 3),
            "dot_positions": (len(self.dot_names), 3),
        }
        for name, tail in fields.items():
            object.__setattr__(self, name, frozen_array(getattr(self, name), tail, name))
        n, m = len(self.joint_time_s), len(self.vision_time_s)
        if len(self.joint_angles) != n or n < 2:
            raise InputError.at(
                where, "joint_angles", self.joint_angles.shape, f"({n}, 2, 4), n>=2"
            )
        for name in ("hand_positions", "dot_positions"):
            if len(getattr(self, name)) != m:
                raise InputError.at(where, name, getattr(self, name).shape, f"{m} camera frames")
        check_sample_times(self.joint_time_s, "joint_time_s")
        check_sample_times(self.vision_time_s, "vision_time_s")
        if self.joint_time_s[0] != 0.0:
            raise InputError.at(where, "joint_time_s[0]", float(self.joint_time_s[0]), "0 s")
        if not np.all(np.isfinite(self.joint_angles)):
            raise InputError.at(where, "joint_angles", "NaN or inf", "finite angles in rad")
        if self.dots_present != bool(self.dot_names):
            raise InputError.at(
                where, "dot_names", self.dot_names, "names exactly when dots_present is true"
            )

    @property
    def condition_id(self) -> str:
        """``f"{arm}-{gesture}-{dots|nodots}"``; the gesture reads ``unknown`` when None."""
        dots = "dots" if self.dots_present else "nodots"
        return f"{self.arm}-{self.gesture or 'unknown'}-{dots}"

    @property
    def arm_index(self) -> int:
        """0 for the left arm, 1 for the right one (the index into axis 1 of the arrays)."""
        return ARMS.index(self.arm)

    @property
    def duration_s(self) -> float:
        """Time of the last joint sample, seconds."""
        return float(self.joint_time_s[-1])

    def same_as(self, other: Demonstration) -> bool:
        """Whether ``other`` holds identical metadata and bit-identical arrays (NaN = NaN)."""
        meta = ("arm", "gesture", "dots_present", "dot_names")
        if any(getattr(self, key) != getattr(other, key) for key in meta):
            return False
        arrays = (
            "joint_time_s",
            "joint_angles",
            "vision_time_s",
            "hand_positions",
            "dot_positions",
        )
        return all(
            getattr(self, key).shape == getattr(other, key).shape
            and np.array_equal(getattr(self, key), getattr(other, key), equal_nan=True)
            for key in arrays
        )


@dataclass(frozen=True, eq=False)
class RandomMotion:
    """Random arm motion of one body, sampled like the sensors (sigma_max calibration).

    Attributes
    ----------
    joint_time_s : array, shape (n,)
        Joint sample times, seconds, from 0.
    joint_angles : array, shape (n, 2, 4)
        Anatomical joint angles with sensor noise, radians; [:, 0] left, [:, 1] right.
    vision_time_s : array, shape (m,)
        Camera frame times, seconds.
    hand_positions : array, shape (m, 2, 3)
        Left / right hand positions in W with camera noise, metres; NaN = missed.
    """

    joint_time_s: NDArray[np.float64]
    joint_angles: NDArray[np.float64]
    vision_time_s: NDArray[np.float64]
    hand_positions: NDArray[np.float64]
