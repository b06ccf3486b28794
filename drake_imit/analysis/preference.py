"""Goal-preference map over the alpha simplex, and learning alpha from choices.

For one demonstration condition the robot has a few candidates ``c`` (e.g.
"left arm, contralateral" and "right arm, ipsilateral"), each with goal costs
``G_c = (G1, G2, G3, G4)`` in [0, 1] (joint angles, hand path, hand-dot,
laterality; eq. 4). A goal preference ``alpha`` lies on the simplex
(``alpha >= 0``, ``sum(alpha) = 1``), ``J_tot(c) = alpha @ G_c`` and the robot
chooses ``argmin_c J_tot(c)``. This module answers two questions over plain
arrays:

* **the map** -- which alpha chooses which candidate (:func:`preference_regions`
  gives each candidate's region as an exact polytope), how far a given alpha
  lies from a flip of the choice (:func:`flip_margin`), ternary slices for
  drawing (:func:`simplex_slice_grid`, :func:`plot_preference_map`);
* **learning** -- the alpha that makes a list of labelled choices optimal with
  the largest margin, a linear program on a Drake ``MathematicalProgram``
  (:func:`learn_preference`); when no alpha does, a minimal set of conflicting
  labels.

Ties: when several candidates have the same J_tot the lowest index is chosen
(:func:`choose`). Regions are closed polytopes, so they share their boundaries.

Feedback files (:func:`load_feedback`) are TOML, one ``[[label]]`` table per
labelled choice; goal costs are in the order (joint, hand path, hand-dot,
laterality)::

    [[label]]
    condition = "right-contralateral-dots"   # optional, free text
    chosen = "right"                         # a candidate's arm, or its 0-based index
    [[label.candidates]]
    arm = "left"                             # optional unless `chosen` names an arm
    gesture = "contralateral"                # optional, free text
    goal_costs = [0.10, 0.05, 0.60, 0.00]
    [[label.candidates]]
    arm = "right"
    gesture = "ipsilateral"
    goal_costs = [0.30, 0.20, 0.05, 1.00]

Each label needs at least two candidates; an arm name given as ``chosen`` must
match exactly one candidate's ``arm``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drake_imit.util.errors import InputError, SolveError
from drake_imit.util.input_limits import MAX_FEEDBACK_LABELS
from drake_imit.util.toml_input import read_entries, refuse_unknown_keys

N_GOALS = 4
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


def _goal_costs(goal_costs: ArrayLike, field: str = "goal_costs") -> NDArray[np.float64]:
    g = np.asarray(goal_costs, dtype=float)
    if g.ndim != 2 or g.shape[1] != N_GOALS or g.shape[0] < 1:
        raise InputError.at(None, field, np.shape(g), f"shape (n_candidates >= 1, {N_GOALS})")
    if not np.all(np.isfinite(g)):
        raise InputError.at(None, field, g.tolist(), "finite goal costs")
    return g


def _alpha(alpha: ArrayLike, *, on_simplex: bool) -> NDArray[np.float64]:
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
    g = _goal_costs(goal_costs)
    return int(np.argmin(g @ _alpha(alpha, on_simplex=False)))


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
    g = _goal_costs(goal_costs)
    j = g @ _alpha(alpha, on_simplex=False)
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
    g = _goal_costs(goal_costs)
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
    g = _goal_costs(goal_costs)
    a = _alpha(alpha, on_simplex=True)
    c = choose(g, a)
    best = FlipMargin(c, math.inf, None, None, jtot_gap(g, a, c))
    for d in range(g.shape[0]):
        if d == c:
            continue
        p = _project_simplex_hyperplane(a, g[c] - g[d])
        if p is not None and (dist := float(np.linalg.norm(p - a))) < best.distance:
            best = FlipMargin(c, dist, d, p, best.jtot_gap)
    return best


# ---------------------------------------------------------------- learning alpha


@dataclass(frozen=True)
class FeedbackLabel:
    """One labelled choice: the candidates' goal costs and the chosen one.

    Attributes
    ----------
    goal_costs : array, shape (n_candidates, 4)
    chosen : int
        Index of the chosen candidate.
    condition : str
        Free text (e.g. the condition id), may be empty.
    arms : tuple of str or None
        Each candidate's arm when given.
    """

    goal_costs: NDArray[np.float64]
    chosen: int
    condition: str = ""
    arms: tuple[str | None, ...] = ()


@dataclass(frozen=True)
class LearnedPreference:
    """The max-margin goal preference for a set of labelled choices.

    Attributes
    ----------
    alpha : array, shape (4,)
        On the simplex (clipped and renormalised from the solver's answer).
    margin : float
        ``min`` over labels and rivals d of ``(G_d - G_label) @ alpha``, evaluated
        exactly at the returned alpha; the LP maximises it.
    feasible : bool
        True when ``margin > MARGIN_TOL``: every label is strictly optimal.
    conflicting : tuple of int
        When infeasible, indices (into the input list) of a minimal set of labels
        that no alpha makes all strictly optimal; empty when feasible.
    status : str
        The solver's status on the full label set.
    solver : str
        The solver's name.
    """

    alpha: NDArray[np.float64]
    margin: float
    feasible: bool
    conflicting: tuple[int, ...]
    status: str
    solver: str


def _label_rows(labelled: Sequence[tuple[NDArray, int]]) -> list[NDArray[np.float64]]:
    """Per label, the rows ``G_d - G_label`` (shape (n_c - 1, 4)) of its margin constraints."""
    return [np.delete(g, k, axis=0) - g[k] for g, k in labelled]


def _solve_margin_lp(rows: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, str, str]:
    """max t s.t. rows @ alpha >= t, alpha on the simplex. Returns alpha, t, status, solver."""
    from pydrake.solvers import ClarabelSolver, MathematicalProgram

    prog = MathematicalProgram()
    alpha = prog.NewContinuousVariables(N_GOALS, "alpha")
    t = prog.NewContinuousVariables(1, "t")
    prog.AddBoundingBoxConstraint(0.0, 1.0, alpha)
    prog.AddLinearEqualityConstraint(np.ones((1, N_GOALS)), np.ones(1), alpha)
    bound = float(np.abs(rows).max()) + 1.0  # |rows @ alpha| <= max|row entry|; keeps t bounded
    prog.AddBoundingBoxConstraint(-bound, bound, t)
    a = np.hstack([rows, -np.ones((rows.shape[0], 1))])
    prog.AddLinearConstraint(
        a, np.zeros(rows.shape[0]), np.full(rows.shape[0], np.inf), np.concatenate([alpha, t])
    )
    prog.AddLinearCost(np.array([-1.0]), 0.0, t)
    solver = ClarabelSolver()
    result = solver.Solve(prog)
    status = result.get_solution_result().name
    if not result.is_success():
        raise SolveError(
            f"margin LP failed: {status}",
            solver="Clarabel",
            status=status,
            program=prog,
            result=result,
        )
    x = np.clip(result.GetSolution(alpha), 0.0, None)
    x = x / x.sum()
    return x, float((rows @ x).min()), status, "Clarabel"


def _normalise_labels(labelled: Sequence[Any]) -> list[tuple[NDArray[np.float64], int]]:
    out = []
    for i, item in enumerate(labelled):
        g, k = (item.goal_costs, item.chosen) if isinstance(item, FeedbackLabel) else item
        g = _goal_costs(g, f"labelled[{i}].goal_costs")
        if g.shape[0] < 2:
            raise InputError.at(None, f"labelled[{i}].goal_costs", g.shape, ">= 2 candidates")
        if not (isinstance(k, int | np.integer) and 0 <= k < g.shape[0]):
            raise InputError.at(
                None, f"labelled[{i}].chosen", k, f"an index in 0..{g.shape[0] - 1}"
            )
        out.append((g, int(k)))
    return out


def _minimal_conflict(rows: Sequence[NDArray[np.float64]]) -> tuple[int, ...]:
    """A minimal set of labels (indices into ``rows``) that no alpha makes all optimal.

    Deletion filtering by blocks: drop a block of labels for good if the others
    still conflict; the block size halves down to one label, whose pass makes
    the set minimal (a subset of a satisfiable set is satisfiable). A small
    conflict among n labels costs O(k log n) LPs instead of n.
    """

    def conflicts(indices: list[int]) -> bool:
        return _solve_margin_lp(np.vstack([rows[j] for j in indices]))[1] <= MARGIN_TOL

    keep = list(range(len(rows)))
    size = max(1, len(keep) // 2)
    while True:
        start = 0
        while start < len(keep):
            trial = keep[:start] + keep[start + size :]
            if trial and conflicts(trial):
                keep = trial
            else:
                start += size
        if size == 1:
            return tuple(keep)
        size = max(1, size // 2)


def learn_preference(
    labelled: Sequence[tuple[ArrayLike, int] | FeedbackLabel],
) -> LearnedPreference:
    """The alpha that makes every labelled choice optimal with the largest margin.

    Solves the linear program ``max t`` s.t. ``(G_d - G_label) @ alpha >= t`` for
    every label and every rival d, ``alpha >= 0``, ``sum(alpha) = 1``, as a Drake
    ``MathematicalProgram`` with Clarabel. If the optimal margin is
    ``<= MARGIN_TOL`` no alpha makes all labels strictly optimal; a minimal
    conflicting subset is then found by deletion filtering over blocks of
    labels (:func:`_minimal_conflict`).

    Parameters
    ----------
    labelled : sequence of (goal_costs, chosen) or FeedbackLabel
        goal_costs shape (n_candidates >= 2, 4); chosen the label's index.

    Returns
    -------
    LearnedPreference

    Raises
    ------
    InputError
        No labels, or a label with fewer than two candidates or a bad index.
    SolveError
        The LP solver failed.
    """
    labels = _normalise_labels(labelled)
    if not labels:
        raise InputError.at(None, "labelled", [], "at least one label")
    rows = _label_rows(labels)
    alpha, margin, status, solver = _solve_margin_lp(np.vstack(rows))
    feasible = margin > MARGIN_TOL
    conflicting: tuple[int, ...] = ()
    if not feasible:
        conflicting = _minimal_conflict(rows)
    return LearnedPreference(alpha, margin, feasible, conflicting, status, solver)


# ---------------------------------------------------------------- feedback files


def _field(raw: Mapping[str, Any], key: str, path: Path, where: str, kind: type | tuple) -> Any:
    if key not in raw:
        raise InputError.at(path, f"{where}.{key}", None, "a value (missing)")
    value = raw[key]
    if not isinstance(value, kind) or isinstance(value, bool):
        raise InputError.at(path, f"{where}.{key}", value, f"a {getattr(kind, '__name__', kind)}")
    return value


def load_feedback(path: str | Path) -> list[FeedbackLabel]:
    """Load labelled choices from a TOML feedback file (format in the module docstring).

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    list of FeedbackLabel
        In file order.

    Raises
    ------
    InputError
        One line naming the file, the field and the value.
    """
    path = Path(path)
    _, raw_labels = read_entries(path, kind="feedback file", entries="label", known={"label"})
    if len(raw_labels) > MAX_FEEDBACK_LABELS:
        raise InputError.at(
            path, "label", f"{len(raw_labels)} labels", f"at most {MAX_FEEDBACK_LABELS} labels"
        )
    return [_feedback_label(raw, i, path) for i, raw in enumerate(raw_labels)]


def _feedback_label(raw: Any, i: int, path: Path) -> FeedbackLabel:
    """The ``i``-th ``[[label]]`` table of a feedback file, checked."""
    where = f"label[{i}]"
    if not isinstance(raw, dict):
        raise InputError.at(path, where, raw, "a [[label]] table")
    refuse_unknown_keys(raw, {"candidates", "chosen", "condition"}, path, f"{where}.")
    cands = _field(raw, "candidates", path, where, list)
    if len(cands) < 2:
        raise InputError.at(path, f"{where}.candidates", len(cands), ">= 2 candidates")
    checked = [_feedback_candidate(cand, f"{where}.candidates[{j}]", path)
               for j, cand in enumerate(cands)]  # fmt: skip
    costs, arms = [c for c, _ in checked], [a for _, a in checked]
    chosen = _field(raw, "chosen", path, where, (int, str))
    if isinstance(chosen, str):
        hits = [j for j, arm in enumerate(arms) if arm == chosen]
        if len(hits) != 1:
            raise InputError.at(
                path,
                f"{where}.chosen",
                chosen,
                f"the arm of exactly one candidate (arms: {arms})",
            )
        chosen = hits[0]
    elif not 0 <= chosen < len(cands):
        raise InputError.at(path, f"{where}.chosen", chosen, f"an index in 0..{len(cands) - 1}")
    condition = raw.get("condition", "")
    if not isinstance(condition, str):
        raise InputError.at(path, f"{where}.condition", condition, "a string")
    return FeedbackLabel(np.array(costs), chosen, condition, tuple(arms))


def _feedback_candidate(cand: Any, cw: str, path: Path) -> tuple[list[float], str | None]:
    """One candidate of a label (at ``cw``), checked: its goal costs (4,) and its arm."""
    if not isinstance(cand, dict):
        raise InputError.at(path, cw, cand, "a table")
    refuse_unknown_keys(cand, {"goal_costs", "arm", "gesture"}, path, f"{cw}.")
    gc = _field(cand, "goal_costs", path, cw, list)
    ok = len(gc) == N_GOALS and all(
        isinstance(v, int | float) and not isinstance(v, bool) and 0.0 <= v <= 1.0 for v in gc
    )
    if not ok:
        raise InputError.at(path, f"{cw}.goal_costs", gc, f"{N_GOALS} numbers in [0, 1]")
    arm = cand.get("arm")
    if arm is not None and arm not in ("left", "right"):
        raise InputError.at(path, f"{cw}.arm", arm, '"left" or "right"')
    if not isinstance(cand.get("gesture", ""), str):
        raise InputError.at(path, f"{cw}.gesture", cand["gesture"], "a string")
    return [float(v) for v in gc], arm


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


def _check_slice(fixed_index: int, fixed_value: float) -> tuple[int, int, int]:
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
    g = _goal_costs(goal_costs)
    free = _check_slice(fixed_index, fixed_value)
    if n < 1:
        raise InputError.at(None, "n", n, "an integer >= 1")
    ijk = np.array([(i, j, n - i - j) for i in range(n + 1) for j in range(n + 1 - i)])
    bary = ijk / n
    alphas = np.zeros((len(bary), N_GOALS))
    alphas[:, list(free)] = (1.0 - fixed_value) * bary
    alphas[:, fixed_index] = fixed_value
    choices = np.argmin(alphas @ g.T, axis=1)
    return SliceGrid(fixed_index, fixed_value, free, bary, alphas, choices)


def _ternary_xy(bary: NDArray[np.float64]) -> NDArray[np.float64]:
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
    g = _goal_costs(goal_costs)
    free = list(_check_slice(fixed_index, fixed_value))
    a_eq = np.vstack([np.ones(N_GOALS), np.eye(N_GOALS)[fixed_index]])
    b_eq = np.array([1.0, fixed_value])
    polys = []
    for c in range(g.shape[0]):
        verts = _polytope_vertices(*_region_halfspaces(g, c), a_eq, b_eq)
        if _affine_dimension(verts) < 2:
            polys.append(np.zeros((0, 3)))
            continue
        bary = verts[:, free] / (1.0 - fixed_value)
        xy = _ternary_xy(bary)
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


def _region_colours(n: int) -> list[str]:
    """The fill colour of each candidate's region."""
    return [f"C{c % 10}" for c in range(n)]


def candidate_handles(labels: Sequence[str]) -> list:
    """Legend entries of the candidates' regions, as :func:`_draw_regions` fills them."""
    from matplotlib.patches import Patch

    colours = _region_colours(len(labels))
    return [Patch(facecolor=colour, edgecolor="black", alpha=0.55, label=label)
            for colour, label in zip(colours, labels, strict=True)]  # fmt: skip


def _legend(ax: Any, labels: Sequence[str]) -> None:
    """The candidates' legend in one row above the slice's apex."""
    ax.legend(handles=candidate_handles(labels), loc="upper center", ncol=len(labels),
              fontsize=8, framealpha=0.8, borderaxespad=0.1, columnspacing=0.8)  # fmt: skip


def _draw_regions(
    ax: Any,
    g: np.ndarray,
    fixed_index: int,
    value: float,
    colours: Sequence[str],
    labels: Sequence[str],
) -> None:
    """Fill each candidate's region of the slice ``alpha[fixed_index] = value``, black borders."""
    for c, poly in enumerate(slice_polygons(g, fixed_index, value)):
        if poly.shape[0]:
            ax.fill(
                *_ternary_xy(poly).T,
                facecolor=colours[c],
                edgecolor="black",
                linewidth=1.2,
                alpha=0.55,
                label=labels[c],
            )


def _draw_corners(ax: Any, free: Sequence[int]) -> None:
    """The slice's triangle and its corners, each named by the free goal it stands for."""
    corners = np.eye(3)
    tri = _ternary_xy(np.vstack([corners, corners[:1]]))
    ax.plot(*tri.T, color="0.3", linewidth=0.8)
    for k, (x, y) in enumerate(_ternary_xy(corners)):
        ax.annotate(
            f"α{free[k] + 1} ({GOAL_NAMES[free[k]]})",
            (x, y),
            ha="center",
            va="top" if y == 0 else "bottom",
            xytext=(0, -6 if y == 0 else 6),
            textcoords="offset points",
            fontsize=8,
        )


TICKS = (0.25, 0.5, 0.75)
"""Where each free goal's grid lines cross a slice (fractions of the free alpha, 1 - value)."""


def _draw_ticks(ax: Any, free: Sequence[int], value: float) -> None:
    """Light grid lines of each free goal's alpha at :data:`TICKS` of the slice (one line
    collection), each labelled with its alpha on the triangle's edge where it starts."""
    from matplotlib.collections import LineCollection

    segments = []
    for k in range(3):
        others = [m for m in range(3) if m != k]
        for t in TICKS:
            ends = np.zeros((2, 3))
            ends[:, k] = t
            ends[0, others[0]], ends[1, others[1]] = 1.0 - t, 1.0 - t
            xy = _ternary_xy(ends)
            segments.append(xy)
            # the label at the edge from this goal's corner to the next (counter-clockwise)
            ax.annotate(f"{t * (1.0 - value):.2g}", xy[_TICK_END[k]], fontsize=7, color="0.35",
                        ha="center", va="center",
                        xytext=_TICK_OFFSETS[k], textcoords="offset points")  # fmt: skip
    ax.add_collection(LineCollection(segments, colors="0.55", linewidths=0.5, alpha=0.6))


_TICK_END = (0, 1, 0)
"""Which end of a goal's grid line lies on the edge from its corner to the next one."""

_TICK_OFFSETS = ((0, -22), (12, 4), (-12, 4))
"""Where a grid line's alpha label sits from its end (points): below the base (under the
corner labels) for the first free goal, right of the right edge and left of the left edge
for the others."""


def _mark_setting(
    ax: Any,
    name: str,
    alpha: np.ndarray,
    free: Sequence[int],
    value: float,
    margin: FlipMargin | None,
) -> None:
    """A star at the setting ``alpha`` (4,) in its slice; with its flip margin and J_tot gap
    when ``margin`` is given (the row's goal costs are this setting's own)."""
    xy = _ternary_xy((alpha[list(free)] / (1.0 - value))[None])[0]
    ax.plot(*xy, marker="*", markersize=12, color="black")
    text = name if margin is None else (
        f"{name}\nmargin {margin.distance:.3f}, ΔJ {margin.jtot_gap:.3f}"
    )  # fmt: skip
    ax.annotate(text, xy, xytext=(6, 6), textcoords="offset points", fontsize=8,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none",
                      "alpha": 0.7})  # fmt: skip


