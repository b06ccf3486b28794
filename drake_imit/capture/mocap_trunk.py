"""The subject's moving trunk and shoulders, frame by frame, and the arms' markers in it.

A person's shoulder is not fixed: the girdle protracts towards the target and
the trunk leans during a reach. Joint sensors on a person measure the arm
relative to the trunk, and the demonstrator's model has its shoulders fixed
on a still torso, so every arm marker is carried into the *body frame*: where
it would be had the trunk and girdle stayed as they were at the start.

- **The trunk's rotation** R_WT(t) since the reference: a rigid fit (Kabsch)
  of the thorax markers seen in each frame (:data:`TRUNK_MARKERS`, Plug-in
  Gait's ``C7``, ``T10``, ``CLAV``, ``STRN``; a BVH skeleton's trunk joint
  gives the virtual ``TRUNK_*`` markers) to their positions over the first
  :data:`REFERENCE_S` of the file. Without thorax markers (at least 3) the
  trunk is taken as still: R_WT = I.
- **Each shoulder joint centre** s(t): the acromion marker moved
  ``acromion_drop_m`` down the trunk's vertical (R_WT(t) applied to W's -z), or
  a skeleton's shoulder joint; its reference s_0 is its median over the first
  :data:`REFERENCE_S`.
- Both are smoothed by a Savitzky-Golay filter over :data:`SMOOTHING_S`
  (quadratic): 2 mm of marker noise on 15 cm between thorax markers is about
  0.5 deg of rotation per frame, and on the acromion 0.1 deg of the arm's
  angles, which the arm would inherit; the trunk and girdle move far slower
  than the filter's window.
- A marker p of an arm in W is at ``R_WT(t)^T (p - s(t)) + s_0`` in the body
  frame (:meth:`BodyFrames.to_body`): the arm's angles solved there are
  relative to the moving trunk, with the shoulder where the acromion put it.

The reference is the start of the file: a file is taken to begin at rest,
the trunk's posture there being the model's upright torso.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from drake_imit.capture.mocap_markers import TRUNK_MARKERS, arm_marker
from drake_imit.io.scenario import ARMS

__all__ = [
    "REFERENCE_S",
    "SMOOTHING_S",
    "TRUNK_MARKERS",
    "VIRTUAL_TRUNK_MARKERS",
    "BodyFrames",
    "body_frames",
    "savgol_quadratic",
    "smooth_frames",
    "trunk_rotation",
]

VIRTUAL_TRUNK_MARKERS: tuple[str, ...] = ("TRUNK_O", "TRUNK_X", "TRUNK_Y", "TRUNK_Z")
"""A BVH skeleton's trunk joint and three points 0.1 m along its axes (mocap_bvh)."""
REFERENCE_S = 0.2
"""The trunk's and shoulders' reference pose is their pose over the file's first this
many seconds (the subject at rest), seconds."""
SMOOTHING_S = 0.5
"""Window of the Savitzky-Golay filter on the trunk's rotation and the shoulders, seconds:
long, as 2 mm of noise on the acromion moves the arm's angles by 0.1 deg per frame (a
marginal hand choice of Table II turns on that), and short against the girdle's and
trunk's motion (a 4 cm protraction over a 1.5 s minimum-jerk reach is followed to
0.1 mm: the filter is exact for cubics)."""
MIN_TRUNK_MARKERS = 3
"""A frame's trunk rotation needs this many thorax markers seen (3 non-collinear points)."""


