"""The step QP of the Gauss-Newton SQP as one dense QP, solved by DAQP (a dual active-set
method for small dense QPs: Arnström, Bemporad and Axehill, IEEE TAC 2022).

The QP is ``min 1/2 y' H y + f' y`` over the knots y = Y.ravel() (4K,), knot-major,
subject to the joint limits (simple bounds), the motion rows (velocity and acceleration
limits, the held end) and each knot's linearised rows (table, collision, end reach).
:class:`DenseStepQP` keeps what is constant within a program (the bounds, the motion
rows, the scatter of the per-knot costs into H) and assembles the rest per solve;
:func:`kkt_residual` is the optimality certificate a solution is tested by.
"""

from __future__ import annotations

from dataclasses import dataclass

import daqp
import numpy as np

DAQP_SETTINGS = {"primal_tol": 1e-10, "dual_tol": 1e-12, "iter_limit": 5000}
"""DAQP's settings. An active-set method solves the equality-constrained QP of its final
active set exactly (to rounding); ``primal_tol`` is how far a row may be broken and
still count as met (DAQP's default 1e-6 is looser than the 1e-8 Clarabel met the rows
to), ``dual_tol`` how negative a multiplier may be."""


DAQP_EXIT = {
    1: "Optimal",
    2: "SoftOptimal",
    -1: "Infeasible",
    -2: "Cycling",
    -3: "Unbounded",
    -4: "IterationLimit",
    -5: "NonConvex",
    -6: "OverdeterminedInitial",
}
"""DAQP's exit flags by name (its documentation, "Exit flags")."""


EQUALITY, INEQUALITY = 5, 0
"""DAQP's constraint senses: an equality (lower = upper) and a two-sided inequality."""


@dataclass(frozen=True)
class DenseQP:
    """One QP ``min 1/2 y'Hy + f'y`` s.t. ``lower <= (y, A y) <= upper``: the first
    ``len(y)`` bounds are simple bounds, the rest bound the rows of A."""

    H: np.ndarray
    f: np.ndarray
    A: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def solve(self) -> tuple[np.ndarray | None, np.ndarray, str]:
        """The minimiser (or None), its multipliers (one per bound, simple bounds first;
        positive at an upper bound, negative at a lower one) and DAQP's status name."""
        sense = np.where(self.lower == self.upper, EQUALITY, INEQUALITY).astype(np.intc)
        x, _, flag, info = daqp.solve(
            self.H, self.f, self.A, self.upper, self.lower, sense, **DAQP_SETTINGS
        )
        status = DAQP_EXIT.get(int(flag), f"exit flag {flag}")
        if flag != 1:
            return None, np.zeros(len(self.upper)), status
        return np.asarray(x, dtype=float), np.asarray(info["lam"], dtype=float), status


def kkt_residual(qp: DenseQP, x: np.ndarray, lam: np.ndarray) -> dict[str, float]:
    """How far (x, lam) is from satisfying the QP's KKT conditions: stationarity
    ``H x + f + [I; A]' lam``, primal feasibility, the multipliers' signs and
    complementary slackness (each the largest violation, in the QP's own units)."""
    n = len(x)
    rows = np.concatenate([x, qp.A @ x])
    gradient = qp.H @ x + qp.f + lam[:n] + qp.A.T @ lam[n:]
    below, above = qp.lower - rows, rows - qp.upper
    # a positive multiplier pushes down from an upper bound, a negative one up from a lower
    # (a multiplier at an infinite bound is a sign violation, not a complementarity one)
    upper_gap = np.where(np.isfinite(qp.upper), qp.upper - rows, 0.0)
    lower_gap = np.where(np.isfinite(qp.lower), rows - qp.lower, 0.0)
    pos, neg = np.maximum(lam, 0.0), np.maximum(-lam, 0.0)
    return {
        "stationarity": float(np.max(np.abs(gradient))),
        "primal": float(max(np.max(below, initial=0.0), np.max(above, initial=0.0), 0.0)),
        "sign": float(
            max(
                np.max(np.where(np.isinf(qp.upper), pos, 0.0), initial=0.0),
                np.max(np.where(np.isinf(qp.lower), neg, 0.0), initial=0.0),
            )
        ),
        "complementarity": float(
            max(
                np.max(np.abs(pos * upper_gap), initial=0.0),
                np.max(np.abs(neg * lower_gap), initial=0.0),
            )
        ),
    }


