"""What a Gauss-Newton run minimises (:class:`Objective`): the least-squares surrogate, or
eq. 4 on the knots' fixed time base, or the exact, Viterbi-aligned eq. 4, each with its
merit value and its models (the goal terms re-weighted by IRLS and, for the exact
cost, re-aligned).
"""

from __future__ import annotations

import math

import numpy as np

from drake_imit.reproduction.cost import goal_costs
from drake_imit.reproduction.program import (
    ReproductionProgram,
    densify,
    knot_goal_cost,
)
from drake_imit.reproduction.terms import GoalTerm
from drake_imit.robot.clearance import hand_positions
from drake_imit.util.errors import SolveError

IRLS_OFF_SLOPE = 0.05
"""Weight of a term in its ramp's dead zone or saturation, relative to the linear region."""


IRLS_FLOOR_FRACTION = 0.25
"""Errors below this fraction of sigma_min get the weight of that error (IRLS delta)."""


# -- Gauss-Newton SQP over a Drake QP --------------------------------------------------
class Objective:
    """What a Gauss-Newton run minimises: its merit value and its model's weights.

    ``"surrogate"``: the least-squares surrogate (fixed weights, the program's
    costs). ``"fixed_time"``: eq. 4 at the knots (``program.knot_goal_cost``, the
    fixed time base) plus the same smoothness term, with iteratively reweighted
    least-squares models (``terms.GoalTerm.irls_weight``). ``"exact"``: the exact eq. 4
    cost that the result is scored by (dense trajectory, Viterbi-aligned, without
    the constant laterality term) plus the smoothness; each model re-aligns: its
    targets are the reference at the model times the Viterbi alignment of the
    current knots gives (the alignment is held fixed within one step), and its
    IRLS weights come from the errors against those targets.
    """

    KINDS = ("surrogate", "fixed_time", "exact")

    def __init__(self, program: ReproductionProgram, kind: str) -> None:
        if kind not in self.KINDS:
            raise SolveError(f"unknown objective {kind!r}", solver="gauss_newton", status=kind)
        self.program, self.kind = program, kind
        self._aligned: dict[bytes, tuple[float, tuple[np.ndarray, ...]]] = {}

    def _alignment(self, X: np.ndarray) -> tuple[float, tuple[np.ndarray, ...]]:
        """Exact goal cost (alpha . G over the goals that vary within a candidate) of knots X
        and each knot model's targets at the knots' aligned model times."""
        key = X.tobytes()
        if key not in self._aligned:
            program = self.program
            reference, time_s = program.reference, program.reference.time_s
            Q = densify(program.knot_times, X, time_s)
            H = hand_positions(program.kinematics, program.arm, Q)
            joint_times, hand_times = reference.model_times(time_s, Q, H)
            G = goal_costs(
                reference,
                program.arm,
                time_s,
                Q,
                H,
                alignment=(joint_times, hand_times),
                goals=program.goals,
            )
            knots = program.knot_times
            joint_at = np.column_stack(
                [np.interp(knots, time_s, joint_times[:, i]) for i in range(4)]
            )
            hand_at = np.interp(knots, time_s, hand_times)
            targets = tuple(
                goal.target_at(reference, joint_at, hand_at) for goal in program.terms.goals
            )
            varies = [i for i, goal in enumerate(program.goals) if goal.varies]
            value = float(np.dot(program.alpha[varies], G[varies]))
            if len(self._aligned) >= 2:  # keep the current and the trial knots
                del self._aligned[next(iter(self._aligned))]
            self._aligned[key] = (value, targets)
        return self._aligned[key]

    def predicted_decrease(self, X: np.ndarray, evaluation: tuple, Y: np.ndarray) -> float:
        """The decrease of the surrogate from X to Y that the linearised hand path predicts
        (``evaluation = _evaluate(program, X)``); +inf for the IRLS objectives (they stop
        at their iteration cap)."""
        if self.kind != "surrogate":
            return math.inf
        P, J = evaluation[0], evaluation[1]
        P_lin = P + np.einsum("kji,ki->kj", J, Y - X)
        terms = self.program.terms
        return terms.value(X, P) - terms.value(Y, P_lin)

    def value(self, X: np.ndarray, P: np.ndarray) -> float:
        terms = self.program.terms
        if self.kind == "surrogate":
            return terms.value(X, P)
        smooth = terms.smooth_weight * float(np.sum(np.diff(X, axis=0) ** 2))
        if self.kind == "exact":
            return self._alignment(X)[0] + smooth
        return knot_goal_cost(terms, X, P) + smooth

    def weights(self, X: np.ndarray, P: np.ndarray, *, align: bool = True) -> tuple[GoalTerm, ...]:
        """The model at knots X with hand P: each goal's knot model with its weights and
        targets; ``align=False`` keeps the fixed-time targets (while an infeasible start is
        restored, only the constraints matter)."""
        goals = self.program.terms.goals
        if self.kind == "surrogate":
            return goals
        targets = tuple(goal.target for goal in goals)
        if self.kind == "exact" and align:
            targets = self._alignment(X)[1]
        models = []
        for goal, target in zip(goals, targets, strict=True):
            model = goal.with_model(goal.weight, target)
            weight = model.irls_weight(
                model.errors(X, P), off_slope=IRLS_OFF_SLOPE, floor_fraction=IRLS_FLOOR_FRACTION
            )
            models.append(model.with_model(weight))
        return tuple(models)