def plot_preference_map(
    goal_costs: ArrayLike,
    candidate_labels: Sequence[str],
    *,
    settings: Mapping[str, ArrayLike] = PAPER_SETTINGS,
    fixed_index: int = 3,
    slices: Sequence[float] | None = None,
    axes: Sequence[Any] | None = None,
    out: str | Path | None = None,
    annotate: Sequence[str] | None = None,
    title: str | None = None,
) -> Any:
    """Draw ternary slices of the preference map, with the settings and their margins.

    Each panel is the slice ``alpha[fixed_index] = value`` of the simplex, its
    corners the other three goals; regions are filled per candidate, region
    borders (where the choice flips) drawn in black, and each setting lying in
    the slice is marked with its flip margin (:func:`flip_margin`, the distance
    in the full 3-D simplex, not within the slice) and its J_tot gap.

    Parameters
    ----------
    goal_costs : array, shape (n_candidates, 4)
    candidate_labels : sequence of str, length n_candidates
    settings : mapping name -> alpha (4,)
        Defaults to the paper's ``no_preference`` and ``goal_directed``.
    fixed_index : int
        The goal held fixed in each panel (default 3, laterality).
    slices : sequence of float, optional
        Values of ``alpha[fixed_index]``; default: those of the settings
        (``0`` and ``0.25`` for the paper's settings).
    axes : sequence of matplotlib Axes, optional
        One per slice; when omitted a new Figure is made (no pyplot state).
    out : path, optional
        Write the figure there (format from the suffix, e.g. PNG).
    annotate : sequence of str, optional
        The settings whose margin and J_tot gap ΔJ are written beside their star (the
        settings whose own reproductions ``goal_costs`` are: ΔJ is always a setting's
        gap on its own reproductions); default: every setting.
    title : str, optional
        The figure's title, when a new figure is made.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from drake_imit.util.atomic_io import write_bytes

    g = _goal_costs(goal_costs)
    if len(candidate_labels) != g.shape[0]:
        raise InputError.at(
            None,
            "candidate_labels",
            list(candidate_labels),
            f"{g.shape[0]} labels, one per candidate",
        )
    setting_alphas = {k: _alpha(v, on_simplex=True) for k, v in settings.items()}
    if slices is None:
        slices = slice_values(setting_alphas.values(), fixed_index)
    made = axes is None
    if axes is None:
        axes = _slice_axes(len(slices), title)
    elif len(axes) != len(slices):
        raise InputError.at(None, "axes", len(axes), f"{len(slices)} axes, one per slice")
    fig = axes[0].figure
    colours = _region_colours(g.shape[0])
    margins = {k: flip_margin(g, a) for k, a in setting_alphas.items()}
    for ax, value in zip(axes, slices, strict=True):
        free = _check_slice(fixed_index, value)
        _draw_regions(ax, g, fixed_index, value, colours, candidate_labels)
        _draw_corners(ax, free)
        _draw_ticks(ax, free, value)
        for name, a in setting_alphas.items():
            if abs(a[fixed_index] - value) <= 1e-9:
                shown = annotate is None or name in annotate
                _mark_setting(ax, name, a, free, value, margins[name] if shown else None)
        ax.set_title(f"α{fixed_index + 1} ({GOAL_NAMES[fixed_index]}) = {value:g}", fontsize=10)
        # room inside the axes for the corner labels (so neither the title above nor the
        # figure's edge cuts them) and, top right, for the legend beside the apex
        ax.set_xlim(-0.25, 1.25)
        ax.set_ylim(-0.2, 1.14)
        ax.set_aspect("equal")
        ax.set_axis_off()
    if made:  # one legend, above the first slice (a caller's axes: the caller's)
        _legend(axes[0], candidate_labels)
    if out is not None:
        import io

        buf = io.BytesIO()
        fig.savefig(buf, format=Path(out).suffix.lstrip(".") or "png", dpi=120)
        write_bytes(out, buf.getvalue())
    return fig


def _slice_axes(n: int, title: str | None) -> list[Any]:
    """A new figure (no pyplot state) of ``n`` slices side by side, titled ``title``."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(5.0 * n, 5.2), layout="constrained")
    if title:
        fig.suptitle(title)
    return [fig.add_subplot(1, n, k + 1) for k in range(n)]


