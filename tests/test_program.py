"""The reproduction program's structure, its surrogate and its cost gradients."""

from __future__ import annotations

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, InitializeAutoDiff

from drake_imit.baseline import ArmLimits
from drake_imit.bench import synthetic_case
from drake_imit.errors import InputError
from drake_imit.program import (
    build_program,
    constraint_violations,
    hand_at_knots,
    surrogate_value,
)
from drake_imit.robot_model import anatomical_to_urdf

KNOTS = 12


@pytest.fixture(scope="module")
def case():
    return synthetic_case()


@pytest.fixture(scope="module")
def program(case):
    return case.program(case.candidates[0], KNOTS)


def _reach_knots(program, case) -> np.ndarray:
    """A plausible knot trajectory: the joint reference, clipped to the bounds."""
    return np.clip(program.terms.joint_target, program.lower, program.upper)


def test_variables_are_both_arms_at_every_knot_in_knot_major_order(program):
    assert program.q.shape == (KNOTS, 8)
    order = [v.get_id() for v in program.prog.decision_variables()]
    assert order == [v.get_id() for v in program.q.ravel()]


def test_term_and_constraint_counts(program):
    counts = {name: len(b) for name, b in program.bindings.items()}
    assert counts == {
        "joint": KNOTS,
        "hand": KNOTS,
        "dot": 2,
        "smooth": KNOTS - 1,
        "limits": KNOTS,
        "velocity": KNOTS - 1,
        "table": (KNOTS - 1) * program.table.size,
        "collision": KNOTS - 1,
    }
    n_costs = sum(counts[k] for k in ("joint", "hand", "dot", "smooth"))
    assert len(program.prog.GetAllCosts()) == n_costs


