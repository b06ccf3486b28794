"""The synthetic human demonstrator (its demonstrations; random motion is ``random_motion``).

A demonstration is one reach of the demonstrator's arm from the common rest
posture to a dot on the table (Bekkering's task, Section IV of the paper), seen
by two sensors: joint-angle sensors on both arms (100 Hz, 1.5 deg) and a camera
that tracks both hands and the dots (15 Hz, 10 mm). :func:`synthesise_demonstrations`
makes ``per_condition`` of them for every condition of a scenario:

1. The hand path is a minimum-jerk profile from the rest-posture hand position
   to a jittered end point around the target dot, plus a vertical arc
   ``h sin(pi s)`` so that the hand travels above the table rather than along
   it. The duration, the time of peak velocity (through a time warp), the end
   point and the arc height vary from one demonstration to the next.
2. Damped least-squares IK on the human model turns the path into joint angles;
   a null-space term pulls towards a per-demonstration posture (rest plus a
   deviation drawn from ``posture_spread``, growing along the reach), which is
   what varies the elbow and humeral rotation between demonstrations. The
   joints are clipped to the anatomical limits.
3. The hand path seen by the camera is recomputed by FK from those joint
   angles (so joints and hand agree); the idle arm stays at rest; the hand holds
   its end point for ``hold_s``.
4. Sensor models: Gaussian noise on every joint sample and every camera point,
   and with ``missed_detection_probability`` a missed hand or dot in a camera
   frame (a NaN point). In the no-dots conditions the gesture is the same and no
   dot is in view (``dot_positions`` has shape ``(m, 0, 3)``).

:func:`random_motion` records a minute (``ramp.calibration_duration_s``) of
smooth random motion of both arms, sampled by the same sensor models, from which
sigma_max is calibrated, as the paper does.

Randomness: every condition (and every random-motion body) draws from its own
``numpy.random.Generator`` seeded by ``SeedSequence([seed, crc32(name)])``, so a
seed gives the same demonstrations whatever other conditions the scenario lists.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drake_imit.encoding.demonstration import Demonstration
from drake_imit.io.scenario import (
    ARMS,
    BodySpec,
    Condition,
    DemonstrationSettings,
    Dot,
    Scenario,
    Sensors,
    side_of_robot,
)
from drake_imit.robot.robot_model import ArmKinematics, body_kinematics

__all__ = [
    "ARC_HEIGHT_M",
    "BodyMotion",
    "BodyTrack",
    "Demonstrator",
    "body_kinematics",
    "minimum_jerk",
    "synthesise_demonstrations",
    "synthesise_with_bodies",
    "target_dot",
    "time_warp",
    "warp_coefficient",
]


ARC_HEIGHT_M = 0.05
"""Mean height of the reach's arc above the straight rest-to-dot line, metres."""


ARC_HEIGHT_SPREAD = 0.25
"""Standard deviation of the arc height, as a fraction of :data:`ARC_HEIGHT_M`."""


IK_DAMPING_M = 0.02
"""Damping of the least-squares IK, metres (regularises near-singular postures)."""


NULL_SPACE_GAIN = 0.1
"""Fraction of the posture error removed per joint sample in the IK's null space."""


MAX_TIME_WARP = 0.6
"""Largest |k| of the time warp ``u + k u (1 - u)`` (|k| < 1 keeps it monotone)."""


RANDOM_SEGMENT_RANGE = (0.6, 1.4)
"""Random-motion segment durations, as fractions of the mean reach duration."""


MIN_START_HEIGHT_M = 0.01
"""A varied start posture keeps the hand at least this far above the table, metres."""


RANDOM_IK_ITERATIONS = 30
"""IK steps from rest towards each random hand target of the calibration motion."""


def minimum_jerk(s: NDArray | float) -> NDArray[np.float64]:
    """The minimum-jerk profile ``10 s^3 - 15 s^4 + 6 s^5`` of a phase s, clipped to [0, 1].

    Parameters
    ----------
    s : array, any shape
        Phase (dimensionless); values outside [0, 1] are clipped.

    Returns
    -------
    array, same shape
        Progress from 0 to 1 with zero velocity and acceleration at both ends.
    """
    s = np.clip(np.asarray(s, dtype=float), 0.0, 1.0)
    return s**3 * (10.0 + s * (-15.0 + 6.0 * s))


