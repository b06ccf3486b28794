"""The reproduction program as a Drake ``MathematicalProgram`` for the NLP solvers (SNOPT,
IPOPT, NLopt), and the preconditioner they share.

Its decision variables are the free knots (the first knot is the fixed start) in
coordinates preconditioned by the Cholesky factors of the Gauss-Newton Hessian's knot
blocks; its objective is one cost per term of :mod:`drake_imit.reproduction.terms`
(each named after its term) plus the smoothness, scaled to about 1 at the initial
guess; its constraints are those of :func:`drake_imit.reproduction.program.build_program`,
written from :mod:`drake_imit.reproduction.evaluators` (docs/solvers.md).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.solvers import MathematicalProgram

from drake_imit.reproduction.evaluators import TableRows
from drake_imit.reproduction.program import (
    ReproductionProgram,
    collision_rows,
    hand_at_knots,
    motion_rows,
)
from drake_imit.reproduction.terms import Smoothness
from drake_imit.robot.clearance import TABLE_BOX_M
from drake_imit.util.errors import SolveError


def preconditioner(program: ReproductionProgram, X: np.ndarray, kind: str) -> np.ndarray:
    """Per-knot maps S_k (K - 1, 4, 4) of the free knots, x_k = S_k z_k, that make the
    scaled objective's Gauss-Newton Hessian at knots X (K, 4) about the identity in z.

    ``kind``: ``"cholesky"`` (S_k the inverse of the Cholesky factor of knot k's 4x4
    block: each knot's block becomes the identity), ``"diagonal"`` (one over the square
    root of the block's diagonal: the bounds stay a box) or ``"none"`` (S_k = I).
    """
    K = program.knots
    if kind == "none":
        return np.broadcast_to(np.eye(4), (K - 1, 4, 4)).copy()
    B = hessian_blocks(program, X)
    idx = np.arange(4)
    B[:, idx, idx] += 1e-9 * np.trace(B, axis1=1, axis2=2)[:, None] + 1e-12
    B /= max(program.terms.value(X, hand_at_knots(program, X)), 1e-12)  # the scaled objective
    if kind == "diagonal":
        return np.stack([np.diag(1.0 / np.sqrt(np.diag(b))) for b in B])
    if kind != "cholesky":
        raise SolveError(f"unknown preconditioner {kind!r}", solver="drake", status=kind)
    L = np.linalg.cholesky(B)  # B = L L', z = L' x
    return np.linalg.inv(np.swapaxes(L, 1, 2))


def hessian_blocks(program: ReproductionProgram, X: np.ndarray) -> np.ndarray:
    """The knot blocks (K - 1, 4, 4) on the diagonal of the objective's Gauss-Newton Hessian
    over the free knots at knots X (K, 4) rad: twice the goal terms' block plus the
    smoothness of the knot's one or two intervals."""
    P, J, _, _ = program.table.evaluate(program.kinematics, program.arm, X)
    H, _ = program.terms.gauss_newton(X, P, J)
    neighbours = np.full(program.knots - 1, 2.0)
    neighbours[-1] = 1.0
    idx = np.arange(4)
    B = H[1:].copy()
    B[:, idx, idx] += program.terms.smooth_weight * neighbours[:, None]
    return 2.0 * B


def gauss_newton_hessian(program: ReproductionProgram, X: np.ndarray) -> np.ndarray:
    """The objective's Gauss-Newton Hessian (4 (K - 1), 4 (K - 1)) over the free knots at
    knots X (K, 4) rad: :func:`hessian_blocks` and the smoothness coupling between knots."""
    n = 4 * (program.knots - 1)
    B = scipy.sparse.block_diag(list(hessian_blocks(program, X))).toarray()
    coupling = np.eye(n, k=4) + np.eye(n, k=-4)
    return B - 2.0 * program.terms.smooth_weight * coupling.reshape(n, n)


def hessian_conditioning(program: ReproductionProgram, X: np.ndarray) -> dict[str, float]:
    """Condition numbers of the Gauss-Newton Hessian at knots X, in the knots (``raw``) and
    in the Drake program's preconditioned variables (``preconditioned``)."""
    B = gauss_newton_hessian(program, X)
    S = scipy.sparse.block_diag(list(preconditioner(program, X, "cholesky"))).toarray()

    def condition(matrix: np.ndarray) -> float:
        eig = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
        return float(eig[-1] / eig[0]) if eig[0] > 0 else math.inf

    return {"raw": condition(B), "preconditioned": condition(S.T @ B @ S)}


@dataclass(frozen=True)
class DrakeProgram:
    """The ``MathematicalProgram`` of a reproduction for Drake's NLP solvers.

    Its decision variables z (4 (K - 1),) are the free knots (the first knot is the
    fixed start) in preconditioned coordinates, ``x_k = S_k z_k``; its objective is the
    least-squares terms (:class:`evaluators.LeastSquaresTerms`) times ``scale``. Each
    term is one binding over all knots (see :func:`drake_program`).

    Attributes
    ----------
    prog : MathematicalProgram
    z : array of Variable, shape (4 (K - 1),)
    S : array, shape (K - 1, 4, 4)
        The preconditioner.
    scale : float
        The objective's scale (1 / its value at the initial guess).
    bindings : dict str -> Binding
        One cost per term, by its name (``joint_angles``, ``hand_path``, ``hand_dot``,
        ``smoothness`` for eq. 4's goals), and ``limits``, ``motion``, ``table``,
        ``collision``, ``end_reach`` (those the program has).
    """

    prog: MathematicalProgram
    z: np.ndarray
    S: np.ndarray
    scale: float
    bindings: dict
    evaluations: list = field(default_factory=lambda: [0])
    """Evaluations of the cost with its gradient so far (one counter, in a list)."""

    def knots(self, rest_posture: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The anatomical knots (K, 4) rad of a value of z, from the fixed first knot."""
        free = np.einsum("kij,kj->ki", self.S, np.asarray(z, dtype=float).reshape(-1, 4))
        return np.vstack([rest_posture, free])

    def guess(self, X: np.ndarray) -> np.ndarray:
        """The value of z (4 (K - 1),) of knots X (K, 4) rad."""
        return np.linalg.solve(self.S, np.asarray(X, dtype=float)[1:, :, None])[..., 0].ravel()


def _with_gradient(function: Callable[..., tuple[np.ndarray, np.ndarray | None]]) -> Callable:
    """A Drake evaluator from ``function(z, gradient) -> (values (m,), jacobian (m, n) or
    None)``: floats in, values out; AutoDiffXd in, AutoDiffXd out, the chain rule applied
    (skipped when z's derivatives are the identity, as the NLP solvers pass them)."""

    def evaluate(z: np.ndarray) -> np.ndarray:
        if z.dtype != object:
            return function(z, False)[0]
        values, jacobian = function(ExtractValue(z).ravel(), True)
        dz = ExtractGradient(z)
        if not _is_identity(dz):
            jacobian = jacobian @ dz
        return InitializeAutoDiff(values, jacobian).ravel()

    return evaluate


def _is_identity(matrix: np.ndarray) -> bool:
    n = matrix.shape[0]
    return (
        matrix.shape == (n, n)
        and bool(np.all(matrix.diagonal() == 1.0))
        and np.count_nonzero(matrix) == n
    )


def _scalar(function: Callable) -> Callable:
    """A scalar Drake cost from a one-row :func:`_with_gradient` evaluator."""

    def evaluate(z: np.ndarray):
        return function(z)[0]

    return evaluate


def _knot_block_jacobian(blocks: np.ndarray) -> np.ndarray:
    """The dense Jacobian (n * m, 4 n) of rows that depend on their own knot only, from
    their blocks (n, m, 4), knot-major."""
    n, m = blocks.shape[:2]
    jac = np.zeros((n, m, n, 4))
    jac[np.arange(n), :, np.arange(n), :] = blocks
    return jac.reshape(n * m, 4 * n)


def _knot_pattern(knots: int, per_knot: int) -> list[tuple[int, int]]:
    """The gradient sparsity of :func:`_knot_block_jacobian`: row r depends on the four
    variables of knot ``r // per_knot``."""
    return [(r, 4 * (r // per_knot) + j) for r in range(knots * per_knot) for j in range(4)]


class _FreeKnots:
    """The Drake program's variables z as knots (``x_k = S_k z_k`` after the fixed start),
    with the kinematics of the last z kept (the cost and the table rows are evaluated at
    the same z, one after the other)."""

    def __init__(self, program: ReproductionProgram, S: np.ndarray) -> None:
        self.program, self.S = program, S
        self.S_sparse = scipy.sparse.block_diag(list(S), format="csr")
        self.last: dict = {}

    def knots(self, zv: np.ndarray) -> np.ndarray:
        free = (self.S_sparse @ zv).reshape(-1, 4)
        return np.vstack([self.program.rest_posture, free])

    def hand(self, zv: np.ndarray) -> np.ndarray:
        """The hand positions (K, 3) at the knots of z (kept for the next term's cost)."""
        key = zv.tobytes()
        if self.last.get("hand_key") != key:
            self.last.update(hand_key=key, hand=hand_at_knots(self.program, self.knots(zv)))
        return self.last["hand"]

    def kinematics(self, zv: np.ndarray) -> tuple[np.ndarray, ...]:
        """Knots X (K, 4) and ``TableClearance.evaluate`` at them: P, J, M, JM."""
        key = zv.tobytes()
        if self.last.get("key") != key:
            X, program = self.knots(zv), self.program
            value = (X, *program.table.evaluate(program.kinematics, program.arm, X))
            self.last.update(key=key, value=value)
        return self.last["value"]


def drake_program(
    program: ReproductionProgram, X0: np.ndarray, *, precondition: str = "cholesky"
) -> DrakeProgram:
    """The reproduction as a ``MathematicalProgram``, preconditioned at knots X0 (K, 4) rad.

    One cost per term (each goal's knot model and the smoothness, with their analytic
    gradients, named after the term: ``bindings[term.name]``), the joint limits (a
    bounding box in z, or linear rows when the preconditioner mixes the joints), the
    motion rows (one sparse linear constraint), the table rows and the collision rows
    (one constraint each over all knots, with its gradient sparsity pattern), and the end
    reach. Every term comes from :mod:`drake_imit.reproduction.evaluators`.
    """
    X0 = np.clip(np.asarray(X0, dtype=float), program.lower, program.upper)
    S = preconditioner(program, X0, precondition)
    scale = 1.0 / max(program.terms.value(X0, hand_at_knots(program, X0)), 1e-12)
    prog = MathematicalProgram()
    z = prog.NewContinuousVariables(4 * (program.knots - 1), "z")
    free = _FreeKnots(program, S)
    evaluations = [0]
    bindings = _add_costs(prog, z, free, scale, evaluations)
    bindings.update(_add_linear_rows(prog, z, free, precondition == "cholesky"))
    if program.table.lower.min() > -TABLE_BOX_M:  # a table to stay above
        bindings["table"] = _add_table_rows(prog, z, free)
    if program.collision is not None:
        bindings["collision"] = _add_collision_rows(prog, z, free)
    if program.end_reach is not None:
        bindings["end_reach"] = _add_end_reach(prog, z, free)
    return DrakeProgram(prog, z, S, scale, bindings, evaluations)


def _add_costs(prog, z, free: _FreeKnots, scale: float, evaluations: list) -> dict:
    """One cost per goal term and one for the smoothness, each times ``scale`` with its
    analytic gradient and named after its term (``set_description``); the gradient
    evaluations of the objective are counted once per point."""
    program = free.program
    bindings = {}
    for goal in program.terms.goals:
        bindings[goal.name] = _add_term_cost(prog, z, free, scale, goal, None)
    smoothness = program.terms.smoothness
    bindings[smoothness.name] = _add_term_cost(prog, z, free, scale, smoothness, evaluations)
    return bindings


def _add_term_cost(prog, z, free: _FreeKnots, scale: float, term, evaluations) -> object:
    """The cost of one term (a goal's knot model or the smoothness) times ``scale``."""
    is_goal = not isinstance(term, Smoothness)

    def cost(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if not gradient:
            X = free.knots(zv)
            value = term.value(X, free.hand(zv)) if is_goal else term.value(X)
            return np.array([scale * value]), None
        if evaluations is not None:
            evaluations[0] += 1
        X, P, J, _, _ = free.kinematics(zv)
        g = np.zeros(X.shape)
        if is_goal:
            term.add_normal_equations(np.zeros((*X.shape, X.shape[1])), g, X, P, J)
        else:
            term.add_gradient(g, X)
        value = term.value(X, P) if is_goal else term.value(X)
        return np.array([scale * value]), 2.0 * scale * (free.S_sparse.T @ g[1:].ravel())[None]

    binding = prog.AddCost(_scalar(_with_gradient(cost)), z)
    binding.evaluator().set_description(term.name)
    return binding


def _add_linear_rows(prog, z, free: _FreeKnots, mixed: bool) -> dict:
    """The joint limits (linear rows when S mixes the joints, else a box) and the motion
    rows of :func:`motion_rows`, in z."""
    program, S = free.program, free.S
    lower, upper = program.lower[1:].ravel(), program.upper[1:].ravel()
    if mixed:
        limits = prog.AddLinearConstraint(free.S_sparse.tocsc(), lower, upper, z)
    else:
        s = np.einsum("kii->ki", S).ravel()
        limits = prog.AddBoundingBoxConstraint(lower / s, upper / s, z)
    D, bound = motion_rows(program)
    D = D.tocsc()
    fixed = D[:, :4] @ program.rest_posture
    A = (D[:, 4:] @ free.S_sparse).tocsc()
    return {
        "limits": limits,
        "motion": prog.AddLinearConstraint(A, -bound - fixed, bound - fixed, z),
    }


def _add_table_rows(prog, z, free: _FreeKnots) -> object:
    """Each clearance shape's lowest point above its bound, at every knot after the first."""
    program, S, K = free.program, free.S, free.program.knots
    rows = TableRows(program.kinematics, program.arm, program.table)
    m = rows.per_knot

    def table_rows(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if not gradient:
            return rows.values(free.knots(zv)).ravel(), None
        _, _, _, M, JM = free.kinematics(zv)
        values, jacobians = rows.lowest(M[1:], JM[1:])
        return values.ravel(), _knot_block_jacobian(np.einsum("ksi,kij->ksj", jacobians, S))

    n_rows = m * (K - 1)
    binding = prog.AddConstraint(
        _with_gradient(table_rows), np.zeros(n_rows), np.full(n_rows, np.inf), z
    )
    binding.evaluator().SetGradientSparsityPattern(_knot_pattern(K - 1, m))
    return binding


def _add_collision_rows(prog, z, free: _FreeKnots) -> object:
    """The minimum-distance penalty <= 1 at every knot after the first."""
    program, S, K = free.program, free.S, free.program.knots
    collision = collision_rows(program)

    def penalties(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray | None]:
        if not gradient:
            return collision.values(free.knots(zv)), None
        values, gradients = collision.values_and_jacobians(free.knots(zv))
        return values, _knot_block_jacobian(np.einsum("ki,kij->kj", gradients, S)[:, None])

    binding = prog.AddConstraint(
        _with_gradient(penalties), np.full(K - 1, -np.inf), np.ones(K - 1), z
    )
    binding.evaluator().SetGradientSparsityPattern(_knot_pattern(K - 1, 1))
    return binding


def _add_end_reach(prog, z, free: _FreeKnots) -> object:
    """The final hand within the end reach's radius: ``|p_K - target|^2 <= radius^2``."""
    program, S, n = free.program, free.S, len(z)
    target, radius = program.end_reach

    def end_reach(zv: np.ndarray, gradient: bool) -> tuple[np.ndarray, np.ndarray]:
        X = free.knots(zv)
        p, J = program.kinematics.hand_position_and_jacobian(program.arm, X[-1])
        jac = np.zeros((1, n))
        jac[0, -4:] = 2.0 * (p - target) @ J @ S[-1]
        return np.array([(p - target) @ (p - target)]), jac

    binding = prog.AddConstraint(_with_gradient(end_reach), [-np.inf], [radius**2], z)
    binding.evaluator().SetGradientSparsityPattern([(0, n - 4 + j) for j in range(4)])
    return binding
