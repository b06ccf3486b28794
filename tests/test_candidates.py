"""Candidates: the mirror map, the similarity rescaling, and the candidates' labels."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.reproduction.candidates import (
    make_candidates,
    mirror,
    mirror_arm,
    reach_map_between,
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
def test_reach_map_takes_both_end_points_and_scales_every_length_alike(seed: int) -> None:
    rng = np.random.default_rng(seed)
    a, b, c, d = rng.normal(size=(4, 3))
    rmap = reach_map_between(a, b, c, d)
    np.testing.assert_allclose(rmap.apply(a), c, atol=1e-12)
    np.testing.assert_allclose(rmap.apply(b), d, atol=1e-12)
    points = rng.normal(size=(10, 3))
    mapped = rmap.apply(points)
    ratio = np.linalg.norm(np.diff(mapped[:, :2], axis=0), axis=1) / np.linalg.norm(
        np.diff(points[:, :2], axis=0), axis=1
    )
    np.testing.assert_allclose(ratio, rmap.scale, rtol=1e-10)
    np.testing.assert_allclose(rmap.invert(mapped), points, atol=1e-12)
    np.testing.assert_allclose(rmap.rotation @ rmap.rotation.T, np.eye(2), atol=1e-12)
    # the chord maps onto the chord, and a height above it scales like a horizontal length
    lam = rng.uniform(size=5)[:, None]
    above = rng.uniform(0.0, 0.1, size=(5, 1)) * np.array([[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(rmap.apply(a + lam * (b - a)), c + lam * (d - c), atol=1e-12)
    np.testing.assert_allclose(
        rmap.apply(a + lam * (b - a) + above) - (c + lam * (d - c)), rmap.scale * above, atol=1e-12
    )


def test_a_hand_that_starts_close_to_the_table_does_not_stretch_the_robots_arc() -> None:
    """A demonstrator's hand 1 cm above the table, reaching 30 cm with a 5 cm arc; the
    robot's rest hand 4.6 cm above it, 10 cm from the target. A map of heights by the ratio
    of the start heights would scale the arc 4.6x (23 cm); every length scales by 1/3."""
    demo = reach_path(np.array([0.3, 0.0, 0.01]), np.array([0.0, 0.0, 0.0]))
    rmap = reach_map_between(demo[0], demo[-1], np.array([-0.1, 0.0, 0.046]), np.zeros(3))
    robot = rmap.apply(demo)
    assert rmap.scale == pytest.approx(1 / 3)
    lam = rmap.progress(demo[:, :2])[:, None]
    demo_arc = demo[:, 2] - (demo[0] + lam * (demo[-1] - demo[0]))[:, 2]
    robot_arc = robot[:, 2] - (robot[0] + lam * (robot[-1] - robot[0]))[:, 2]
    np.testing.assert_allclose(robot_arc, demo_arc / 3, atol=1e-12)
    assert robot_arc.max() == pytest.approx(0.05 / 3, rel=0.02)
    assert robot[:, 2].min() >= -1e-12  # and it stays above the table


def test_reach_map_of_a_purely_vertical_motion_keeps_scale_one() -> None:
    rmap = reach_map_between(np.zeros(3), np.array([0, 0, 1.0]), np.ones(3), np.array([1, 1, 3.0]))
    np.testing.assert_allclose(rmap.apply(np.zeros(3)), np.ones(3), atol=1e-12)
    np.testing.assert_allclose(rmap.invert(rmap.apply([0, 0, 1.0])), [0, 0, 1.0], atol=1e-12)
    assert rmap.scale == 1.0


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
    # The whole path stays above the table top (the demonstration's does).
    assert mirror_c.hand_path[:, 2].min() >= -1e-12 and other.hand_path[:, 2].min() >= -1e-12
    # The arc above the table survives the map (the path is not flattened into the table).
    assert mirror_c.hand_path[len(demo) // 2, 2] > 0.0
