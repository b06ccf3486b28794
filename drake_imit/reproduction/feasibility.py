"""Whether a knot trajectory meets the reproduction program's constraints: the largest
violation of each kind, and the tolerances a solution is held to.
"""

from __future__ import annotations

import numpy as np

from drake_imit.reproduction.program import ReproductionProgram, dense_table_violation
from drake_imit.robot.clearance import hand_positions


def constraint_violations(program: ReproductionProgram, X: np.ndarray) -> dict[str, float]:
    """Largest violation of each constraint kind at knots X (K, 4) rad (0 = satisfied).

    Keys: ``limits`` and ``start`` (rad), ``velocity`` (rad/s; over a held interval any
    motion), ``acceleration`` (rad/s^2, the knots' second differences), ``table`` (m below
    its bound, the deepest table-clearance point at the knots after the first),
    ``table_dense`` (the same on the dense trajectory, see
    :func:`dense_table_violation`), ``collision`` (penalty above 1; 0 without a
    collision model), and, when the program has an end reach, ``end_reach`` (m beyond
    its radius).
    """
    X = np.asarray(X, dtype=float)
    M = program.table.margins(program.kinematics, program.arm, X)
    dt = np.diff(program.knot_times)
    excess = np.abs(np.diff(X, axis=0)) - program.velocity_steps[:, None]
    second = np.abs(np.diff(X, n=2, axis=0)) - program.acceleration_step
    out = {
        "limits": float(max(np.max(program.lower - X), np.max(X - program.upper), 0.0)),
        "start": float(np.max(np.abs(X[0] - program.rest_posture))),
        "velocity": float(max(np.max(excess / dt[:, None]), 0.0)),
        "acceleration": float(max(np.max(second, initial=0.0) / np.mean(dt) ** 2, 0.0)),
        "table": float(max(-np.min(M[1:]), 0.0)),
        "table_dense": dense_table_violation(program, X, M),
        "collision": 0.0,
    }
    if program.end_reach is not None:
        target, radius = program.end_reach
        end = hand_positions(program.kinematics, program.arm, X[-1:])[0]
        out["end_reach"] = max(float(np.linalg.norm(end - target)) - radius, 0.0)
    if program.collision is not None:
        Q = program.plant_positions(X)
        out["collision"] = float(max(max(program.collision.value(q) for q in Q[1:]) - 1.0, 0.0))
    return out


# -- feasibility ----------------------------------------------------------------
FEASIBILITY_TOLERANCE = {
    "limits": 1e-6,
    "start": 1e-9,
    "velocity": 1e-4,
    "acceleration": 0.05,
    "table": 1e-5,
    "table_dense": 1e-3,
    "collision": 1e-3,
    "end_reach": 1e-4,
}
"""Largest violation of each constraint kind (units of ``constraint_violations``) accepted."""


def is_feasible(violations: dict[str, float]) -> bool:
    """Every violation of :func:`constraint_violations` within ``FEASIBILITY_TOLERANCE``."""
    return all(violations[key] <= FEASIBILITY_TOLERANCE[key] for key in violations)
