"""PCHIP interpolation of knot trajectories on a fixed time grid, fast.

The reproduction's knots are densified on the same sample times at every
iteration of a solve (eq. 1 scores the dense trajectory), so the Hermite basis
of each sample (its interval and four weights) depends only on the two time
grids and is built once; each evaluation is then the slopes of the knots (the
Fritsch-Carlson harmonic mean, as ``scipy.interpolate.PchipInterpolator``
computes them, edges included) and one weighted gather. Equal to scipy's
``PchipInterpolator(knot_times, X, axis=0)(time_s)`` to rounding.
"""

from __future__ import annotations

import functools

import numpy as np


@functools.lru_cache(maxsize=64)
def _basis(knot_key: bytes, time_key: bytes) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Interval index (n,), Hermite weights (4, n) and interval lengths (K-1,) of a grid."""
    t = np.frombuffer(knot_key)
    s = np.clip(np.frombuffer(time_key), t[0], t[-1])
    h = np.diff(t)
    i = np.clip(np.searchsorted(t, s, side="right") - 1, 0, len(t) - 2)
    u = (s - t[i]) / h[i]
    u2, u3 = u * u, u * u * u
    weights = np.stack(
        [
            2.0 * u3 - 3.0 * u2 + 1.0,  # value at the left knot
            (u3 - 2.0 * u2 + u) * h[i],  # slope at the left knot
            -2.0 * u3 + 3.0 * u2,  # value at the right knot
            (u3 - u2) * h[i],  # slope at the right knot
        ]
    )
    for array in (i, weights, h):
        array.flags.writeable = False
    return i, weights, h


def _edge_slope(h0: float, h1: float, m0: np.ndarray, m1: np.ndarray) -> np.ndarray:
    """The one-sided three-point end slope, shape-preserving (scipy's ``_edge_case``)."""
    d = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
    d = np.where(np.sign(d) != np.sign(m0), 0.0, d)
    flip = (np.sign(m0) != np.sign(m1)) & (np.abs(d) > 3.0 * np.abs(m0))
    return np.where(flip, 3.0 * m0, d)


def slopes(h: np.ndarray, Y: np.ndarray) -> np.ndarray:
    """PCHIP slopes (K, d) of values Y (K, d) on knots with interval lengths h (K-1,)."""
    m = np.diff(Y, axis=0) / h[:, None]
    if len(h) == 1:  # two knots: the straight line
        return np.repeat(m, 2, axis=0)
    d = np.zeros_like(Y)
    hk, hk1 = h[1:, None], h[:-1, None]  # the intervals after and before each inner knot
    w1, w2 = 2.0 * hk + hk1, hk + 2.0 * hk1
    mk, mk1 = m[1:], m[:-1]
    flat = (np.sign(mk) != np.sign(mk1)) | (mk == 0.0) | (mk1 == 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        harmonic = (w1 + w2) / (w1 / mk1 + w2 / mk)
    d[1:-1] = np.where(flat, 0.0, harmonic)
    d[0] = _edge_slope(h[0], h[1], m[0], m[1])
    d[-1] = _edge_slope(h[-1], h[-2], m[-1], m[-2])
    return d


def densify(knot_times: np.ndarray, X: np.ndarray, time_s: np.ndarray) -> np.ndarray:
    """Knots X (K, d) at ``knot_times`` (K,) -> PCHIP values (n, d) at ``time_s`` (n,),
    held at the end values outside the knots."""
    knot_times = np.ascontiguousarray(knot_times, dtype=float)
    time_s = np.ascontiguousarray(time_s, dtype=float)
    i, w, h = _basis(knot_times.tobytes(), time_s.tobytes())
    X = np.asarray(X, dtype=float)
    D = slopes(h, X)
    left, right = (w[0, :, None], w[1, :, None]), (w[2, :, None], w[3, :, None])
    return left[0] * X[i] + left[1] * D[i] + right[0] * X[i + 1] + right[1] * D[i + 1]
