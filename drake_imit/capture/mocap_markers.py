"""The upper-body marker set of motion-capture input, its name maps, gaps and resampling.

The marker set (per arm; ``L_`` left, ``R_`` right, the subject's own sides)::

    L_ACROMION     acromion, top of the shoulder     -> shoulder joint centre
    L_ELBOW_LAT    lateral epicondyle of the humerus  \\ the elbow's flexion axis;
    L_ELBOW_MED    medial epicondyle                  / their mid-point is the elbow centre
    L_WRIST_RAD    radial styloid (thumb side)        \\ their mid-point is the wrist
    L_WRIST_ULN    ulnar styloid (little-finger side) /
    L_FINGERTIP    tip of the index finger            -> the hand path

    L_KNUCKLE      head of the 2nd metacarpal         -> instead of a fingertip: the hand
                                                     path is then the contact point

plus one marker per dot, ``DOT_<name>`` (``DOT_red``), unless the labels file
gives the dots' positions, and optionally the thorax markers
:data:`TRUNK_MARKERS` (the trunk's rotation, ``mocap_trunk``).
``docs/marker_set.png`` shows them (drawn by ``docs/marker_set.py``). The
shoulder joint centre is taken :data:`ACROMION_DROP_M` below the acromion
marker, along the trunk's vertical, in every frame (``mocap_trunk``). Each arm
needs its acromion, its fingertip or knuckle, and at least one marker of each
pair (Plug-in Gait has only the lateral epicondyle, ``LELB``): a missing
partner is then replaced by the segment widths of :data:`DEFAULT_WIDTHS_M` (or
the labels file's ``[subject]``).

Name maps (:data:`PRESETS`) give, per canonical name, the name in the file:
``"drake-imit"`` (the names above) and ``"plug-in-gait"`` (Vicon's upper-body
model: ``LSHO``, ``LELB``, ``LWRA``, ``LWRB``, and ``LFIN`` as the knuckle: it
sits on the head of the second metacarpal, ``hand_contact``). The labels
file's ``[markers]`` table names a preset and overrides single names.

Gaps: runs of missing samples shorter than :data:`MAX_FILLED_GAP_S` are filled
by a cubic spline through the marker's other samples; longer runs stay missing
(NaN) and become missed detections of the hand or dot. All positions are in
metres in the world frame W once :class:`LabFrame` has mapped them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.interpolate import CubicSpline

from drake_imit.io.scenario import ARMS
from drake_imit.util.errors import InputError

__all__ = [
    "ACROMION_DROP_M",
    "ARM_MARKERS",
    "DEFAULT_WIDTHS_M",
    "MAX_FILLED_GAP_S",
    "PRESETS",
    "TRUNK_MARKERS",
    "LabFrame",
    "arm_marker",
    "dot_marker",
    "fill_gaps",
    "resample_angles",
    "resample_points",
    "resolve_names",
    "sample_times",
]

ARM_MARKERS: tuple[str, ...] = (
    "ACROMION",
    "ELBOW_LAT",
    "ELBOW_MED",
    "WRIST_RAD",
    "WRIST_ULN",
    "FINGERTIP",
)
"""The six markers of one arm, proximal to distal (canonical names without the side)."""

TRUNK_MARKERS: tuple[str, ...] = ("C7", "T10", "CLAV", "STRN")
"""Thorax markers (Plug-in Gait's names, the same in every preset), optional: with 3 or
more the trunk's rotation is followed (``mocap_trunk``): 7th cervical and 10th thoracic
vertebrae, jugular notch, xiphoid process."""

MARKER_MEANING: dict[str, str] = {
    "ACROMION": "acromion",
    "ELBOW_LAT": "lateral epicondyle",
    "ELBOW_MED": "medial epicondyle",
    "WRIST_RAD": "radial styloid",
    "WRIST_ULN": "ulnar styloid",
    "FINGERTIP": "fingertip",
    "KNUCKLE": "index knuckle",
}

PAIRS: dict[str, tuple[str, str]] = {
    "elbow": ("ELBOW_LAT", "ELBOW_MED"),
    "wrist": ("WRIST_RAD", "WRIST_ULN"),
}
"""The two markers either side of a joint: lateral (radial) first."""

ACROMION_DROP_M = 0.04
"""The shoulder joint centre lies this far below the acromion marker, metres."""

DEFAULT_WIDTHS_M: dict[str, float] = {"elbow": 0.07, "wrist": 0.055}
"""Epicondyle and styloid distances, metres, used when one marker of a pair is absent."""

MAX_FILLED_GAP_S = 0.1
"""Gaps shorter than this are filled by a spline; longer ones stay missing, seconds."""

_SIDE = {"left": "L", "right": "R"}


def arm_marker(arm: str, marker: str) -> str:
    """Canonical marker name, e.g. ``arm_marker("left", "FINGERTIP") == "L_FINGERTIP"``."""
    return f"{_SIDE[arm]}_{marker}"


def dot_marker(dot: str) -> str:
    """Canonical name of a dot's marker: ``DOT_<name>``."""
    return f"DOT_{dot}"


def _plug_in_gait() -> dict[str, str | None]:
    names = {"ACROMION": "SHO", "ELBOW_LAT": "ELB", "ELBOW_MED": None}
    names |= {"WRIST_RAD": "WRA", "WRIST_ULN": "WRB", "FINGERTIP": None, "KNUCKLE": "FIN"}
    return {
        arm_marker(arm, key): (None if value is None else f"{_SIDE[arm]}{value}")
        for arm in ARMS
        for key, value in names.items()
    }


_THORAX = {name: name for name in TRUNK_MARKERS}

PRESETS: dict[str, dict[str, str | None]] = {
    "drake-imit": {
        arm_marker(arm, m): arm_marker(arm, m) for arm in ARMS for m in (*ARM_MARKERS, "KNUCKLE")
    }
    | _THORAX,
    "plug-in-gait": _plug_in_gait() | _THORAX,
}
"""Canonical name -> name in the file (None: the convention has no such marker)."""


def resolve_names(
    preset: str, overrides: Mapping[str, str | None], source: object
) -> dict[str, str | None]:
    """The name map of a preset with the labels file's overrides applied.

    Raises
    ------
    InputError
        An unknown preset or an override of a name that is not a marker of the set.
    """
    if preset not in PRESETS:
        raise InputError.at(source, "markers.preset", preset, "one of " + ", ".join(PRESETS))
    names = dict(PRESETS[preset])
    for key, value in overrides.items():
        if key not in names and not key.startswith("DOT_"):
            known = ", ".join(sorted(names))
            raise InputError.at(source, f"markers.{key}", value, f"a marker of the set ({known})")
        names[key] = value
    return names


@dataclass(frozen=True)
class LabFrame:
    """How the capture system's frame maps to W: ``p_W = R_z(yaw) P p_lab * unit + origin``.

    Attributes
    ----------
    up : {"x", "y", "z"}
        The lab's vertical axis ("z" for Vicon and Qualisys, "y" for OptiTrack and BVH).
        ``P`` turns it into W's z, keeping the frame right-handed.
    yaw : float
        Rotation about the vertical from the lab's axes to W's, radians.
    origin_m : array, shape (3,)
        Where the lab's origin lies in W, metres.
    unit_m : float
        The length of one file unit in metres (1e-3 for mm).
    """

    up: str = "z"
    yaw: float = 0.0
    origin_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    unit_m: float = 1.0

    def rotation(self) -> NDArray[np.float64]:
        """R_WL, shape (3, 3): lab axes to W axes."""
        permutations = {
            "z": np.eye(3),
            "y": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]),
            "x": np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]]),
        }
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return yaw @ permutations[self.up]

    def to_world(self, p_lab: NDArray) -> NDArray[np.float64]:
        """Points (..., 3) in lab units -> W, metres (NaN stays NaN)."""
        p = np.asarray(p_lab, dtype=float) * self.unit_m
        return p @ self.rotation().T + np.asarray(self.origin_m)

    def to_lab(self, p_W: NDArray) -> NDArray[np.float64]:
        """Inverse of :meth:`to_world`: points (..., 3) in W, metres -> lab units."""
        p = np.asarray(p_W, dtype=float) - np.asarray(self.origin_m)
        return (p @ self.rotation()) / self.unit_m


