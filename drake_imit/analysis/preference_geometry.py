"""The goal-preference map: which alpha of the simplex chooses which candidate.

For one demonstration condition the robot has a few candidates ``c`` (e.g.
"left arm, contralateral" and "right arm, ipsilateral"), each with goal costs
``G_c = (G1, G2, G3, G4)`` in [0, 1] (joint angles, hand path, hand-dot,
laterality; eq. 4). A goal preference ``alpha`` lies on the simplex
(``alpha >= 0``, ``sum(alpha) = 1``), ``J_tot(c) = alpha @ G_c`` and the robot
chooses ``argmin_c J_tot(c)``.

Over plain arrays: :func:`preference_regions` gives each candidate's region as an exact
polytope, :func:`flip_margin` how far a given alpha lies from a flip of the choice, and
:func:`simplex_slice_grid` / :func:`slice_polygons` the ternary slices a figure draws
(:mod:`~drake_imit.analysis.preference_plots`).

Ties: when several candidates have the same J_tot the lowest index is chosen
(:func:`choose`). Regions are closed polytopes, so they share their boundaries.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drake_imit.util.errors import InputError
from drake_imit.util.goal_layout import N_GOALS

GOAL_NAMES = ("joint", "hand_path", "hand_dot", "laterality")
NO_PREFERENCE = np.full(N_GOALS, 0.25)
GOAL_DIRECTED = np.array([1.0, 2.0, 4.0, 0.0]) / 7.0
PAPER_SETTINGS: Mapping[str, NDArray[np.float64]] = {
    "no_preference": NO_PREFERENCE,
    "goal_directed": GOAL_DIRECTED,
}

_GEOM_TOL = 1e-9  # feasibility / dedup tolerance of exact vertex enumeration
_SIMPLEX_TOL = 1e-9  # how far an alpha may stray from the simplex
MARGIN_TOL = 1e-7  # learned margins at or below this count as "no alpha works"


# ---------------------------------------------------------------- validation


def as_goal_costs(goal_costs: ArrayLike, field: str = "goal_costs") -> NDArray[np.float64]:
    """Goal costs (n_candidates, 4) as a float array, checked (``field`` names them)."""
    g = np.asarray(goal_costs, dtype=float)
    if g.ndim != 2 or g.shape[1] != N_GOALS or g.shape[0] < 1:
        raise InputError.at(None, field, np.shape(g), f"shape (n_candidates >= 1, {N_GOALS})")
    if not np.all(np.isfinite(g)):
        raise InputError.at(None, field, g.tolist(), "finite goal costs")
    return g


def as_alpha(alpha: ArrayLike, *, on_simplex: bool) -> NDArray[np.float64]:
    """A goal preference alpha (4,) as a float array, checked (on the simplex if asked)."""
    a = np.asarray(alpha, dtype=float)
    if a.shape != (N_GOALS,) or not np.all(np.isfinite(a)):
        raise InputError.at(None, "alpha", np.asarray(alpha).tolist(), f"{N_GOALS} finite numbers")
    if on_simplex and (a.min() < -_SIMPLEX_TOL or abs(a.sum() - 1.0) > _SIMPLEX_TOL):
        raise InputError.at(None, "alpha", a.tolist(), "alpha >= 0 with sum(alpha) = 1")
    return a


# ---------------------------------------------------------------- choice


def choose(goal_costs: ArrayLike, alpha: ArrayLike) -> int:
    """The candidate with the lowest ``J_tot = alpha @ G_c`` (eq. 4).

    Parameters
    ----------
    goal_costs : array, shape (n_candidates, 4)
        Goal costs G_c of each candidate, dimensionless.
    alpha : array, shape (4,)
        Goal preference. Any finite weights are accepted here (the choice is
        defined off the simplex too).

    Returns
    -------
    int
        Index of the chosen candidate; exact ties go to the lowest index.
    """
    g = as_goal_costs(goal_costs)
    return int(np.argmin(g @ as_alpha(alpha, on_simplex=False)))


def jtot_gap(goal_costs: ArrayLike, alpha: ArrayLike, candidate: int) -> float:
    """Signed J_tot gap of one candidate: best rival's J_tot minus its own.

    Positive when ``candidate`` is chosen with room to spare, negative when a
    rival beats it, zero on a tie. ``inf`` when there is no rival.

    Parameters
    ----------
    goal_costs : array, shape (n_candidates, 4)
    alpha : array, shape (4,)
    candidate : int
    """
    g = as_goal_costs(goal_costs)
    j = g @ as_alpha(alpha, on_simplex=False)
    rivals = np.delete(j, candidate)
    return float(rivals.min() - j[candidate]) if rivals.size else math.inf


# ---------------------------------------------------------------- exact polytopes


def _polytope_vertices(
    a_ub: NDArray[np.float64],
    b_ub: NDArray[np.float64],
    a_eq: NDArray[np.float64],
    b_eq: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Vertices of the bounded polytope {x in R^4 : a_ub x <= b_ub, a_eq x = b_eq}.

    Exact enumeration: every choice of ``4 - len(a_eq)`` inequalities made
    active together with the equalities is solved as a square linear system;
    feasible, distinct solutions are the vertices. Returns shape (n_vertices, 4),
    possibly (0, 4).
    """
    n_act = N_GOALS - a_eq.shape[0]
    combos = np.array(list(itertools.combinations(range(a_ub.shape[0]), n_act)), dtype=int)
    found = [np.zeros((0, N_GOALS))]
    for chunk in np.array_split(combos.reshape(-1, n_act), max(1, len(combos) // 20_000)):
        m = np.concatenate([a_ub[chunk], np.broadcast_to(a_eq, (len(chunk), *a_eq.shape))], 1)
        rhs = np.concatenate([b_ub[chunk], np.broadcast_to(b_eq, (len(chunk), len(b_eq)))], 1)
        square = np.linalg.svd(m, compute_uv=False)[:, -1] > 1e-12  # rank N_GOALS
        x = np.linalg.solve(m[square], rhs[square][..., None])[..., 0]
        found.append(x[np.all(x @ a_ub.T <= b_ub + _GEOM_TOL, axis=1)])
    candidates = np.concatenate(found) + 0.0  # + 0.0 turns -0.0 into 0.0
    vertices: list[NDArray[np.float64]] = []
    for x in candidates:  # distinct, in the order found
        if not any(np.linalg.norm(x - v) < 1e-8 for v in vertices):
            vertices.append(x)
    return np.array(vertices).reshape(-1, N_GOALS)


def _region_halfspaces(g: NDArray[np.float64], c: int) -> tuple[NDArray, NDArray]:
    """H-representation ``A alpha <= 0`` (simplex bounds first, then one row per rival)."""
    rivals = [d for d in range(g.shape[0]) if d != c]
    a = np.vstack([-np.eye(N_GOALS), g[c] - g[rivals]]) if rivals else -np.eye(N_GOALS)
    return a, np.zeros(a.shape[0])


@dataclass(frozen=True)
class Region:
    """Where on the alpha simplex one candidate is chosen.

    The closed polytope ``{alpha : A @ alpha <= b, sum(alpha) = 1}``.

    Attributes
    ----------
    candidate : int
        Index of the candidate chosen in this region.
    A : array, shape (4 + n_candidates - 1, 4)
        Inequality rows: ``-alpha_g <= 0`` for the 4 goals, then
        ``(G_c - G_d) @ alpha <= 0`` for each rival d in index order.
    b : array, shape (4 + n_candidates - 1,)
        Right-hand sides (all zero).
    rivals : tuple of int
        The rival index of each of the rows after the first 4.
    vertices : array, shape (n_vertices, 4)
        The region's vertices, exact up to floating point; (0, 4) when empty.
    dimension : int
        Affine dimension of the region: 3 = a solid part of the simplex,
        0..2 = a point, segment or face only (ties), -1 = empty.
    """

    candidate: int
    A: NDArray[np.float64]
    b: NDArray[np.float64]
    rivals: tuple[int, ...]
    vertices: NDArray[np.float64]
    dimension: int

    @property
    def empty(self) -> bool:
        """True when no alpha on the simplex chooses this candidate."""
        return self.dimension < 0

    def contains(self, alpha: ArrayLike, tol: float = _GEOM_TOL) -> bool:
        """Whether ``alpha`` (shape (4,)) satisfies the region's inequalities."""
        return bool(np.all(self.A @ np.asarray(alpha, dtype=float) <= self.b + tol))


def _affine_dimension(points: NDArray[np.float64]) -> int:
    if points.shape[0] == 0:
        return -1
    return int(np.linalg.matrix_rank(points - points[0], tol=1e-9))


def preference_regions(goal_costs: ArrayLike) -> list[Region]:
    """The region of the alpha simplex where each candidate is chosen.

    Parameters
    ----------
    goal_costs : array, shape (n_candidates, 4)
        Goal costs G_c of each candidate.

    Returns
    -------
    list of Region
        One per candidate, in index order. The regions cover the simplex and
        overlap only on their boundaries (and fully for identical candidates,
        where :func:`choose` takes the lowest index).
    """
    g = as_goal_costs(goal_costs)
    ones = np.ones((1, N_GOALS))
    envelope = _envelope_vertices(g) if g.shape[0] > EXACT_MAX_CANDIDATES else None
    if envelope is not None:
        j_tot = envelope @ g.T  # (n_vertices, n_candidates)
        least = j_tot.min(axis=1)
    regions = []
    for c in range(g.shape[0]):
        a, b = _region_halfspaces(g, c)
        if envelope is None:
            verts = _polytope_vertices(a, b, ones, np.ones(1))
        else:  # the envelope's vertices where candidate c's J_tot is the least
            verts = envelope[j_tot[:, c] <= least + _GEOM_TOL]
        rivals = tuple(d for d in range(g.shape[0]) if d != c)
        regions.append(Region(c, a, b, rivals, verts, _affine_dimension(verts)))
    return regions


EXACT_MAX_CANDIDATES = 8
"""Up to this many candidates (the experiment has 2 per condition) each region's vertices
are enumerated exactly, O(n^4); beyond, :func:`_envelope_vertices` finds them all at once."""


def _envelope_vertices(g: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """The vertices (n_vertices, 4) of all the regions at once, or None if qhull fails.

    The least J_tot, ``min_c alpha . G_c`` over the simplex, is concave and piecewise
    linear; the polytope under it, ``{(alpha, t) : t <= alpha . G_c for all c}``, has one
    top facet per region, so its top vertices (one halfspace intersection, qhull,
    O(n log n)) are the regions' vertices.
    """
    from scipy.spatial import HalfspaceIntersection, QhullError

    slope = g[:, :3] - g[:, 3:]  # alpha = (y, 1 - sum(y)): alpha . G_c = slope . y + G_c[3]
    bottom = float(g.min()) - 1.0
    halfspaces = np.vstack(
        [
            np.column_stack([-slope, np.ones(len(g)), -g[:, 3]]),  # t <= alpha . G_c
            np.column_stack([-np.eye(3), np.zeros((3, 1)), np.zeros((3, 1))]),  # y >= 0
            [[1.0, 1.0, 1.0, 0.0, -1.0]],  # sum(y) <= 1
            [[0.0, 0.0, 0.0, -1.0, bottom]],  # t >= bottom (closes the polytope)
        ]
    )
    try:
        points = HalfspaceIntersection(halfspaces, np.array([0.25, 0.25, 0.25, bottom + 0.5]))
    except (QhullError, ValueError):
        return None
    top = points.intersections[points.intersections[:, 3] > bottom + 0.25]
    alpha = np.column_stack([top[:, :3], 1.0 - top[:, :3].sum(axis=1)])
    alpha = np.clip(alpha, 0.0, None)
    alpha /= alpha.sum(axis=1, keepdims=True)
    vertices: list[NDArray[np.float64]] = []
    for x in alpha:
        if not any(np.linalg.norm(x - v) < 1e-8 for v in vertices):
            vertices.append(x + 0.0)
    return np.array(vertices).reshape(-1, N_GOALS)


# ---------------------------------------------------------------- flip margin


def _project_simplex_hyperplane(
    alpha: NDArray[np.float64], h: NDArray[np.float64]
) -> NDArray[np.float64] | None:
    """Closest point to ``alpha`` of ``{a >= 0, sum a = 1, h @ a = 0}``, or None if empty.

    Closed form by active-set enumeration: for every set Z of coordinates held
    at zero, the equality-constrained least-squares point (sum a = 1, h @ a = 0,
    a_Z = 0) is computed from its KKT system; the nearest feasible one over all
    16 sets is the exact projection (the true optimum is one of them).
    """
    best, best_d = None, math.inf
    for k in range(N_GOALS):
        for zeros in itertools.combinations(range(N_GOALS), k):
            e = np.vstack([np.ones(N_GOALS), h, np.eye(N_GOALS)[list(zeros)]])
            rhs = np.concatenate([[1.0, 0.0], np.zeros(k)])
            # min |a - alpha|^2 s.t. e a = rhs  ->  a = alpha - e^T y, (e e^T) y = e alpha - rhs
            y, *_ = np.linalg.lstsq(e @ e.T, e @ alpha - rhs, rcond=None)
            a = alpha - e.T @ y
            if np.abs(e @ a - rhs).max() > 1e-10 or a.min() < -1e-12:
                continue
            d = float(np.linalg.norm(a - alpha))
            if d < best_d:
                best, best_d = np.clip(a, 0.0, None), d
    return best


@dataclass(frozen=True)
class FlipMargin:
    """How far a goal preference lies from a flip of the choice.

    Attributes
    ----------
    chosen : int
        The candidate chosen at alpha.
    distance : float
        Euclidean distance, within the simplex plane, from alpha to the nearest
        alpha on the simplex where a rival ties with ``chosen``; ``inf`` when no
        alpha on the simplex makes any rival tie. Dimensionless.
    rival : int or None
        The candidate that ties at the nearest point.
    nearest : array, shape (4,) or None
        That nearest point on the simplex.
    jtot_gap : float
        ``J_tot(best rival) - J_tot(chosen)`` at alpha, >= 0 (``inf`` if no rival).
    """

    chosen: int
    distance: float
    rival: int | None
    nearest: NDArray[np.float64] | None
    jtot_gap: float


def flip_margin(goal_costs: ArrayLike, alpha: ArrayLike) -> FlipMargin:
    """Distance from ``alpha`` to the nearest boundary where the choice flips.

    The distance is ``min_d dist(alpha, {a on simplex : (G_c* - G_d) @ a = 0})``
    with c* the chosen candidate; each distance is an exact projection onto the
    simplex cut by one hyperplane (closed form, see
    ``_project_simplex_hyperplane``). Since the region of c* is convex, this is
    also the distance to the nearest alpha on the simplex that chooses another
    candidate (0 on a boundary). Strictly it is the distance to the nearest
    *tie*: where a tie only touches the simplex (e.g. at a corner) without a
    crossing, the choice there flips only if the rival has the lower index.

    Parameters
    ----------
    goal_costs : array, shape (n_candidates, 4)
    alpha : array, shape (4,), on the simplex

    Returns
    -------
    FlipMargin
    """
    g = as_goal_costs(goal_costs)
    a = as_alpha(alpha, on_simplex=True)
    c = choose(g, a)
    best = FlipMargin(c, math.inf, None, None, jtot_gap(g, a, c))
    for d in range(g.shape[0]):
        if d == c:
            continue
        p = _project_simplex_hyperplane(a, g[c] - g[d])
        if p is not None and (dist := float(np.linalg.norm(p - a))) < best.distance:
            best = FlipMargin(c, dist, d, p, best.jtot_gap)
    return best


# ---------------------------------------------------------------- slices and figure


@dataclass(frozen=True)
class SliceGrid:
    """The choice on a barycentric grid of one 2-D slice of the alpha simplex.

    Attributes
    ----------
    fixed_index : int
        The goal whose weight is held at ``fixed_value``.
    fixed_value : float
    free_indices : tuple of int
        The other three goals, in increasing order (the ternary corners).
    barycentric : array, shape (n_points, 3)
        Grid points in the slice's own barycentric coordinates (sum 1).
    alphas : array, shape (n_points, 4)
        The same points as full alphas: free weights ``(1 - fixed_value) * barycentric``.
    choices : array of int, shape (n_points,)
        :func:`choose` at each point.
    """

    fixed_index: int
    fixed_value: float
    free_indices: tuple[int, int, int]
    barycentric: NDArray[np.float64]
    alphas: NDArray[np.float64]
    choices: NDArray[np.int64]


def check_slice(fixed_index: int, fixed_value: float) -> tuple[int, int, int]:
    """The three free goal indices of the slice alpha[fixed_index] = fixed_value, checked."""
    if fixed_index not in range(N_GOALS):
        raise InputError.at(None, "fixed_index", fixed_index, "0, 1, 2 or 3")
    if not 0.0 <= fixed_value < 1.0:
        raise InputError.at(None, "fixed_value", fixed_value, "a weight in [0, 1)")
    a, b, c = (i for i in range(N_GOALS) if i != fixed_index)
    return a, b, c


def simplex_slice_grid(
    goal_costs: ArrayLike, fixed_index: int, fixed_value: float, n: int
) -> SliceGrid:
    """The choice on the barycentric grid of the slice ``alpha[fixed_index] = fixed_value``.

    Parameters
    ----------
    goal_costs : array, shape (n_candidates, 4)
    fixed_index : int
        Goal held fixed (3 = laterality for the paper's two settings).
    fixed_value : float
        Its weight, in [0, 1).
    n : int
        Steps per side; the grid has ``(n + 1) (n + 2) / 2`` points.

    Returns
    -------
    SliceGrid
    """
    g = as_goal_costs(goal_costs)
    free = check_slice(fixed_index, fixed_value)
    if n < 1:
        raise InputError.at(None, "n", n, "an integer >= 1")
    ijk = np.array([(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)])
    bary = ijk / n
    alphas = np.zeros((len(bary), N_GOALS))
    alphas[:, list(free)] = (1.0 - fixed_value) * bary
    alphas[:, fixed_index] = fixed_value
    choices = np.argmin(alphas @ g.T, axis=1)
    return SliceGrid(fixed_index, fixed_value, free, bary, alphas, choices)


def ternary_xy(bary: NDArray[np.float64]) -> NDArray[np.float64]:
    """Barycentric (n, 3) to ternary plot coordinates (n, 2): corners (0,0), (1,0), (1/2, √3/2)."""
    return np.column_stack([bary[:, 1] + 0.5 * bary[:, 2], bary[:, 2] * math.sqrt(3) / 2])


def slice_polygons(
    goal_costs: ArrayLike, fixed_index: int, fixed_value: float
) -> list[NDArray[np.float64]]:
    """Each candidate's region cut by the slice, as a polygon in slice barycentrics.

    Returns one array per candidate, shape (n_vertices, 3), vertices in
    counter-clockwise order in ternary coordinates; (0, 3) when the region
    misses the slice (or touches it in a point or segment only).
    """
    g = as_goal_costs(goal_costs)
    free = list(check_slice(fixed_index, fixed_value))
    a_eq = np.vstack([np.ones(N_GOALS), np.eye(N_GOALS)[fixed_index]])
    b_eq = np.array([1.0, fixed_value])
    polys = []
    for c in range(g.shape[0]):
        verts = _polytope_vertices(*_region_halfspaces(g, c), a_eq, b_eq)
        if _affine_dimension(verts) < 2:
            polys.append(np.zeros((0, 3)))
            continue
        bary = verts[:, free] / (1.0 - fixed_value)
        xy = ternary_xy(bary)
        angle = np.arctan2(*(xy - xy.mean(axis=0)).T[::-1])
        polys.append(bary[np.argsort(angle)])
    return polys


def slice_values(alphas: Iterable[ArrayLike], fixed_index: int = 3) -> list[float]:
    """The slices ``alpha[fixed_index] = v`` that show these settings, sorted.

    ``alpha[fixed_index] = 1`` is the simplex's vertex, not a slice: a setting
    there (e.g. laterality only, ``[0, 0, 0, 1]``) has no triangle to be drawn
    in and adds none. Without any slice: ``[0, 0.25]``.
    """
    values = {round(float(np.asarray(a)[fixed_index]), 12) for a in alphas}
    return sorted(v for v in values if v < 1.0 - 1e-9) or [0.0, 0.25]