# -- reports over an experiment's results --------------------------------------------


def labels_from_results(results: Mapping[str, Any], preference: str) -> list[FeedbackLabel]:
    """The choices one preference setting made in ``results.json``, as feedback labels.

    Learning alpha back from them (:func:`learn_preference`) must find a setting
    that reproduces every one of those choices.
    """
    labels = []
    for condition in results["conditions"]:
        pref = condition["preferences"].get(preference)
        if pref is None:
            raise InputError.at(None, "preference", preference, "a setting present in results")
        candidates = pref["candidates"]
        chosen = [c["arm"] for c in candidates].index(pref["chosen"]["arm"])
        labels.append(
            FeedbackLabel(
                goal_costs=np.array([c["goal_costs"] for c in candidates], dtype=float),
                chosen=chosen,
                condition=condition["id"],
                arms=tuple(c["arm"] for c in candidates),
            )
        )
    return labels


def labels_from_choices(
    results: Mapping[str, Any], choices: Sequence[str], source: Path | None = None
) -> list[FeedbackLabel]:
    """Feedback labels from a ``results.json`` and the arms a person chose: each choice
    ``"COND:SETTING=ARM"`` labels the candidates of condition ``COND`` under setting
    ``SETTING`` (their stored goal costs G) with the candidate of arm ``ARM`` chosen.

    Parameters
    ----------
    results : mapping
        A checked ``results.json`` (``results_input.load_results``).
    choices : sequence of str
        ``"right-contralateral-dots:goal_directed=right"``, ...
    source : Path, optional
        The results file, for messages.

    Raises
    ------
    InputError
        A choice not of that form, or naming a condition, setting or arm the file lacks
        (the message lists what it has).
    """
    by_id = {c["id"]: c for c in results["conditions"]}
    labels = []
    for choice in choices:
        where, _, arm = str(choice).rpartition("=")
        condition_id, _, setting = where.rpartition(":")
        if not (condition_id and setting and arm):
            raise InputError.at(None, "--label", choice, "COND:SETTING=ARM, e.g."
                                " right-contralateral-dots:goal_directed=right")  # fmt: skip
        if condition_id not in by_id:
            raise InputError.at(source, "--label", choice,
                                "a condition of the file: " + ", ".join(by_id))  # fmt: skip
        prefs = by_id[condition_id]["preferences"]
        if setting not in prefs:
            raise InputError.at(source, "--label", choice,
                                "a setting of the file: " + ", ".join(prefs))  # fmt: skip
        candidates = prefs[setting]["candidates"]
        arms = [c["arm"] for c in candidates]
        if arms.count(arm) != 1:
            raise InputError.at(source, "--label", choice, f"the arm of one candidate: {arms}")
        labels.append(
            FeedbackLabel(
                goal_costs=np.array([c["goal_costs"] for c in candidates], dtype=float),
                chosen=arms.index(arm),
                condition=f"{condition_id}:{setting}",
                arms=tuple(arms),
            )
        )
    return labels


