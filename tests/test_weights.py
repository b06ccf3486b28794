"""Ramp, weights (eq. 3), laterality, end-point model and the exact cost of eq. 1."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.encoding.hmm import encode_variable
from drake_imit.encoding.weights import (
    end_point_cost,
    end_point_model,
    end_point_weight,
    exact_cost,
    exact_error,
    fixed_time_cost,
    fixed_time_error,
    laterality_cost,
    laterality_weight,
    ramp,
    sigma_max_from_random_motion,
    weight_from_spread,
)
from drake_imit.util.errors import InputError

NOISE_RAD = np.deg2rad(1.5)
SIGMA_MAX_RAD = 0.3


def min_jerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def demo(points, rng: np.random.Generator):
    pts = np.asarray(points) * (1.0 + 0.05 * rng.standard_normal())
    durations = 0.8 * (1.0 + 0.1 * rng.standard_normal(len(points) - 1))
    t_k = np.concatenate([[0.0], np.cumsum(durations)])
    t = np.arange(0.0, t_k[-1] + 1e-9, 0.01)
    x = np.full(t.shape, pts[0])
    for i, d in enumerate(durations):
        x = x + (pts[i + 1] - pts[i]) * min_jerk((t - t_k[i]) / d)
    return t, (x + NOISE_RAD * rng.standard_normal(t.shape))[:, None]


@pytest.fixture(scope="module", params=[[0.0, 1.0, 0.0], [0.0, 0.8, 0.3, 0.8, 0.0]])
def encoded(request):
    rng = np.random.default_rng(17)
    demos = [demo(request.param, rng) for _ in range(5)]
    return encode_variable(demos, kind="joint", noise_std=NOISE_RAD, random_state=0)


def test_ramp_is_zero_below_one_above_and_linear_between() -> None:
    x = np.array([-1.0, 0.1, 0.2, 0.35, 0.5, 0.9])
    np.testing.assert_allclose(ramp(x, 0.2, 0.5), [0.0, 0.0, 0.0, 0.5, 1.0, 1.0])
    np.testing.assert_allclose(ramp([[0.3, 0.3]], [0.2, 0.0], [0.4, 1.0]), [[0.5, 0.3]])
    with pytest.raises(InputError):
        ramp(x, 0.5, 0.5)


def test_weight_from_spread_falls_from_one_to_zero() -> None:
    rng = np.random.default_rng(0)
    sigma = rng.uniform(0.0, 0.6, size=(50, 4))
    w = weight_from_spread(sigma, 0.05, 0.4)
    assert w.shape == (4,) and np.all((w >= 0.0) & (w <= 1.0))
    np.testing.assert_allclose(w, 1.0 - np.clip((sigma.mean(0) - 0.05) / 0.35, 0, 1))
    assert weight_from_spread(np.full((5, 1), 0.01), 0.05, 0.4)[0] == 1.0
    assert weight_from_spread(np.full((5, 1), 0.5), 0.05, 0.4)[0] == 0.0


def test_laterality_weight_and_cost() -> None:
    assert laterality_weight(0.0) == 1.0 and laterality_weight(1.0) == 1.0
    assert laterality_weight(0.5) == 0.0
    assert laterality_weight(0.8) == pytest.approx(0.6)
    assert laterality_cost(1.0, 0.0) == 1.0 and laterality_cost(0.3, 0.3) == 0.0
    with pytest.raises(InputError):
        laterality_weight(1.5)


def test_end_point_model_matches_numpy_and_missing_dot_weighs_zero() -> None:
    rng = np.random.default_rng(1)
    diffs = rng.normal([0.01, -0.02, 0.0], 0.004, size=(5, 3))
    mean, std = end_point_model(diffs)
    np.testing.assert_allclose(mean, diffs.mean(axis=0))
    np.testing.assert_allclose(std, diffs.std(axis=0))
    w = end_point_weight(std, 0.01, 0.05)
    np.testing.assert_array_equal(w, 1.0)  # stds below sigma_min
    missing = diffs.copy()
    missing[:, 2] = np.nan
    mean_m, std_m = end_point_model(missing)
    w_m = end_point_weight(std_m, 0.01, 0.05)
    assert w_m[2] == 0.0 and np.all(w_m[:2] == 1.0)
    cost = end_point_cost(mean_m, mean + np.array([0.03, 0.0, 1.0]), 0.01, 0.05)
    np.testing.assert_allclose(cost, [0.5, 0.0, 0.0])


def test_sigma_max_is_the_largest_per_variable_std() -> None:
    rng = np.random.default_rng(2)
    x = rng.normal(0.0, [0.1, 0.3, 0.2], size=(6000, 3))
    expected = max(np.sqrt(np.mean((x[:, j] - x[:, j].mean()) ** 2)) for j in range(3))
    assert sigma_max_from_random_motion(x) == pytest.approx(expected)


def test_generalised_trajectory_costs_nothing(encoded) -> None:
    t = encoded.time_base_s
    e = exact_error(encoded, t, encoded.values)
    assert e[0] < 0.25 * NOISE_RAD  # only the smoothing's keypoint jitter remains
    assert exact_cost(encoded, t, encoded.values, sigma_min=NOISE_RAD, sigma_max=0.3)[0] == 0.0
    assert fixed_time_error(encoded, t, encoded.values)[0] == 0.0


def test_cost_rises_monotonically_with_a_shift_and_saturates(encoded) -> None:
    t = encoded.time_base_s
    shifts = np.linspace(0.0, 1.5 * SIGMA_MAX_RAD, 16)
    costs = [
        exact_cost(encoded, t, encoded.values + c, sigma_min=NOISE_RAD, sigma_max=SIGMA_MAX_RAD)[0]
        for c in shifts
    ]
    assert np.all(np.diff(costs) >= 0.0), costs
    assert costs[0] == 0.0 and costs[-1] == 1.0
    assert 0.0 < costs[len(costs) // 2] < 1.0


def test_viterbi_alignment_forgives_a_slower_reproduction(encoded) -> None:
    t = encoded.time_base_s
    slow_t = np.linspace(0.0, 1.3 * t[-1], t.size)  # same shape, 30 % slower
    exact = exact_error(encoded, slow_t, encoded.values)[0]
    fixed = fixed_time_error(encoded, slow_t, encoded.values)[0]
    assert exact < 0.25 * fixed


def test_affine_reference_for_a_mirrored_rescaled_space(encoded) -> None:
    t = encoded.time_base_s
    scale, offset = -0.5, 0.2
    repro = scale * encoded.values + offset
    kwargs = dict(sigma_min=0.5 * NOISE_RAD, sigma_max=0.5 * SIGMA_MAX_RAD, scale=scale)
    assert exact_cost(encoded, t, repro, offset=offset, **kwargs)[0] == 0.0
    assert exact_cost(encoded, t, encoded.values, offset=offset, **kwargs)[0] > 0.5
    # A dense reference given directly gives the same answer as the affine default.
    ref = scale * encoded.values + offset
    shifted = repro + 0.05
    a = fixed_time_cost(encoded, t, shifted, offset=offset, **kwargs)
    b = fixed_time_cost(encoded, t, shifted, offset=offset, reference=ref, **kwargs)
    np.testing.assert_allclose(a, b)
    with pytest.raises(InputError):
        exact_cost(encoded, t, repro, reference=ref[:-1], **kwargs)