def test_each_cost_is_bound_to_its_own_knot_only(program):
    n_table = program.table.size
    for name in ("joint", "hand", "table", "collision", "limits"):
        offset = 1 if name in ("table", "collision") else 0
        for i, binding in enumerate(program.bindings[name]):
            k = offset + (i // n_table if name == "table" else i)
            ids = {v.get_id() for v in binding.variables()}
            assert ids <= {v.get_id() for v in program.q[k]}, (name, k)
    for k, binding in enumerate(program.bindings["smooth"], start=1):
        ids = {v.get_id() for v in binding.variables()}
        assert ids <= {v.get_id() for v in program.q[k - 1 : k + 1].ravel()}
    for binding in program.bindings["dot"]:
        assert {v.get_id() for v in binding.variables()} <= {v.get_id() for v in program.q[-1]}


def test_idle_arm_and_start_are_fixed_at_rest(program):
    rest_idle = anatomical_to_urdf("right", program.rest_posture)
    for k, binding in enumerate(program.bindings["limits"]):
        lb, ub = binding.evaluator().lower_bound(), binding.evaluator().upper_bound()
        np.testing.assert_array_equal(lb[program.idle_index], ub[program.idle_index])
        np.testing.assert_allclose(lb[program.idle_index], rest_idle)
        if k == 0:
            np.testing.assert_array_equal(lb, ub)
        else:
            assert np.all(ub[program.moving_index] > lb[program.moving_index])


def test_program_costs_sum_to_the_least_squares_surrogate(program, case):
    X = _reach_knots(program, case)
    x = program.plant_positions(X).ravel()
    total = sum(float(program.prog.EvalBinding(b, x)[0]) for b in program.prog.GetAllCosts())
    expected = surrogate_value(program.terms, X, hand_at_knots(program, X))
    assert total == pytest.approx(expected, rel=1e-10)


@pytest.mark.parametrize("term", ["joint", "hand", "dot", "smooth", "table", "collision"])
def test_gradient_matches_finite_differences(program, case, term):
    X = _reach_knots(program, case)
    x_all = program.plant_positions(X).ravel()
    index = {v.get_id(): i for i, v in enumerate(program.prog.decision_variables())}
    for binding in program.bindings[term][-2:]:
        cols = [index[v.get_id()] for v in binding.variables()]
        x = x_all[cols]
        analytic = ExtractGradient(binding.evaluator().Eval(InitializeAutoDiff(x)))
        h = 1e-6
        numeric = np.column_stack(
            [
                (binding.evaluator().Eval(x + h * e) - binding.evaluator().Eval(x - h * e))
                / (2 * h)
                for e in np.eye(len(x))
            ]
        )
        np.testing.assert_allclose(analytic, numeric, atol=1e-5 * max(1.0, np.abs(numeric).max()))


def test_start_outside_the_limits_is_reported_as_infeasible(case):
    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    rest = case.rest_posture.copy()
    rest[1] = limits.lower[1] - 0.2  # abduction below its limit
    with pytest.raises(InputError, match="infeasible"):
        build_program(
            case.kinematics, candidate, case.reference, case.alpha, rest, limits, knots=KNOTS
        )


def test_collision_value_is_at_least_its_nearest_pairs_penalty(program):
    """``pair_penalty`` (what the Gauss-Newton screening relies on) bounds Drake's
    minimum-distance value from below: at random postures clear of the bound the value is
    at least the penalty of the nearest pair, nearly equal to it near the bound, at its floor
    (not 0) where every pair is beyond the influence distance."""
    from drake_imit.clearance import INFLUENCE_OFFSET_M, MIN_DISTANCE_M, pair_penalty

    rng = np.random.default_rng(3)
    X = rng.uniform(program.lower[1], program.upper[1], size=(400, 4))
    Q = program.plant_positions(X)
    distance = np.array([program.collision.clearance(q, 0.1) for q in Q])
    value = np.array([program.collision.value(q) for q in Q])
    penalty = np.array([pair_penalty(d) for d in distance])
    influence = MIN_DISTANCE_M + INFLUENCE_OFFSET_M
    near = (distance > 0.0) & (distance < influence)
    assert near.sum() >= 10, "too few postures near contact: the test would not test"
    clear = distance >= MIN_DISTANCE_M  # (inside the bound Drake's value grows a little slower)
    assert np.all(value[clear] >= penalty[clear] - 1e-9)
    at_bound = np.abs(distance - MIN_DISTANCE_M) < 0.002
    assert at_bound.any()
    np.testing.assert_allclose(value[at_bound], penalty[at_bound], atol=0.05)
    far = distance > influence
    assert far.any() and np.ptp(value[far]) < 1e-9 and value[far][0] > 0.0
    assert pair_penalty(MIN_DISTANCE_M) == pytest.approx(1.0)


def test_constraint_check_flags_a_speed_and_table_violation(program, case):
    X = _reach_knots(program, case)
    assert constraint_violations(program, X)["start"] < 1e-12
    jump = X.copy()
    jump[1:] = program.upper[1:]  # an instant jump to the upper limits
    assert constraint_violations(program, jump)["velocity"] > 0.0


def test_knot_goal_cost_is_the_fixed_time_cost_when_knots_are_the_samples(case):
    """With K = T the knot cost is cost.goal_costs(exact=False) without laterality."""
    from drake_imit.cost import goal_costs
    from drake_imit.program import knot_errors, knot_goal_cost

    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    T = len(case.reference.time_s)
    prog = build_program(
        case.kinematics, candidate, case.reference, case.alpha, case.rest_posture, limits, knots=T
    )
    X = np.clip(prog.terms.joint_target + 0.05, prog.lower, prog.upper)
    P = hand_at_knots(prog, X)
    G = goal_costs(case.reference, candidate.arm, case.reference.time_s, X, P, exact=False)
    expected = float(np.dot(case.alpha[:3], G[:3]))
    assert knot_goal_cost(prog.ramps, knot_errors(prog.terms, X, P)) == pytest.approx(
        expected, rel=1e-9
    )


def test_irls_weights_give_the_ramp_cost_gradient(program):
    """d/de sum W e^2 at the current errors equals the finite-difference gradient of the
    ramp cost in the linear region (errors kept away from the IRLS floor)."""
    from drake_imit.program import KnotErrors, irls_weights, knot_goal_cost

    rng = np.random.default_rng(3)
    ramps = program.ramps
    jr, pr = ramps.joint_ramp, ramps.position_ramp
    K = program.knots
    mid_j = 0.5 * (jr.sigma_min + jr.sigma_max)
    mid_p = 0.5 * (pr.sigma_min + pr.sigma_max)
    sign = rng.choice([-1.0, 1.0], size=(K, 4))
    errors = KnotErrors(
        joint=sign * mid_j * rng.uniform(0.8, 1.2, (K, 4)),
        hand=rng.choice([-1.0, 1.0], (K, 3)) * mid_p * rng.uniform(0.8, 1.2, (K, 3)),
        dot=np.full((2, 3), mid_p),
    )
    wj, wh, wd = irls_weights(ramps, errors, off_slope=0.05, floor_fraction=0.25)
    h = 1e-7
    for name, weight in (("joint", wj), ("hand", wh), ("dot", wd)):
        e = getattr(errors, name)
        for index in [(0, 0), (K // 2, 1), (1, 2)] if name != "dot" else [(0, 0), (1, 2)]:
            bumped = {n: getattr(errors, n).copy() for n in ("joint", "hand", "dot")}
            bumped[name][index] += h
            up = knot_goal_cost(ramps, KnotErrors(**bumped))
            bumped[name][index] -= 2 * h
            down = knot_goal_cost(ramps, KnotErrors(**bumped))
            numeric = (up - down) / (2 * h)
            assert 2 * weight[index] * e[index] == pytest.approx(numeric, rel=1e-5), (name, index)


# -- table clearance of the whole arm ------------------------------------------------
def _box_heights(kinematics, arm: str, Q: np.ndarray) -> dict[str, np.ndarray]:
    """Lowest corner height (T,) m of every upper-arm / forearm collision box, computed
    independently from the model's shapes (rigid transforms, not the program's points)."""
    from drake_imit.robot_model import collision_shapes

    plant = kinematics.plant
    context = plant.CreateDefaultContext()
    out = {}
    for shape in collision_shapes(kinematics.model_file):
        if not shape.body.startswith(f"{arm}_") or "palm" in shape.body:
            continue
        half = 0.5 * shape.size_m
        heights = []
        for q in Q:
            plant.SetPositions(context, kinematics.to_plant_positions(q, q))
            X_WB = plant.GetBodyByName(shape.body).EvalPoseInWorld(context).GetAsMatrix4()
            R = (X_WB @ shape.X_BG)[:3, :3]
            z = (X_WB @ shape.X_BG)[2, 3]
            heights.append(z - np.sum(half * np.abs(R[2])))  # the box's signed height
        out[shape.name] = np.array(heights)
    return out


@pytest.fixture(scope="module")
def touching():
    """A reach whose fingertip ends on the table at the dot, with the demonstrated end
    posture rotated so that a level forearm would lie on the table: (program, results
    of the Gauss-Newton solver with the whole arm / only the fingertip kept above it)."""
    import dataclasses

    from drake_imit.clearance import TableClearance
    from drake_imit.solvers import solve_program

    case = synthetic_case(posture_offset=(0.0, -0.2, 1.0, 0.0))
    candidate = case.candidates[0]
    limits = ArmLimits(*case.kinematics.joint_limits(candidate.arm))
    program = build_program(
        case.kinematics, candidate, case.reference, case.alpha, case.rest_posture, limits, knots=15
    )
    name, points = program.table.frame_points[0]
    hand_only = TableClearance(((name, points[:1]),), program.table.lower[:1], ("fingertip",), 0.3)
    loose = dataclasses.replace(program, table=hand_only, cache={})
    warm = np.clip(program.terms.joint_target, program.lower, program.upper)
    results = {}
    for name, prog in (("arm", program), ("fingertip", loose)):
        results[name] = solve_program(prog, "gauss_newton", warm)
    return program, results


def test_reach_keeps_forearm_and_upper_arm_out_of_the_table(case, touching):
    """Signed heights of the boxes (computed from the shapes, not the program's points)."""
    program, results = touching
    result = results["arm"]
    assert result.success, result.status
    dot = case.reference.dot_positions[0]
    assert np.min(result.hand_path[:, 2]) > -1e-3
    assert abs(result.hand_path[-1, 2]) < 0.01  # the reach ends at the table
    assert np.linalg.norm(result.hand_path[-1] - dot) < 0.02
    knots = _box_heights(case.kinematics, program.arm, result.knot_angles)
    dense = _box_heights(case.kinematics, program.arm, result.joint_angles)
    for name in knots:
        assert knots[name][1:].min() >= -1e-4, name
        assert dense[name].min() >= -1e-3, name


def test_without_the_arm_clearance_the_forearm_enters_the_table(case, touching):
    """The same reach with only the fingertip kept above z = 0 puts a forearm box
    into the table: the arm-clearance points are what keeps it out."""
    program, results = touching
    result = results["fingertip"]
    dense = _box_heights(case.kinematics, program.arm, result.joint_angles)
    assert min(h.min() for h in dense.values()) < -2e-3
    assert constraint_violations(program, result.knot_angles)["table"] > 2e-3


def test_dense_check_equals_the_unscreened_dense_minimum(case, touching):
    """The screened dense check returns the deepest dip of a brute-force evaluation of
    every dense sample (on a trajectory that does go into the table)."""
    from drake_imit.program import dense_table_violation, densify

    program, results = touching
    X = results["fingertip"].knot_angles
    Q = densify(program.knot_times, X, case.reference.time_s)
    M = program.table.margins(program.kinematics, program.arm, Q[1:])
    brute = max(-M.min(), 0.0)
    assert brute > 2e-3
    assert dense_table_violation(program, X) == pytest.approx(brute, abs=1e-9)


@pytest.mark.parametrize("arm", ["left", "right"])
def test_batched_point_kinematics_equal_drake_fk_and_jacobian(case, arm):
    """The numpy chain of the table-clearance points equals Drake's FK and Jacobian, at
    random postures and with a yawed, shifted base."""
    from drake_imit.clearance import point_kinematics, table_clearance
    from drake_imit.robot_model import ArmKinematics

    rng = np.random.default_rng(5)
    for kinematics in (
        case.kinematics,
        ArmKinematics("human_arms.urdf", base_position_m=(0.5, 0.1, 0.3), base_yaw_rad=2.0),
    ):
        table = table_clearance(kinematics, arm)
        X = rng.uniform(-1.5, 1.5, (6, 4))
        p, J = point_kinematics(kinematics, arm, table.frame_points).evaluate(X)
        for k in range(len(X)):
            p_drake, J_drake = kinematics.points_and_jacobian(arm, X[k], table.frame_points)
            np.testing.assert_allclose(p[k], p_drake, atol=1e-12)
            np.testing.assert_allclose(J[k], J_drake, atol=1e-12)
