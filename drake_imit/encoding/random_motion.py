"""Random motion around the set-up (``random_motion``): the recordings the ramp f is
calibrated on (``sigma_max`` of eq. 1), made by the same demonstrator model and sensors
as the demonstrations.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from drake_imit.encoding.demonstration import RandomMotion
from drake_imit.encoding.demonstrations import (
    IK_DAMPING_M,
    NULL_SPACE_GAIN,
    RANDOM_IK_ITERATIONS,
    RANDOM_SEGMENT_RANGE,
    _observe_points,
    _stream,
    minimum_jerk,
    sample_times,
)
from drake_imit.io.scenario import (
    ARMS,
    Dot,
    Scenario,
)
from drake_imit.robot.robot_model import ArmKinematics, body_kinematics
from drake_imit.util.errors import InputError


def set_up_workspace(
    dots: Sequence[Dot], kin: ArmKinematics, rest: NDArray, margin: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The box (lower (3,), upper (3,)) in W, metres, that the set-up's motions span.

    The box around both rest hands and both dots, grown by ``margin`` times the
    arm's reach on every side, from the table top (z = 0) up to shoulder height
    plus the margin. The paper's sigma_max comes from arms moving randomly
    "around the set-up": this is that region, for each body at its own scale.
    """
    points = [kin.hand_position(arm, rest) for arm in ARMS]
    points += [np.asarray(dot.position_m, dtype=float) for dot in dots]
    points = np.array(points)
    grow = margin * kin.reach(ARMS[0])
    lower = points.min(axis=0) - grow
    upper = points.max(axis=0) + grow
    lower[2] = 0.0
    upper[2] = max(kin.shoulder_position(arm)[2] for arm in ARMS) + grow
    return lower, upper


def _random_targets(
    kin: ArmKinematics,
    arm: str,
    count: int,
    workspace: tuple[NDArray, NDArray],
    rest: NDArray,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """``count`` joint targets (count, 4), radians: the arm's natural postures for
    hand targets drawn uniformly in the set-up's workspace box.

    Each hand target is reached by damped least-squares IK from the rest posture
    with a null-space pull back to rest (:data:`RANDOM_IK_ITERATIONS` steps), the
    way a person moves the hand about without contorting the arm; targets out of
    reach end at the closest posture the IK finds within the joint limits.
    """
    lower, upper = kin.joint_limits(arm)
    box_low, box_high = workspace
    damping = IK_DAMPING_M**2 * np.eye(3)
    targets = np.empty((count, 4))
    for i, hand_target in enumerate(rng.uniform(box_low, box_high, size=(count, 3))):
        q = np.asarray(rest, dtype=float).copy()
        for _ in range(RANDOM_IK_ITERATIONS):
            p, J = kin.hand_position_and_jacobian(arm, q)
            J_pinv = np.linalg.solve(J @ J.T + damping, J).T
            pull = NULL_SPACE_GAIN * (rest - q)
            q = np.clip(q + J_pinv @ (hand_target - p) + pull - J_pinv @ (J @ pull), lower, upper)
        targets[i] = q
    return targets


def _piecewise_minimum_jerk(
    knot_time_s: NDArray, knots: NDArray, at_s: NDArray
) -> NDArray[np.float64]:
    """Minimum-jerk motion through ``knots`` (k, 4) at ``knot_time_s`` (k,), at times (n,)."""
    segment = np.clip(np.searchsorted(knot_time_s, at_s, side="right") - 1, 0, len(knots) - 2)
    t0, t1 = knot_time_s[segment], knot_time_s[segment + 1]
    s = minimum_jerk((at_s - t0) / (t1 - t0))[:, None]
    return knots[segment] + s * (knots[segment + 1] - knots[segment])


def random_motion(
    scenario: Scenario,
    body: str,
    *,
    duration_s: float | None = None,
    seed: int | None = None,
) -> RandomMotion:
    """Smooth random motion of both arms of a body, sampled like the sensors.

    Each arm moves by minimum-jerk segments (durations 0.6-1.4 times the mean
    reach duration) between the postures that reach random hand targets in the
    set-up's workspace (:func:`set_up_workspace`: around the rest hands and the
    dots, above the table), found by IK from rest (:func:`_random_targets`). The motion
    starts at the rest posture. Joint noise, camera noise and missed detections
    are those of ``scenario.sensors``.

    Parameters
    ----------
    scenario : Scenario
    body : {"demonstrator", "robot"}
    duration_s : float, optional
        Length of the recording, seconds; default ``scenario.ramp.calibration_duration_s``.
    seed : int, optional
        Overrides ``scenario.seed``.

    Returns
    -------
    RandomMotion
    """
    specs = {"demonstrator": scenario.demonstrator, "robot": scenario.robot}
    if body not in specs:
        raise InputError.at(scenario.source, "body", body, "'demonstrator' or 'robot'")
    spec = specs[body]
    kin = body_kinematics(spec, body)
    duration = scenario.ramp.calibration_duration_s if duration_s is None else float(duration_s)
    if not math.isfinite(duration) or duration <= 0.0:
        raise InputError.at(scenario.source, "duration_s", duration_s, "a positive duration in s")
    seed = scenario.seed if seed is None else int(seed)
    rng = _stream(seed, f"random-motion-{body}")
    sensors = scenario.sensors
    rest = np.asarray(spec.rest_posture, dtype=float)
    workspace = set_up_workspace(scenario.dots, kin, rest, scenario.ramp.calibration_margin)
    mean_segment = scenario.demonstrations.duration_s

    joint_t = sample_times(duration, sensors.joint_rate_hz)
    vision_t = sample_times(duration, sensors.vision_rate_hz)
    joints = np.empty((len(joint_t), 2, 4))
    hands = np.empty((len(vision_t), 2, 3))
    low, high = RANDOM_SEGMENT_RANGE
    for index, arm in enumerate(ARMS):
        count = math.ceil(duration / (low * mean_segment)) + 1
        steps = rng.uniform(low, high, size=count) * mean_segment
        knot_t = np.concatenate([[0.0], np.cumsum(steps)])
        used = int(np.searchsorted(knot_t, duration)) + 1
        knot_t = knot_t[: used + 1]
        knots = np.vstack([rest, _random_targets(kin, arm, used, workspace, rest, rng)])
        joints[:, index] = _piecewise_minimum_jerk(knot_t, knots, joint_t)
        hands[:, index] = kin.hand_positions(arm, _piecewise_minimum_jerk(knot_t, knots, vision_t))
    noisy = joints + rng.normal(0.0, sensors.joint_noise, size=joints.shape)
    return RandomMotion(
        joint_time_s=joint_t,
        joint_angles=noisy,
        vision_time_s=vision_t,
        hand_positions=_observe_points(hands, sensors, rng),
    )
