# cython: language_level=3, boundscheck=False, wraparound=False, initializedcheck=False
"""The compiled path of eq. 1's Viterbi alignment (``weights.viterbi_time_warps``).

Eq. 1's exact cost aligns every reproduction it scores: about 1100 alignments of five
variables per experiment, each a few dozen small numpy calls in the plain path. These
two functions do the same arithmetic, in the same order, in one call each, so their
answers are bit-identical to the plain reference implementation beside them
(``tests/test_fast_alignment.py`` holds the two together):

- :func:`keypoint_indices` is ``keypoints.keypoint_indices`` (scipy's
  ``find_peaks`` maxima and prominences, then the greedy merge);
- :func:`decode_anchors` is ``weights.decode_anchors`` (the keypoints' HMM sequence,
  its diagonal-Gaussian emissions, the Viterbi path with the final-state constraint
  and the warp's monotone anchors).
"""

import numpy as np

from libc.math cimport isfinite


cdef Py_ssize_t _maxima(
    const double[::1] x, double sign, double threshold, double scale,
    Py_ssize_t[::1] idx, double[::1] prom, Py_ssize_t m,
):
    """scipy's ``_local_maxima_1d`` then ``_peak_prominences`` (whole signal) of
    ``sign * x``: appends each maximum whose prominence is at least ``threshold`` to
    ``idx`` and its prominence over ``scale`` to ``prom`` from position ``m``; returns
    the new count."""
    cdef Py_ssize_t n = x.shape[0], i = 1, i_max = n - 1, i_ahead, peak, j
    cdef double top, left_min, right_min, p
    while i < i_max:
        if sign * x[i - 1] < sign * x[i]:
            i_ahead = i + 1
            while i_ahead < i_max and sign * x[i_ahead] == sign * x[i]:
                i_ahead += 1
            if sign * x[i_ahead] < sign * x[i]:
                peak = (i + i_ahead - 1) // 2
                top = sign * x[peak]
                left_min = top
                j = peak
                while 0 <= j and sign * x[j] <= top:
                    if sign * x[j] < left_min:
                        left_min = sign * x[j]
                    j -= 1
                right_min = top
                j = peak
                while j <= n - 1 and sign * x[j] <= top:
                    if sign * x[j] < right_min:
                        right_min = sign * x[j]
                    j += 1
                p = top - (left_min if left_min > right_min else right_min)
                if threshold <= p:
                    idx[m] = peak
                    prom[m] = p / scale
                    m += 1
                i = i_ahead
        i += 1
    return m


cdef int _sign(double v):
    return (v > 0.0) - (v < 0.0)


def keypoint_indices(
    const double[::1] t, const double[:, :] xs, double noise_std, double prominence,
    double min_separation_s,
):
    """Sample indices (sorted) of the keypoints of smoothed samples xs (n, d) at times
    t (n,) s: start, end and the extrema at least ``prominence`` prominent, the most
    prominent (in noise units) first, each kept where it is at least
    ``min_separation_s`` from every one kept before."""
    cdef Py_ssize_t n = xs.shape[0], d = xs.shape[1], j, i, q, m = 0, k, a, b, o
    cdef double[::1] x
    cdef bint trend
    cdef int previous, current
    idx_array = np.empty(2 * n * d + 2, dtype=np.intp)
    prom_array = np.empty(2 * n * d + 2)
    cdef Py_ssize_t[::1] idx = idx_array
    cdef double[::1] prom = prom_array
    for j in range(d):
        x = np.ascontiguousarray(xs[:, j])
        trend = False
        if n >= 3:
            previous = _sign(x[1] - x[0])
            for i in range(1, n - 1):
                current = _sign(x[i + 1] - x[i])
                if current != previous:
                    trend = True
                    break
                previous = current
        if not trend:  # monotone (or constant): no extremum
            continue
        m = _maxima(x, 1.0, prominence, noise_std, idx, prom, m)
        m = _maxima(x, -1.0, prominence, noise_std, idx, prom, m)
    # stable order of decreasing prominence (numpy's stable argsort of -prominence)
    order_array = np.arange(m, dtype=np.intp)
    cdef Py_ssize_t[::1] order = order_array
    for a in range(1, m):
        o = order[a]
        b = a - 1
        while b >= 0 and -prom[order[b]] > -prom[o]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = o
    kept_array = np.empty(m + 2, dtype=np.intp)
    cdef Py_ssize_t[::1] kept = kept_array
    kept[0], kept[1], k = 0, n - 1, 2
    cdef bint far
    for a in range(m):
        i = idx[order[a]]
        far = True
        for q in range(k):
            if not abs(t[kept[q]] - t[i]) >= min_separation_s:
                far = False
                break
        if far:
            kept[k] = i
            k += 1
    for a in range(1, k):  # sorted, without repeats (numpy's unique)
        o = kept[a]
        b = a - 1
        while b >= 0 and kept[b] > o:
            kept[b + 1] = kept[b]
            b -= 1
        kept[b + 1] = o
    m = 1
    for a in range(1, k):
        if kept[a] != kept[m - 1]:
            kept[m] = kept[a]
            m += 1
    return kept_array[:m]


