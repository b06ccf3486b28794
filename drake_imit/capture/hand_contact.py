"""Where the hand touches: the hand path of a marker set without a fingertip marker.

The experiment's hand path is the point that touches the dot. A fingertip
marker is that point; Plug-in Gait's ``LFIN`` / ``RFIN`` is not: it sits on
the back of the hand at the head of the second metacarpal, some 6 to 10 cm
from the fingertip, and a robot copying the knuckle's path stops that far
short of every dot. Such a marker set is read with the canonical ``KNUCKLE``
marker instead of ``FINGERTIP``, and its hand path is the *contact point*, a
point fixed on the hand:

- **From the dot contact (used whenever the session has reaches with dots).**
  The hand frame H of a frame is built from the knuckle and the two styloids
  (:func:`hand_frame`). Over the last :data:`CONTACT_WINDOW_S` of every
  reach with dots, the hand rests on its dot, so the dot's position in H is
  where the hand touches; its mean over the arm's reaches
  (:func:`calibrate_contact`) is the contact point's place on the hand, and
  every frame's hand path is ``p_K + R_WH p_HC``.
- **From the hand segment (the fallback: an arm without a reach with dots).**
  The contact point is ``hand_length_m`` (``[subject]``, default
  :data:`DEFAULT_HAND_LENGTH_M`, wrist centre to index fingertip) from the
  wrist centre along the line through the knuckle marker.

Why the dot contact first: it measures the hand's own geometry, where the
lab put the marker and how the subject points, with no assumption about
either. The hand-segment line assumes the fingertip lies on the wrist-knuckle
line; a knuckle marker 2 cm radial of the hand's axis and 1.5 cm above it (it
sits on the back of the hand, over the second metacarpal) turns that line by
some 16 deg: the tests measure its path 54-55 mm RMS from the fingertip's,
against 3-5 mm for the dot contact. The price: the dot contact takes the mean
reach as touching its dot, so a subject who stops short of every dot reads
as one who touches them; the report gives each reach's end distance and the
spread of the calibration over reaches, which shows a reach unlike the others.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from drake_imit.capture.mocap_markers import arm_marker
from drake_imit.capture.mocap_trunk import smooth_frames

__all__ = [
    "CONTACT_WINDOW_S",
    "DEFAULT_HAND_LENGTH_M",
    "HandContact",
    "ReachEnd",
    "calibrate_contact",
    "end_window",
    "hand_frame",
    "nearest_dot",
]

CONTACT_WINDOW_S = 0.2
"""The last this many seconds of a reach with dots: the hand on its dot, seconds."""
DEFAULT_HAND_LENGTH_M = 0.19
"""Wrist centre to index fingertip of an adult hand, metres ([subject] hand_length_m)."""


def hand_frame(markers: Mapping[str, NDArray], arm: str) -> tuple[NDArray, NDArray] | None:
    """The hand frame H per frame: origin p_K (n, 3) at the knuckle marker and R_WH
    (n, 3, 3); None without the knuckle and both styloids.

    x runs from the wrist centre (the styloids' mid-point) to the knuckle, z is normal
    to the plane of x and the radial-to-ulnar line, y = z x x. A frame with a marker
    missing is NaN.
    """
    names = [arm_marker(arm, m) for m in ("KNUCKLE", "WRIST_RAD", "WRIST_ULN")]
    if not all(name in markers for name in names):
        return None
    knuckle, radial, ulnar = (np.asarray(markers[name], dtype=float) for name in names)
    x = knuckle - 0.5 * (radial + ulnar)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    z = np.cross(x, radial - ulnar)
    z /= np.linalg.norm(z, axis=1, keepdims=True)
    return knuckle, np.stack([x, np.cross(z, x), z], axis=2)


def _wrist_centre(markers: Mapping[str, NDArray], arm: str) -> NDArray[np.float64]:
    """The wrist centre (n, 3): the styloids' mid-point, or the one styloid (or joint)."""
    names = [arm_marker(arm, m) for m in ("WRIST_RAD", "WRIST_ULN", "WRIST")]
    present = [markers[name] for name in names if name in markers]
    if len(present) >= 2:
        return 0.5 * (np.asarray(present[0]) + np.asarray(present[1]))
    return np.asarray(present[0], dtype=float)


def end_window(time_s: NDArray, first: int, last: int) -> slice:
    """The frames of the last :data:`CONTACT_WINDOW_S` of the trial [first, last]."""
    t = np.asarray(time_s)
    start = int(np.searchsorted(t, t[last] - CONTACT_WINDOW_S - 1e-9))
    return slice(max(start, first), last + 1)


def nearest_dot(point_m: NDArray, dots_m: NDArray) -> tuple[int, float]:
    """The dot (index into ``dots_m`` (k, 3)) nearest to ``point_m`` (3,), and its distance."""
    d = np.linalg.norm(np.asarray(dots_m) - np.asarray(point_m), axis=1)
    k = int(np.argmin(d))
    return k, float(d[k])


@dataclass(frozen=True)
class ReachEnd:
    """The end of one reach with dots, for the contact's calibration.

    Attributes
    ----------
    markers : mapping canonical marker -> array, shape (n, 3)
        The file's gap-filled markers in W, metres.
    window : slice
        The trial's last frames (:func:`end_window`).
    dots_m : array, shape (k, 3)
        The dots' positions in W during the trial, metres.
    time_s : array, shape (n,)
        The file's frame times, seconds.
    """

    markers: Mapping[str, NDArray]
    window: slice
    dots_m: NDArray
    time_s: NDArray


@dataclass(frozen=True)
class HandContact:
    """How one arm's hand path is found when it has no fingertip marker.

    Attributes
    ----------
    arm : {"left", "right"}
    p_HC : array, shape (3,), or None
        The contact point in the hand frame (:func:`hand_frame`), metres; None: the
        hand-segment line is used.
    hand_length_m : float
        Wrist centre to contact point along the knuckle line (the fallback), metres.
    reaches : int
        Reaches with dots the contact was calibrated on.
    spread_m : float
        RMS over those reaches of each one's own estimate about the mean, metres.
    """

    arm: str
    p_HC: NDArray | None
    hand_length_m: float
    reaches: int = 0
    spread_m: float = float("nan")

    @property
    def method(self) -> str:
        """``"dot contact"`` or ``"hand length"``."""
        return "dot contact" if self.p_HC is not None else "hand length"

    def path(self, markers: Mapping[str, NDArray], time_s: NDArray) -> NDArray[np.float64]:
        """The contact point (n, 3) in W, metres, at frame times (n,), s; NaN where a
        marker it needs is missing.

        The knuckle-to-contact vector ``R_WH p_HC`` is smoothed (``mocap_trunk.
        smooth_frames``): the hand frame's axes come from markers 5 to 10 cm apart, so
        2 mm of marker noise turns them by over a degree, and the hand turns far slower.
        """
        frame = hand_frame(markers, self.arm) if self.p_HC is not None else None
        if frame is not None:
            p_K, R_WH = frame
            offset = smooth_frames(time_s, np.einsum("nij,j->ni", R_WH, self.p_HC))
            return p_K + offset
        wrist = _wrist_centre(markers, self.arm)
        line = np.asarray(markers[arm_marker(self.arm, "KNUCKLE")]) - wrist
        line /= np.linalg.norm(line, axis=1, keepdims=True)
        return wrist + self.hand_length_m * line


def calibrate_contact(arm: str, ends: Sequence[ReachEnd], hand_length_m: float) -> HandContact:
    """The contact point of one arm from the ends of its reaches with dots (module docstring).

    Each reach's end gives the dot nearest to the hand-segment estimate, in the hand
    frame, averaged over its window; the contact point is the mean over the reaches.
    Without a reach whose window has the hand frame, the hand-segment line.
    """
    fallback = HandContact(arm, None, hand_length_m)
    per_reach = []
    for end in ends:
        frame = hand_frame(end.markers, arm)
        if frame is None:
            return fallback
        p_K, R_WH = frame[0][end.window], frame[1][end.window]
        ok = np.all(np.isfinite(p_K), axis=1) & np.all(np.isfinite(R_WH), axis=(1, 2))
        if not ok.any():
            continue
        windowed = {k: v[end.window] for k, v in end.markers.items()}
        guess = fallback.path(windowed, end.time_s[end.window])
        k, _ = nearest_dot(np.nanmean(guess, axis=0), end.dots_m)
        in_hand = np.einsum("nji,nj->ni", R_WH[ok], end.dots_m[k] - p_K[ok])
        per_reach.append(in_hand.mean(axis=0))
    if not per_reach:
        return fallback
    samples = np.array(per_reach)
    p_HC = samples.mean(axis=0)
    spread = float(np.sqrt(np.mean(np.sum((samples - p_HC) ** 2, axis=1))))
    return HandContact(arm, p_HC, hand_length_m, reaches=len(samples), spread_m=spread)
