"""Viterbi generalisation of a variable's HMM, and the dense trajectory through it.

:func:`generalise` reads the generalised keypoints off a
:class:`~drake_imit.encoding.left_right_hmm.LeftRightHMM`: the states on its most likely
path, each at the mean time the training sequences are in it, with the state's mean
value; the trajectory through them is reconstructed by cosine interpolation for joint
angles (:func:`cosine_interpolation`: every keypoint an extremum) and a cubic spline for
the hand path (:func:`spline_interpolation`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.interpolate import CubicSpline

from drake_imit.encoding.keypoints import Keypoints
from drake_imit.encoding.left_right_hmm import LeftRightHMM
from drake_imit.util.errors import InputError

__all__ = ["Generalised", "cosine_interpolation", "generalise", "spline_interpolation"]

Kind = Literal["joint", "position"]
KINDS = ("joint", "position")
"""The kinds of variable: joint angles (cosine interpolation) and positions (a spline)."""

_MIN_LAG_GAP_S = 1e-6


# -- reconstruction ------------------------------------------------------------------


def _segments(key_t: np.ndarray, t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Segment index (T,) and position s in [0, 1] (T,) of each time in the keypoints."""
    seg = np.clip(np.searchsorted(key_t, t, side="right") - 1, 0, key_t.shape[0] - 2)
    s = (t - key_t[seg]) / (key_t[seg + 1] - key_t[seg])
    return seg, np.clip(s, 0.0, 1.0)


