"""The fast PCHIP against scipy's PchipInterpolator (an independent implementation)."""

import numpy as np
import pytest
from scipy.interpolate import PchipInterpolator

from drake_imit.util.pchip import densify


def _scipy(t, X, s):
    return PchipInterpolator(t, X, axis=0)(np.clip(s, t[0], t[-1]))


@pytest.mark.parametrize("seed", range(5))
def test_matches_scipy_on_random_knots(seed):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.05, 0.3, size=12))
    X = rng.normal(size=(12, 4))
    X[3:6, 1] = 0.7  # a flat stretch: zero slopes
    X[:, 2] = np.cumsum(rng.uniform(0.0, 1.0, size=12))  # monotone: no overshoot
    s = np.linspace(t[0] - 0.2, t[-1] + 0.2, 301)  # beyond both ends: held
    np.testing.assert_allclose(densify(t, X, s), _scipy(t, X, s), rtol=0, atol=1e-12)


def test_edge_slopes_are_shape_preserving_like_scipy():
    t = np.array([0.0, 1.0, 1.1, 3.0])
    # edge cases of the three-point end slope: its sign flips, and it exceeds 3 m0
    for column in ([0.0, 1.0, 0.0, 1.0], [0.0, 0.1, 5.0, 4.0], [1.0, 0.0, 0.2, 0.1]):
        X = np.array(column)[:, None]
        s = np.linspace(0.0, 3.0, 97)
        np.testing.assert_allclose(densify(t, X, s), _scipy(t, X, s), rtol=0, atol=1e-12)


def test_two_knots_are_a_straight_line():
    t, X = np.array([0.0, 2.0]), np.array([[1.0, -1.0], [3.0, 1.0]])
    s = np.array([0.0, 0.5, 2.0])
    np.testing.assert_allclose(densify(t, X, s), [[1.0, -1.0], [1.5, -0.5], [3.0, 1.0]])