def preference_summary(results: Mapping[str, Any]) -> dict[str, Any]:
    """Per condition: each setting's choice, its J_tot gap and its flip margin.

    Returns the plain dict written as ``preference_map.json``: per condition, each
    setting's margins with the goal costs they come from (the setting's own
    reproductions), and the goal costs the map is drawn from (``map_setting``'s).
    """
    summary: dict[str, Any] = {"scenario": results.get("scenario"), "conditions": []}
    for condition in results["conditions"]:
        entry: dict[str, Any] = {"id": condition["id"], "settings": {}}
        for name, pref in condition["preferences"].items():
            costs = np.array([c["goal_costs"] for c in pref["candidates"]], dtype=float)
            margin = flip_margin(costs, np.asarray(pref["alpha"], dtype=float))
            entry["settings"][name] = {
                "alpha": pref["alpha"],
                "chosen": pref["candidates"][margin.chosen]["arm"],
                "J_tot_gap": margin.jtot_gap,
                "flip_margin": margin.distance,
                "nearest_flip_alpha": (
                    None if margin.nearest is None else [float(a) for a in margin.nearest]
                ),
                "goal_costs": costs.tolist(),  # this setting's reproductions': its margins
            }
            # the map is drawn from the last setting's reproductions (each setting's differ)
            entry["map_setting"] = name
            entry["goal_costs"] = costs.tolist()
            entry["candidates"] = [f"{c['arm']} {c['gesture']}" for c in pref["candidates"]]
        summary["conditions"].append(entry)
    return summary