class DenseStepQP:
    """The step QP's constant parts over K knots and its assembly per solve.

    The cost is a per-knot term over ``(y_k-1, y_k)`` ((8, 8) ``H8[k]``, (8,) ``b8[k]``,
    k >= 1) plus one over ``y_0`` ((4, 4), (4,)); the rows are the motion rows ``|D y| <=
    bound`` (held fixed) and, at the active knots, each knot's rows ``lb <= A_k y_k <=
    ub``. The assembly is vectorised over the knots: each Hessian entry is summed in the
    order a sum over the pairs would (pair k's, then pair k + 1's, then y_0's term).
    """

    def __init__(
        self, lower: np.ndarray, upper: np.ndarray, D: np.ndarray, bound: np.ndarray
    ) -> None:
        K = len(lower)
        self.K, self.n = K, 4 * K
        self.lower, self.upper = lower.ravel().astype(float), upper.ravel().astype(float)
        self.D = np.asarray(D.toarray() if hasattr(D, "toarray") else D, dtype=float)
        self.bound = np.asarray(bound, dtype=float)
        k = np.arange(K)
        block = 4 * k[:, None, None] * (self.n + 1) + (
            np.arange(4)[:, None] * self.n + np.arange(4)[None, :]
        )  # (K, 4, 4): the flat index of knot k's diagonal block in H
        self._diagonal = block
        self._above = block[:-1] + 4  # (K - 1, 4, 4): block (k, k + 1)
        self._below = block[:-1] + 4 * self.n  # block (k + 1, k)

    def assemble(
        self,
        H0: np.ndarray,
        b0: np.ndarray,
        H8: np.ndarray,
        b8: np.ndarray,
        rows: tuple[np.ndarray, np.ndarray, np.ndarray],
        active: np.ndarray,
    ) -> DenseQP:
        """The QP of one solve: ``H0, b0`` over y_0, ``H8[1:], b8[1:]`` over the pairs, and the
        per-knot rows ``rows = (A (K, r, 4), lb (K, r), ub (K, r))`` of the ``active``
        knots (k >= 1; a row unbounded on both sides is left out)."""
        n = self.n
        H = np.zeros(n * n)
        diagonal = np.zeros((self.K, 4, 4))
        diagonal[1:] = H8[1:, 4:, 4:]  # pair k's block at y_k, then pair k + 1's
        diagonal[:-1] += H8[1:, :4, :4]
        diagonal[0] += H0
        H[self._diagonal] = diagonal
        H[self._above] = H8[1:, :4, 4:]
        H[self._below] = H8[1:, 4:, :4]
        f = np.zeros((self.K, 4))
        f[1:] = b8[1:, 4:]
        f[:-1] += b8[1:, :4]
        f[0] += b0
        A_k, lb_k, ub_k = rows
        use = active.copy()
        use[0] = False
        knot, row = np.nonzero(use[:, None] & (np.isfinite(lb_k) | np.isfinite(ub_k)))
        A_rows = np.zeros((len(knot), self.K, 4))
        A_rows[np.arange(len(knot)), knot] = A_k[knot, row]
        return DenseQP(
            H=H.reshape(n, n),
            f=f.ravel(),
            A=np.vstack([self.D, A_rows.reshape(len(knot), n)]),
            lower=np.concatenate([self.lower, -self.bound, lb_k[knot, row]]),
            upper=np.concatenate([self.upper, self.bound, ub_k[knot, row]]),
        )
