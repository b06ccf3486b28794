"""Candidates: the mirror map, the similarity rescaling, and the candidates' labels."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.candidates import (
    make_candidates,
    mirror,
    mirror_arm,
    similarity_between,
    target_location,
)


def reach_path(start: np.ndarray, end: np.ndarray, n: int = 60) -> np.ndarray:
    """A minimum-jerk reach that arcs 5 cm above the straight line."""
    s = np.linspace(0.0, 1.0, n)
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    path = start + blend[:, None] * (end - start)
    path[:, 2] += 0.05 * np.sin(np.pi * s)
    return path


def test_mirror_is_an_involution_through_x_zero() -> None:
    rng = np.random.default_rng(1)
    points = rng.normal(size=(20, 3))
    np.testing.assert_array_equal(mirror(mirror(points)), points)
    np.testing.assert_array_equal(mirror(points)[:, 1:], points[:, 1:])
    np.testing.assert_array_equal(mirror(points)[:, 0], -points[:, 0])


def test_mirror_correspondence_swaps_arms() -> None:
    assert mirror_arm("right") == "left" and mirror_arm("left") == "right"


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_similarity_maps_both_end_points_and_scales_every_distance(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b, c, d = rng.normal(size=(4, 3))
    smap = similarity_between(a, b, c, d)
    np.testing.assert_allclose(smap.apply(a), c, atol=1e-12)
    np.testing.assert_allclose(smap.apply(b), d, atol=1e-12)
    points = rng.normal(size=(10, 3))
    mapped = smap.apply(points)
    ratio = np.linalg.norm(mapped[1:] - mapped[:-1], axis=1) / np.linalg.norm(
        points[1:] - points[:-1], axis=1
    )
    np.testing.assert_allclose(ratio, smap.scale, rtol=1e-10)
    np.testing.assert_allclose(smap.invert(mapped), points, atol=1e-12)
    np.testing.assert_allclose(smap.rotation @ smap.rotation.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(smap.rotation) == pytest.approx(1.0)


def test_similarity_of_opposite_directions_is_a_proper_rotation() -> None:
    smap = similarity_between(
        np.zeros(3), np.array([1.0, 0, 0]), np.zeros(3), np.array([-2.0, 0, 0])
    )
    np.testing.assert_allclose(smap.apply([1.0, 0, 0]), [-2.0, 0, 0], atol=1e-12)
    assert np.linalg.det(smap.rotation) == pytest.approx(1.0)


def test_target_is_the_dot_nearest_the_demonstrated_end() -> None:
    dots = np.array([[0.0, 0.09, 0.0], [0.0, -0.09, 0.0]])
    target, index = target_location(np.array([0.01, -0.08, 0.02]), dots)
    assert index == 1
    np.testing.assert_array_equal(target, dots[1])
    target, index = target_location(np.array([0.01, -0.08, 0.02]), None)
    assert index is None
    np.testing.assert_allclose(target, [0.01, -0.08, 0.0])


def test_candidates_of_a_right_arm_contralateral_demonstration() -> None:
    # The demonstrator (x > 0, facing -x) reaches with its right arm (+y) to the dot at -y.
    demo = reach_path(np.array([0.25, 0.2, 0.05]), np.array([0.0, -0.09, 0.0]))
    rest = {"left": np.array([0.04, 0.12, 0.05]), "right": np.array([0.04, -0.12, 0.05])}
    target = np.array([0.0, -0.09, 0.0])
    mirror_c, other = make_candidates(demo, "right", rest, target)
    assert (mirror_c.arm, mirror_c.gesture, mirror_c.is_mirror) == ("left", "contralateral", True)
    assert (other.arm, other.gesture, other.is_mirror) == ("right", "ipsilateral", False)
    for cand in (mirror_c, other):
        np.testing.assert_allclose(cand.hand_path[0], rest[cand.arm], atol=1e-12)
        np.testing.assert_allclose(cand.hand_path[-1], target, atol=1e-12)
    # The robot is ~3x smaller: the rescaled path is shorter than the demonstrated one.
    assert mirror_c.path_map.scale < 0.8
    # The arc above the table survives the map (the path is not flattened into the table).
    assert mirror_c.hand_path[len(demo) // 2, 2] > 0.0
