"""The compiled path of eq. 1's alignment (``encoding/fast_alignment.pyx``) against its plain
reference: the same keypoints, anchors and warps, to the bit."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.encoding import weights
from drake_imit.encoding.keypoints import PROMINENCE_FACTOR, keypoint_indices


def test_the_compiled_alignment_is_built() -> None:
    """An install compiles it; without it every alignment takes the plain path (4x slower)."""
    assert weights.fast_alignment is not None


def _signal(rng: np.random.Generator, kind: int, n: int, d: int) -> np.ndarray:
    t = np.linspace(0.0, 2.0, n)
    x = np.column_stack(
        [np.sin(2 * np.pi * rng.uniform(0.2, 4.0) * t + rng.uniform(0, 6)) for _ in range(d)]
    )
    if kind == 1:
        x += rng.normal(0.0, 0.05, x.shape)  # noisy: many small extrema
    if kind == 2:
        x = np.round(x + rng.normal(0.0, 0.05, x.shape), 1)  # plateaus, equal prominences
    if kind == 3:
        x[: n // 2] = 0.3  # a constant part
    if kind == 4:
        x = np.cumsum(np.abs(x), axis=0)  # monotone
    return x


@pytest.mark.parametrize("seed", range(60))
def test_compiled_keypoints_are_the_reference_keypoints(seed: int) -> None:
    """Smooth, noisy, plateaued, half-constant and monotone signals of 1-3 components."""
    rng = np.random.default_rng(seed)
    n, d = int(rng.integers(2, 200)), int(rng.integers(1, 4))
    t = np.sort(rng.uniform(0.0, 2.0, n)) + np.arange(n) * 1e-3  # strictly increasing
    xs = np.ascontiguousarray(_signal(rng, seed % 5, n, d))
    noise = float(rng.uniform(0.005, 0.1))
    separation = float(rng.uniform(0.0, 0.4))
    expected = keypoint_indices(t, xs, noise_std=noise, min_separation_s=separation)
    got = weights.fast_alignment.keypoint_indices(
        t, xs, noise, PROMINENCE_FACTOR * noise, separation
    )
    np.testing.assert_array_equal(got, expected)


def _recorded_alignments(program, warm) -> list[tuple]:
    """The arguments of every alignment (``viterbi_time_warps``) of Gauss-Newton solves of
    the program on the exact objective: from the warm start, from a start that stops
    half-way and from five perturbed ones."""
    from drake_imit.reproduction import condition_model
    from drake_imit.reproduction.gauss_newton import gauss_newton

    recorded = []
    plain = condition_model.viterbi_time_warps

    def record(variables, time_s, values):
        recorded.append((variables, np.array(time_s), [np.array(v) for v in values]))
        return plain(variables, time_s, values)

    half_way = warm.copy()
    half_way[len(warm) // 2 :] = warm[len(warm) // 2]  # stops at the middle knot's posture
    rng = np.random.default_rng(0)
    perturbed = [warm + rng.normal(0.0, 0.1, warm.shape) for _ in range(5)]
    for start in perturbed:
        start[0] = warm[0]
    condition_model.viterbi_time_warps = record
    try:
        for start in (warm, half_way, *perturbed):
            gauss_newton(program, start, tolerance=1e-6, max_time_s=60.0, objective="exact")
    finally:
        condition_model.viterbi_time_warps = plain
    return recorded


def test_compiled_warps_are_the_reference_warps_on_recorded_alignments(
    scenario_reach, monkeypatch
) -> None:
    """Every alignment of two real solves (the default scenario's mirror reach, 5 variables
    each, some thirty or more): the compiled and the plain path give the same warps, bit for
    bit, and the compiled path ran."""
    recorded = _recorded_alignments(*scenario_reach)
    assert len(recorded) >= 40
    compiled = [weights.viterbi_time_warps(*call) for call in recorded]
    monkeypatch.setattr(weights, "fast_alignment", None)
    for call, warps in zip(recorded, compiled, strict=True):
        for got, expected in zip(warps, weights.viterbi_time_warps(*call), strict=True):
            np.testing.assert_array_equal(got, expected)


def _encoded(kind: str, d: int, seed: int = 0):
    """One variable encoded over five noisy demonstrations of a reach with a bump."""
    from drake_imit.encoding.hmm import encode_variable

    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 2.0, 97)
    shape = np.column_stack([np.sin(np.pi * t / 2 + j) + 0.3 * np.sin(3 * t) for j in range(d)])
    noise = 0.01
    demos = [(t, shape + 0.05 * i + rng.normal(0.0, noise, shape.shape)) for i in range(5)]
    return t, shape, encode_variable(demos, kind=kind, noise_std=noise, random_state=seed)


@pytest.mark.parametrize(("kind", "d"), [("joint", 1), ("position", 3)])
def test_compiled_anchors_are_the_reference_anchors_on_half_way_reaches(kind, d) -> None:
    """The anchors (the states decoded under the final-state constraint) of reaches that
    stop at 20-100 % of the way: the short ones cannot reach the end state and end in the
    latest state they reach."""
    t, shape, encoded = _encoded(kind, d)
    rng = np.random.default_rng(1)
    for fraction in np.linspace(0.2, 1.0, 9):
        xs = shape.copy()
        cut = int(fraction * (len(t) - 1)) + 1
        xs[cut:] = xs[cut - 1]
        xs = np.ascontiguousarray(xs + rng.normal(0.0, 0.002, xs.shape))
        kept = keypoint_indices(t, xs, noise_std=encoded.noise_std)
        got = weights.compiled_anchors(encoded, t, xs, kept)
        expected = weights.decode_anchors(encoded, t, xs, kept)
        for a, b in zip(got, expected, strict=True):
            np.testing.assert_array_equal(a, b)


def test_the_plain_path_still_names_a_mismatched_model() -> None:
    """Samples wider than the model: the plain path's one-line error, not compiled code
    reading past the model's arrays."""
    from drake_imit.util.errors import InputError

    t, shape, encoded = _encoded("joint", 1)
    with pytest.raises(InputError, match="seq"):
        weights.viterbi_time_warp(encoded, t, np.column_stack([shape, shape]))


def test_a_variable_wider_than_the_compiled_path_takes_the_plain_one(monkeypatch) -> None:
    """Past ``COMPILED_WIDTH`` numpy sums the emission's terms in another order than the
    compiled loop: such a variable is aligned by the plain path, whatever is built."""
    t, shape, encoded = _encoded("position", weights.COMPILED_WIDTH, seed=2)
    xs = np.ascontiguousarray(shape)
    expected = weights.viterbi_time_warp(encoded, t, xs)
    monkeypatch.setattr(weights, "compiled_anchors", None)  # any use of it would fail
    np.testing.assert_array_equal(weights.viterbi_time_warp(encoded, t, xs), expected)
