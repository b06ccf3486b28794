"""The reproduction program's terms, written once: vectorised evaluators over all knots.

Every solver uses these and nothing else for the objective and the nonlinear
constraints:

- :class:`LeastSquaresTerms` is the least-squares objective (the goal terms'
  knot models, :mod:`terms`, and the smoothness) with its value, gradient, residuals,
  residual Jacobian and Gauss-Newton model. The Drake program binds its value and
  gradient (SNOPT, IPOPT, NLopt), ``scipy.optimize.least_squares`` takes its
  residuals, and the Gauss-Newton SQP its model; the exact eq. 4 is the same terms
  re-weighted and re-aligned (``objective.Objective``: an outer loop that only
  changes the weights and targets).
- :class:`TableRows` keeps the moving arm above the table: the height of every
  clearance point above its bound (``clearance.TableClearance``), reduced to the
  lowest point of each shape (a box's lowest point is a corner; one row per shape
  and knot).
- :class:`CollisionRows` keeps it off the torso and the other arm: Drake's
  ``MinimumDistanceLowerBoundConstraint`` per knot (its penalty, <= 1 feasible), in
  the moving arm's anatomical angles; a knot whose double-valued penalty is 0 (no pair
  within the influence distance) gets a zero gradient without an AutoDiff evaluation.

All arrays are over the moving arm's anatomical knots X (K, 4) rad; the first knot
is the fixed start, so the constraint rows start at knot 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np
import scipy.sparse

from drake_imit.reproduction.terms import GoalTerm, Smoothness
from drake_imit.robot.clearance import CollisionModel, TableClearance
from drake_imit.robot.robot_model import ArmKinematics


@dataclass(frozen=True)
class LeastSquaresTerms:
    """The least-squares objective over the moving arm's knots: the goals' squared errors
    and the smoothness regulariser::

        sum_g sum_r weight_g,r e_g,r(X)^2 + ws sum_k |x_k+1 - x_k|^2

    with each goal's errors e_g those of its knot model (:mod:`terms`: joint angles
    against their targets, the hand path, the final hand against ``dot + mu``).

    Attributes
    ----------
    knot_times : array, shape (K,), seconds
    goals : tuple of GoalTerm
        The knot models of the goals that vary within a candidate, in eq. 4's order.
    smoothness : Smoothness
    """

    knot_times: np.ndarray
    goals: tuple[GoalTerm, ...]
    smoothness: Smoothness

    @property
    def knots(self) -> int:
        return len(self.knot_times)

    @property
    def smooth_weight(self) -> float:
        """Coefficient of each squared knot difference, 1/rad^2."""
        return self.smoothness.weight

    def goal(self, kind: type[GoalTerm]) -> GoalTerm:
        """The knot model of one goal, by its class."""
        for goal in self.goals:
            if isinstance(goal, kind):
                return goal
        raise KeyError(kind.name)

    def with_goals(self, goals: tuple[GoalTerm, ...]) -> LeastSquaresTerms:
        """The same objective with other knot models (one Gauss-Newton model's weights)."""
        return replace(self, goals=tuple(goals))

    def value(self, X: np.ndarray, P: np.ndarray) -> float:
        """The objective at knots X (K, 4) rad with hand positions P (K, 3) m."""
        total = 0.0
        for goal in self.goals:
            total = total + goal.value(X, P)
        return float(total + self.smoothness.value(X))

    def gauss_newton(
        self, X: np.ndarray, P: np.ndarray, J: np.ndarray, *, smooth: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """The knots' Gauss-Newton blocks of the goal terms (smoothness left out) and the
        objective's half-gradient.

        Parameters
        ----------
        X : array, shape (K, 4), rad
        P : array, shape (K, 3), m
        J : array, shape (K, 3, 4), m/rad
            d P / d X per knot.

        Returns
        -------
        H : array, shape (K, 4, 4)
            ``sum w (d e / d x_k)' (d e / d x_k)`` of the goals' residuals at each knot
            (the objective's Hessian is 2 H plus the smoothness, up to second
            derivatives of P).
        g : array, shape (K, 4)
            Half the objective's gradient (without the smoothness unless ``smooth``).
        """
        H = np.zeros((len(X), X.shape[1], X.shape[1]))
        g = np.zeros(X.shape)
        for goal in self.goals:
            goal.add_normal_equations(H, g, X, P, J)
        if smooth:
            self.smoothness.add_gradient(g, X)
        return H, g

    def gradient(self, X: np.ndarray, P: np.ndarray, J: np.ndarray) -> np.ndarray:
        """d value / d X (K, 4) at knots X with hand P and its Jacobians J (K, 3, 4)."""
        return 2.0 * self.gauss_newton(X, P, J)[1]

    def residuals(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The residuals r with ``value = |r|^2``: each goal's in turn, then the
        smoothness (4 (K - 1))."""
        parts = [goal.residuals(X, P) for goal in self.goals]
        return np.concatenate([*parts, self.smoothness.residuals(X)])

    def residual_jacobian(self, X: np.ndarray, J: np.ndarray) -> scipy.sparse.csr_matrix:
        """d residuals / d X[1:].ravel(): the sparse Jacobian over the free knots (the first
        knot is the fixed start), rows in the order of :meth:`residuals`."""
        K, n = X.shape
        rows, cols, vals, row0 = [], [], [], 0
        for goal in self.goals:
            r, c, v, count = goal.residual_jacobian(X, J, row0)
            rows.append(r)
            cols.append(c)
            vals.append(v)
            row0 += count
        r, c, v, count = self.smoothness.residual_jacobian(X, row0)
        rows += r
        cols += c
        vals += v
        return scipy.sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(row0 + count, n * (K - 1)),
        )


@dataclass(frozen=True)
class TableRows:
    """The moving arm above the table: one row per clearance shape and knot (knots 1..K-1).

    Attributes
    ----------
    kinematics : ArmKinematics
    arm : str
    table : TableClearance
    groups : array of int, shape (N,)
        The shape (row) of each clearance point.
    """

    kinematics: ArmKinematics
    arm: str
    table: TableClearance
    groups: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        labels = list(dict.fromkeys(self.table.labels))
        object.__setattr__(
            self, "groups", np.array([labels.index(label) for label in self.table.labels])
        )

    @property
    def per_knot(self) -> int:
        """Rows per knot: the number of clearance shapes."""
        return int(self.groups.max()) + 1

    def values(self, X: np.ndarray) -> np.ndarray:
        """Heights (K - 1, S) m of each shape's lowest point above its bound at knots X."""
        M = self.table.margins(self.kinematics, self.arm, X[1:])
        S = self.per_knot
        out = np.full((len(M), S), np.inf)
        np.minimum.at(out, (slice(None), self.groups), M)
        return out

    def lowest(self, M: np.ndarray, JM: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Each shape's lowest point (n, S) and its derivatives (n, S, 4) from the margins
        (n, N) m and derivatives (n, N, 4) m/rad of every clearance point at n knots."""
        S = self.per_knot
        # the lowest point of each shape: sort the points by (shape, margin), take the first
        order = np.lexsort((M, np.broadcast_to(self.groups, M.shape)), axis=-1)
        first = np.searchsorted(self.groups[order[0]], np.arange(S))
        lowest = order[:, first]  # (K - 1, S) point indices
        values = np.take_along_axis(M, lowest, axis=1)
        jacobians = np.take_along_axis(JM, lowest[:, :, None], axis=1)
        return values, jacobians


@dataclass(frozen=True)
class CollisionRows:
    """The minimum-distance constraint of the moving arm at knots 1..K-1 (penalty <= 1).

    Attributes
    ----------
    collision : CollisionModel
    plant_positions : callable
        Anatomical knots (K, 4) -> plant positions (K, nq) (``ReproductionProgram``).
    moving_index : array of int, shape (4,)
    sign : array, shape (4,)
        d q_urdf / d q_anat of the moving arm.
    """

    collision: CollisionModel
    plant_positions: object
    moving_index: np.ndarray
    sign: np.ndarray

    def at(self, q_plant: np.ndarray) -> tuple[float, np.ndarray]:
        """The penalty at plant positions q (nq,) and its gradient (4,) per rad of the moving
        arm's anatomical angles."""
        value, gradient = self.collision.value_and_gradient(q_plant)
        return value, gradient[self.moving_index] * self.sign

    def values(self, X: np.ndarray) -> np.ndarray:
        """Penalties (K - 1,) at knots X (K, 4) rad."""
        Q = self.plant_positions(X)
        return np.array([self.collision.value(q) for q in Q[1:]])

    def values_and_jacobians(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Penalties (K - 1,) and their gradients (K - 1, 4) per rad at knots X (K, 4) rad."""
        Q = self.plant_positions(X)
        values = np.zeros(len(X) - 1)
        gradients = np.zeros((len(X) - 1, X.shape[1]))
        for k in range(1, len(X)):
            value = self.collision.value(Q[k])
            if value > 0.0:  # some pair within the influence distance
                value, gradients[k - 1] = self.at(Q[k])
            values[k - 1] = value
        return values, gradients