def _peak_phase_of_warp(k: float, grid: NDArray) -> float:
    """Phase of the peak of d/du minimum_jerk(u + k u (1 - u)) on ``grid``."""
    w = grid + k * grid * (1.0 - grid)
    speed = 30.0 * w**2 * (1.0 - w) ** 2 * (1.0 + k * (1.0 - 2.0 * grid))
    return float(grid[np.argmax(speed)])


def warp_coefficient(peak_phase: float) -> float:
    """The k of the warp ``u + k u (1 - u)`` that puts the minimum-jerk peak speed at
    ``peak_phase`` (bisection; |k| capped at :data:`MAX_TIME_WARP`)."""
    grid = np.linspace(0.0, 1.0, 2001)
    low, high = -MAX_TIME_WARP, MAX_TIME_WARP  # the peak phase falls as k rises
    for _ in range(40):
        k = 0.5 * (low + high)
        if _peak_phase_of_warp(k, grid) > peak_phase:
            low = k
        else:
            high = k
    return 0.5 * (low + high)


def time_warp(u: NDArray, peak_phase: float) -> NDArray[np.float64]:
    """Warp ``u + k u (1 - u)`` of a phase u in [0, 1] that moves the peak velocity.

    ``k`` (from :func:`warp_coefficient`) puts the peak speed of
    ``minimum_jerk(time_warp(u))`` at ``u = peak_phase``; |k| < 1 keeps the warp
    strictly increasing, with the same end points 0 and 1.

    Parameters
    ----------
    u : array, shape (n,)
        Phase, dimensionless.
    peak_phase : float
        Wanted phase of the peak velocity, in (0, 1).
    """
    k = warp_coefficient(peak_phase)
    u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
    return u + k * u * (1.0 - u)


def sample_times(duration_s: float, rate_hz: float) -> NDArray[np.float64]:
    """Sample times ``i / rate`` from 0 up to ``duration_s`` (inclusive), seconds, shape (n,)."""
    count = math.floor(duration_s * rate_hz + 1e-9) + 1
    return np.arange(count) / rate_hz


def target_dot(
    dots: Sequence[Dot], robot: BodySpec, kin: ArmKinematics, arm: str, gesture: str
) -> Dot:
    """The dot an arm reaches in a gesture: ipsilateral = the dot on the arm's own side.

    Sides are those of the robot's mid-plane (:func:`scenario.side_of_robot`, of the
    ``robot`` spec), which the demonstrator faces; the arm's side is its shoulder's, so
    it holds for any body yaw (the demonstrator's right arm is at the robot's left).
    """
    side = math.copysign(1.0, side_of_robot(robot, kin.shoulder_position(arm)))
    same_side = [
        dot for dot in dots if math.copysign(1.0, side_of_robot(robot, dot.position_m)) == side
    ]
    other_side = [dot for dot in dots if dot not in same_side]
    return (same_side if gesture == "ipsilateral" else other_side)[0]


def _stream(seed: int, name: str) -> np.random.Generator:
    """An independent, reproducible random stream for ``name`` under ``seed``."""
    return np.random.default_rng(np.random.SeedSequence([seed, zlib.crc32(name.encode())]))


def _interpolate_joints(time_s: NDArray, joints: NDArray, at_s: NDArray) -> NDArray[np.float64]:
    """Piecewise-linear joint angles (len(at_s), 4) at times ``at_s`` from (n,), (n, 4)."""
    return np.column_stack([np.interp(at_s, time_s, joints[:, j]) for j in range(4)])


def _observe_points(
    points: NDArray, sensors: Sensors, rng: np.random.Generator
) -> NDArray[np.float64]:
    """Camera model: Gaussian noise on (m, k, 3) points; missed points become NaN."""
    seen = points + rng.normal(0.0, sensors.vision_noise_m, size=points.shape)
    missed = rng.random(points.shape[:2]) < sensors.missed_detection_probability
    seen[missed] = np.nan
    return seen


@dataclass(frozen=True)
class ReachVariation:
    """What varies between two demonstrations of one condition.

    Attributes
    ----------
    duration_s : float
        Reach duration (without the hold), seconds.
    peak_phase : float
        Phase of the peak hand velocity, fraction of the duration.
    end_offset_m : array, shape (3,)
        End point minus the dot position, metres (z = 0: the hand touches the table).
    arc_height_m : float
        Height of the arc above the straight line, metres.
    posture_offset : array, shape (4,)
        Deviation of the null-space posture target from rest at the end, radians.
    start_offset : array, shape (4,)
        Deviation of this demonstration's start posture from the rest posture,
        radians (a person never returns to exactly the same posture).
    """

    duration_s: float
    peak_phase: float
    end_offset_m: NDArray[np.float64]
    arc_height_m: float
    posture_offset: NDArray[np.float64]
    start_offset: NDArray[np.float64]


