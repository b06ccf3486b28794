"""One demonstrated condition, encoded: its HMMs, generalised motion and weights (Table I).

It fits the left-right HMMs of the 4 joint angles and of the hand path over the
condition's demonstrations and turns their spreads into the weights w of eq. 3
(:func:`encode_condition`); the ramp f's limits are calibrated once per scenario
(:func:`calibrate_ramps`).

Choices (``docs/method.md``, "Ambiguities"):
- One ramp f, as in the paper: its limits are calibrated once, on the demonstrator
  (whom the paper's sensors measure), and serve both the weights (eq. 3, in the
  demonstrator's space) and the costs of the robot's reproductions (eq. 1-4, against
  references mapped into the robot's space). sigma_min is the sensors' accuracy and
  sigma_max the spread of random arm motion *around the set-up*: properties of the
  sensors and of the scene (the same table, dots and cameras for both bodies), not of
  the body that moves. An error of sigma_max is "as uninformative as random motion
  there"; below it the cost still tells a near miss from a far one. A calibration on
  the robot's own random motion (5.5 cm on the default scenario, against the set-up's
  17.3 cm) saturates the hand-dot term at 5.5 cm: a crossing arm stopped 4.7 cm short
  of the far dot (f = 0.82 per coordinate) would cost almost what ending on the other
  dot, 14 cm away (f = 1), costs; with the set-up's 17.3 cm the two cost 0.23 and 0.80.
- The hand-dot reference (one-state model) is the mean over demonstrations of the
  end-of-motion hand-minus-dot difference, averaged over the final frames in which the
  hand rests (``END_WINDOW_S``), and the dot position averaged over every frame in which
  it was detected (a dot does not move).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from drake_imit.encoding.demonstration import Demonstration, RandomMotion
from drake_imit.encoding.hmm import EncodedVariable, encode_variable
from drake_imit.encoding.weights import (
    GoalWeights,
    RampLimits,
    arm_probability,
    end_point_model,
    end_point_weight,
    laterality_weight,
    sigma_max_from_random_motion,
    weight_from_spread,
)
from drake_imit.io.scenario import ARMS, Condition, Dot, Ramp, Sensors
from drake_imit.util.errors import InputError

END_WINDOW_S = 0.2
"""The end-of-motion hand position is the mean of the vision frames in this last window."""


TIME_BASE_HZ = 50.0
"""Sample rate of the generalised time base that the reproduction stages use."""


@dataclass(frozen=True)
class Ramps:
    """Ramp limits for joint angles (rad) and positions (m) of one body."""

    joint: RampLimits
    position: RampLimits


@dataclass(frozen=True, eq=False)
class EncodedCondition:
    """The encoding of one condition's demonstrations.

    Attributes
    ----------
    condition : Condition
    demonstrations : tuple of Demonstration
    joints : tuple of 4 EncodedVariable
        One left-right HMM per anatomical joint angle of the demonstrated arm.
    hand : EncodedVariable
        The hand-path HMM (x, y, z).
    time_s : array, shape (T,)
        The generalised time base, seconds.
    dot_positions : array, shape (O, 3)
        Mean detected dot positions in W (scenario positions when absent), m.
    dot_mean, dot_std : array, shape (O, 3)
        One-state model of the end hand-minus-dot differences (NaN when absent), m.
    p_left : float
        Fraction of the demonstrations made with the demonstrator's left arm.
    weights : GoalWeights
    """

    condition: Condition
    demonstrations: tuple[Demonstration, ...]
    joints: tuple[EncodedVariable, ...]
    hand: EncodedVariable
    time_s: np.ndarray
    dot_positions: np.ndarray
    dot_mean: np.ndarray
    dot_std: np.ndarray
    p_left: float
    weights: GoalWeights

    @property
    def joint_angles(self) -> np.ndarray:
        """The generalised joint angles (T, 4), anatomical, radians."""
        return np.column_stack([j.values[:, 0] for j in self.joints])

    @property
    def hand_path(self) -> np.ndarray:
        """The generalised hand path (T, 3) in W, metres."""
        return self.hand.values


def _end_of_motion(demo: Demonstration, arm_index: int) -> tuple[np.ndarray, np.ndarray]:
    """Hand position at the end (3,) and mean dot positions (O, 3); NaN where missing."""
    t = demo.vision_time_s
    window = t >= t[-1] - END_WINDOW_S
    hand = demo.hand_positions[window, arm_index]
    ok = np.all(np.isfinite(hand), axis=1)
    end = hand[ok].mean(axis=0) if ok.any() else np.full(3, np.nan)
    dots = np.full((demo.dot_positions.shape[1], 3), np.nan)
    for k in range(dots.shape[0]):
        seen = np.all(np.isfinite(demo.dot_positions[:, k]), axis=1)
        if seen.any():
            dots[k] = demo.dot_positions[seen, k].mean(axis=0)
    return end, dots


def needs_calibration(ramp: Ramp) -> bool:
    """Whether a sigma_max of the ramp is to be calibrated (the file: ``"calibrate"``)."""
    return ramp.joint_sigma_max is None or ramp.position_sigma_max_m is None


def calibrate_ramps(ramp: Ramp, motion: RandomMotion | None) -> Ramps:
    """Ramp limits: sigma_min the sensor accuracy, sigma_max calibrated.

    sigma_max is, as in the paper, the largest standard deviation measured while
    the arms move randomly around the set-up: ``motion``, ``calibration_duration_s``
    of it (``random_motion.random_motion``). A number given in the scenario's
    ``[ramp]`` is used instead; ``motion`` may be None when both are given
    (:func:`needs_calibration`).
    """
    joint_max, position_max = ramp.joint_sigma_max, ramp.position_sigma_max_m
    if needs_calibration(ramp):
        if motion is None:
            raise ValueError("calibrate_ramps: a sigma_max to calibrate needs the random motion")
        if joint_max is None:
            joint_max = sigma_max_from_random_motion(motion.joint_angles.reshape(-1, 8))
        if position_max is None:
            hands = motion.hand_positions.reshape(-1, 6)
            position_max = sigma_max_from_random_motion(hands[np.all(np.isfinite(hands), axis=1)])
    return Ramps(
        joint=RampLimits(ramp.joint_sigma_min, max(joint_max, 1.01 * ramp.joint_sigma_min)),
        position=RampLimits(
            ramp.position_sigma_min_m, max(position_max, 1.01 * ramp.position_sigma_min_m)
        ),
    )


def _hand_paths(demos: Sequence[Demonstration], a: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Per demonstration, the frames where arm ``a``'s hand was detected: time (n,) s, (n, 3) m.

    Raises
    ------
    InputError
        If a demonstration has fewer than 4 such frames.
    """
    hand_demos = []
    for i, d in enumerate(demos):
        ok = np.all(np.isfinite(d.hand_positions[:, a]), axis=1)
        if ok.sum() < 4:
            field = f"{d.condition_id} demonstration {i + 1} hand_positions"
            raise InputError.at(None, field, int(ok.sum()), "at least 4 frames with the hand seen")
        hand_demos.append((d.vision_time_s[ok], d.hand_positions[ok, a]))
    return hand_demos


