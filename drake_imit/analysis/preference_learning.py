"""Learning alpha from labelled choices, and the feedback file that holds them.

:func:`learn_preference` finds the alpha that makes a list of labelled choices optimal
with the largest margin, a linear program on a Drake ``MathematicalProgram``; when no
alpha does, a minimal set of conflicting labels. Labels come from a feedback file, from
a run's ``results.json`` or from named choices.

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

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from drake_imit.analysis.preference_geometry import MARGIN_TOL, N_GOALS, as_goal_costs
from drake_imit.io.results import Results
from drake_imit.util.errors import InputError, SolveError
from drake_imit.util.input_limits import MAX_FEEDBACK_LABELS
from drake_imit.util.toml_input import read_entries, refuse_unknown_keys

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
        g = as_goal_costs(g, f"labelled[{i}].goal_costs")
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
    checked = [
        _feedback_candidate(cand, f"{where}.candidates[{j}]", path) for j, cand in enumerate(cands)
    ]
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


# -- reports over an experiment's results --------------------------------------------


def labels_from_results(results: Results, preference: str) -> list[FeedbackLabel]:
    """The choices one preference setting made in a run, as feedback labels.

    Learning alpha back from them (:func:`learn_preference`) must find a setting
    that reproduces every one of those choices.
    """
    labels = []
    for condition in results.conditions:
        pref = condition.preferences.get(preference)
        if pref is None:
            raise InputError.at(None, "preference", preference, "a setting present in results")
        candidates = pref.candidates
        chosen = [c.arm for c in candidates].index(pref.chosen["arm"])
        labels.append(
            FeedbackLabel(
                goal_costs=np.array([c.goal_costs for c in candidates], dtype=float),
                chosen=chosen,
                condition=condition.id,
                arms=tuple(c.arm for c in candidates),
            )
        )
    return labels


def labels_from_choices(
    results: Results, choices: Sequence[str], source: Path | None = None
) -> list[FeedbackLabel]:
    """Feedback labels from a ``results.json`` and the arms a person chose: each choice
    ``"COND:SETTING=ARM"`` labels the candidates of condition ``COND`` under setting
    ``SETTING`` (their stored goal costs G) with the candidate of arm ``ARM`` chosen.

    Parameters
    ----------
    results : io.results.Results
        A run's results, or a ``results.json`` read back (``Results.from_dict`` of
        ``results_input.load_results``).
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
    by_id = {c.id: c for c in results.conditions}
    labels = []
    for choice in choices:
        where, _, arm = str(choice).rpartition("=")
        condition_id, _, setting = where.rpartition(":")
        if not (condition_id and setting and arm):
            raise InputError.at(
                None,
                "--label",
                choice,
                "COND:SETTING=ARM, e.g. right-contralateral-dots:goal_directed=right",
            )
        if condition_id not in by_id:
            raise InputError.at(
                source, "--label", choice, "a condition of the file: " + ", ".join(by_id)
            )
        prefs = by_id[condition_id].preferences
        if setting not in prefs:
            raise InputError.at(
                source, "--label", choice, "a setting of the file: " + ", ".join(prefs)
            )
        candidates = prefs[setting].candidates
        arms = [c.arm for c in candidates]
        if arms.count(arm) != 1:
            raise InputError.at(source, "--label", choice, f"the arm of one candidate: {arms}")
        labels.append(
            FeedbackLabel(
                goal_costs=np.array([c.goal_costs for c in candidates], dtype=float),
                chosen=arms.index(arm),
                condition=f"{condition_id}:{setting}",
                arms=tuple(arms),
            )
        )
    return labels
