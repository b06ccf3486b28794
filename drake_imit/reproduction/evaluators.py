"""The reproduction program's terms, written once: vectorised evaluators over all knots.

Every solver uses these and nothing else for the objective and the nonlinear
constraints:

- :class:`LeastSquaresTerms` is the least-squares objective (the joint,
  hand-path, hand-dot and smoothness terms) with its value, gradient, residuals,
  residual Jacobian and Gauss-Newton model. The Drake program binds its value and
  gradient (SNOPT, IPOPT, NLopt), ``scipy.optimize.least_squares`` takes its
  residuals, and the Gauss-Newton SQP its model; the exact eq. 4 is the same terms
  re-weighted and re-aligned (``gauss_newton.Objective``: an outer loop that only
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

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse

from drake_imit.robot.clearance import CollisionModel, TableClearance
from drake_imit.robot.robot_model import ArmKinematics


@dataclass(frozen=True)
class LeastSquaresTerms:
    """The least-squares objective over the moving arm's knots::

        sum_k sum_i wj_ki (x_ki - tj_ki)^2 + sum_k sum_j wh_kj (p_kj - th_kj)^2
      + sum_o sum_j wd_oj (p_Kj - td_oj)^2 + ws sum_k |x_k+1 - x_k|^2

    with p_k the hand position at knot k. All joint quantities anatomical (rad);
    positions in W (m). The weights are per knot and coordinate, or one row that
    holds at every knot.

    Attributes
    ----------
    knot_times : array, shape (K,), seconds
    joint_target : array, shape (K, 4), radians
    joint_weight : array, shape (4,) or (K, 4), 1/rad^2
    hand_target : array, shape (K, 3), metres
    hand_weight : array, shape (3,) or (K, 3), 1/m^2
    dot_target : array, shape (O, 3), metres
        Where eq. 4's hand-dot term wants the final hand: ``dot + mu``.
    dot_weight : array, shape (O, 3), 1/m^2
    smooth_weight : float
        Coefficient of each squared knot difference, 1/rad^2.
    """

    knot_times: np.ndarray
    joint_target: np.ndarray
    joint_weight: np.ndarray
    hand_target: np.ndarray
    hand_weight: np.ndarray
    dot_target: np.ndarray
    dot_weight: np.ndarray
    smooth_weight: float

    @property
    def knots(self) -> int:
        return len(self.knot_times)

    def value(self, X: np.ndarray, P: np.ndarray) -> float:
        """The objective at knots X (K, 4) rad with hand positions P (K, 3) m."""
        joint = np.sum(self.joint_weight * (X - self.joint_target) ** 2)
        hand = np.sum(self.hand_weight * (P - self.hand_target) ** 2)
        dot = np.sum(self.dot_weight * (P[-1] - self.dot_target) ** 2)
        smooth = self.smooth_weight * np.sum(np.diff(X, axis=0) ** 2)
        return float(joint + hand + dot + smooth)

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
            ``sum w (d e / d x_k)' (d e / d x_k)`` of the joint, hand and hand-dot
            residuals at each knot (the objective's Hessian is 2 H plus the
            smoothness, up to second derivatives of P).
        g : array, shape (K, 4)
            Half the objective's gradient (without the smoothness unless ``smooth``).
        """
        wj = np.broadcast_to(self.joint_weight, X.shape)
        wh = np.broadcast_to(self.hand_weight, P.shape)
        g = wj * (X - self.joint_target)
        g += np.einsum("kji,kj->ki", J, wh * (P - self.hand_target))
        H = np.einsum("kji,kj,kjl->kil", J, wh, J)
        idx = np.arange(X.shape[1])
        H[:, idx, idx] += wj
        if len(self.dot_weight):
            wd = self.dot_weight.sum(axis=0)
            H[-1] += J[-1].T @ (wd[:, None] * J[-1])
            g[-1] += J[-1].T @ np.sum(self.dot_weight * (P[-1] - self.dot_target), axis=0)
        if smooth:
            dX = np.diff(X, axis=0) * self.smooth_weight
            g[:-1] -= dX
            g[1:] += dX
        return H, g

    def gradient(self, X: np.ndarray, P: np.ndarray, J: np.ndarray) -> np.ndarray:
        """d value / d X (K, 4) at knots X with hand P and its Jacobians J (K, 3, 4)."""
        return 2.0 * self.gauss_newton(X, P, J)[1]

    def residuals(self, X: np.ndarray, P: np.ndarray) -> np.ndarray:
        """The residuals r with ``value = |r|^2``: joint (4K), hand (3K), hand-dot (3 O),
        smoothness (4 (K - 1)), in that order."""
        wj = np.broadcast_to(self.joint_weight, X.shape)
        wh = np.broadcast_to(self.hand_weight, P.shape)
        return np.concatenate(
            [
                (np.sqrt(wj) * (X - self.joint_target)).ravel(),
                (np.sqrt(wh) * (P - self.hand_target)).ravel(),
                (np.sqrt(self.dot_weight) * (P[-1] - self.dot_target)).ravel(),
                (np.sqrt(self.smooth_weight) * np.diff(X, axis=0)).ravel(),
            ]
        )

    def residual_jacobian(self, X: np.ndarray, J: np.ndarray) -> scipy.sparse.csr_matrix:
        """d residuals / d X[1:].ravel(): the sparse Jacobian over the free knots (the first
        knot is the fixed start), rows in the order of :meth:`residuals`."""
        K, n = X.shape
        nd = len(self.dot_weight)
        wj = np.sqrt(np.broadcast_to(self.joint_weight, X.shape))
        wh = np.sqrt(np.broadcast_to(self.hand_weight, (K, 3)))
        free = np.arange(1, K)
        col = n * (free[:, None] - 1) + np.arange(n)  # (K-1, n): the columns of knot k
        rows, cols, vals = [], [], []
        rows.append((n * free[:, None] + np.arange(n)).ravel())  # joint: diagonal
        cols.append(col.ravel())
        vals.append(wj[1:].ravel())
        r0 = n * K  # hand: 3 rows per knot, n columns each
        rh = r0 + 3 * free[:, None, None] + np.arange(3)[None, :, None]
        rh, ch = np.broadcast_arrays(rh, col[:, None, :])
        rows.append(rh.ravel())
        cols.append(ch.ravel())
        vals.append((wh[1:, :, None] * J[1:]).ravel())
        r1 = r0 + 3 * K  # hand-dot: 3 rows per dot, on the last knot
        rd, cd = np.broadcast_arrays(
            r1 + np.arange(3 * nd).reshape(nd, 3)[:, :, None], col[-1][None, None, :]
        )
        rows.append(rd.ravel())
        cols.append(cd.ravel())
        vals.append((np.sqrt(self.dot_weight)[:, :, None] * J[-1][None]).ravel())
        r2 = r1 + 3 * nd  # smoothness: x_k+1 - x_k, k = 0 .. K-2
        i = np.arange(n * (K - 1))
        ss = np.sqrt(self.smooth_weight)
        rows += [r2 + i, r2 + i[n:]]
        cols += [i, i[:-n]]
        vals += [np.full(len(i), ss), np.full(len(i) - n, -ss)]
        return scipy.sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(r2 + n * (K - 1), n * (K - 1)),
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
