"""The paper's reproduction method (Section IV): the baseline the Drake program must beat.

1. Resolved-rate inverse kinematics with the damped Jacobian pseudo-inverse and a
   null-space pull to the middle of each joint's range::

       T+ = T^T (T T^T + lambda^2 I)^-1
       thetadot_c = T+ xdot + k (I - T+ T) (theta_r - theta)

   where ``xdot`` is the candidate hand path's velocity plus a feedback term on
   the hand's position error (so the roll-out does not drift), and
   ``theta_r`` the middle of the joint range. The damping (lambda ~ 1e-2 m) keeps
   the step bounded near the almost straight arm (``docs/prototype_findings.md``).
2. Blend with the demonstrated joint velocities (eq. 6):
   ``thetadot = gamma thetadot_c + (1 - gamma) thetadot_d``, joint angles kept
   inside their limits.
3. Gradient descent on gamma from gamma = 0 to a local optimum of J_tot: the best
   gamma found is kept, so the result is never worse than gamma = 0.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from drake_imit.reproduction.candidates import Candidate
from drake_imit.reproduction.cost import goal_costs, total_cost
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.robot.robot_model import ArmLimits


@dataclass(frozen=True)
class BaselineSettings:
    """Gains of the resolved-rate IK and of the gamma descent.

    Attributes
    ----------
    null_space_gain : float
        k, 1/s: pull of the null-space term towards mid-range.
    position_gain : float
        1/s: feedback on the hand-position error.
    damping_m : float
        lambda of the damped pseudo-inverse, metres.
    gamma_step : float
        Finite-difference and initial step of the gamma descent.
    gamma_tolerance : float
        The descent stops when its step falls below this.
    max_evaluations : int
        At most this many roll-outs per descent.
    """

    null_space_gain: float = 2.0
    position_gain: float = 20.0
    damping_m: float = 1e-2
    gamma_step: float = 0.1
    gamma_tolerance: float = 0.01
    max_evaluations: int = 12


@dataclass(frozen=True)
class BaselineResult:
    """The baseline's reproduction of one candidate under one goal preference.

    Attributes
    ----------
    gamma : float
        The gamma of eq. 6 the descent ended at, in [0, 1].
    joint_angles : array, shape (T, 4)
        Anatomical joint angles of the moving arm, radians, on the reference's time base.
    hand_path : array, shape (T, 3)
        Its hand positions in W, metres.
    goal_costs : array, shape (4,)
    J_tot : float
    evaluations : int
        Roll-outs the descent used.
    time_s : float
        Wall time of the descent, seconds.
    """

    gamma: float
    joint_angles: np.ndarray
    hand_path: np.ndarray
    goal_costs: np.ndarray
    J_tot: float
    evaluations: int
    time_s: float


def pseudo_inverse_velocity(
    jacobian: np.ndarray,
    hand_velocity: np.ndarray,
    q: np.ndarray,
    q_middle: np.ndarray,
    *,
    null_space_gain: float,
    damping_m: float,
) -> np.ndarray:
    """thetadot_c = T+ xdot + k (I - T+ T)(theta_r - theta) (4,), rad/s.

    Parameters
    ----------
    jacobian : array, shape (3, 4)
        T, the hand's translational Jacobian, m/rad.
    hand_velocity : array, shape (3,)
        xdot, the requested hand velocity, m/s.
    q, q_middle : array, shape (4,)
        Current joint angles and the middle of the ranges, radians.
    """
    J = np.asarray(jacobian, dtype=float)
    pinv = np.linalg.solve(J @ J.T + damping_m**2 * np.eye(3), J).T  # damped T+ (n, 3)
    to_middle = np.asarray(q_middle, dtype=float) - q  # g(theta) = theta_r - theta
    return pinv @ hand_velocity + null_space_gain * (to_middle - pinv @ (J @ to_middle))


def roll_out(
    kinematics,
    candidate: Candidate,
    reference: ConditionReference,
    rest_posture: np.ndarray,
    limits: ArmLimits,
    gamma: float,
    settings: BaselineSettings = BaselineSettings(),
) -> tuple[np.ndarray, np.ndarray]:
    """Integrate eq. 6 along the reference time base for one gamma.

    Returns
    -------
    joint_angles : array, shape (T, 4), radians
    hand_path : array, shape (T, 3), metres
    """
    time_s = reference.time_s
    path = candidate.hand_path
    demo_velocity = np.gradient(reference.joint_reference, time_s, axis=0)
    q = limits.clip(np.asarray(rest_posture, dtype=float))
    Q = np.empty((len(time_s), 4))
    H = np.empty((len(time_s), 3))
    dt = np.diff(time_s)
    path_velocity = np.diff(path, axis=0) / dt[:, None]
    for k in range(len(time_s)):
        Q[k] = q
        if gamma == 0.0:  # pure joint-space imitation: no IK needed
            if k + 1 < len(time_s):
                q = limits.clip(q + dt[k] * demo_velocity[k])
            continue
        H[k], J = kinematics.hand_position_and_jacobian(candidate.arm, q)
        if k + 1 == len(time_s):
            break
        xdot = path_velocity[k] + settings.position_gain * (path[k] - H[k])
        qdot_c = pseudo_inverse_velocity(
            J,
            xdot,
            q,
            limits.middle,
            null_space_gain=settings.null_space_gain,
            damping_m=settings.damping_m,
        )
        q = limits.clip(q + dt[k] * (gamma * qdot_c + (1.0 - gamma) * demo_velocity[k]))
    if gamma == 0.0:
        H = kinematics.hand_positions(candidate.arm, Q)
    return Q, H


def descend_gamma(
    cost_of: Callable[[float], float], settings: BaselineSettings = BaselineSettings()
) -> tuple[float, float, int]:
    """Projected gradient descent on gamma in [0, 1], from gamma = 0.

    The gradient is a finite difference (one-sided at the bounds); a step that
    does not lower the cost is halved. The best gamma seen is returned, so the
    result is never worse than gamma = 0.

    Returns
    -------
    gamma, cost, evaluations
    """
    cache: dict[float, float] = {}

    def f(gamma: float) -> float:
        gamma = round(min(max(gamma, 0.0), 1.0), 9)
        if gamma not in cache:
            cache[gamma] = cost_of(gamma)
        return cache[gamma]

    h = settings.gamma_step
    gamma, best = 0.0, f(0.0)
    step = settings.gamma_step
    while step >= settings.gamma_tolerance and len(cache) + 2 <= settings.max_evaluations:
        ahead = gamma + h if gamma + h <= 1.0 else gamma - h
        slope = (f(ahead) - best) / (ahead - gamma)
        if slope == 0.0:
            break
        trial = min(max(gamma - np.sign(slope) * step, 0.0), 1.0)
        if trial != gamma and f(trial) < best:
            gamma, best = trial, f(trial)
            step *= 1.5
        else:
            step *= 0.5
        h = max(min(h, step), settings.gamma_tolerance / 2)
    return gamma, best, len(cache)


class Rollouts:
    """The roll-outs of one candidate, memoised by gamma.

    A roll-out does not depend on the goal preference, only its cost does, so
    the gamma descents of every preference setting share these.

    Parameters are those of :func:`roll_out`.
    """

    def __init__(
        self,
        kinematics,
        candidate: Candidate,
        reference: ConditionReference,
        rest_posture: np.ndarray,
        limits: ArmLimits,
        settings: BaselineSettings = BaselineSettings(),
    ) -> None:
        self.kinematics = kinematics
        self.candidate = candidate
        self.reference = reference
        self.rest_posture = np.asarray(rest_posture, dtype=float)
        self.limits = limits
        self.settings = settings
        self._rollouts: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._costs: dict[tuple[float, bool], np.ndarray] = {}

    def motion(self, gamma: float) -> tuple[np.ndarray, np.ndarray]:
        """Joint angles (T, 4) and hand path (T, 3) of the roll-out with ``gamma``."""
        key = round(float(gamma), 9)
        if key not in self._rollouts:
            self._rollouts[key] = roll_out(
                self.kinematics,
                self.candidate,
                self.reference,
                self.rest_posture,
                self.limits,
                key,
                self.settings,
            )
        return self._rollouts[key]

    def goal_costs(self, gamma: float, *, exact: bool) -> np.ndarray:
        """G (4,) of the roll-out; ``exact`` uses the Viterbi alignment (eq. 1)."""
        key = (round(float(gamma), 9), exact)
        if key not in self._costs:
            Q, H = self.motion(gamma)
            self._costs[key] = goal_costs(
                self.reference, self.candidate.arm, self.reference.time_s, Q, H, exact=exact
            )
        return self._costs[key]


def reproduce_baseline(rollouts: Rollouts, alpha: np.ndarray) -> BaselineResult:
    """The paper's reproduction of one candidate under goal preference ``alpha``.

    The gamma descent runs on the fixed-time-base cost (the optimiser's view,
    cheap and smooth in gamma); the result is scored with the exact cost, and
    gamma = 0 is kept instead if it is better on the exact cost too.
    """
    start = time.perf_counter()
    alpha = np.asarray(alpha, dtype=float)
    gamma, _, evaluations = descend_gamma(
        lambda g: total_cost(alpha, rollouts.goal_costs(g, exact=False)), rollouts.settings
    )
    if total_cost(alpha, rollouts.goal_costs(0.0, exact=True)) < total_cost(
        alpha, rollouts.goal_costs(gamma, exact=True)
    ):
        gamma = 0.0
    Q, H = rollouts.motion(gamma)
    G = rollouts.goal_costs(gamma, exact=True)
    return BaselineResult(
        gamma=gamma,
        joint_angles=Q,
        hand_path=H,
        goal_costs=G,
        J_tot=total_cost(alpha, G),
        evaluations=evaluations,
        time_s=time.perf_counter() - start,
    )


def reach_motion(time_s: np.ndarray, rest: np.ndarray, posture: np.ndarray) -> np.ndarray:
    """A minimum-jerk joint motion (T, 4) rad from ``rest`` to ``posture`` over ``time_s``."""
    from drake_imit.encoding.demonstrations import minimum_jerk

    t = np.asarray(time_s, dtype=float)
    s = minimum_jerk((t - t[0]) / (t[-1] - t[0]))[:, None]
    return np.asarray(rest, dtype=float) + s * (np.asarray(posture) - np.asarray(rest))


def other_starts(rollouts: Rollouts, result: BaselineResult) -> tuple[np.ndarray, ...]:
    """Further starts (joint angles (T, 4) rad) for a program warm-started from ``result``:
    the gamma descent's own start, gamma = 0 (the demonstrated joint motion), unless the
    result is that roll-out, and a minimum-jerk reach from rest to the result's final
    posture (:func:`reach_motion`: the result's goal, reached the way a human reach goes).
    The IK's roll-outs (gamma > 0) carry its postures into the table, and restoring them
    can end in a worse basin of the saturating ramps; on the default scenario the three
    starts end within 1 % of a 10-start multi-start on 31 of 32 candidates, the first two
    on 29, the first alone on 18 (``docs/solvers.md``, "Three starts")."""
    return tuple(Q for _, Q in named_other_starts(rollouts, result))


def named_other_starts(
    rollouts: Rollouts, result: BaselineResult
) -> tuple[tuple[str, np.ndarray], ...]:
    """:func:`other_starts` with their names (``"gamma = 0"``, ``"minimum-jerk reach"``)."""
    reach = reach_motion(rollouts.reference.time_s, rollouts.rest_posture, result.joint_angles[-1])
    gamma_zero = (("gamma = 0", rollouts.motion(0.0)[0]),) if result.gamma != 0.0 else ()
    return (*gamma_zero, ("minimum-jerk reach", reach))
