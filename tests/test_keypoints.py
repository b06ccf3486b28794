"""Keypoints: start, end and the robust local extrema of a trajectory."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.encoding.keypoints import find_keypoints
from drake_imit.util.errors import InputError

NOISE_RAD = np.deg2rad(1.5)


def min_jerk(tau: np.ndarray) -> np.ndarray:
    tau = np.clip(tau, 0.0, 1.0)
    return 10 * tau**3 - 15 * tau**4 + 6 * tau**5


def out_and_back(fs: float = 100.0, duration: float = 2.0, peak: float = 1.0):
    """Reach out to ``peak`` (rad) at duration/2 and come back: one real extremum."""
    t = np.arange(0.0, duration, 1.0 / fs)
    half = duration / 2
    x = peak * (min_jerk(t / half) - min_jerk((t - half) / half))
    return t, x


@pytest.mark.parametrize("seed", range(8))
def test_noisy_reach_gives_a_handful_of_keypoints_including_the_peak(seed: int) -> None:
    rng = np.random.default_rng(seed)
    t, x = out_and_back()
    kp = find_keypoints(t, x + NOISE_RAD * rng.standard_normal(t.shape), noise_std=NOISE_RAD)
    assert 3 <= kp.count <= 6, f"seed {seed}: {kp.count} keypoints"
    assert np.min(np.abs(kp.time_s - 1.0)) < 0.1  # the real extremum survives


def test_clean_reach_keeps_its_one_extremum() -> None:
    t, x = out_and_back()
    kp = find_keypoints(t, x, noise_std=NOISE_RAD)
    assert kp.count == 3
    assert kp.time_s[1] == pytest.approx(1.0, abs=0.02)
    assert kp.values[1, 0] == pytest.approx(1.0, abs=0.01)


def test_flat_noisy_trajectory_gives_start_and_end_only() -> None:
    rng = np.random.default_rng(3)
    t = np.arange(0.0, 2.0, 0.01)
    x = 0.3 + NOISE_RAD * rng.standard_normal(t.shape)
    kp = find_keypoints(t, x, noise_std=NOISE_RAD)
    assert kp.count == 2
    np.testing.assert_allclose(kp.time_s, [t[0], t[-1]])


def test_monotone_reach_gives_start_and_end_only() -> None:
    t = np.arange(0.0, 1.5, 0.01)
    kp = find_keypoints(t, 0.8 * min_jerk(t / 1.5), noise_std=NOISE_RAD)
    assert kp.count == 2


def test_lags_are_time_differences_and_the_first_is_zero() -> None:
    t, x = out_and_back()
    kp = find_keypoints(t + 5.0, x, noise_std=NOISE_RAD)
    assert kp.lag_s[0] == 0.0
    np.testing.assert_allclose(np.cumsum(kp.lag_s) + kp.time_s[0], kp.time_s)
    seq = kp.as_sequence()
    assert seq.shape == (kp.count, 2)


def test_noisy_hand_path_at_15_hz_keeps_few_keypoints() -> None:
    """3-D path: x monotone, z lifts and lands (one extremum), y still."""
    rng = np.random.default_rng(11)
    t = np.arange(0.0, 2.0, 1.0 / 15.0)
    s = min_jerk(t / 2.0)
    path = np.column_stack([0.4 * s, np.zeros_like(s), 0.15 * np.sin(np.pi * s)])
    noisy = path + 0.010 * rng.standard_normal(path.shape)
    kp = find_keypoints(t, noisy, noise_std=0.010)
    assert 2 <= kp.count <= 5
    clean = find_keypoints(t, path, noise_std=0.010)
    assert clean.count == 3  # start, the top of the lift, end
    assert clean.values.shape == (3, 3)


def test_bad_input_is_rejected_with_input_error() -> None:
    t = np.array([0.0, 0.1, 0.1, 0.2])
    with pytest.raises(InputError):
        find_keypoints(t, np.zeros(4), noise_std=0.01)
    with pytest.raises(InputError):
        find_keypoints(np.arange(4.0), np.zeros(4), noise_std=0.0)
    with pytest.raises(InputError):
        find_keypoints(np.arange(4.0), np.zeros(3), noise_std=0.01)


@pytest.mark.parametrize("seed", range(40))
def test_prominent_peaks_are_scipys_find_peaks(seed: int) -> None:
    """The compiled steps called directly give find_peaks' peaks and prominences exactly,
    on smooth, noisy, plateaued and constant signals."""
    from scipy.signal import find_peaks

    from drake_imit.encoding.keypoints import prominent_peaks

    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 300))
    t = np.linspace(0.0, 1.0, n)
    kind = seed % 4
    x = np.sin(2 * np.pi * rng.uniform(0.5, 6.0) * t) + rng.normal(0.0, 0.05 * (kind > 0), n)
    if kind == 2:
        x = np.round(x, 1)  # plateaus
    if kind == 3:
        x[: n // 2] = 0.0
    for signal in (x, -x):
        signal = np.ascontiguousarray(signal)
        prominence = float(rng.uniform(0.0, 0.5))
        expected, properties = find_peaks(signal, prominence=prominence)
        peaks, prominences = prominent_peaks(signal, prominence)
        np.testing.assert_array_equal(peaks, expected)
        np.testing.assert_array_equal(prominences, properties["prominences"])
