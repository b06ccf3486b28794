"""The ramp f, the weights w (eq. 3, Table I) and the exact cost J of eq. 1.

The paper uses one ramp f (0 below sigma_min, 1 above sigma_max, linear in
between) both ways: an error becomes a cost ``J = f(e)`` in [0, 1] (eq. 1), and
a standard deviation becomes a weight ``w = 1 - f(sigma)`` (eq. 3, Fig. 3: low
spread across the demonstrations -> weight near 1).

Time alignment of eq. 1 (:func:`exact_cost`): mu_t are "the means along the
Viterbi state sequence of the reproduction in the model". Concretely:

1. the reproduction (mapped into the model's space by the inverse of the
   affine map ``x_ref = scale * x_model + offset``) is cut into keypoints with
   the model's own segmentation (:func:`drake_imit.encoding.keypoints.find_keypoints`,
   the model's ``noise_std``);
2. its keypoint sequence ``[lag, values...]`` is Viterbi-decoded in the HMM,
   which gives a state for each reproduction keypoint; the path must end in the
   generalisation's end state (the final-state constraint of a left-right model,
   Rabiner 1989), or, with too few keypoints to get there, in the latest state it
   reaches: the whole reproduction is compared with the whole reference;
3. each reproduction keypoint time t'_i is paired with the model time of its
   state (``Generalised.state_time_s``); keeping the pairs that increase
   strictly in both times gives the anchors of a monotone piecewise-linear warp
   w(t') from reproduction time to model time; beyond the last anchor it goes on
   with slope 1;
4. mu_t = the reference trajectory (the generalised one through the affine map,
   or a caller's dense ``reference``) evaluated at w(t'_t), held at its ends.

When the reproduction's keypoints sit at the model's keypoint times the anchors
lie on the diagonal and w is the identity, so :func:`exact_cost` equals
:func:`fixed_time_cost` (the optimiser's smooth variant, identity warp).

Steps 1-3 run compiled (``fast_alignment``, built from Cython at install) beside
their plain reference (:func:`~drake_imit.encoding.keypoints.keypoint_indices`,
:func:`decode_anchors`) for observations up to :data:`COMPILED_WIDTH` wide; the two give
bit-identical answers (``tests/test_fast_alignment.py``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from drake_imit.encoding.hmm import EncodedVariable
from drake_imit.encoding.keypoints import (
    PROMINENCE_FACTOR,
    SMOOTHING_S,
    Keypoints,
    as_variable,
    keypoint_indices,
    smooth,
)
from drake_imit.util.errors import InputError

try:
    from drake_imit.encoding import fast_alignment
except ImportError:  # a source tree whose extension is not built: the plain path, same answers
    fast_alignment = None

COMPILED_WIDTH = 8
"""The widest HMM observation (1 + d) the compiled alignment takes: up to 8 terms numpy's
sum of the emission adds in order, as the compiled path does; beyond, it sums in blocks."""

__all__ = [
    "GoalWeights",
    "RampLimits",
    "arm_probability",
    "end_point_cost",
    "end_point_model",
    "end_point_weight",
    "exact_cost",
    "exact_error",
    "fixed_time_cost",
    "fixed_time_error",
    "laterality_cost",
    "laterality_weight",
    "ramp",
    "sigma_max_from_random_motion",
    "viterbi_time_warp",
    "viterbi_time_warps",
    "weight_from_spread",
]


@dataclass(frozen=True)
class RampLimits:
    """The ramp f of Section III: 0 up to ``sigma_min``, 1 from ``sigma_max``, linear between."""

    sigma_min: float
    sigma_max: float

    def __call__(self, error: np.ndarray | float) -> np.ndarray:
        return ramp(error, self.sigma_min, self.sigma_max)


@dataclass(frozen=True)
class GoalWeights:
    """The weights w of eq. 4 (Table I), each in [0, 1].

    Attributes
    ----------
    joint : array, shape (4,)
        w1, one per anatomical joint angle.
    hand : array, shape (3,)
        w2, one per hand-path coordinate x, y, z.
    dot : array, shape (O, 3)
        w3, hand-dot difference per dot and coordinate; 0 where a dot is missing.
    laterality : float
        w4 = 2 |p(left) - 0.5|.
    """

    joint: np.ndarray
    hand: np.ndarray
    dot: np.ndarray
    laterality: float

    def as_dict(self) -> dict:
        """The ``weights`` entry of ``results.json``."""
        return {
            "joint": [float(v) for v in self.joint],
            "hand": [float(v) for v in self.hand],
            "dot": [[float(v) for v in row] for row in self.dot],
            "laterality": float(self.laterality),
        }


def ramp(x: np.ndarray | float, sigma_min: np.ndarray | float, sigma_max: np.ndarray | float):
    """The paper's ramp f: 0 below sigma_min, 1 above sigma_max, linear between.

    Parameters
    ----------
    x : array, any shape
        Errors or standard deviations (same unit as the limits).
    sigma_min, sigma_max : float or array broadcastable to ``x``
        Limits with sigma_min < sigma_max everywhere.

    Returns
    -------
    array of the broadcast shape, in [0, 1] (NaN stays NaN).

    Raises
    ------
    InputError
        Unless sigma_min < sigma_max.
    """
    lo = np.asarray(sigma_min, dtype=float)
    hi = np.asarray(sigma_max, dtype=float)
    if not np.all(lo < hi):
        raise InputError.at(None, "sigma_min", sigma_min, f"less than sigma_max = {sigma_max}")
    return np.clip((np.asarray(x, dtype=float) - lo) / (hi - lo), 0.0, 1.0)


def weight_from_spread(
    sigma_dense: np.ndarray, sigma_min: np.ndarray | float, sigma_max: np.ndarray | float
) -> np.ndarray:
    """Weights of eq. 3, ``w = 1 - f(mean_t sigma_t)``, per output.

    Parameters
    ----------
    sigma_dense : array, shape (T, d)
        Standard deviation along the best state sequence (rad or m).
    sigma_min, sigma_max : float or array (d,)

    Returns
    -------
    array, shape (d,), in [0, 1].
    """
    s = np.asarray(sigma_dense, dtype=float)
    if s.ndim == 1:
        s = s[:, None]
    if s.ndim != 2 or s.shape[0] < 1 or not np.all(np.isfinite(s)):
        raise InputError.at(None, "sigma_dense", s.shape, "finite array of shape (T, d)")
    return 1.0 - ramp(s.mean(axis=0), sigma_min, sigma_max)


def arm_probability(arms: Sequence[str]) -> float:
    """p(h = left): the fraction of demonstrations made with the left arm."""
    if len(arms) == 0 or any(a not in ("left", "right") for a in arms):
        raise InputError.at(None, "arms", list(arms), '"left"/"right" for each demonstration')
    return sum(a == "left" for a in arms) / len(arms)


def _check_probability(p: float, field: str) -> float:
    if not (np.isfinite(p) and 0.0 <= p <= 1.0):
        raise InputError.at(None, field, p, "a probability in [0, 1]")
    return float(p)


def laterality_weight(p_left: float) -> float:
    """w4 = 2 |p(h=1) - 0.5|: 1 when one arm is always used, 0 when none is preferred."""
    return 2.0 * abs(_check_probability(p_left, "p_left") - 0.5)


def laterality_cost(p_left_demo: float, p_left_repro: float) -> float:
    """J4 = |p(h=1) - p(h'=1)| (eq. 4), in [0, 1]."""
    return abs(
        _check_probability(p_left_demo, "p_left_demo")
        - _check_probability(p_left_repro, "p_left_repro")
    )


def end_point_model(
    differences: np.ndarray, *, min_std: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """One-state model of the end-of-motion hand-dot differences (J3 of eq. 4).

    Parameters
    ----------
    differences : array, shape (n_demos, 3)
        Hand minus dot at the end of each demonstration, in m; NaN where the
        dot was not detected.
    min_std : float
        Floor of the standard deviation, in m (e.g. the vision accuracy).

    Returns
    -------
    mean, std : arrays, shape (3,), in m
        Over the demonstrations where the component is present (ML std, ddof
        0); NaN for a component missing in every demonstration.
    """
    d = np.asarray(differences, dtype=float)
    if d.ndim != 2 or d.shape[0] < 1:
        raise InputError.at(None, "differences", d.shape, "shape (n_demos, 3)")
    present = np.isfinite(d)
    count = present.sum(axis=0)
    filled = np.where(present, d, 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.where(count > 0, filled.sum(axis=0) / count, np.nan)
        sq = np.where(present, (d - mean) ** 2, 0.0).sum(axis=0)
        std = np.where(count > 0, np.sqrt(sq / count), np.nan)
    return mean, np.where(np.isnan(std), np.nan, np.maximum(std, min_std))


def end_point_weight(
    std: np.ndarray, sigma_min: np.ndarray | float, sigma_max: np.ndarray | float
) -> np.ndarray:
    """w3 = 1 - f(std) per component; exactly 0 where the dot is missing (NaN)."""
    s = np.asarray(std, dtype=float)
    w = 1.0 - ramp(np.where(np.isnan(s), 0.0, s), sigma_min, sigma_max)
    return np.where(np.isnan(s), 0.0, w)


def end_point_cost(
    mean: np.ndarray,
    difference: np.ndarray,
    sigma_min: np.ndarray | float,
    sigma_max: np.ndarray | float,
) -> np.ndarray:
    """J3 = f(|d' - mean|) per component (a one-state J1); 0 where the model is missing.

    Parameters
    ----------
    mean : array, shape (3,)
        From :func:`end_point_model`, in m (NaN = dot never detected).
    difference : array, shape (3,)
        Hand minus dot at the end of the reproduction, in m.
    """
    m = np.asarray(mean, dtype=float)
    d = np.asarray(difference, dtype=float)
    if d.shape != m.shape or np.any(np.isnan(d) & ~np.isnan(m)):
        raise InputError.at(None, "difference", d, f"finite array of shape {m.shape}")
    j = ramp(np.abs(np.where(np.isnan(m), 0.0, d - m)), sigma_min, sigma_max)
    return np.where(np.isnan(m), 0.0, j)


def sigma_max_from_random_motion(values: np.ndarray) -> float:
    """sigma_max: the largest per-variable std of a random-motion recording (calibration).

    Parameters
    ----------
    values : array, shape (n, d)
        About a minute of random arm motion around the set-up (rad or m).
    """
    x = np.asarray(values, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2 or x.shape[0] < 2 or not np.all(np.isfinite(x)):
        raise InputError.at(None, "values", x.shape, "finite array (n >= 2, d)")
    return float(x.std(axis=0).max())


# -- exact cost of eq. 1 --------------------------------------------------------------


def _affine(scale: np.ndarray | float, offset: np.ndarray | float, d: int):
    s = np.broadcast_to(np.asarray(scale, dtype=float), (d,))
    o = np.broadcast_to(np.asarray(offset, dtype=float), (d,))
    if not (np.all(np.isfinite(s)) and np.all(s != 0.0) and np.all(np.isfinite(o))):
        raise InputError.at(None, "scale", scale, "finite, non-zero scale and finite offset")
    return s, o


def _reference(
    encoded: EncodedVariable, reference: np.ndarray | None, s: np.ndarray, o: np.ndarray
) -> np.ndarray:
    if reference is None:
        return encoded.values * s + o
    ref = np.asarray(reference, dtype=float)
    if ref.ndim == 1:
        ref = ref[:, None]
    if ref.shape != encoded.values.shape or not np.all(np.isfinite(ref)):
        raise InputError.at(
            None, "reference", ref.shape, f"finite array of shape {encoded.values.shape}"
        )
    return ref


def _evaluate(time_base_s: np.ndarray, reference: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Reference (T, d) on its time base, linearly interpolated at t (n,), held at the ends."""
    return np.column_stack(
        [np.interp(t, time_base_s, reference[:, j]) for j in range(reference.shape[1])]
    )


def viterbi_time_warp(
    encoded: EncodedVariable, time_s: np.ndarray, values_model: np.ndarray
) -> np.ndarray:
    """Monotone warp from reproduction time to model time, by Viterbi alignment.

    Parameters
    ----------
    encoded : EncodedVariable
    time_s : array, shape (n,)
        Reproduction times, in s (any origin).
    values_model : array, shape (n, d)
        The reproduction in the model's space.

    Returns
    -------
    array, shape (n,)
        Model time (s from the model's start) of each reproduction sample.
    """
    return viterbi_time_warps((encoded,), time_s, (values_model,))[0]


def viterbi_time_warps(
    variables: Sequence[EncodedVariable], time_s: np.ndarray, values_model: Sequence[np.ndarray]
) -> list[np.ndarray]:
    """:func:`viterbi_time_warp` of several variables sampled at the same times.

    Their samples are validated and smoothed together (one product with the
    smoothing operator: eq. 1's alignment of a reproduction warps five variables).
    """
    values = [np.asarray(v, dtype=float) for v in values_model]
    values = [v[:, None] if v.ndim == 1 else v for v in values]
    t, x = as_variable(time_s, np.hstack(values))
    t = t - t[0]
    xs = smooth(t, x)
    ends = np.cumsum([v.shape[1] for v in values])
    return [
        _warp(encoded, t, np.ascontiguousarray(part))
        for encoded, part in zip(variables, np.split(xs, ends[:-1], axis=1), strict=True)
    ]


def _warp(encoded: EncodedVariable, t: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """The warp of smoothed samples xs (n, d) at times t (n,) s, Viterbi-decoded with
    the final-state constraint: the whole reproduction is aligned with the whole model (its
    last keypoint with the generalisation's end state), so one that stops half-way is
    compared with the whole reference, not with the part it got through."""
    width = encoded.model.means_.shape[1]
    if fast_alignment is not None and width == 1 + xs.shape[1] <= COMPILED_WIDTH:
        noise = encoded.noise_std
        kept = fast_alignment.keypoint_indices(t, xs, noise, PROMINENCE_FACTOR * noise, SMOOTHING_S)
        ar, am = compiled_anchors(encoded, t, xs, kept)
    else:  # the plain path (which also names what is wrong with a mismatched model)
        kept = keypoint_indices(t, xs, noise_std=encoded.noise_std)
        ar, am = decode_anchors(encoded, t, xs, kept)
    warp = np.interp(t, ar, am)
    beyond = t > ar[-1]
    warp[beyond] = am[-1] + (t[beyond] - ar[-1])
    return warp


def compiled_anchors(
    encoded: EncodedVariable, t: np.ndarray, xs: np.ndarray, kept: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`decode_anchors` by the compiled path (``fast_alignment.decode_anchors``), given
    the encoded model's tables; xs (n, d) C-contiguous, with d + 1 the model's width."""
    model = encoded.model
    log_start, log_a, _ = model.log_parameters(use_end=False)
    return fast_alignment.decode_anchors(
        t,
        xs,
        kept,
        model.means_,
        model.stds_,
        model.log_normalisers(),
        log_start,
        log_a,
        int(encoded.generalised.states[-1]),
        encoded.generalised.state_time_s,
    )


def decode_anchors(
    encoded: EncodedVariable, t: np.ndarray, xs: np.ndarray, kept: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The warp's anchors ``(reproduction times, model times)``, each (m,) s: the
    keypoints ``kept`` (indices into t (n,) s and xs (n, d)) Viterbi-decoded with the
    final-state constraint, where both times increase strictly.

    The plain reference of ``fast_alignment.decode_anchors`` (the compiled path, which
    must give the same anchors).
    """
    kp = Keypoints.from_times(t[kept], xs[kept])
    end_state = int(encoded.generalised.states[-1])
    _, states = encoded.model.decode(kp.as_sequence(), end_state=end_state)
    model_t = encoded.generalised.state_time_s[states]
    anchors_rep, anchors_model = [kp.time_s[0]], [model_t[0]]
    for tr, tm in zip(kp.time_s[1:], model_t[1:], strict=True):
        if tr > anchors_rep[-1] and tm > anchors_model[-1]:
            anchors_rep.append(tr)
            anchors_model.append(tm)
    return np.asarray(anchors_rep), np.asarray(anchors_model)


def _mean_error(
    encoded: EncodedVariable,
    time_s: np.ndarray,
    values: np.ndarray,
    scale: np.ndarray | float,
    offset: np.ndarray | float,
    reference: np.ndarray | None,
    *,
    viterbi: bool,
) -> np.ndarray:
    """e of eq. 1 per output; ``viterbi`` chooses the Viterbi warp or the identity."""
    t, x = as_variable(time_s, values)
    s, o = _affine(scale, offset, x.shape[1])
    ref = _reference(encoded, reference, s, o)
    if ref.shape[1] != x.shape[1]:
        raise InputError.at(None, "values", x.shape, f"{ref.shape[1]} columns")
    model_t = viterbi_time_warp(encoded, t, (x - o) / s) if viterbi else t - t[0]
    mu = _evaluate(encoded.time_base_s, ref, model_t)
    return np.mean(np.abs(x - mu), axis=0)


def exact_error(
    encoded: EncodedVariable,
    time_s: np.ndarray,
    values: np.ndarray,
    *,
    scale: np.ndarray | float = 1.0,
    offset: np.ndarray | float = 0.0,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """e of eq. 1, ``(1/T) sum_t |x'_t - mu_t|`` per output, Viterbi-aligned.

    Parameters
    ----------
    encoded : EncodedVariable
    time_s : array, shape (n,)
        Reproduction times, in s.
    values : array, shape (n, d)
        Reproduction, in the reference's space (rad or m).
    scale, offset : float or array (d,)
        The affine map from the model's space to the reference's space,
        ``x_ref = scale * x_model + offset`` (e.g. mirror and rescale into the
        robot's space); its inverse maps the reproduction back for decoding.
    reference : array, shape (T, d), optional
        Dense reference on ``encoded.time_base_s`` in the reproduction's space;
        default the generalised trajectory through the affine map.

    Returns
    -------
    array, shape (d,), same unit as ``values``.
    """
    return _mean_error(encoded, time_s, values, scale, offset, reference, viterbi=True)


def fixed_time_error(
    encoded: EncodedVariable,
    time_s: np.ndarray,
    values: np.ndarray,
    *,
    scale: np.ndarray | float = 1.0,
    offset: np.ndarray | float = 0.0,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """e of eq. 1 with the identity warp (reproduction time from its start = model time).

    Same arguments and result as :func:`exact_error`.
    """
    return _mean_error(encoded, time_s, values, scale, offset, reference, viterbi=False)


def exact_cost(
    encoded: EncodedVariable,
    time_s: np.ndarray,
    values: np.ndarray,
    *,
    sigma_min: np.ndarray | float,
    sigma_max: np.ndarray | float,
    scale: np.ndarray | float = 1.0,
    offset: np.ndarray | float = 0.0,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """J of eq. 1, ``f(e)`` per output with the Viterbi-aligned e (:func:`exact_error`).

    sigma_min, sigma_max are in the reproduction's space. Returns shape (d,), in [0, 1].
    """
    e = _mean_error(encoded, time_s, values, scale, offset, reference, viterbi=True)
    return ramp(e, sigma_min, sigma_max)


def fixed_time_cost(
    encoded: EncodedVariable,
    time_s: np.ndarray,
    values: np.ndarray,
    *,
    sigma_min: np.ndarray | float,
    sigma_max: np.ndarray | float,
    scale: np.ndarray | float = 1.0,
    offset: np.ndarray | float = 0.0,
    reference: np.ndarray | None = None,
) -> np.ndarray:
    """J of eq. 1 with the identity warp (:func:`fixed_time_error`), shape (d,)."""
    e = _mean_error(encoded, time_s, values, scale, offset, reference, viterbi=False)
    return ramp(e, sigma_min, sigma_max)


# ---------------------------------------------------------------- Table I over conditions

PAPER_TABLE_I = {
    "joint": (0.96, 0.98, 0.88, 0.73),
    "hand": (0.89, 0.93, 0.82),
    "dot": (1.00,) * 6,
    "laterality": (1.00,),
}
"""Table I of the paper: mean weights with the dots present."""

TABLE_I_ROWS = (
    (
        "joint",
        (
            "w1_1 shoulder flexion",
            "w1_2 shoulder abduction",
            "w1_3 humeral rotation",
            "w1_4 elbow flexion",
        ),
    ),
    ("hand", ("w2_1 hand x", "w2_2 hand y", "w2_3 hand z")),
    (
        "dot",
        (
            "w3_11 dot 1 x",
            "w3_12 dot 1 y",
            "w3_13 dot 1 z",
            "w3_21 dot 2 x",
            "w3_22 dot 2 y",
            "w3_23 dot 2 z",
        ),
    ),
    ("laterality", ("w4 laterality",)),
)


def _flat_weights(weights: Mapping[str, Any], kind: str) -> list[float]:
    value = weights[kind]
    return [float(v) for v in np.ravel(value)]


def mean_weights(conditions: Sequence[Any], dots: bool) -> dict[str, list[float]]:
    """Mean of each weight over the conditions with (or without) dots (Table I).

    ``conditions`` are a run's (``io.results.ConditionResult``: ``dots``, ``weights``);
    returns kind -> the mean weights, in :data:`TABLE_I_ROWS` order (empty
    when no condition matches).
    """
    chosen = [c for c in conditions if c.dots == dots]
    if not chosen:
        return {}
    return {
        kind: list(np.mean([_flat_weights(c.weights, kind) for c in chosen], axis=0))
        for kind, _ in TABLE_I_ROWS
    }