@dataclass(frozen=True, eq=False)
class BodyFrames:
    """The trunk's rotation and the shoulder centres of one file, frame by frame.

    Attributes
    ----------
    rotation : array, shape (n, 3, 3)
        R_WT(t): the trunk's rotation since the reference, in W.
    shoulders : array, shape (n, 2, 3)
        Left and right shoulder joint centres s(t) in W, metres.
    reference : array, shape (2, 3)
        Their reference s_0, metres: where the model's shoulders are welded.
    trunk_markers : tuple of str
        The thorax markers used (empty: the trunk taken as still).
    """

    rotation: NDArray[np.float64]
    shoulders: NDArray[np.float64]
    reference: NDArray[np.float64]
    trunk_markers: tuple[str, ...]

    def to_body(self, arm: str, p_W: NDArray) -> NDArray[np.float64]:
        """An arm's marker (n, 3) in W -> the body frame: ``R^T (p - s(t)) + s_0``, metres."""
        a = ARMS.index(arm)
        local = np.einsum("nji,nj->ni", self.rotation, np.asarray(p_W) - self.shoulders[:, a])
        return local + self.reference[a]

    def to_world(self, arm: str, p_B: NDArray) -> NDArray[np.float64]:
        """The inverse of :meth:`to_body`: points (n, 3) of an arm in the body frame -> W."""
        a = ARMS.index(arm)
        moved = np.einsum("nij,nj->ni", self.rotation, np.asarray(p_B) - self.reference[a])
        return moved + self.shoulders[:, a]


def smooth_frames(time_s: NDArray, values: NDArray) -> NDArray[np.float64]:
    """Values (n, d) at frame times (n,), s, with NaN rows bridged linearly (the ends
    held), then smoothed by a quadratic Savitzky-Golay filter over :data:`SMOOTHING_S`."""
    t = np.asarray(time_s, dtype=float)
    v = np.array(values, dtype=float)
    ok = np.all(np.isfinite(v), axis=1)
    if not ok.any():
        return v
    v = np.column_stack([np.interp(t, t[ok], v[ok, j]) for j in range(v.shape[1])])
    rate = 1.0 / float(np.median(np.diff(t)))
    window = min(round(SMOOTHING_S * rate) | 1, len(t) if len(t) % 2 else len(t) - 1)
    if window <= 3:
        return v
    return savgol_quadratic(v, window)


def savgol_quadratic(values: NDArray, window: int) -> NDArray[np.float64]:
    """Savitzky-Golay smoothing of (n, d) values along axis 0: the quadratic least-squares
    fit over ``window`` (odd, <= n) samples centred on each one; the first and last
    ``window // 2`` samples from the fits to the first and last windows (what
    ``scipy.signal.savgol_filter(values, window, 2, axis=0, mode="interp")`` does,
    written out: ``scipy.signal`` costs over a second to import, each command)."""
    v = np.asarray(values, dtype=float)
    half = window // 2
    x = np.arange(-half, half + 1, dtype=float)
    A = np.vander(x, 3, increasing=True)  # (window, 3): 1, x, x^2
    fit = np.linalg.pinv(A)  # (3, window): the polynomial's coefficients from the samples
    centre = fit[0]  # the fitted value at x = 0
    out = np.empty_like(v)
    n = len(v)
    windows = np.lib.stride_tricks.sliding_window_view(v, window, axis=0)  # (n-w+1, d, w)
    out[half : n - half] = windows @ centre
    out[:half] = A[:half] @ (fit @ v[:window])
    out[n - half :] = A[half + 1 :] @ (fit @ v[n - window :])
    return out


def _reference_rows(time_s: NDArray) -> NDArray[np.bool_]:
    return np.asarray(time_s) <= time_s[0] + REFERENCE_S


def _kabsch(template: NDArray, points: NDArray, seen: NDArray) -> NDArray[np.float64]:
    """Per frame the rotation (n, 3, 3) that best carries ``template`` (k, 3) onto the
    seen ``points`` (n, k, 3); NaN where fewer than :data:`MIN_TRUNK_MARKERS` are seen."""
    w = seen.astype(float)[..., None]  # (n, k, 1)
    count = np.maximum(w.sum(axis=1), 1.0)  # (n, 1)
    p = np.where(seen[..., None], points, 0.0)
    p_mean = (w * p).sum(axis=1) / count
    q_mean = (w * template[None]).sum(axis=1) / count
    H = np.einsum("nki,nkj->nij", w * (template[None] - q_mean[:, None]), p - p_mean[:, None])
    U, _, Vt = np.linalg.svd(H)
    sign = np.sign(np.linalg.det(np.einsum("nji,nkj->nik", Vt, U)))
    D = np.zeros_like(H)
    D[:, 0, 0], D[:, 1, 1], D[:, 2, 2] = 1.0, 1.0, sign
    R = np.einsum("nji,njk,nlk->nil", Vt, D, U)  # V D U^T
    R[seen.sum(axis=1) < MIN_TRUNK_MARKERS] = np.nan
    return R


