"""One demonstrated condition in the robot's space: its candidates and the reference every
candidate is scored against (``reference.ConditionReference``), from the condition's
encoding (``encoding.condition``).

The joint reference is the demonstrated joint *displacement* added to the robot's rest
posture, in the anatomical convention (same meaning for both arms); the hand path is
mirrored and mapped to each candidate arm (``candidates``); the hand-dot reference is
the encoding's one-state model (``docs/method.md``, "Ambiguities").
"""

from __future__ import annotations

import numpy as np

from drake_imit.encoding.condition import EncodedCondition, Ramps
from drake_imit.encoding.weights import viterbi_time_warps
from drake_imit.reproduction.candidates import Candidate, make_candidates, mirror, target_location
from drake_imit.reproduction.reference import ConditionReference


def robot_reference(
    encoded: EncodedCondition,
    rest_hand_m: dict[str, np.ndarray],
    rest_posture: np.ndarray,
    ramps: Ramps,
) -> tuple[ConditionReference, tuple[Candidate, ...]]:
    """The candidates of a condition and the reference they are scored against.

    Parameters
    ----------
    encoded : EncodedCondition
    rest_hand_m : dict arm -> array (3,)
        The robot's hand positions at rest, in W, metres.
    rest_posture : array, shape (4,)
        The robot's anatomical rest posture, radians.
    ramps : Ramps
        The ramp limits of the costs (the calibration the weights use: the paper's
        one f, see the module docstring).

    Returns
    -------
    reference : ConditionReference
    candidates : tuple of Candidate
        Mirror candidate first.
    """
    dots_present = encoded.condition.dots and bool(np.isfinite(encoded.dot_mean).any())
    target, _ = target_location(
        encoded.hand_path[-1], encoded.dot_positions if dots_present else None
    )
    candidates = make_candidates(encoded.hand_path, encoded.condition.arm, rest_hand_m, target)
    mirror_candidate = candidates[0]
    demo_joints = encoded.joint_angles
    offset = np.asarray(rest_posture, dtype=float) - demo_joints[0]
    path_map = mirror_candidate.path_map

    def align(
        time_s: np.ndarray, joint_angles: np.ndarray, hand_path: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        demo_space = mirror(path_map.invert(hand_path))
        *joint_times, hand_times = viterbi_time_warps(
            (*encoded.joints, encoded.hand),
            time_s,
            (*(joint_angles - offset).T, demo_space),
        )
        return np.column_stack(joint_times), hand_times

    reference = ConditionReference(
        condition_id=encoded.condition.id,
        time_s=encoded.time_s,
        joint_reference=demo_joints + offset,
        hand_reference=mirror_candidate.hand_path,
        dot_positions=encoded.dot_positions,
        dot_reference=np.nan_to_num(encoded.dot_mean),
        weights=encoded.weights,
        p_left=1.0 - encoded.p_left,  # the demonstrator's right arm = the robot's left arm
        joint_ramp=ramps.joint,
        position_ramp=ramps.position,
        align=align,
    )
    return reference, candidates
