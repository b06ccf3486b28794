"""The goals of eq. 4 as terms: one class per goal, each owning everything about it.

A goal term knows

- its name (``name``, what each Drake binding and ``results.json`` call it), its key in
  the weights and ``J_terms`` entries (``key``) and its symbol in the paper (``symbol``);
- its exact per-variable costs J on a whole reproduction (eq. 1-3,
  :meth:`GoalTerm.variable_costs`), its weights w (:meth:`GoalTerm.goal_weights`) and
  so its G_i (:meth:`GoalTerm.goal_cost`);
- its knot model (an instance, :meth:`GoalTerm.at_knots`): the targets and weights of
  its squared errors at the program's knots, their residuals and Jacobian over the
  knots, its ramp cost on the knots and its iteratively reweighted least-squares
  weights.

The program and its solvers work on a sequence of terms (:data:`EQ4_TERMS` by
default), never on a goal by name: a new goal is one subclass here, or anywhere else,
passed in ``build_program(goals=...)`` with one more entry in alpha. A term whose
cost cannot change within a candidate (laterality: the moving arm is fixed) has
``varies = False`` and no knot model.

Arrays at the knots: X (K, 4) anatomical knots, rad; P (K, 3) hand positions in W, m;
J (K, 3, 4) = dP/dX per knot, m/rad. A term's errors E have one row per error sample
(``(K, c)`` for a path, ``(O, 3)`` for the end's hand-dot differences).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import ClassVar

import numpy as np

from drake_imit.encoding.weights import GoalWeights, RampLimits, laterality_cost
from drake_imit.reproduction.reference import N_COORDS, N_JOINTS, ConditionReference, fixed_times
from drake_imit.util.goal_layout import GOAL_NAMES


@dataclass(frozen=True)
class Sample:
    """A whole reproduction as eq. 1 scores it, with the reference at its aligned times.

    Attributes
    ----------
    reference : ConditionReference
    arm : str
        The moving robot arm.
    joint_angles : array, shape (T, 4), rad
    hand_path : array, shape (T, 3), m
    joint_reference : array, shape (T, 4), rad
        The reference joint angles at each sample's (aligned) model time.
    hand_reference : array, shape (T, 3), m
        The reference hand path at each sample's (aligned) model time.
    """

    reference: ConditionReference
    arm: str
    joint_angles: np.ndarray
    hand_path: np.ndarray
    joint_reference: np.ndarray
    hand_reference: np.ndarray


def ramp_slope(limits: RampLimits, value: np.ndarray, off_slope: float) -> np.ndarray:
    """The ramp's slope (per unit of ``value``) where it is linear, ``off_slope`` times it
    in the dead zone and in saturation (where it is 0: kept small, not 0, so every
    error stays weighted and the step problem well posed)."""
    span = limits.sigma_max - limits.sigma_min
    linear = (value >= limits.sigma_min) & (value <= limits.sigma_max)
    return np.where(linear, 1.0, off_slope) / span


@dataclass(frozen=True)
class GoalTerm:
    """One goal of eq. 4; an instance is its model at the program's knots.

    The class methods are the exact goal (on a whole reproduction); the instance's
    fields and methods its squared-error model at the knots, what the solvers minimise.
    A subclass sets the class attributes, :meth:`goal_weights`,
    :meth:`variable_costs`, :meth:`target_at`, :meth:`errors` and
    :meth:`error_jacobian`; the rest follows.

    Attributes
    ----------
    target : array
        What the errors are taken against at the knots (shape of the errors).
    weight : array
        The squared errors' weights (broadcast against the errors), 1/unit^2.
    coef : array
        ``alpha_g w / n``: each variable's coefficient in G (the ramp cost).
    ramp : RampLimits
        The ramp f of the errors' unit.
    """

    name: ClassVar[str]
    key: ClassVar[str]
    symbol: ClassVar[str]
    varies: ClassVar[bool] = True
    over_time: ClassVar[bool] = True
    """The error is a mean over the knots (a path), not one sample per variable."""

    target: np.ndarray
    weight: np.ndarray
    coef: np.ndarray
    ramp: RampLimits

    # -- the exact goal (eq. 1-4) -----------------------------------------------------
    @classmethod
    def goal_weights(cls, w: GoalWeights) -> np.ndarray:
        """This goal's weights w (one per variable) from eq. 4's weights."""
        raise NotImplementedError(cls.__name__)

    @classmethod
    def variable_costs(cls, sample: Sample) -> np.ndarray:
        """The per-variable costs J in [0, 1], unweighted (eq. 1-3)."""
        raise NotImplementedError(cls.__name__)

    @classmethod
    def goal_cost(cls, costs: np.ndarray, w: GoalWeights) -> float:
        """G_i: the costs weighted by w and averaged over the variables (eq. 4)."""
        weights = cls.goal_weights(w)
        return float(np.mean(weights * costs)) if np.size(weights) else 0.0

    @classmethod
    def ramp_of(cls, reference: ConditionReference) -> RampLimits:
        """The ramp f of this goal's errors."""
        return reference.position_ramp

    @classmethod
    def target_at(
        cls, reference: ConditionReference, joint_times: np.ndarray, hand_times: np.ndarray
    ) -> np.ndarray:
        """The knot target at the knots' model times: joints (K, 4), hand (K,) seconds."""
        raise NotImplementedError(cls.__name__)

    @classmethod
    def at_knots(
        cls, reference: ConditionReference, alpha_g: float, knot_times: np.ndarray
    ) -> GoalTerm:
        """The knot model on the fixed time base: the least-squares stand-in of this goal's
        alpha-weighted ramp cost, ``coef / span^2`` per squared error (divided by K for a
        path: a mean over the knots)."""
        ramp = cls.ramp_of(reference)
        weights = np.asarray(cls.goal_weights(reference.weights), dtype=float)
        coef = alpha_g * weights / cls.variable_count(reference, weights)
        span = ramp.sigma_max - ramp.sigma_min
        weight = coef / span**2 / len(knot_times) if cls.over_time else coef / span**2
        target = cls.target_at(reference, *fixed_times(knot_times))
        return cls(target=target, weight=weight, coef=coef, ramp=ramp)

    @classmethod
    def variable_count(cls, reference: ConditionReference, weights: np.ndarray) -> int:
        """The n of ``alpha_g w / n``: how many variables G_i averages."""
        return max(np.size(weights), 1)

    # -- the knot model ---------------------------------------------------------------
    def errors(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The signed errors against ``target`` at knots X with hand positions P."""
        raise NotImplementedError(type(self).__name__)

    def error_jacobian(self, X: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(knot (R,), D (R, c, 4))``: error row r depends on knot ``knot[r]`` only, with
        derivative ``D[r]`` (errors (R, c))."""
        raise NotImplementedError(type(self).__name__)

    def with_model(self, weight: np.ndarray, target: np.ndarray | None = None) -> GoalTerm:
        """The same term with other weights (and targets): one Gauss-Newton model."""
        return replace(self, weight=weight, target=self.target if target is None else target)

    def value(self, X: np.ndarray, P: np.ndarray) -> float:
        """``sum weight * E^2``."""
        return np.sum(self.weight * self.errors(X, P) ** 2)

    def add_normal_equations(
        self, H: np.ndarray, g: np.ndarray, X: np.ndarray, P: np.ndarray, J: np.ndarray
    ) -> None:
        """Add this term's Gauss-Newton blocks to H (K, 4, 4) and its half-gradient to g
        (K, 4), in place."""
        E = self.errors(X, P)
        W = np.broadcast_to(self.weight, E.shape)
        knot, D = self.error_jacobian(X, J)
        np.add.at(g, knot, np.einsum("rci,rc->ri", D, W * E))
        np.add.at(H, knot, np.einsum("rci,rc,rcl->ril", D, W, D))

    def residuals(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        """``sqrt(weight) * E``, flattened: ``value = |residuals|^2``."""
        E = self.errors(X, P)
        return (np.sqrt(np.broadcast_to(self.weight, E.shape)) * E).ravel()

    def residual_jacobian(
        self, X: np.ndarray, J: np.ndarray, row0: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """Sparse triplets ``(rows, cols, values)`` of d residuals / d X[1:].ravel() (the
        first knot is the fixed start) from row ``row0``, and the number of rows."""
        knot, D = self.error_jacobian(X, J)
        c = D.shape[1]
        W = np.sqrt(np.broadcast_to(self.weight, (len(knot), c)))
        rows = row0 + c * np.arange(len(knot))[:, None, None] + np.arange(c)[None, :, None]
        cols = 4 * (knot[:, None, None] - 1) + np.arange(4)[None, None, :]
        rows, cols = np.broadcast_arrays(rows, cols)
        free = knot >= 1
        values = (W[:, :, None] * D)[free].ravel()
        return rows[free].ravel(), cols[free].ravel(), values, c * len(knot)

    def ramp_cost(self, E: np.ndarray) -> float:
        """The term's alpha-weighted ramp cost of errors E (eq. 4 on the knots)."""
        if self.over_time:
            return np.dot(self.coef, self.ramp(np.mean(np.abs(E), axis=0)))
        return np.sum(self.coef * self.ramp(np.abs(E)))

    def irls_weight(self, E: np.ndarray, *, off_slope: float, floor_fraction: float) -> np.ndarray:
        """Per-sample weights of the squared errors whose gradient is that of the ramp cost.

        For a term ``c f(mean_k |e_k|)`` in the ramp's linear region the gradient with
        respect to ``e_k`` is ``c / (span K) sign(e_k)``; the weight ``W_k = c / (2 span K
        max(|e_k|, delta))`` gives ``d/de_k sum W_k e_k^2`` the same value (iteratively
        reweighted least squares for a mean absolute error; the quadratic majorises
        ``|e|`` at the current error). ``delta = floor_fraction * sigma_min`` keeps the
        weights finite near zero error. Shape of E, 1/unit^2.
        """
        a = np.abs(E)
        if self.over_time:
            slope = self.coef * ramp_slope(self.ramp, a.mean(axis=0), off_slope) / len(E)
        else:
            slope = self.coef * ramp_slope(self.ramp, a, off_slope)
        return slope / (2.0 * np.maximum(a, floor_fraction * self.ramp.sigma_min))


# -- the four goals of eq. 4 ----------------------------------------------------------
@dataclass(frozen=True)
class _TrackedPath(GoalTerm):
    """A goal that tracks a path of the reference over time: the mean absolute error of each
    of its ``count`` variables (eq. 1), through the ramp named ``ramp_name``."""

    moved: ClassVar[str]
    """The ``Sample`` field of the reproduction's path (T, count)."""
    reference_path: ClassVar[str]
    """The ``Sample`` field of the reference at the aligned times (T, count)."""
    ramp_name: ClassVar[str]
    count: ClassVar[int]
    reference_index: ClassVar[int]
    """Which of ``reference.reference_at``'s (joints, hand) the knot target is."""

    @classmethod
    def ramp_of(cls, reference: ConditionReference) -> RampLimits:
        return getattr(reference, cls.ramp_name)

    @classmethod
    def variable_costs(cls, sample: Sample) -> np.ndarray:
        moved, reference = getattr(sample, cls.moved), getattr(sample, cls.reference_path)
        return cls.ramp_of(sample.reference)(np.mean(np.abs(moved - reference), axis=0))

    @classmethod
    def variable_count(cls, reference: ConditionReference, weights: np.ndarray) -> int:
        return cls.count

    @classmethod
    def target_at(
        cls, reference: ConditionReference, joint_times: np.ndarray, hand_times: np.ndarray
    ) -> np.ndarray:
        return reference.reference_at(joint_times, hand_times)[cls.reference_index]


@dataclass(frozen=True)
class JointAngles(_TrackedPath):
    """G1: the anatomical joint angles against the reference, one variable per joint."""

    name: ClassVar[str] = "joint_angles"
    key: ClassVar[str] = "joint"
    symbol: ClassVar[str] = "G1"
    moved: ClassVar[str] = "joint_angles"
    reference_path: ClassVar[str] = "joint_reference"
    ramp_name: ClassVar[str] = "joint_ramp"
    count: ClassVar[int] = N_JOINTS
    reference_index: ClassVar[int] = 0

    @classmethod
    def goal_weights(cls, w: GoalWeights) -> np.ndarray:
        return w.joint

    def errors(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return X - self.target

    def error_jacobian(self, X: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        K, n = X.shape
        return np.arange(K), np.broadcast_to(np.eye(n), (K, n, n))

    def add_normal_equations(self, H, g, X, P, J) -> None:
        W = np.broadcast_to(self.weight, X.shape)
        g += W * self.errors(X, P)
        idx = np.arange(X.shape[1])
        H[:, idx, idx] += W

    def residual_jacobian(self, X, J, row0):
        K, n = X.shape
        free = np.arange(1, K)
        W = np.sqrt(np.broadcast_to(self.weight, X.shape))
        rows = (row0 + n * free[:, None] + np.arange(n)).ravel()
        cols = (n * (free[:, None] - 1) + np.arange(n)).ravel()
        return rows, cols, W[1:].ravel(), n * K


@dataclass(frozen=True)
class HandPath(_TrackedPath):
    """G2: the hand path against the reference, one variable per coordinate x, y, z."""

    name: ClassVar[str] = "hand_path"
    key: ClassVar[str] = "hand"
    symbol: ClassVar[str] = "G2"
    moved: ClassVar[str] = "hand_path"
    reference_path: ClassVar[str] = "hand_reference"
    ramp_name: ClassVar[str] = "position_ramp"
    count: ClassVar[int] = N_COORDS
    reference_index: ClassVar[int] = 1

    @classmethod
    def goal_weights(cls, w: GoalWeights) -> np.ndarray:
        return w.hand

    def errors(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return P - self.target

    def error_jacobian(self, X: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.arange(len(X)), J

    def add_normal_equations(self, H, g, X, P, J) -> None:
        W = np.broadcast_to(self.weight, P.shape)
        g += np.einsum("kji,kj->ki", J, W * self.errors(X, P))
        H += np.einsum("kji,kj,kjl->kil", J, W, J)


@dataclass(frozen=True)
class HandDot(GoalTerm):
    """G3: the final hand-dot difference against the demonstrated one, one variable per
    dot and coordinate (none without dots). The target is ``dot + mu``."""

    name: ClassVar[str] = "hand_dot"
    key: ClassVar[str] = "dot"
    symbol: ClassVar[str] = "G3"
    over_time: ClassVar[bool] = False

    @classmethod
    def goal_weights(cls, w: GoalWeights) -> np.ndarray:
        return w.dot

    @classmethod
    def variable_costs(cls, sample: Sample) -> np.ndarray:
        reference = sample.reference
        end_differences = sample.hand_path[-1] - reference.dot_positions
        return reference.position_ramp(np.abs(end_differences - reference.dot_reference))

    @classmethod
    def variable_count(cls, reference: ConditionReference, weights: np.ndarray) -> int:
        return max(len(reference.dot_positions), 1) * N_COORDS

    @classmethod
    def target_at(
        cls, reference: ConditionReference, joint_times: np.ndarray, hand_times: np.ndarray
    ) -> np.ndarray:
        return np.asarray(reference.dot_positions, float).reshape(-1, 3) + np.asarray(
            reference.dot_reference, float
        ).reshape(-1, 3)

    @classmethod
    def at_knots(
        cls, reference: ConditionReference, alpha_g: float, knot_times: np.ndarray
    ) -> GoalTerm:
        term = super().at_knots(reference, alpha_g, knot_times)
        return replace(term, weight=term.weight.reshape(-1, 3), coef=term.coef.reshape(-1, 3))

    def errors(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        return P[-1] - self.target

    def error_jacobian(self, X: np.ndarray, J: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.target)
        return np.full(n, len(X) - 1), np.broadcast_to(J[-1], (n, *J[-1].shape))

    def add_normal_equations(self, H, g, X, P, J) -> None:
        if not len(self.weight):
            return
        wd = self.weight.sum(axis=0)
        H[-1] += J[-1].T @ (wd[:, None] * J[-1])
        g[-1] += J[-1].T @ np.sum(self.weight * self.errors(X, P), axis=0)


@dataclass(frozen=True)
class Laterality(GoalTerm):
    """G4: the moving arm against the demonstrated one's probability (constant within a
    candidate, so without a knot model)."""

    name: ClassVar[str] = "laterality"
    key: ClassVar[str] = "laterality"
    symbol: ClassVar[str] = "G4"
    varies: ClassVar[bool] = False

    @classmethod
    def goal_weights(cls, w: GoalWeights) -> np.ndarray:
        return np.float64(w.laterality)

    @classmethod
    def variable_costs(cls, sample: Sample) -> np.ndarray:
        moving_left = 1.0 if sample.arm == "left" else 0.0
        return np.float64(laterality_cost(sample.reference.p_left, moving_left))

    @classmethod
    def goal_cost(cls, costs: np.ndarray, w: GoalWeights) -> float:
        return float(w.laterality * costs)


EQ4_TERMS: tuple[type[GoalTerm], ...] = (JointAngles, HandPath, HandDot, Laterality)
"""Eq. 4's goals, in the order of alpha and G (``util.goal_layout.GOAL_NAMES``)."""

if tuple(term.name for term in EQ4_TERMS) != GOAL_NAMES:  # the files' alpha layout
    raise ImportError("EQ4_TERMS must follow util.goal_layout.GOAL_NAMES")


@dataclass(frozen=True)
class Smoothness:
    """The regulariser ``weight sum_k |x_k+1 - x_k|^2`` over the knots (rad^-2)."""

    name: ClassVar[str] = "smoothness"
    weight: float

    def value(self, X: np.ndarray) -> float:
        return self.weight * np.sum(np.diff(X, axis=0) ** 2)

    def add_gradient(self, g: np.ndarray, X: np.ndarray) -> None:
        """Add half the gradient (K, 4) in place."""
        dX = np.diff(X, axis=0) * self.weight
        g[:-1] -= dX
        g[1:] += dX

    def residuals(self, X: np.ndarray) -> np.ndarray:
        return (np.sqrt(self.weight) * np.diff(X, axis=0)).ravel()

    def residual_jacobian(
        self, X: np.ndarray, row0: int
    ) -> tuple[list[np.ndarray], list[np.ndarray], list[np.ndarray], int]:
        """Triplets of d residuals / d X[1:].ravel() from row ``row0`` (``x_k+1 - x_k``)."""
        K, n = X.shape
        i = np.arange(n * (K - 1))
        s = np.sqrt(self.weight)
        rows = [row0 + i, row0 + i[n:]]
        cols = [i, i[:-n]]
        vals = [np.full(len(i), s), np.full(len(i) - n, -s)]
        return rows, cols, vals, n * (K - 1)