def trunk_rotation(
    time_s: NDArray, markers: Mapping[str, NDArray]
) -> tuple[NDArray[np.float64], tuple[str, ...]]:
    """R_WT(t), shape (n, 3, 3), smoothed, and the thorax markers it came from.

    Parameters
    ----------
    time_s : array, shape (n,)
        Frame times, seconds.
    markers : mapping canonical name -> array, shape (n, 3)
        Positions in W, metres, NaN where unseen; the thorax markers among them are used.
    """
    n = len(time_s)
    ref = _reference_rows(time_s)
    names = []
    for name in (*TRUNK_MARKERS, *VIRTUAL_TRUNK_MARKERS):
        p = markers.get(name)
        if p is not None and np.all(np.isfinite(p[ref]), axis=1).any():
            names.append(name)
    if len(names) < MIN_TRUNK_MARKERS:
        return np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), ()
    points = np.stack([np.asarray(markers[name], dtype=float) for name in names], axis=1)
    seen = np.all(np.isfinite(points), axis=2)
    template = np.array([np.nanmedian(points[ref, k], axis=0) for k in range(len(names))])
    R = _kabsch(template, points, seen)
    ok = np.all(np.isfinite(R), axis=(1, 2))
    rotvec = np.full((n, 3), np.nan)
    if ok.any():
        rotvec[ok] = Rotation.from_matrix(R[ok]).as_rotvec()
    else:
        rotvec[:] = 0.0
    smooth = smooth_frames(time_s, rotvec)
    return Rotation.from_rotvec(smooth).as_matrix(), tuple(names)


def body_frames(
    time_s: NDArray, markers: Mapping[str, NDArray], acromion_drop_m: float
) -> BodyFrames:
    """The trunk and shoulders of one file (module docstring).

    Parameters
    ----------
    time_s : array, shape (n,)
        Frame times, seconds.
    markers : mapping canonical name -> array, shape (n, 3)
        Gap-filled positions in W, metres: per arm ``<S>_SHOULDER`` (a skeleton's joint
        centre) or ``<S>_ACROMION``, and any thorax markers.
    acromion_drop_m : float
        The shoulder joint centre below the acromion, along the trunk's vertical, metres.
    """
    rotation, names = trunk_rotation(time_s, markers)
    down = rotation @ np.array([0.0, 0.0, -acromion_drop_m])  # (n, 3)
    shoulders = np.empty((len(time_s), 2, 3))
    reference = np.empty((2, 3))
    ref = _reference_rows(time_s)
    for a, arm in enumerate(ARMS):
        if arm_marker(arm, "SHOULDER") in markers:
            raw = np.asarray(markers[arm_marker(arm, "SHOULDER")], dtype=float)
        else:
            raw = np.asarray(markers[arm_marker(arm, "ACROMION")], dtype=float) + down
        shoulders[:, a] = smooth_frames(time_s, raw)
        reference[a] = np.median(shoulders[ref, a], axis=0)
    return BodyFrames(rotation, shoulders, _level(reference), names)


def _level(shoulders: NDArray) -> NDArray[np.float64]:
    """The model's shoulders (2, 3) for measured ones: level, either side of their mid-point
    at their distance (the model's torso is upright, its shoulders at one height)."""
    mid = shoulders.mean(axis=0)
    across = shoulders[0] - shoulders[1]
    level = np.array([across[0], across[1], 0.0])
    half = 0.5 * float(np.linalg.norm(across)) * level / float(np.linalg.norm(level))
    return np.array([mid + half, mid - half])