def _runs(missing: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Half-open index ranges [start, stop) of the True runs of a boolean (n,) array."""
    edges = np.diff(np.concatenate([[0], missing.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def fill_gaps(
    time_s: NDArray, points: NDArray, *, max_gap_s: float = MAX_FILLED_GAP_S
) -> NDArray[np.float64]:
    """Fill the short gaps of one marker by a cubic spline through its samples.

    Parameters
    ----------
    time_s : array, shape (n,)
        Frame times, seconds, strictly increasing.
    points : array, shape (n, 3)
        Marker positions; a row with any NaN is missing.
    max_gap_s : float
        A gap is filled when its missing frames span less than this, seconds
        (``(k + 1) / rate`` from the last seen sample to the next one, for k
        missing frames, is below ``max_gap_s + 1 / rate``). Gaps at the start
        or the end of the recording are never filled.

    Returns
    -------
    array, shape (n, 3)
        A copy, the filled gaps replaced, the others NaN (whole rows).
    """
    t = np.asarray(time_s, dtype=float)
    out = np.array(points, dtype=float)
    missing = ~np.all(np.isfinite(out), axis=1)
    out[missing] = np.nan
    seen = ~missing
    if seen.sum() < 4 or not missing.any():
        return out
    spline = CubicSpline(t[seen], out[seen], axis=0)
    for start, stop in _runs(missing):
        if start == 0 or stop == len(t):
            continue
        if t[stop] - t[start - 1] < max_gap_s + (t[stop] - t[stop - 1]) - 1e-9:
            out[start:stop] = spline(t[start:stop])
    return out


def sample_times(duration_s: float, rate_hz: float) -> NDArray[np.float64]:
    """``i / rate_hz`` from 0 up to ``duration_s`` inclusive, seconds, shape (n,)."""
    count = math.floor(duration_s * rate_hz + 1e-9) + 1
    return np.arange(count) / rate_hz


def resample_points(time_s: NDArray, points: NDArray, at_s: NDArray) -> NDArray[np.float64]:
    """Points (n, k, 3) at frame times (n,) -> (len(at_s), k, 3), linearly.

    A resampled point is NaN when either frame around it is missing: a long gap
    stays a gap, at the new rate.
    """
    t = np.asarray(time_s, dtype=float)
    p = np.asarray(points, dtype=float)
    right = np.clip(np.searchsorted(t, at_s, side="right"), 1, len(t) - 1)
    left = right - 1
    w = np.clip((at_s - t[left]) / (t[right] - t[left]), 0.0, 1.0)[:, None, None]
    out = (1.0 - w) * p[left] + w * p[right]
    exact = np.isclose(at_s, t[left])[:, None, None]
    out = np.where(exact, p[left], out)  # a sample on a frame needs only that frame
    bad = ~np.all(np.isfinite(out), axis=2)
    out[bad] = np.nan
    return out


def resample_angles(time_s: NDArray, angles: NDArray, at_s: NDArray) -> NDArray[np.float64]:
    """Joint angles (n, d) at frame times (n,) -> (len(at_s), d) by a cubic spline.

    Frames without angles (NaN rows: no marker of the arm seen) are bridged by
    the spline through the others, so every output angle is finite.

    Raises
    ------
    InputError
        Fewer than 2 frames with angles.
    """
    t = np.asarray(time_s, dtype=float)
    a = np.asarray(angles, dtype=float)
    ok = np.all(np.isfinite(a), axis=1)
    if ok.sum() < 2:
        raise InputError.at(None, "joint angles", int(ok.sum()), "at least 2 frames with angles")
    if ok.sum() < 4:
        return np.column_stack([np.interp(at_s, t[ok], a[ok, j]) for j in range(a.shape[1])])
    return CubicSpline(t[ok], a[ok], axis=0)(np.clip(at_s, t[ok][0], t[ok][-1]))
