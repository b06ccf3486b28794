"""The best reach sees the geometry the reproduction program sees: the table rows.

Without them the best reach of a dot on the table laid the HOAP-2's fingertip sphere
1.6 mm deeper into the table than the program allows, and Baxter's gripper body 11-13 mm
into it: a posture no reproduction may end in, against which the gesture check measured
the reaches that end as close as the arm can.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from drake_imit.experiment import BestReach, robot_setup
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.best_reach import TABLE_TOLERANCE_M
from drake_imit.robot.clearance import table_clearance, table_rows, torso_clearance

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def _own_dots(scenario) -> list[tuple[str, np.ndarray]]:
    """(arm, the dot on its own side) for both arms (y > 0 is the left)."""
    dots = [np.asarray(dot.position_m, dtype=float) for dot in scenario.dots]
    sides = (("left", 1.0), ("right", -1.0))
    return [(arm, max(dots, key=lambda p: sign * p[1])) for arm, sign in sides]


@pytest.mark.parametrize(("name", "sunk_m"), [("bekkering", 0.001), ("baxter", 0.008)])
def test_the_best_reach_of_an_own_dot_keeps_the_arm_above_the_table(name, sunk_m) -> None:
    scenario = load_scenario(PROBLEMS / f"{name}.toml")
    setup = robot_setup(scenario.robot)
    kin, rest = setup.kinematics, setup.rest_posture
    best_reach = BestReach(kin, rest)
    for arm, dot in _own_dots(scenario):
        table = table_clearance(kin, arm)
        clear = torso_clearance(kin, arm, rest)
        q_free, d_free = kin.closest_reach(arm, dot, keep_clear=clear)
        assert np.min(table.margins(kin, arm, q_free[None])) < -sunk_m  # into the table
        q, distance = best_reach.posture(arm, dot)
        margins, jacobian = table_rows(kin, arm)(q)
        assert np.min(margins) >= -TABLE_TOLERANCE_M
        assert clear(q)[0] <= 1.0 + 1e-6
        assert distance >= d_free - 1e-9  # a constraint never brings the hand closer
        assert distance < 0.012  # the dot stays within reach
        # the rows' Jacobian is that of their margins (finite differences)
        step = 1e-6
        numeric = np.stack(
            [
                (table_rows(kin, arm)(q + step * e)[0] - table_rows(kin, arm)(q - step * e)[0])
                / (2 * step)
                for e in np.eye(4)
            ],
            axis=1,
        )
        np.testing.assert_allclose(jacobian, numeric, atol=1e-6)


def test_the_best_reach_of_a_far_dot_is_unchanged_where_the_table_does_not_bind() -> None:
    """The HOAP-2's crossing arm: its best posture is far above the table, so the best
    reach is the one without the table rows (to SNOPT's tolerance: a start whose answer
    dips into the table goes on with the rows it broke)."""
    scenario = load_scenario(PROBLEMS / "bekkering.toml")
    setup = robot_setup(scenario.robot)
    kin, rest = setup.kinematics, setup.rest_posture
    for arm, own in _own_dots(scenario):
        far = next(np.asarray(d.position_m) for d in scenario.dots if d.position_m[1] != own[1])
        clear = torso_clearance(kin, arm, rest)
        _, d_free = kin.closest_reach(arm, far, keep_clear=clear)
        q, distance = BestReach(kin, rest).posture(arm, far)
        assert abs(distance - d_free) < 1e-6
        assert np.min(table_clearance(kin, arm).margins(kin, arm, q[None])) > 0.01
        assert 0.04 < distance < 0.07  # the HOAP-2 cannot adduct past -1 deg


@pytest.mark.parametrize("name", ["bekkering", "baxter"])
def test_the_constrained_program_is_drakes_evaluators_and_matches_the_python_ones(name) -> None:
    """The constrained best-reach program on the plant positions (``ReachProgram``) holds
    only Drake's own evaluators (SNOPT calls no Python), and at random postures its cost,
    minimum-distance and table rows equal the anatomical-angle functions the checks use."""
    from pydrake.solvers import BoundingBoxConstraint

    from drake_imit.robot.best_reach import ReachProgram

    scenario = load_scenario(PROBLEMS / f"{name}.toml")
    setup = robot_setup(scenario.robot)
    kin, rest = setup.kinematics, setup.rest_posture
    rng = np.random.default_rng(1)
    for arm in ("left", "right"):
        clear, above = torso_clearance(kin, arm, rest), table_rows(kin, arm)
        target = np.asarray(scenario.dots[0].position_m, dtype=float)
        reach = ReachProgram(kin, arm, target, clear)
        rows = np.zeros(above.table.size, dtype=bool)
        rows[rng.choice(above.table.size, size=min(6, above.table.size), replace=False)] = True
        prog, _ = reach.program(clear, above, rows)
        kinds = {type(b.evaluator()).__name__ for b in prog.GetAllConstraints()}
        kinds |= {type(b.evaluator()).__name__ for b in prog.GetAllCosts()}
        assert kinds == {
            "BoundingBoxConstraint",
            "PositionConstraint",
            "MinimumDistanceLowerBoundConstraint",
            "PositionCost",
        }
        box = prog.bounding_box_constraints()[0].evaluator()
        assert isinstance(box, BoundingBoxConstraint)
        bindings = [b.evaluator() for b in prog.generic_constraints()]
        distance = [e for e in bindings if type(e).__name__.startswith("MinimumDistance")]
        positions = [e for e in bindings if type(e).__name__ == "PositionConstraint"]
        assert len(distance) == 1 and len(positions) == np.count_nonzero(rows)
        # the box: the arm's driven joints between the plant's own limits, everything else
        # held (the idle arm at rest, the held joints at their angles)
        index = kin.position_indices(arm)
        driven = index[list(kin.layout(arm).driven)]
        x_lower, x_upper = box.lower_bound(), box.upper_bound()
        plant_lower = kin.plant.GetPositionLowerLimits()
        plant_upper = kin.plant.GetPositionUpperLimits()
        np.testing.assert_allclose(x_lower[driven], plant_lower[driven], atol=1e-12)
        np.testing.assert_allclose(x_upper[driven], plant_upper[driven], atol=1e-12)
        held = np.setdiff1d(np.arange(len(x_lower)), driven)
        np.testing.assert_array_equal(x_lower[held], x_upper[held])
        idle = kin.to_plant_positions(rest, rest)
        other = np.setdiff1d(np.arange(len(x_lower)), index)
        np.testing.assert_allclose(x_lower[other], idle[other], atol=1e-12)
        lower, upper = kin.joint_limits(arm)
        scale = 1.0 / kin.reach(arm) ** 2
        for _ in range(5):
            q = rng.uniform(lower, upper)
            x0 = reach.held.copy()
            x0[reach.index] = kin.layout(arm).to_urdf(q)
            assert np.all(box.lower_bound() <= x0) and np.all(x0 <= box.upper_bound())
            d = kin.hand_position(arm, q) - target
            cost = prog.GetAllCosts()[0].evaluator().Eval(x0)[0]
            assert cost == pytest.approx(scale * float(d @ d), rel=1e-12, abs=1e-15)
            assert distance[0].Eval(x0)[0] == pytest.approx(clear(q)[0], abs=1e-12)
            heights = [e.Eval(x0)[2] for e in positions]  # in the order of the rows
            margins = above(q)[0][rows] + above.table.lower[rows]
            np.testing.assert_allclose(heights, margins, atol=1e-12)
