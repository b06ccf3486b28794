"""The cost of a reproduction: the goal costs G1..G4 and J_tot (the paper's eq. 1-4).

With N = 4 joint angles, P = 3 hand coordinates, O = 2 dots::

    J_tot = a1/N  sum_i w1_i J1_i  +  a2/P sum_j w2_j J2_j
          + a3/(OP) sum_kj w3_kj J3_kj  +  a4 w4 J4          (eq. 4)
          = alpha @ G,   G = (G1, G2, G3, G4) in [0, 1]^4.

Each J is the ramp f (``sigma_min`` -> 0, ``sigma_max`` -> 1) of a mean absolute
error (eq. 1). Everything is scored in the robot's space: the references are
the demonstrations mirrored and mapped into it (``candidates``). The ramp is the
paper's one f, calibrated on random motion around the set-up (the sensors and
the scene, shared by both bodies; ``condition_model``), so a goal the robot
cannot reach still pulls it: a near miss costs less than a far one.

Time alignment: the exact cost aligns the reproduction with the model by the
Viterbi alignment that the encoding stage provides (``ConditionReference.align``);
on the generalised time base that alignment is the identity.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drake_imit.encoding.weights import laterality_cost, ramp

N_JOINTS, N_COORDS = 4, 3

Alignment = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``align(time_s (T,), joint_angles (T, 4), hand_path (T, 3))`` ->
``(joint_model_times (T, 4), hand_model_times (T,))``: for each sample of a
reproduction, the time on the reference's time base it is compared with."""


@dataclass(frozen=True)
class RampLimits:
    """The ramp f of Section III: 0 up to ``sigma_min``, 1 from ``sigma_max``, linear between."""

    sigma_min: float
    sigma_max: float

    def __call__(self, error: np.ndarray | float) -> np.ndarray:
        return ramp(error, self.sigma_min, self.sigma_max)


@dataclass(frozen=True)
class GoalWeights:
    """The weights w of eq. 4 (Table I), each in [0, 1].

    Attributes
    ----------
    joint : array, shape (4,)
        w1, one per anatomical joint angle.
    hand : array, shape (3,)
        w2, one per hand-path coordinate x, y, z.
    dot : array, shape (O, 3)
        w3, hand-dot difference per dot and coordinate; 0 where a dot is missing.
    laterality : float
        w4 = 2 |p(left) - 0.5|.
    """

    joint: np.ndarray
    hand: np.ndarray
    dot: np.ndarray
    laterality: float

    def as_dict(self) -> dict:
        """The ``weights`` entry of ``results.json``."""
        return {
            "joint": [float(v) for v in self.joint],
            "hand": [float(v) for v in self.hand],
            "dot": [[float(v) for v in row] for row in self.dot],
            "laterality": float(self.laterality),
        }