def preference_markdown(summary: Mapping[str, Any]) -> str:
    """The margins table: how far each paper setting lies from a change of hand."""
    lines = [
        "# Goal-preference map: margins to a change of hand",
        "",
        "Distance in the alpha simplex from each setting to the nearest alpha where the",
        "choice flips (exact, from that setting's reproductions' goal costs, stored with it in",
        "preference_map.json), and the J_tot gap to the runner-up.",
        "",
        "| condition | setting | chosen | J_tot gap | flip margin |",
        "|---|---|---|---|---|",
    ]
    for condition in summary["conditions"]:
        for name, s in condition["settings"].items():
            lines.append(
                f"| {condition['id']} | {name} | {s['chosen']} | {s['J_tot_gap']:.4f} "
                f"| {s['flip_margin']:.4f} |"
            )
    return "\n".join(lines) + "\n"


def plot_preference_rows(
    rows: Sequence[tuple[str, ArrayLike, ArrayLike]],
    candidate_labels: Sequence[str],
    title: str,
    figure: Any = None,
) -> Any:
    """The preference map of one condition: a row of slices (:func:`plot_preference_map`)
    per setting, drawn from that setting's own reproductions' goal costs.

    Every row marks every setting; a setting's margin and ΔJ are written in its own row
    only, so ΔJ has one meaning everywhere: the setting's J_tot gap on its own
    reproductions (``preference_map.md``'s).

    Parameters
    ----------
    rows : sequence of (name, alpha (4,), goal costs (n_candidates, 4))
    candidate_labels : sequence of str
    title : str
        What the map is of (a condition), for the figure's title.
    figure : matplotlib Figure, optional
        Draw into this (empty, constrained-layout) figure; a new one when None.
    """
    from matplotlib.figure import Figure

    settings = {name: np.asarray(alpha, dtype=float) for name, alpha, _ in rows}
    slices = slice_values(settings.values())
    if figure is None:
        figure = Figure(figsize=(4.2 * len(slices) + 0.4, 3.6 * len(rows) + 1.0),
                        layout="constrained")  # fmt: skip
    axes = figure.subplots(len(rows), len(slices), squeeze=False)
    for row, (name, alpha, goal_costs) in enumerate(rows):
        plot_preference_map(goal_costs, candidate_labels, settings=settings, slices=slices,
                            axes=list(axes[row]), annotate=[name])  # fmt: skip
        shown = ", ".join(f"{a:.2g}" for a in np.asarray(alpha, dtype=float))
        axes[row, 0].annotate(f"reproductions optimised for\n{name} (α = {shown})",
                              (0.0, 0.5), xycoords="axes fraction", xytext=(-4, 0),
                              textcoords="offset points", rotation=90, ha="right",
                              va="center", fontsize=9)  # fmt: skip
    figure.suptitle(f"{title}: which arm each goal preference α chooses")
    _legend(axes[0, 0], candidate_labels)
    figure.supxlabel(
        "Regions: the α (each panel a slice at fixed α4) where that arm's reproduction has the\n"
        "lowest J_tot = α·G, with G from the reproductions of that row.  ★: the settings; in\n"
        "its own row each gives its distance to the nearest change of choice (margin) and its\n"
        "J_tot gap to the other arm (ΔJ), as preference_map.md does.",
        fontsize=8,
    )
    return figure


def _png(figure: Any) -> bytes:
    import io

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=80)
    return buffer.getvalue()


def write_preference_report(results: Mapping[str, Any], out: str | Path) -> list[Path]:
    """Write ``preference_map.json``, ``preference_map.md`` and one PNG per condition."""
    from drake_imit.util import atomic_io
    from drake_imit.util.results_input import inside, safe_slug

    out = Path(out)
    summary = preference_summary(results)
    written = []
    for condition in summary["conditions"]:
        rows = [(name, np.asarray(s["alpha"]), np.asarray(s["goal_costs"]))
                for name, s in condition["settings"].items()]  # fmt: skip
        # the id comes from a results.json that may be crafted: a slug, checked inside out/
        path = inside(out, f"preference_map_{safe_slug(str(condition['id']))}.png")
        figure = plot_preference_rows(rows, condition["candidates"], str(condition["id"]))
        atomic_io.write_bytes(path, _png(figure))
        written.append(path)
    written.append(atomic_io.write_text(out / "preference_map.md", preference_markdown(summary)))
    written.append(atomic_io.write_json(out / "preference_map.json", summary))
    return written
