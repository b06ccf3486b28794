"""Segmentation of a trajectory into keypoints at its inflexion points (Section II.C).

The paper cuts every trajectory at its *inflexion points*: the local extrema that
the reconstruction (cosine interpolation for joint angles, cubic spline for the
hand path) keeps as extrema. Here a keypoint is

- the first and the last sample (always), and
- every local extremum of a smoothed copy of the signal whose prominence is at
  least ``prominence_factor * noise_std``.

For a multi-dimensional variable (the hand path, d = 3) the extrema of **each
component** are pooled: the spline through the keypoints then passes through
every component's turning points, which is what keeps them extrema. Extrema of
different components that fall closer together than ``min_separation_s`` are
merged (the more prominent one is kept), and extrema that close to the start or
the end are absorbed by it.

Noise: the signal is smoothed with a Savitzky-Golay filter whose window spans
``smoothing_s`` seconds at the signal's own sample rate (at least 5 samples,
polynomial order 2), and the prominence threshold of a few sensor standard
deviations removes the extrema that noise alone creates, so a noisy reach gives a
handful of keypoints rather than dozens. A flat or monotone trajectory has no
extremum and gives just its start and end (the documented fallback). Keypoint
values are read from the smoothed signal.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.signal import savgol_coeffs, savgol_filter
from scipy.signal._peak_finding_utils import _local_maxima_1d, _peak_prominences

from drake_imit.util.errors import InputError

__all__ = [
    "PROMINENCE_FACTOR",
    "SMOOTHING_S",
    "Keypoints",
    "as_variable",
    "find_keypoints",
    "keypoint_indices",
    "keypoints_of_smoothed",
    "smooth",
]

SMOOTHING_S = 0.2
"""Savitzky-Golay window (s) of keypoint extraction, and the distance (s) within which
extrema merge unless told otherwise."""

PROMINENCE_FACTOR = 3.0
"""An extremum is a keypoint when its prominence is at least this many noise stds."""


@dataclass(frozen=True, eq=False)
class Keypoints:
    """Keypoints of one trajectory.

    Attributes
    ----------
    time_s : array, shape (k,)
        Time of each keypoint, in seconds, on the trajectory's own clock.
    lag_s : array, shape (k,)
        Time since the previous keypoint, in seconds (0 for the first).
    values : array, shape (k, d)
        The variable at each keypoint (radians for joint angles, metres for a
        hand path).
    """

    time_s: np.ndarray
    lag_s: np.ndarray
    values: np.ndarray

    @property
    def count(self) -> int:
        """Number of keypoints k."""
        return int(self.time_s.shape[0])

    def as_sequence(self) -> np.ndarray:
        """The HMM observation sequence ``[lag, values...]``, shape (k, 1 + d)."""
        return np.column_stack([self.lag_s, self.values])

    @classmethod
    def from_times(cls, time_s: np.ndarray, values: np.ndarray) -> Keypoints:
        """Build keypoints from their times (k,) in s and values (k, d)."""
        time_s = np.asarray(time_s, dtype=float)
        lag_s = np.concatenate([[0.0], np.diff(time_s)]) if time_s.size else time_s
        return cls(time_s=time_s, lag_s=lag_s, values=np.asarray(values, dtype=float))


def as_variable(time_s: np.ndarray, values: np.ndarray, *, field: str = "values") -> tuple:
    """Validate one demonstrated variable and return ``(time_s (n,), values (n, d))``.

    Parameters
    ----------
    time_s : array, shape (n,)
        Strictly increasing sample times, in seconds.
    values : array, shape (n,) or (n, d)
        Samples; a 1-D array is read as d = 1.
    field : str
        Name used in error messages.

    Raises
    ------
    InputError
        On a shape mismatch, fewer than 2 samples, non-finite entries or time
        stamps that do not increase.
    """
    t = np.asarray(time_s, dtype=float)
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if t.ndim != 1 or x.ndim != 2 or x.shape[0] != t.shape[0]:
        raise InputError.at(
            None, field, x.shape, f"shape (n, d) matching time_s of shape {t.shape}"
        )
    if t.shape[0] < 2:
        raise InputError.at(None, "time_s", t.shape, "at least 2 samples")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
        raise InputError.at(None, field, "non-finite entries", "finite time stamps and values")
    if np.any(np.diff(t) <= 0.0):
        raise InputError.at(None, "time_s", "non-increasing", "strictly increasing time stamps")
    return t, x


def smooth(
    time_s: np.ndarray, values: np.ndarray, *, smoothing_s: float = SMOOTHING_S
) -> np.ndarray:
    """Savitzky-Golay smoothing with a window of ``smoothing_s`` seconds.

    Parameters
    ----------
    time_s : array, shape (n,)
        Sample times in seconds (the median step sets the sample rate).
    values : array, shape (n, d)
        Samples.
    smoothing_s : float
        Window length in seconds; the window has at least 5 samples and is
        shrunk to the signal length if needed (no smoothing below 5 samples).

    Returns
    -------
    array, shape (n, d)
        Smoothed samples, same units as ``values``.
    """
    n = values.shape[0]
    dt = float(np.median(np.diff(time_s)))
    window = max(5, round(smoothing_s / dt) | 1)  # odd, at least 5
    if window > n:
        window = n if n % 2 == 1 else n - 1
    if window < 5:
        return values.copy()
    if n * window > MAX_CACHED_OPERATOR_ENTRIES:  # a long or dense signal: scipy's own pass
        return savgol_filter(values, window_length=window, polyorder=2, axis=0, mode="interp")
    return _savgol_operator(n, window) @ values


MAX_CACHED_OPERATOR_ENTRIES = 1_000_000
"""Non-zero entries (n x window) of the largest Savitzky-Golay operator kept (12 MB)."""


@functools.lru_cache(maxsize=32)
def _savgol_operator(n: int, window: int) -> sparse.csr_array:
    """The (n, n) banded matrix of scipy's quadratic Savitzky-Golay filter (mode "interp"),
    sparse: n x ``window`` entries, in proportion to the signal.

    The filter is linear: inside, each row is the filter's ``window`` coefficients; the
    first and last ``window // 2`` rows are the polynomial fitted to the first and last
    ``window`` samples. Applying it is one product instead of scipy's per-call edge
    polynomial fits (eq. 1's alignment smooths every reproduction it scores).
    """
    half = window // 2
    inside = savgol_coeffs(window, 2, use="dot")
    edges = savgol_filter(np.eye(window), window_length=window, polyorder=2, axis=0, mode="interp")
    centres = np.arange(half, n - half)
    rows = [np.repeat(np.arange(half), window), np.repeat(centres, window)]
    cols = [
        np.tile(np.arange(window), half),
        (centres[:, None] + np.arange(-half, half + 1)).ravel(),
    ]
    data = [edges[:half].ravel(), np.tile(inside, len(centres))]
    rows.append(np.repeat(np.arange(n - half, n), window))
    cols.append(np.tile(np.arange(n - window, n), half))
    data.append(edges[window - half :].ravel())
    shape = (n, n)
    return sparse.csr_array(
        (np.concatenate(data), (np.concatenate(rows), np.concatenate(cols))), shape
    )


def _component_extrema(x: np.ndarray, prominence: float) -> tuple[np.ndarray, np.ndarray]:
    """Indices and prominences of the maxima and minima of a 1-D signal."""
    trend = np.diff(np.sign(np.diff(x)))
    if not np.any(trend):  # monotone (or constant): no extremum, skip the peak search
        return np.zeros(0, dtype=int), np.zeros(0)
    x = np.ascontiguousarray(x, dtype=np.float64)
    idx_max, p_max = prominent_peaks(x, prominence)
    idx_min, p_min = prominent_peaks(-x, prominence)
    return np.concatenate([idx_max, idx_min]), np.concatenate([p_max, p_min])


def prominent_peaks(x: np.ndarray, prominence: float) -> tuple[np.ndarray, np.ndarray]:
    """The maxima of a 1-D float64 C-contiguous signal x whose prominence is at least
    ``prominence``, and their prominences: ``scipy.signal.find_peaks(x,
    prominence=prominence)`` as scipy computes it, its two compiled steps called
    directly (eq. 1's alignment finds peaks about 16,000 times per experiment, and the
    Python checks around them cost more than the search)."""
    peaks, _, _ = _local_maxima_1d(x)
    prominences = _peak_prominences(x, peaks, -1)[0]  # wlen -1: the whole signal
    keep = prominence <= prominences
    return peaks[keep], prominences[keep]


def find_keypoints(
    time_s: np.ndarray,
    values: np.ndarray,
    *,
    noise_std: float,
    prominence_factor: float = PROMINENCE_FACTOR,
    smoothing_s: float = SMOOTHING_S,
    min_separation_s: float | None = None,
) -> Keypoints:
    """Keypoints of one trajectory: start, end and its robust local extrema.

    Parameters
    ----------
    time_s : array, shape (n,)
        Strictly increasing sample times, in seconds.
    values : array, shape (n,) or (n, d)
        The trajectory (radians or metres).
    noise_std : float
        Sensor standard deviation, same unit as ``values`` (> 0).
    prominence_factor : float
        An extremum is kept when its prominence is at least
        ``prominence_factor * noise_std``.
    smoothing_s : float
        Savitzky-Golay window, in seconds (see :func:`smooth`).
    min_separation_s : float, optional
        Extrema closer than this (in seconds) to each other, to the start or to
        the end are merged; defaults to ``smoothing_s``.

    Returns
    -------
    Keypoints
        k >= 2 keypoints in time order, values read from the smoothed signal.

    Raises
    ------
    InputError
        On bad arrays or a non-positive ``noise_std``.
    """
    t, x = as_variable(time_s, values)
    if not (np.isfinite(noise_std) and noise_std > 0.0):
        raise InputError.at(None, "noise_std", noise_std, "a positive standard deviation")
    if min_separation_s is None:
        min_separation_s = smoothing_s
    return keypoints_of_smoothed(
        t,
        smooth(t, x, smoothing_s=smoothing_s),
        noise_std=noise_std,
        prominence_factor=prominence_factor,
        min_separation_s=min_separation_s,
    )


def keypoints_of_smoothed(
    t: np.ndarray,
    xs: np.ndarray,
    *,
    noise_std: float,
    prominence_factor: float = PROMINENCE_FACTOR,
    min_separation_s: float = SMOOTHING_S,
) -> Keypoints:
    """:func:`find_keypoints` of samples already validated and smoothed.

    Several variables sampled at the same times can share one :func:`smooth` (it
    is linear); ``t`` (n,) s and ``xs`` (n, d) are taken as they are.
    """
    kept = keypoint_indices(
        t,
        xs,
        noise_std=noise_std,
        prominence_factor=prominence_factor,
        min_separation_s=min_separation_s,
    )
    return Keypoints.from_times(t[kept], xs[kept])


def keypoint_indices(
    t: np.ndarray,
    xs: np.ndarray,
    *,
    noise_std: float,
    prominence_factor: float = PROMINENCE_FACTOR,
    min_separation_s: float = SMOOTHING_S,
) -> np.ndarray:
    """The sample indices (sorted) of :func:`keypoints_of_smoothed`'s keypoints.

    The plain reference of ``fast_alignment.keypoint_indices`` (the compiled path of
    eq. 1's alignment, which must give the same indices).
    """
    idx_all: list[np.ndarray] = []
    prom_all: list[np.ndarray] = []
    for j in range(xs.shape[1]):
        idx, prom = _component_extrema(xs[:, j], prominence_factor * noise_std)
        idx_all.append(idx)
        # Compare prominences across components in noise units.
        prom_all.append(prom / noise_std)
    idx = np.concatenate(idx_all).astype(int)
    prom = np.concatenate(prom_all)

    # Greedy merge: the most prominent extremum wins its neighbourhood.
    kept = [0, t.shape[0] - 1]
    for i in idx[np.argsort(-prom, kind="stable")]:
        if np.all(np.abs(t[kept] - t[i]) >= min_separation_s):
            kept.append(int(i))
    return np.array(sorted(set(kept)), dtype=int)