def fixed_times(time_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The identity alignment: each sample's own time as its model time, for the joints
    (T, 4) and the hand (T,)."""
    time_s = np.asarray(time_s, dtype=float)
    return np.repeat(time_s[:, None], N_JOINTS, axis=1), time_s


@dataclass(frozen=True)
class ConditionReference:
    """What eq. 4 compares a robot reproduction of one condition with, in robot space.

    Attributes
    ----------
    condition_id : str
    time_s : array, shape (T,)
        The generalised time base, seconds, from 0.
    joint_reference : array, shape (T, 4)
        Anatomical joint angles, radians: the demonstrated joint displacement
        (generalised) added to the robot's rest posture.
    hand_reference : array, shape (T, 3)
        The generalised hand path, mirrored and mapped into the robot's space, m.
    dot_positions : array, shape (O, 3)
        The dots in W, metres.
    dot_reference : array, shape (O, 3)
        Mean end-of-motion hand-minus-dot difference of the demonstrations, m.
    weights : GoalWeights
    p_left : float
        Probability that the robot's *left* arm is the demonstrated one under
        the mirror correspondence (the demonstrator's right arm).
    joint_ramp, position_ramp : RampLimits
        The ramp limits of the costs (radians, metres): the paper's one f.
    align : Alignment or None
        The exact (Viterbi) time alignment; ``None`` is the identity.
    """

    condition_id: str
    time_s: np.ndarray
    joint_reference: np.ndarray
    hand_reference: np.ndarray
    dot_positions: np.ndarray
    dot_reference: np.ndarray
    weights: GoalWeights
    p_left: float
    joint_ramp: RampLimits
    position_ramp: RampLimits
    align: Alignment | None = None

    def model_times(
        self, time_s: np.ndarray, joint_angles: np.ndarray, hand_path: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Model times of a reproduction's samples: joints (T, 4) and hand (T,), by the
        exact (Viterbi) alignment, or the reproduction's own times without one."""
        if self.align is not None:
            return self.align(time_s, joint_angles, hand_path)
        return fixed_times(time_s)

    def reference_at(
        self, joint_times: np.ndarray, hand_times: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The joint (T', 4) and hand (T', 3) references at the given model times."""
        joint = np.column_stack(
            [
                np.interp(joint_times[:, i], self.time_s, self.joint_reference[:, i])
                for i in range(N_JOINTS)
            ]
        )
        hand = np.column_stack(
            [np.interp(hand_times, self.time_s, self.hand_reference[:, j]) for j in range(N_COORDS)]
        )
        return joint, hand


@dataclass(frozen=True)
class GoalTerms:
    """The per-variable costs J of eq. 1-4 of one reproduction, each in [0, 1] (unweighted:
    ``goal_costs`` weighs them by w and averages them into G).

    Attributes
    ----------
    joint : array, shape (4,)
        J1, one per anatomical joint angle.
    hand : array, shape (3,)
        J2, one per hand-path coordinate x, y, z.
    dot : array, shape (O, 3)
        J3, the end's hand-dot difference per dot and coordinate.
    laterality : float
        J4.
    """

    joint: np.ndarray
    hand: np.ndarray
    dot: np.ndarray
    laterality: float

    def weighted(self, w: GoalWeights) -> np.ndarray:
        """G (4,): each goal's terms weighted by w and averaged (eq. 4)."""
        return np.array(
            [
                float(np.mean(w.joint * self.joint)),
                float(np.mean(w.hand * self.hand)),
                float(np.mean(w.dot * self.dot)) if w.dot.size else 0.0,
                float(w.laterality * self.laterality),
            ]
        )

    def as_dict(self) -> dict:
        """The ``J_terms`` entry of a candidate in ``results.json``."""
        return {
            "joint": [float(v) for v in self.joint],
            "hand": [float(v) for v in self.hand],
            "dot": [[float(v) for v in row] for row in self.dot],
            "laterality": float(self.laterality),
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
) -> GoalTerms:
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
    end_differences = hand_path[-1] - reference.dot_positions
    return GoalTerms(
        joint=reference.joint_ramp(np.mean(np.abs(joint_angles - joint_ref), axis=0)),
        hand=reference.position_ramp(np.mean(np.abs(hand_path - hand_ref), axis=0)),
        dot=reference.position_ramp(np.abs(end_differences - reference.dot_reference)),
        laterality=laterality_cost(reference.p_left, 1.0 if arm == "left" else 0.0),
    )


def goal_costs(
    reference: ConditionReference,
    arm: str,
    time_s: np.ndarray,
    joint_angles: np.ndarray,
    hand_path: np.ndarray,
    *,
    exact: bool = True,
    alignment: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The goal costs G (4,) of a robot reproduction, each in [0, 1] (eq. 1-4):
    ``(G1, G2, G3, G4)``, ``J_tot = alpha @ G``; the arguments are :func:`goal_terms`'."""
    terms = goal_terms(
        reference, arm, time_s, joint_angles, hand_path, exact=exact, alignment=alignment
    )
    return terms.weighted(reference.weights)


def total_cost(alpha: np.ndarray, goal_cost: np.ndarray) -> float:
    """J_tot = sum_g alpha_g G_g (eq. 4)."""
    return float(np.dot(np.asarray(alpha, dtype=float), np.asarray(goal_cost, dtype=float)))
