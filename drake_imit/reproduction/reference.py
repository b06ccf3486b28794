"""What eq. 4 compares a reproduction with: the reference of one condition in robot space.

The references are the demonstrations mirrored and mapped into the robot's space
(``candidates``), generalised by the encoding stage; the ramp f that turns an error
into a cost is the paper's one f, calibrated on random motion around the set-up
(``condition_model``). The exact cost aligns a reproduction with the model by the
Viterbi alignment that the encoding stage provides (``ConditionReference.align``); on
the generalised time base that alignment is the identity (:func:`fixed_times`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drake_imit.encoding.weights import GoalWeights, RampLimits

N_JOINTS, N_COORDS = 4, 3

Alignment = Callable[[np.ndarray, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``align(time_s (T,), joint_angles (T, 4), hand_path (T, 3))`` ->
``(joint_model_times (T, 4), hand_model_times (T,))``: for each sample of a
reproduction, the time on the reference's time base it is compared with."""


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