def decode_anchors(
    const double[::1] t, const double[:, :] xs, const Py_ssize_t[::1] kept,
    const double[:, ::1] means, const double[:, ::1] stds, const double[:, ::1] log_norm,
    const double[::1] log_start, const double[:, ::1] log_a, Py_ssize_t end_state,
    const double[::1] state_time_s,
):
    """The warp's anchors ``(reproduction times, model times)``, each (m,) s, of the
    keypoints ``kept`` of xs (n, d) at times t (n,) s: the HMM sequence ``[lag,
    values]``, its emissions under diagonal Gaussians (``means``, ``stds`` and
    ``log_norm = log(stds * sqrt(2 pi))``, each (states, 1 + d)), the Viterbi path ending
    in ``end_state`` (else in the latest state reached before it, else the latest
    reached), and the keypoints where both times increase."""
    cdef Py_ssize_t k = kept.shape[0], n_states = means.shape[0], f = means.shape[1]
    cdef Py_ssize_t r, s, c, i, j, best, last = -1, latest = -1, m = 1
    cdef double z, acc, value, top, tr, tm
    seq_array = np.empty((k, f))
    log_b_array = np.empty((k, n_states))
    back_array = np.empty((k, n_states), dtype=np.intp)
    delta_array = np.empty(n_states)
    new_array = np.empty(n_states)
    states_array = np.empty(k, dtype=np.intp)
    anchors_rep = np.empty(k)
    anchors_model = np.empty(k)
    cdef double[:, ::1] seq = seq_array, log_b = log_b_array
    cdef Py_ssize_t[:, ::1] back = back_array
    cdef double[::1] delta = delta_array, new = new_array, ar = anchors_rep, am = anchors_model
    cdef Py_ssize_t[::1] states = states_array
    for r in range(k):
        seq[r, 0] = 0.0 if r == 0 else t[kept[r]] - t[kept[r - 1]]
        for c in range(1, f):
            seq[r, c] = xs[kept[r], c - 1]
    for r in range(k):
        for s in range(n_states):
            z = (seq[r, 0] - means[s, 0]) / stds[s, 0]
            acc = -0.5 * (z * z) - log_norm[s, 0]
            for c in range(1, f):
                z = (seq[r, c] - means[s, c]) / stds[s, c]
                acc = acc + (-0.5 * (z * z) - log_norm[s, c])
            log_b[r, s] = acc
    for s in range(n_states):
        delta[s] = log_start[s] + log_b[0, s]
    for r in range(1, k):
        for j in range(n_states):
            best = 0
            top = delta[0] + log_a[0, j]
            for i in range(1, n_states):
                value = delta[i] + log_a[i, j]
                if value > top:  # numpy's argmax: the first of equal maxima
                    top = value
                    best = i
            back[r, j] = best
            new[j] = top + log_b[r, j]
        delta[:] = new
    for s in range(n_states):
        if isfinite(delta[s]):
            latest = s
            if s <= end_state:
                last = s
    if latest < 0:
        raise ValueError("no state of the HMM can emit this keypoint sequence")
    states[k - 1] = last if last >= 0 else latest
    for r in range(k - 1, 0, -1):
        states[r - 1] = back[r, states[r]]
    ar[0] = t[kept[0]]
    am[0] = state_time_s[states[0]]
    for r in range(1, k):
        tr = t[kept[r]]
        tm = state_time_s[states[r]]
        if tr > ar[m - 1] and tm > am[m - 1]:
            ar[m] = tr
            am[m] = tm
            m += 1
    return anchors_rep[:m], anchors_model[:m]