def draw_variation(settings: DemonstrationSettings, rng: np.random.Generator) -> ReachVariation:
    """Draw one demonstration's :class:`ReachVariation` from the spreads of ``settings``."""
    scale = 1.0 + settings.duration_spread * rng.standard_normal()
    duration = settings.duration_s * float(np.clip(scale, 0.5, 1.5))
    peak = float(np.clip(0.5 + settings.peak_time_spread * rng.standard_normal(), 0.3, 0.7))
    end = np.zeros(3)
    end[:2] = settings.end_point_spread_m * rng.standard_normal(2)
    arc = ARC_HEIGHT_M * max(0.0, 1.0 + ARC_HEIGHT_SPREAD * rng.standard_normal())
    posture = np.asarray(settings.posture_spread) * rng.standard_normal(4)
    start = np.asarray(settings.start_posture_spread) * rng.standard_normal(4)
    return ReachVariation(duration, peak, end, arc, posture, start)


@dataclass(frozen=True)
class BodyMotion:
    """A demonstrator unlike the default one: its body moves during a reach beyond the
    arm joints that the sensors measure, and its motion law differs (the robustness draws,
    ``analysis.robustness``). The defaults are the default demonstrator's.

    Attributes
    ----------
    girdle_protraction_m : float
        How far the moving arm's shoulder slides towards the target by the end of the
        reach (with the reach's progress), metres; the joint sensors do not see it.
    trunk_lean : float
        How far the trunk leans forward by the end of the reach, radians, about a hip
        ``hip_below_shoulders_m`` below the shoulders' mid-point; both arms lean with it
        and the joint sensors do not see it.
    hip_below_shoulders_m : float
    peak_phase : float
        Mean phase of the peak hand velocity (the default demonstrator's is 0.5).
    arc_scale : float
        The reach's arc height, as a multiple of :data:`ARC_HEIGHT_M`.
    bow_m : float
        Sideways bow of the hand path at mid-reach, metres (to the left of the direction
        of the reach, seen from above).
    """

    girdle_protraction_m: float = 0.0
    trunk_lean: float = 0.0
    hip_below_shoulders_m: float = 0.45
    peak_phase: float = 0.5
    arc_scale: float = 1.0
    bow_m: float = 0.0

    def varied(self, variation: ReachVariation) -> ReachVariation:
        """One demonstration's variation under this motion law."""
        peak = float(np.clip(variation.peak_phase + self.peak_phase - 0.5, 0.3, 0.7))
        return replace(
            variation, peak_phase=peak, arc_height_m=variation.arc_height_m * self.arc_scale
        )

    def bowed(self, path_m: NDArray, phase: NDArray) -> NDArray[np.float64]:
        """The hand path (n, 3) with its sideways bow ``bow_m sin(pi s)``."""
        chord = (path_m[-1] - path_m[0])[:2]
        length = float(np.linalg.norm(chord))
        if length == 0.0 or self.bow_m == 0.0:
            return path_m
        left = np.array([-chord[1], chord[0], 0.0]) / length
        return path_m + np.outer(self.bow_m * np.sin(np.pi * phase), left)

    def body_poses(
        self, kin: ArmKinematics, arm: str, target_m: NDArray, phase: NDArray
    ) -> tuple[NDArray, NDArray, NDArray]:
        """Per sample of progress ``phase`` (n,): the trunk's rotation R (n, 3, 3) about the
        hip (3,) and the moving arm's girdle shift (n, 3), in W: a point p of that arm's
        fixed-body model is at ``R (p - hip) + hip + shift``, of the other arm with no shift."""
        mid = 0.5 * sum(kin.shoulder_position(a) for a in ARMS)
        hip = mid - np.array([0.0, 0.0, self.hip_below_shoulders_m])
        towards = (np.asarray(target_m, dtype=float) - kin.shoulder_position(arm))[:2]
        forward = towards / max(float(np.linalg.norm(towards)), 1e-9)
        axis = np.array([-forward[1], forward[0], 0.0])  # z x forward: leans z towards it
        angles = self.trunk_lean * np.asarray(phase, dtype=float)
        R = np.array([_rotation_about(axis, angle) for angle in angles])
        shift = np.outer(self.girdle_protraction_m * np.asarray(phase), [*forward, 0.0])
        return R, hip, shift