def _dots_at_the_end(
    demos: Sequence[Demonstration], a: int, dots: Sequence[Dot]
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where the dots are, and where the hand ends relative to each (the dot goals).

    Returns
    -------
    dot_positions : array, shape (n_dots, 3)
        Mean detected position of each dot in W, metres (the scenario's ``dots``
        where a dot was never seen).
    dot_mean, dot_std : arrays, shape (n_dots, 3)
        Mean and spread of the end-of-motion hand minus the dot, metres.
    """
    n_dots = len(dots)
    ends, seen_dots = zip(*(_end_of_motion(d, a) for d in demos), strict=True)
    dot_seen = np.array(
        [dd if dd.shape[0] == n_dots else np.full((n_dots, 3), np.nan) for dd in seen_dots]
    )
    with np.errstate(invalid="ignore"):
        differences = np.array(ends)[:, None, :] - dot_seen  # (n_demos, O, 3)
    models = [end_point_model(differences[:, k], min_std=0.0) for k in range(n_dots)]
    dot_mean = np.array([m for m, _ in models])
    dot_std = np.array([s for _, s in models])
    scenario_dots = np.array([dot.position_m for dot in dots])
    seen = np.isfinite(dot_seen).all(axis=2)  # (n_demos, O)
    count = seen.sum(axis=0)[:, None]
    total = np.where(seen[..., None], dot_seen, 0.0).sum(axis=0)
    dot_positions = np.where(count > 0, total / np.maximum(count, 1), scenario_dots)
    return dot_positions, dot_mean, dot_std


def _weights(
    joints: Sequence[EncodedVariable],
    hand: EncodedVariable,
    dot_std: np.ndarray,
    p_left: float,
    human_ramps: Ramps,
) -> GoalWeights:
    """The weights w of eq. 3 from the spreads of each goal (Table I)."""
    joint, position = human_ramps.joint, human_ramps.position
    return GoalWeights(
        joint=np.array(
            [weight_from_spread(j.sigma, joint.sigma_min, joint.sigma_max)[0] for j in joints]
        ),
        hand=weight_from_spread(hand.sigma, position.sigma_min, position.sigma_max),
        dot=np.array(
            [end_point_weight(s, position.sigma_min, position.sigma_max) for s in dot_std]
        ),
        laterality=laterality_weight(p_left),
    )


def encode_condition(
    condition: Condition,
    demonstrations: tuple[Demonstration, ...],
    human_ramps: Ramps,
    *,
    sensors: Sensors,
    dots: Sequence[Dot],
    seed: int,
) -> EncodedCondition:
    """Encode one condition's demonstrations and compute its weights (eq. 3, Table I).

    ``sensors`` give the accuracy the HMMs assume, ``dots`` the scenario's dots (where
    one is never seen), ``seed`` the HMMs' ``random_state``.

    Raises
    ------
    InputError
        If there are fewer than 2 demonstrations, or the hand is never detected.
    """
    demos = tuple(d for d in demonstrations if d.condition_id == condition.id)
    if len(demos) < 2:
        raise InputError.at(None, f"demonstrations[{condition.id}]", len(demos), "at least 2")
    a = ARMS.index(condition.arm)
    duration = float(np.mean([d.joint_time_s[-1] - d.joint_time_s[0] for d in demos]))
    time_s = np.linspace(0.0, duration, max(2, round(duration * TIME_BASE_HZ) + 1))
    joints = tuple(
        encode_variable(
            [(d.joint_time_s, d.joint_angles[:, a, i : i + 1]) for d in demos],
            kind="joint",
            noise_std=sensors.joint_noise,
            time_base_s=time_s,
            random_state=seed,
        )
        for i in range(4)
    )
    hand = encode_variable(
        _hand_paths(demos, a),
        kind="position",
        noise_std=sensors.vision_noise_m,
        time_base_s=time_s,
        random_state=seed,
    )
    dot_positions, dot_mean, dot_std = _dots_at_the_end(demos, a, dots)
    p_left = arm_probability([d.arm for d in demos])
    weights = _weights(joints, hand, dot_std, p_left, human_ramps)
    return EncodedCondition(
        condition=condition,
        demonstrations=demos,
        joints=joints,
        hand=hand,
        time_s=time_s,
        dot_positions=dot_positions,
        dot_mean=dot_mean,
        dot_std=dot_std,
        p_left=p_left,
        weights=weights,
    )
