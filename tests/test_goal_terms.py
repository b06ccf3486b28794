"""Eq. 4's goals as terms: a new goal is one class, solved end to end; each built-in goal's
fast paths equal the generic ones the base class derives from its errors."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest

from drake_imit.encoding.weights import GoalWeights, RampLimits
from drake_imit.reproduction.drake_nlp import drake_program
from drake_imit.reproduction.program import build_program, start_knots
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.reproduction.solvers import solve_program
from drake_imit.reproduction.terms import EQ4_TERMS, GoalTerm, Sample
from drake_imit.robot.robot_model import ArmLimits
from drake_imit.util.errors import InputError
from drake_imit.util.goal_layout import GOAL_NAMES, N_GOALS

KNOTS = 12
ELBOW = 3
"""Index of elbow flexion among the anatomical angles."""


@dataclass(frozen=True)
class FinalElbow(GoalTerm):
    """A toy fifth goal: end the reach with the elbow flexed to ``TARGET_RAD``."""

    name: ClassVar[str] = "final_elbow"
    key: ClassVar[str] = "final_elbow"
    symbol: ClassVar[str] = "G5"
    over_time: ClassVar[bool] = False
    TARGET_RAD: ClassVar[float] = 1.0

    @classmethod
    def goal_weights(cls, w: GoalWeights) -> np.ndarray:
        return np.ones((1, 1))

    @classmethod
    def ramp_of(cls, reference: ConditionReference) -> RampLimits:
        return reference.joint_ramp

    @classmethod
    def variable_costs(cls, sample: Sample) -> np.ndarray:
        error = np.abs(sample.joint_angles[-1:, ELBOW:] - cls.TARGET_RAD)
        return sample.reference.joint_ramp(error)

    @classmethod
    def target_at(cls, reference, joint_times, hand_times) -> np.ndarray:
        return np.full((1, 1), cls.TARGET_RAD)

    def errors(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return X[-1:, ELBOW:] - self.target

    def error_jacobian(self, X: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        D = np.zeros((1, 1, X.shape[1]))
        D[0, 0, ELBOW] = 1.0
        return np.array([len(X) - 1]), D


FIVE_GOALS = (*EQ4_TERMS, FinalElbow)


def _solve(case, alpha_5: float | None):
    """The Gauss-Newton reproduction of the case's mirror candidate, with the toy goal at
    preference ``alpha_5`` (None: eq. 4's four goals only)."""
    from drake_imit.analysis.bench import baseline_of

    candidate = case.candidates[0]
    goals, alpha = EQ4_TERMS, np.asarray(case.alpha, dtype=float)
    if alpha_5 is not None:
        goals, alpha = FIVE_GOALS, np.r_[alpha, alpha_5]
    program = build_program(
        case.kinematics,
        candidate,
        case.reference,
        alpha,
        case.rest_posture,
        ArmLimits(*case.kinematics.joint_limits(candidate.arm)),
        knots=KNOTS,
        with_collision=False,
        goals=goals,
    )
    warm = start_knots(program, baseline_of(case, candidate).joint_angles)
    return program, solve_program(program, "gauss_newton", warm)


@pytest.fixture(scope="module")
def solved(case):
    return {a: _solve(case, a) for a in (None, 0.0, 2.0)}


def test_a_fifth_goal_is_one_class_solved_end_to_end(solved):
    """Preferring the toy goal moves the final elbow to its target; its G is scored."""
    _, four = solved[None]
    _, off = solved[0.0]
    program, on = solved[2.0]
    assert len(on.goal_costs) == len(FIVE_GOALS) and len(four.goal_costs) == N_GOALS
    assert on.success, on.status
    miss_off = abs(off.knot_angles[-1, ELBOW] - FinalElbow.TARGET_RAD)
    miss_on = abs(on.knot_angles[-1, ELBOW] - FinalElbow.TARGET_RAD)
    assert miss_on < 0.5 * miss_off, (miss_off, miss_on)
    assert on.goal_costs[-1] < off.goal_costs[-1]
    drake = drake_program(program, on.knot_angles)
    assert drake.bindings["final_elbow"].evaluator().get_description() == "final_elbow"


def test_a_fifth_goal_without_preference_changes_nothing(solved):
    """With alpha_5 = 0 the five-goal program is the four-goal one: the same motion."""
    _, four = solved[None]
    _, off = solved[0.0]
    np.testing.assert_allclose(off.knot_angles, four.knot_angles, atol=1e-9)
    np.testing.assert_allclose(off.goal_costs[:N_GOALS], four.goal_costs, atol=1e-12)


def test_alpha_must_have_one_entry_per_goal(case):
    with pytest.raises(InputError, match="alpha"):
        case.program(case.candidates[0], KNOTS, with_collision=False, goals=FIVE_GOALS)


def test_the_files_goal_layout_is_eq4s_terms():
    assert tuple(goal.name for goal in EQ4_TERMS) == GOAL_NAMES
    assert [goal.symbol for goal in EQ4_TERMS] == ["G1", "G2", "G3", "G4"]


@pytest.mark.parametrize("goal_index", [0, 1, 2])
def test_each_goals_fast_paths_equal_the_generic_ones(case, goal_index):
    """JointAngles, HandPath and HandDot write their normal equations and residual
    Jacobian by hand; they equal what GoalTerm derives from ``error_jacobian``."""
    program = case.program(case.candidates[0], KNOTS, with_collision=False)
    goal = program.terms.goals[goal_index]
    rng = np.random.default_rng(goal_index)
    X = np.clip(
        program.terms.goals[0].target + rng.normal(scale=0.05, size=(KNOTS, 4)),
        program.lower,
        program.upper,
    )
    P, J, _, _ = program.table.evaluate(program.kinematics, program.arm, X)
    fast, generic = [(np.zeros((KNOTS, 4, 4)), np.zeros((KNOTS, 4))) for _ in range(2)]
    type(goal).add_normal_equations(goal, *fast, X, P, J)
    GoalTerm.add_normal_equations(goal, *generic, X, P, J)
    for a, b in zip(fast, generic, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)
    dense = []
    for method in (type(goal).residual_jacobian, GoalTerm.residual_jacobian):
        rows, cols, vals, n_rows = method(goal, X, J, 0)
        matrix = np.zeros((n_rows, 4 * (KNOTS - 1)))
        np.add.at(matrix, (rows, cols), vals)
        dense.append(matrix)
    np.testing.assert_allclose(dense[0], dense[1], rtol=1e-12, atol=1e-15)