@dataclass(frozen=True, eq=False)
class BodyTrack:
    """Where a moving-body demonstrator's trunk and girdle were during one reach.

    Attributes
    ----------
    motion : BodyMotion
    arm : {"left", "right"}
        The moving arm (its girdle is the one that protracts).
    target_m : array, shape (3,)
        The reach's end point in W, metres (the girdle slides towards it).
    time_s : array, shape (n,)
        The joint samples' times, seconds.
    phase : array, shape (n,)
        The reach's progress at those times, in [0, 1].
    """

    motion: BodyMotion
    arm: str
    target_m: NDArray[np.float64]
    time_s: NDArray[np.float64]
    phase: NDArray[np.float64]

    def poses(
        self, kin: ArmKinematics, at_s: NDArray
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """The body's poses at times ``at_s`` (k,), s: as :meth:`BodyMotion.body_poses`
        (R (k, 3, 3), hip (3,), the moving arm's girdle shift (k, 3), W, metres)."""
        phase = np.interp(np.asarray(at_s, dtype=float), self.time_s, self.phase)
        return self.motion.body_poses(kin, self.arm, self.target_m, phase)


def _rotation_about(axis: NDArray, angle: float) -> NDArray[np.float64]:
    """Rotation matrix (3, 3) by ``angle`` rad about the unit ``axis`` (Rodrigues)."""
    K = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + math.sin(angle) * K + (1.0 - math.cos(angle)) * (K @ K)


def hand_path(
    time_s: NDArray, start_m: NDArray, end_m: NDArray, variation: ReachVariation
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The wanted hand path of a reach and its phase.

    Parameters
    ----------
    time_s : array, shape (n,)
        Sample times, seconds; after ``variation.duration_s`` the hand holds.
    start_m, end_m : array, shape (3,)
        Start and end hand positions in W, metres.
    variation : ReachVariation

    Returns
    -------
    path_m : array, shape (n, 3)
        p_WH wanted at each sample, metres.
    phase : array, shape (n,)
        Minimum-jerk progress s in [0, 1].
    """
    u = np.asarray(time_s, dtype=float) / variation.duration_s
    s = minimum_jerk(time_warp(u, variation.peak_phase))
    line = start_m + np.outer(s, end_m - start_m)
    line[:, 2] += variation.arc_height_m * np.sin(np.pi * s)
    return line, s


def track_path(
    kin: ArmKinematics,
    arm: str,
    q_start: NDArray,
    path_m: NDArray,
    posture_targets: NDArray,
) -> NDArray[np.float64]:
    """Damped least-squares IK along a hand path, one step per sample.

    ``dq = J+ e + (I - J+ J) g (q_posture - q)``, with ``J+`` the damped
    pseudo-inverse (damping :data:`IK_DAMPING_M`), ``e`` the error to the next
    path point and ``g`` = :data:`NULL_SPACE_GAIN`; clipped to the joint limits.

    Parameters
    ----------
    kin : ArmKinematics
    arm : {"left", "right"}
    q_start : array, shape (4,)
        Anatomical angles at the first sample, radians.
    path_m : array, shape (n, 3)
        Wanted p_WH, metres; ``path_m[0]`` should be the hand at ``q_start``.
    posture_targets : array, shape (n, 4)
        Null-space posture target per sample, radians.

    Returns
    -------
    array, shape (n, 4)
        Anatomical joint angles, radians.
    """
    lower, upper = kin.joint_limits(arm)
    damping = IK_DAMPING_M**2 * np.eye(3)
    identity = np.eye(4)
    q = np.asarray(q_start, dtype=float).copy()
    out = np.empty((len(path_m), 4))
    out[0] = q
    for k in range(1, len(path_m)):
        p, J = kin.hand_position_and_jacobian(arm, q)
        J_pinv = np.linalg.solve(J @ J.T + damping, J).T  # J^T (J J^T + d^2 I)^-1
        null = identity - J_pinv @ J
        dq = J_pinv @ (path_m[k] - p) + null @ (NULL_SPACE_GAIN * (posture_targets[k] - q))
        q = np.clip(q + dq, lower, upper)
        out[k] = q
    return out


def _start_posture(
    kin: ArmKinematics, arm: str, start_q: np.ndarray, rest: np.ndarray
) -> np.ndarray:
    """``start_q`` (4,) rad within the joint limits, shrunk towards ``rest`` while the hand
    would start in the table."""
    lower, upper = kin.joint_limits(arm)
    start_q = np.clip(start_q, lower, upper)
    for _ in range(8):
        if kin.hand_position(arm, start_q)[2] >= MIN_START_HEIGHT_M:
            break
        start_q = 0.5 * (start_q + rest)
    return start_q


def _hands_seen(
    kin: ArmKinematics,
    arm: str,
    joint_t: np.ndarray,
    q_arm: np.ndarray,
    vision_t: np.ndarray,
    rest: np.ndarray,
) -> np.ndarray:
    """Both hands at the camera's times (n, 2, 3), metres, W: the moving arm follows
    ``q_arm`` (at ``joint_t``), the other stays at ``rest``."""
    hands = np.empty((len(vision_t), 2, 3))
    for index, name in enumerate(ARMS):
        if name == arm:
            q_seen = _interpolate_joints(joint_t, q_arm, vision_t)
            hands[:, index] = kin.hand_positions(name, q_seen)
        else:
            hands[:, index] = kin.hand_position(name, rest)
    return hands


def _moving_body_reach(
    kin: ArmKinematics,
    arm: str,
    start_q: NDArray,
    motion: BodyMotion,
    phase: NDArray,
    reach: tuple[NDArray, NDArray, NDArray, NDArray],
) -> tuple[NDArray[np.float64], Any]:
    """The joint angles (n, 4) of a reach whose trunk and girdle move (``motion``) and the
    camera's view of both hands, ``seen(q_arm, vision_t, rest)`` (m, 2, 3); ``reach`` is
    (joint times (n,), wanted hand path in W (n, 3), posture targets (n, 4), end (3,)).
    The arm tracks the wanted path as seen from its moving shoulder, and the camera sees
    the hands where the moved body puts them."""
    joint_t, path, posture, end = reach
    path = motion.bowed(path, phase)
    R, hip, shift = motion.body_poses(kin, arm, end, phase)
    in_body = np.einsum("nji,nj->ni", R, path - shift - hip) + hip  # R^T (p - shift - hip)
    q_arm = track_path(kin, arm, start_q, in_body, posture)

    def seen(q: NDArray, vision_t: NDArray, rest: NDArray) -> NDArray[np.float64]:
        hands = _hands_seen(kin, arm, joint_t, q, vision_t, rest)
        at = np.interp(vision_t, joint_t, phase)
        R_v, _, shift_v = motion.body_poses(kin, arm, end, at)
        moved = np.einsum("nij,nkj->nki", R_v, hands - hip) + hip
        moved[:, ARMS.index(arm)] += shift_v
        return moved

    return q_arm, seen


@dataclass(frozen=True, eq=False)
class Demonstrator:
    """The synthetic demonstrator of a scenario: its body, how its reaches vary, what it
    reaches for and how it is seen.

    Attributes
    ----------
    kinematics : ArmKinematics
        The human model at its scenario pose.
    rest_posture : array, shape (4,)
        Anatomical rest posture of both arms, radians.
    settings : DemonstrationSettings
    sensors : Sensors
    dots : tuple of Dot
    robot : BodySpec
        The robot the demonstrator faces: its mid-plane tells the dots' sides.
    """

    kinematics: ArmKinematics
    rest_posture: NDArray[np.float64]
    settings: DemonstrationSettings
    sensors: Sensors
    dots: tuple[Dot, ...]
    robot: BodySpec
    motion: BodyMotion | None = None


def _dots_seen(
    demonstrator: Demonstrator, present: bool, frames: int, rng: np.random.Generator
) -> tuple[NDArray[np.float64], tuple[str, ...]]:
    """The camera's view of the dots in ``frames`` frames (frames, m, 3), and their names;
    no dot in view (m = 0) when they are absent."""
    if not present:
        return np.empty((frames, 0, 3)), ()
    dots = np.array([d.position_m for d in demonstrator.dots], dtype=float)
    seen = _observe_points(np.broadcast_to(dots, (frames, *dots.shape)), demonstrator.sensors, rng)
    return seen, tuple(d.name for d in demonstrator.dots)


def synthesise_reach(
    demonstrator: Demonstrator, condition: Condition, rng: np.random.Generator
) -> Demonstration:
    """One demonstration of one condition (see the module docstring for the model).

    Parameters
    ----------
    demonstrator : Demonstrator
    condition : Condition
    rng : numpy Generator
        Source of the variation and of the sensor noise.
    """
    return _reach_and_body(demonstrator, condition, rng)[0]


def _reach_and_body(
    demonstrator: Demonstrator, condition: Condition, rng: np.random.Generator
) -> tuple[Demonstration, BodyTrack | None]:
    """One demonstration and, for a moving-body demonstrator, its body's track."""
    kin, sensors, settings = demonstrator.kinematics, demonstrator.sensors, demonstrator.settings
    motion = demonstrator.motion
    variation = draw_variation(settings, rng)
    if motion is not None:
        variation = motion.varied(variation)
    rest = demonstrator.rest_posture
    start_q = _start_posture(kin, condition.arm, rest + variation.start_offset, rest)
    arm = ARMS.index(condition.arm)
    dot = target_dot(demonstrator.dots, demonstrator.robot, kin, condition.arm, condition.gesture)

    total_s = variation.duration_s + settings.hold_s
    joint_t = sample_times(total_s, sensors.joint_rate_hz)
    start = kin.hand_position(condition.arm, start_q).copy()
    end = np.asarray(dot.position_m) + variation.end_offset_m
    path, phase = hand_path(joint_t, start, end, variation)
    posture = start_q + np.outer(phase, rest + variation.posture_offset - start_q)
    body = None
    if motion is None:
        q_arm = track_path(kin, condition.arm, start_q, path, posture)
        seen = partial(_hands_seen, kin, condition.arm, joint_t)
    else:
        body = BodyTrack(motion, condition.arm, end, joint_t, phase)
        q_arm, seen = _moving_body_reach(
            kin, condition.arm, start_q, motion, phase, (joint_t, path, posture, end)
        )

    joints = np.broadcast_to(rest, (len(joint_t), 2, 4)).copy()
    joints[:, arm] = q_arm
    noisy_joints = joints + rng.normal(0.0, sensors.joint_noise, size=joints.shape)

    vision_t = sample_times(total_s, sensors.vision_rate_hz)
    hands = seen(q_arm, vision_t, rest)
    seen_hands = _observe_points(hands, sensors, rng)
    seen_dots, names = _dots_seen(demonstrator, condition.dots, len(vision_t), rng)
    demo = Demonstration(
        arm=condition.arm,
        gesture=condition.gesture,
        dots_present=condition.dots,
        joint_time_s=joint_t,
        joint_angles=noisy_joints,
        vision_time_s=vision_t,
        hand_positions=seen_hands,
        dot_positions=seen_dots,
        dot_names=names,
    )
    return demo, body


def synthesise_demonstrations(
    scenario: Scenario, *, seed: int | None = None, motion: BodyMotion | None = None
) -> tuple[Demonstration, ...]:
    """All demonstrations of a scenario: ``per_condition`` per condition, in order.

    Parameters
    ----------
    scenario : Scenario
    seed : int, optional
        Overrides ``scenario.seed``. Each condition draws from its own stream
        (see the module docstring), so results are deterministic per seed.
    motion : BodyMotion, optional
        A demonstrator whose trunk and girdle move and whose motion law differs
        (default: the scenario's demonstrator as it is).

    Returns
    -------
    tuple of Demonstration
        ``len(scenario.conditions) * per_condition`` records, grouped by
        condition in ``scenario.conditions`` order.
    """
    return tuple(demo for demo, _ in synthesise_with_bodies(scenario, seed=seed, motion=motion))


def synthesise_with_bodies(
    scenario: Scenario, *, seed: int | None = None, motion: BodyMotion | None = None
) -> tuple[tuple[Demonstration, BodyTrack | None], ...]:
    """:func:`synthesise_demonstrations`, each demonstration with its body's track (None
    for the default, still-bodied demonstrator): what a motion-capture writer needs to
    put markers on a moving trunk and girdle."""
    seed = scenario.seed if seed is None else int(seed)
    spec = scenario.demonstrator
    demonstrator = Demonstrator(
        kinematics=body_kinematics(spec, "demonstrator"),
        rest_posture=np.asarray(spec.rest_posture, dtype=float),
        settings=scenario.demonstrations,
        sensors=scenario.sensors,
        dots=scenario.dots,
        robot=scenario.robot,
        motion=motion,
    )
    demos: list[tuple[Demonstration, BodyTrack | None]] = []
    for condition in scenario.conditions:
        rng = _stream(seed, condition.id)
        demos.extend(
            _reach_and_body(demonstrator, condition, rng)
            for _ in range(demonstrator.settings.per_condition)
        )
    return tuple(demos)
