"""The best reach: the posture of an arm whose hand comes closest to a target.

The gesture check measures where a reproduction ends against this (``made``: within
2 cm of it), the set-up check refuses a dot no arm reaches, and the closest-reach solve
of a candidate starts from its posture. It is a small Drake ``MathematicalProgram``,
``min |p_WH(q) - p_W_target|^2`` within the anatomical joint limits, solved by SNOPT
from several starts, with the constraints the reproduction program itself has where
the best posture without them breaks them:

- ``keep_clear``: the minimum-distance constraint against the torso and the other arm
  (``clearance.torso_clearance``);
- ``keep_above``: the table rows (``clearance.table_clearance``): every point of the
  arm's collision geometry except the hand's contact surface above the table top.

The free solves are in the four anatomical angles (one FK and Jacobian per evaluation,
a Python cost). The constrained ones (:class:`ReachProgram`) are on the plant's positions,
every cost and constraint a Drake evaluator (``PositionCost``, the
``MinimumDistanceLowerBoundConstraint``, a ``PositionConstraint`` per table row), so
SNOPT calls no Python: the HOAP-2 experiment's 33 best reaches take 1.4 s of CPU instead
of 4.6 s ("Best reach" in ``docs/performance.md``).

Without the table rows the best reach of a dot on the table could lay a forearm, a
finger or a hull into the table (Baxter's finger links 11-13 mm, an iCub hull 25 mm
below the top), a posture no reproduction may end in: the gesture check then called a
reach that ends as close as the arm can "short" of a best reach it cannot have.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue
from pydrake.solvers import MathematicalProgram, SnoptSolver, Solve, SolverOptions

from drake_imit.util.errors import InputError

BEST_REACH_MAJOR_ITERATIONS = 100
"""SNOPT's major-iteration limit in a best-reach solve (an iteration count, not a clock). On
the G1 (minimum distance over mesh hulls) some starts spent up to 0.9 s at a hull edge
before info 41; with the limit its 31 best reaches take 14.9 s of CPU instead of 28.4 s,
24 identical, 7 within 2.1e-5 rad and 9e-9 m ("Best reach" in ``docs/performance.md``)."""

TABLE_TOLERANCE_M = 1e-6
"""How far (m) a table row may be broken at a best-reach posture and still count as met
(SNOPT's default feasibility tolerance)."""

NEAR_TABLE_M = 0.03
"""A constrained best-reach solve carries the table rows within this height (m) of their
bound (``_constrained_solve``)."""

GAP_M = 0.001
"""A constrained best-reach search ends at the first answer within this distance (m) of
the best reach without the constraints, which no constrained answer can beat (on a
reachable target most starts reach it, each with another posture)."""

SCREENING_ROUNDS = 6
"""At most this many solves, each with the rows its last answer came near, per start."""

CLEAR_SLACK = 1e-6
"""How far above 1 the minimum-distance penalty of a solved posture may be and count as
clear (the re-solve is made whenever the unconstrained best is above 1)."""

KeepClear = Any
"""``clearance.TorsoClearance`` (``torso_clearance``): ``keep_clear(q) -> (value, gradient
(4,))``, feasible where value <= 1, with the Drake constraint the constrained solves bind."""

KeepAbove = Any
"""``clearance.TableRows`` (``table_rows``): ``keep_above(q, rows=None) -> (margins (N,) m,
Jacobian (N, 4) m/rad)``, feasible where every margin >= 0 (with a mask ``rows`` (N,), those
rows only), with each row as the Drake constraint the constrained solves bind."""


def closest_reach(
    kinematics: Any,
    arm: str,
    p_W_target: ArrayLike,
    *,
    seeds: int = 8,
    rng: np.random.Generator | None = None,
    keep_clear: KeepClear | None = None,
    keep_above: KeepAbove | None = None,
) -> tuple[NDArray[np.float64], float]:
    """The posture within the joint limits whose fingertip comes closest to a target
    (``ArmKinematics.closest_reach``, which documents the parameters).

    The solves start from the middle of the limits, then from uniform draws within them;
    the best result is kept. When the best posture breaks ``keep_clear`` or
    ``keep_above``, the solves are repeated with both as constraints and the best
    posture that meets them is kept (the unconstrained one when no start meets them).
    """
    target = np.asarray(p_W_target, dtype=float)
    if target.shape != (3,) or not np.all(np.isfinite(target)):
        raise InputError.at(None, "p_W_target", p_W_target, "3 finite numbers in m")
    if seeds < 1:
        raise InputError.at(None, "seeds", seeds, "at least 1")
    rng = np.random.default_rng(0) if rng is None else rng
    lower, upper = kinematics.joint_limits(arm)
    _check_constraints(keep_clear, keep_above)
    cost = _distance_cost(kinematics, arm, target)

    def free(start: NDArray) -> NDArray:
        prog = MathematicalProgram()
        q_var = prog.NewContinuousVariables(4, "q")
        prog.AddBoundingBoxConstraint(lower, upper, q_var)
        prog.AddCost(cost, q_var)
        return np.clip(_solve_best_reach(prog, start).GetSolution(q_var), lower, upper)

    starts = [0.5 * (lower + upper)] + [rng.uniform(lower, upper) for _ in range(seeds - 1)]
    best, ends = _best_of(kinematics, arm, free, starts, target, None)
    if (keep_clear or keep_above) and not _meets(best[0], keep_clear, keep_above, 0.0):

        def feasible(q: NDArray) -> bool:
            return _meets(q, keep_clear, keep_above, CLEAR_SLACK)

        reach = ReachProgram(kinematics, arm, target, keep_clear)

        def constrained(seed: tuple[NDArray, bool]) -> NDArray:
            start, fresh = seed
            return _constrained_solve(reach, start, fresh, keep_clear, keep_above)

        # a start whose answer breaks only the table rows goes on from that answer (the same
        # basin, a few iterations away); one inside the torso starts afresh, clear carried
        seeds_again = [
            (end, False) if _meets(end, keep_clear, None, 0.0) else (start, True)
            for start, end in zip(starts, ends, strict=True)
        ]
        met, _ = _best_of(
            kinematics, arm, constrained, seeds_again, target, feasible, best[1] + GAP_M
        )
        if np.isfinite(met[1]):  # else no start met them: keep the best
            best = met
    return best


def _check_constraints(keep_clear: KeepClear | None, keep_above: KeepAbove | None) -> None:
    """Refuse constraints that do not carry their Drake form (a plain callable)."""
    if keep_clear is not None and not hasattr(keep_clear, "model"):
        raise InputError.at(None, "keep_clear", type(keep_clear).__name__, "a TorsoClearance")
    if keep_above is not None and not hasattr(keep_above, "constraint"):
        raise InputError.at(None, "keep_above", type(keep_above).__name__, "a TableRows")


def _distance_cost(kinematics, arm: str, target: NDArray) -> Callable:
    """``|p_WH(q) - target|^2`` over the squared reach (a dimensionless cost of order 1),
    for doubles and AutoDiff (the double-plant FK and Jacobian supply the gradient): the
    free solves' cost, in anatomical angles."""
    scale = 1.0 / kinematics.reach(arm) ** 2

    def cost(x: NDArray) -> float | AutoDiffXd:
        if x.dtype == object:
            p, J = kinematics.hand_position_and_jacobian(arm, ExtractValue(x).ravel())
            d = p - target
            gradient = (2.0 * scale * d @ J) @ ExtractGradient(x)
            return AutoDiffXd(scale * float(d @ d), gradient)
        d = kinematics.hand_position(arm, x) - target
        return scale * float(d @ d)

    return cost


def _meets(
    q: NDArray, keep_clear: KeepClear | None, keep_above: KeepAbove | None, slack: float
) -> bool:
    """Whether posture q meets ``keep_clear <= 1 + slack`` and the table rows (to
    ``TABLE_TOLERANCE_M``), those of the two that are given."""
    if keep_clear is not None and keep_clear(q)[0] > 1.0 + slack:
        return False
    return keep_above is None or bool(np.min(keep_above(q)[0]) >= -TABLE_TOLERANCE_M)


def _constrained_solve(reach, start, fresh, keep_clear, keep_above) -> NDArray:
    """One solve from ``start`` with ``keep_clear`` and the table rows as constraints.

    A constraint is carried where it can bind. From a ``fresh`` start (a start whose
    unconstrained answer was inside the torso) that is ``keep_clear`` alone; from an
    unconstrained answer, the table rows (hundreds on a mesh arm) within
    ``NEAR_TABLE_M`` of their bound there, and ``keep_clear`` if it breaks it. Where an
    answer breaks what it does not carry, that is added (the table rows within
    ``NEAR_TABLE_M`` at the answer, which the next solve starts from; ``keep_clear``
    from the start), at most ``SCREENING_ROUNDS`` times. An answer that meets what it
    carries and breaks nothing else is the answer with every constraint carried (the
    others are not active).
    """
    origin = start
    clear = keep_clear is not None and (fresh or keep_clear(start)[0] > 1.0)
    near = None
    if keep_above is not None:
        near = keep_above(start)[0] < NEAR_TABLE_M
        near &= not fresh  # a fresh start carries no table row until an answer breaks one
    for _ in range(SCREENING_ROUNDS):
        prog = reach.program(keep_clear if clear else None, keep_above, near)
        q = reach.solve(prog, start)
        margins = None if keep_above is None else keep_above(q)[0]
        broken_table = margins is not None and np.any((margins < -TABLE_TOLERANCE_M) & ~near)
        broken_clear = not clear and keep_clear is not None and keep_clear(q)[0] > 1.0
        if not (broken_table or broken_clear):
            return q
        if broken_table:
            near |= margins < NEAR_TABLE_M
            start = q
        if broken_clear:
            clear, start = True, origin
    return q


class ReachProgram:
    """The best-reach program of one arm and target on the plant positions of the
    kinematics' plant: ``min |p_WH - target|^2 / reach^2`` (a Drake ``PositionCost``), the
    arm's driven joints within the joint limits and every other position held (the other
    arm at the idle posture of ``keep_clear``, else at anatomical zero; held joints at their
    angles), with the constraints as Drake evaluators: SNOPT calls no Python.

    The anatomical angles map onto the plant's by a shift and a sign per joint
    (``description.ArmLayout``), so the program is the one in anatomical angles, solved
    in the plant's.
    """

    def __init__(self, kinematics: Any, arm: str, target: NDArray, keep_clear: Any) -> None:
        from pydrake.multibody.inverse_kinematics import PositionCost

        plant = kinematics.plant
        self.layout = kinematics.layout(arm)
        self.index = kinematics.position_indices(arm)
        self.lower, self.upper = kinematics.joint_limits(arm)
        if keep_clear is not None:
            if not np.array_equal(keep_clear.index, self.index):  # another arm, or plant
                raise InputError.at(
                    None, "keep_clear", keep_clear.index, f"the {arm} arm's joints {self.index}"
                )
            held = keep_clear.q_plant.copy()
        else:
            held = kinematics.to_plant_positions(np.zeros(4), np.zeros(4))
        a, b = self.layout.to_urdf(self.lower), self.layout.to_urdf(self.upper)
        self.x_lower, self.x_upper, self.held = held.copy(), held.copy(), held
        self.x_lower[self.index] = np.minimum(a, b)
        self.x_upper[self.index] = np.maximum(a, b)
        scale = 1.0 / kinematics.reach(arm) ** 2
        self.context = plant.CreateDefaultContext()
        hand = plant.GetFrameByName(f"{arm}_hand", kinematics.model_instance)
        self.cost = PositionCost(
            plant, plant.world_frame(), target, hand, np.zeros(3), scale * np.eye(3), self.context
        )

    def program(self, keep_clear: Any = None, keep_above: Any = None, rows: NDArray | None = None):
        """The program (and its variables), with ``keep_clear <= 1`` and the table rows of
        the mask ``rows`` as constraints, those that are given."""
        prog = MathematicalProgram()
        x = prog.NewContinuousVariables(len(self.held), "q")
        prog.AddBoundingBoxConstraint(self.x_lower, self.x_upper, x)
        prog.AddCost(self.cost, x)
        if keep_clear is not None:
            prog.AddConstraint(keep_clear.model.constraint, x)
        if keep_above is not None and rows is not None:
            for row in np.flatnonzero(rows):
                prog.AddConstraint(keep_above.constraint(int(row)), x)
        return prog, x

    def solve(self, program: tuple, start: NDArray) -> NDArray:
        """The anatomical posture (4,) rad, within the limits, of a solve from ``start``."""
        prog, x = program
        x0 = self.held.copy()
        x0[self.index] = self.layout.to_urdf(start)
        q = self.layout.to_anatomical(_solve_best_reach(prog, x0).GetSolution(x)[self.index])
        return np.clip(q, self.lower, self.upper)


def _best_of(kinematics, arm, solve, starts, target, feasible, good_enough_m=-1.0) -> tuple:
    """Of ``solve(start) -> q`` from each of ``starts``, the answer whose hand comes
    closest (and is ``feasible`` if given), as (q, distance), and every start's answer
    (up to the first that comes within ``good_enough_m``)."""
    best_q, best_d, ends = None, np.inf, []
    for start in starts:
        if best_d <= good_enough_m:
            break
        q = solve(start)
        ends.append(q)
        if feasible is not None and not feasible(q):
            continue
        d = float(np.linalg.norm(kinematics.hand_position(arm, q) - target))
        if d < best_d:
            best_q, best_d = q, d
    return (best_q, best_d), ends


def _solve_best_reach(prog: MathematicalProgram, start: NDArray) -> object:
    """One best-reach solve from ``start``: SNOPT with ``BEST_REACH_MAJOR_ITERATIONS``
    (Drake's choice of solver, with its defaults, where SNOPT is missing)."""
    solver = SnoptSolver()
    if not solver.available():
        return Solve(prog, start)
    options = SolverOptions()
    options.SetOption(solver.solver_id(), "Major iterations limit", BEST_REACH_MAJOR_ITERATIONS)
    return solver.Solve(prog, start, options)
