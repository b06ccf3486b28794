"""The cost of a reproduction: the goal costs G and J_tot (the paper's eq. 1-4).

With N = 4 joint angles, P = 3 hand coordinates, O = 2 dots::

    J_tot = a1/N  sum_i w1_i J1_i  +  a2/P sum_j w2_j J2_j
          + a3/(OP) sum_kj w3_kj J3_kj  +  a4 w4 J4          (eq. 4)
          = alpha @ G,   G = (G1, G2, G3, G4) in [0, 1]^4.

Each J is the ramp f (``sigma_min`` -> 0, ``sigma_max`` -> 1) of a mean absolute
error (eq. 1). Everything is scored in the robot's space, against the condition's
:class:`~drake_imit.reproduction.reference.ConditionReference`; a goal the robot
cannot reach still pulls it: a near miss costs less than a far one. Each goal is a
term of :mod:`drake_imit.reproduction.terms`; this module adds them up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from drake_imit.encoding.weights import GoalWeights
from drake_imit.reproduction.reference import ConditionReference, fixed_times
from drake_imit.reproduction.terms import EQ4_TERMS, GoalTerm, Sample


@dataclass(frozen=True)
class TermCosts:
    """The per-variable costs J of eq. 1-4 of one reproduction, each in [0, 1], per goal
    (unweighted: :meth:`weighted` weighs them by w and averages them into G).

    Attributes
    ----------
    goals : tuple of GoalTerm subclasses
        The goals, in the order of G.
    costs : tuple of arrays
        Each goal's J: (4,) joint angles, (3,) hand path, (O, 3) hand-dot, () laterality.
    """

    goals: tuple[type[GoalTerm], ...]
    costs: tuple[np.ndarray, ...]

    def __getitem__(self, key: str) -> np.ndarray:
        """One goal's J by its key (``"joint"``, ``"hand"``, ``"dot"``, ``"laterality"``)."""
        for goal, cost in zip(self.goals, self.costs, strict=True):
            if goal.key == key:
                return cost
        raise KeyError(key)

    def weighted(self, w: GoalWeights) -> np.ndarray:
        """G (n_goals,): each goal's costs weighted by w and averaged (eq. 4)."""
        return np.array(
            [goal.goal_cost(cost, w) for goal, cost in zip(self.goals, self.costs, strict=True)]
        )

    def as_dict(self) -> dict:
        """The ``J_terms`` entry of a candidate in ``results.json``: key -> J as lists."""
        return {
            goal.key: np.asarray(cost, dtype=float).tolist()
            for goal, cost in zip(self.goals, self.costs, strict=True)
        }


def goal_terms(
    reference: ConditionReference,
    arm: str,
    time_s: np.ndarray,
    joint_angles: np.ndarray,
    hand_path: np.ndarray,
    *,
    exact: bool = True,
    alignment: tuple[np.ndarray, np.ndarray] | None = None,
    goals: tuple[type[GoalTerm], ...] = EQ4_TERMS,
) -> TermCosts:
    """The per-variable costs J of a robot reproduction, each in [0, 1] (eq. 1-4).

    Parameters
    ----------
    reference : ConditionReference
    arm : str
        The robot arm that moves.
    time_s : array, shape (T,)
        Sample times of the reproduction, seconds.
    joint_angles : array, shape (T, 4)
        The moving arm's anatomical joint angles, radians.
    hand_path : array, shape (T, 3)
        The moving hand's positions in W (by forward kinematics), metres.
    exact : bool
        Use the reference's Viterbi alignment (the paper's eq. 1); ``False`` compares
        sample by sample on the fixed time base (the least-squares surrogate's view).
    alignment : (joint_times (T, 4), hand_times (T,)), optional
        ``reference.model_times(time_s, joint_angles, hand_path)`` when already computed.
    goals : tuple of GoalTerm subclasses
        The goals scored (eq. 4's by default).
    """
    time_s = np.asarray(time_s, dtype=float)
    joint_angles = np.asarray(joint_angles, dtype=float)
    hand_path = np.asarray(hand_path, dtype=float)
    if exact and alignment is not None:
        joint_times, hand_times = alignment
    elif exact:
        joint_times, hand_times = reference.model_times(time_s, joint_angles, hand_path)
    else:
        joint_times, hand_times = fixed_times(time_s)
    joint_ref, hand_ref = reference.reference_at(joint_times, hand_times)
    sample = Sample(reference, arm, joint_angles, hand_path, joint_ref, hand_ref)
    return TermCosts(goals, tuple(goal.variable_costs(sample) for goal in goals))


def goal_costs(
    reference: ConditionReference,
    arm: str,
    time_s: np.ndarray,
    joint_angles: np.ndarray,
    hand_path: np.ndarray,
    *,
    exact: bool = True,
    alignment: tuple[np.ndarray, np.ndarray] | None = None,
    goals: tuple[type[GoalTerm], ...] = EQ4_TERMS,
) -> np.ndarray:
    """The goal costs G (n_goals,) of a robot reproduction, each in [0, 1] (eq. 1-4):
    ``(G1, G2, G3, G4)`` by default, ``J_tot = alpha @ G``; the arguments are
    :func:`goal_terms`'."""
    terms = goal_terms(
        reference,
        arm,
        time_s,
        joint_angles,
        hand_path,
        exact=exact,
        alignment=alignment,
        goals=goals,
    )
    return terms.weighted(reference.weights)


def total_cost(alpha: np.ndarray, goal_cost: np.ndarray) -> float:
    """J_tot = sum_g alpha_g G_g (eq. 4)."""
    return float(np.dot(np.asarray(alpha, dtype=float), np.asarray(goal_cost, dtype=float)))