def cosine_interpolation(key_t: np.ndarray, key_v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cosine interpolation between keypoints (joint angles).

    Between keypoints a and b, ``x = a + (b - a)(1 - cos(pi s)) / 2`` with s in
    [0, 1]: zero velocity at every keypoint (cycloidal velocity), so keypoints
    stay local extrema. Held constant outside the keypoints' span.

    Parameters
    ----------
    key_t : array, shape (k,)
        Strictly increasing keypoint times, in s.
    key_v : array, shape (k, d)
        Keypoint values.
    t : array, shape (T,)
        Evaluation times, in s.

    Returns
    -------
    array, shape (T, d)
    """
    key_v = np.asarray(key_v, dtype=float).reshape(key_t.shape[0], -1)
    if key_t.shape[0] == 1:
        return np.repeat(key_v, t.shape[0], axis=0)
    seg, s = _segments(key_t, t)
    blend = ((1.0 - np.cos(np.pi * s)) / 2.0)[:, None]
    return key_v[seg] + (key_v[seg + 1] - key_v[seg]) * blend


def spline_interpolation(key_t: np.ndarray, key_v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Clamped cubic spline through keypoints (hand path), zero velocity at both ends.

    Same arguments and shapes as :func:`cosine_interpolation`; held constant
    outside the keypoints' span.
    """
    key_v = np.asarray(key_v, dtype=float).reshape(key_t.shape[0], -1)
    if key_t.shape[0] == 1:
        return np.repeat(key_v, t.shape[0], axis=0)
    spline = CubicSpline(key_t, key_v, axis=0, bc_type="clamped")
    return spline(np.clip(t, key_t[0], key_t[-1]))


@dataclass(frozen=True, eq=False)
class Generalised:
    """The generalisation of a variable over its demonstrations.

    Attributes
    ----------
    kind : {"joint", "position"}
    states : array, shape (k,) int
        The generalised state sequence (increasing).
    keypoints : Keypoints
        The state means along it: times (s, from 0), lags (s) and values.
    keypoint_sigma : array, shape (k, d)
        Emission standard deviation of the values at each keypoint.
    state_time_s : array, shape (n_states,)
        Model time of every state: the keypoint time for states on the path,
        interpolated on the state index for the others (used by the time warp).
    time_base_s : array, shape (T,)
        Dense time base, in s from the start of the motion.
    values : array, shape (T, d)
        Reconstructed generalised trajectory.
    sigma : array, shape (T, d)
        Standard deviation of the active state along the best state sequence,
        cosine-interpolated between keypoints (continuous, stays between the two
        keypoints' values and positive).
    """

    kind: str
    states: np.ndarray
    keypoints: Keypoints
    keypoint_sigma: np.ndarray
    state_time_s: np.ndarray
    time_base_s: np.ndarray
    values: np.ndarray
    sigma: np.ndarray


def _generalised_states(model: LeftRightHMM) -> np.ndarray:
    """The generalised state sequence from the training sequences' Viterbi paths.

    Start in state 0; end in the state most training sequences end in (ties:
    the later one); in between keep the states that at least half of the
    training sequences visit. A keypoint only one demonstration shows (a noise
    extremum) is thereby left out of the generalisation.
    """
    paths = [model.decode(s)[1] for s in model.training_sequences_]
    n_seq = len(paths)
    ends = np.bincount([int(p[-1]) for p in paths], minlength=model.n_states_)
    end = int(np.flatnonzero(ends == ends.max())[-1])
    visits = np.zeros(model.n_states_, dtype=int)
    for p in paths:
        visits[np.unique(p)] += 1
    middle = [s for s in range(1, end) if 2 * visits[s] >= n_seq]
    return np.array(sorted({0, *middle, end}), dtype=int)


def _keypoint_times(model: LeftRightHMM, states: np.ndarray) -> np.ndarray:
    """Times (k,) s of the generalised keypoints: for each state on the generalised path,
    the mean over the training sequences of the time at which their Viterbi path is in
    it (the first keypoint there), kept increasing by at least ``_MIN_LAG_GAP_S``.

    Not the running sum of the states' mean lags: a demonstration whose path skips a
    state that the generalisation keeps carries the skipped interval in its next lag,
    so that sum counts it twice and runs past the motion's end (on the default scenario's
    right-contralateral humeral rotation it ends at 2.1 s of a 1.9 s motion). A mean of
    times within the demonstrations stays within their mean duration.
    """
    times: list[list[float]] = [[] for _ in range(model.n_states_)]
    for sequence in model.training_sequences_:
        path = model.decode(sequence)[1]
        t = np.cumsum(np.asarray(sequence)[:, 0])
        t -= t[0]
        for state in np.unique(path):
            times[state].append(float(t[np.flatnonzero(path == state)[0]]))
    key_t = np.array([np.mean(times[s]) if times[s] else np.nan for s in states])
    key_t[0] = 0.0
    key_t = np.where(np.isfinite(key_t), key_t, model.means_[states, 0].cumsum())
    for i in range(1, len(key_t)):
        key_t[i] = max(key_t[i], key_t[i - 1] + _MIN_LAG_GAP_S)
    return key_t


def generalise(
    model: LeftRightHMM, time_base_s: np.ndarray | None = None, *, kind: Kind = "joint"
) -> Generalised:
    """Generalised keypoints and dense trajectory of a fitted model.

    Parameters
    ----------
    model : LeftRightHMM
        Fitted on ``[lag, values...]`` sequences.
    time_base_s : array, shape (T,), optional
        Dense times in s from the start of the motion; default 100 Hz over the
        generalised duration.
    kind : {"joint", "position"}
        Cosine interpolation (joint angles) or clamped cubic spline (hand path).

    Returns
    -------
    Generalised
    """
    if kind not in KINDS:
        raise InputError.at(None, "kind", kind, '"joint" or "position"')
    states = _generalised_states(model)
    key_t = _keypoint_times(model, states)
    lags = np.diff(key_t, prepend=0.0)
    keypoints = Keypoints(time_s=key_t, lag_s=lags, values=model.means_[states, 1:].copy())
    key_sigma = model.stds_[states, 1:].copy()
    state_time = np.interp(np.arange(model.n_states_), states, key_t)
    if time_base_s is None:
        time_base_s = np.linspace(0.0, key_t[-1], max(2, round(key_t[-1] / 0.01) + 1))
    t = np.asarray(time_base_s, dtype=float)
    if t.ndim != 1 or t.size < 1 or not np.all(np.isfinite(t)):
        raise InputError.at(None, "time_base_s", t.shape, "finite times, shape (T,)")
    interp = cosine_interpolation if kind == "joint" else spline_interpolation
    return Generalised(
        kind=kind,
        states=states,
        keypoints=keypoints,
        keypoint_sigma=key_sigma,
        state_time_s=state_time,
        time_base_s=t,
        values=interp(key_t, keypoints.values, t),
        sigma=cosine_interpolation(key_t, key_sigma, t),
    )
