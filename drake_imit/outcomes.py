"""The experiment's typed outcomes (per condition, setting and candidate) and the
``results.json`` written from them (``docs/results.schema.json``), with the stage
timings of a run.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drake_imit.encoding.condition import EncodedCondition, Ramps
from drake_imit.io.results import CandidateResult, ConditionResult, Results, SettingResult
from drake_imit.io.scenario import Scenario
from drake_imit.reproduction.baseline import BaselineResult
from drake_imit.reproduction.candidates import Candidate
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.util.results_input import RESULTS_FORMAT, RESULTS_FORMAT_VERSION

CPU_STAGES = frozenset({"baseline", "program", "optimisation", "gesture_check"})
"""The stages whose time is CPU time, summed over the worker processes."""


def process_cpu_s() -> float:
    """CPU seconds of this process and of its finished worker processes (user + system)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


@dataclass
class Timings:
    """Seconds per stage, in the order the stages ran: wall time, except the stages
    :data:`CPU_STAGES` (CPU time of the candidates' solves, summed over the workers);
    ``total`` is the run's wall time, ``cpu_total`` its CPU time (this process and its
    workers)."""

    stages: dict[str, float] = field(default_factory=dict)
    start: float = field(default_factory=time.perf_counter)
    cpu_start: float = field(default_factory=process_cpu_s)

    @contextmanager
    def stage(self, name: str) -> Iterator[None]:
        begin = time.perf_counter()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - begin)

    def add(self, name: str, seconds: float) -> None:
        """Count ``seconds`` more to stage ``name``."""
        self.stages[name] = self.stages.get(name, 0.0) + seconds

    def as_dict(self) -> dict[str, float]:
        return {
            "total": time.perf_counter() - self.start,
            "cpu_total": process_cpu_s() - self.cpu_start,
            **self.stages,
        }


@dataclass(frozen=True, eq=False)
class CandidateOutcome:
    """One candidate's reproduction under one preference setting.

    ``joint_angles`` (T, 4) and ``hand_path`` (T, 3) are the reproduction the
    choice is based on (the program's, or the baseline's if it was better).
    """

    candidate: Candidate
    baseline: BaselineResult
    program: Any  # solvers.ProgramResult
    goal_costs: np.ndarray
    J_tot: float
    joint_angles: np.ndarray
    hand_path: np.ndarray
    best_reach_m: float = float("nan")
    gesture_check: Any = None  # gesture_check.GestureCheck
    trajectory: tuple[np.ndarray, np.ndarray] | None = None
    """The reproduction every 10 ms (``trajectory.dense_motion``): time (n,) s, anatomical
    joint angles (n, 4) rad; what is simulated and exported."""


def reproduction_trajectory(
    reference: ConditionReference, program: Any
) -> tuple[np.ndarray, np.ndarray]:
    """The 10 ms trajectory of a program result (``solvers.ProgramResult``): the PCHIP curve
    through its knots, or through the baseline's dense roll-out where that was kept."""
    from drake_imit.reproduction.trajectory import dense_motion

    if program.used_warm_start:
        return dense_motion(reference.time_s, program.joint_angles)
    return dense_motion(program.knot_times, program.knot_angles)


@dataclass(frozen=True, eq=False)
class PreferenceOutcome:
    """The candidates of one condition under one goal preference, and the choice."""

    name: str
    alpha: np.ndarray
    candidates: tuple[CandidateOutcome, ...]
    chosen: int
    simulation: Any = None  # simulation.SimulationCheck


@dataclass(frozen=True, eq=False)
class ConditionOutcome:
    """Everything computed for one demonstrated condition."""

    encoded: EncodedCondition
    reference: ConditionReference
    preferences: dict[str, PreferenceOutcome]


REACHABLE_TOLERANCE_M = 0.005
"""A target is reachable by an arm if some posture within the limits puts the hand this close."""


def drake_version() -> str:
    """The installed Drake's version (its package's metadata: pydrake has no
    ``__version__``), or ``"unknown"`` when Drake was not installed as a package."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("drake")
    except PackageNotFoundError:
        return "unknown"


def experiment_results(
    scenario: Scenario,
    outcomes: Sequence[ConditionOutcome],
    timings: dict[str, float],
    ramps: Ramps,
) -> Results:
    """The results of a run (``io.results``; ``results.json`` is their ``to_dict()``): with
    the calibrated ramps and the solver settings, so that the costs and weights can be read
    from the file alone."""
    solver = scenario.solver
    return Results(
        format=RESULTS_FORMAT,
        format_version=RESULTS_FORMAT_VERSION,
        scenario=scenario.name,
        scenario_file=str(scenario.source) if scenario.source else None,
        seed=scenario.seed,
        drake_version=drake_version(),
        timings_s=timings,
        ramps={
            "joint_rad": {"sigma_min": ramps.joint.sigma_min, "sigma_max": ramps.joint.sigma_max},
            "position_m": {
                "sigma_min": ramps.position.sigma_min,
                "sigma_max": ramps.position.sigma_max,
            },
        },
        solver={
            "knots": solver.knots,
            "tolerance": solver.tolerance,
            "max_time_s": solver.max_time_s,
            "solvers": list(solver.solvers),
        },
        conditions=tuple(_condition_result(outcome) for outcome in outcomes),
    )


def _condition_result(outcome: ConditionOutcome) -> ConditionResult:
    """One condition's results: its weights and, per setting, the candidates."""
    condition = outcome.encoded.condition
    preferences = {}
    for name, pref in outcome.preferences.items():
        chosen = pref.candidates[pref.chosen].candidate
        preferences[name] = SettingResult(
            alpha=tuple(float(a) for a in pref.alpha),
            candidates=tuple(_candidate_result(r, outcome, name) for r in pref.candidates),
            chosen={"arm": chosen.arm, "gesture": chosen.gesture},
            simulation=pref.simulation.as_dict() if pref.simulation is not None else None,
        )
    return ConditionResult(
        id=condition.id,
        demonstrated_arm=condition.arm,
        gesture=condition.gesture,
        dots=condition.dots,
        weights=outcome.encoded.weights.as_dict(),
        preferences=preferences,
    )


def _candidate_result(
    r: CandidateOutcome, outcome: ConditionOutcome, setting: str
) -> CandidateResult:
    """One candidate's results under the setting ``setting``."""
    from drake_imit.reproduction.cost import goal_terms
    from drake_imit.reproduction.trajectory import (
        dense_motion,
        file_name,
        motion_check,
        ros_file_name,
    )

    program, reference = r.program, outcome.reference
    baseline_motion = dense_motion(reference.time_s, r.baseline.joint_angles)
    terms = goal_terms(reference, r.candidate.arm, reference.time_s, r.joint_angles, r.hand_path)
    csv = file_name(outcome.encoded.condition.id, setting, r.candidate.arm, r.candidate.gesture)
    return CandidateResult(
        arm=r.candidate.arm,
        gesture=r.candidate.gesture,
        goal_costs=tuple(float(g) for g in r.goal_costs),
        J_terms=terms.as_dict(),
        J_tot=r.J_tot,
        baseline={
            "J_tot": r.baseline.J_tot,
            "gamma": r.baseline.gamma,
            "time_s": r.baseline.time_s,
            "feasible": bool(program.warm_start_feasible),
            "motion": motion_check(*baseline_motion).as_dict(),
        },
        program=program.as_dict(),
        final_hand_m=tuple(float(v) for v in r.hand_path[-1]),
        target_m=tuple(float(v) for v in r.candidate.target_m),
        target={
            "reachable": bool(r.best_reach_m <= REACHABLE_TOLERANCE_M),
            "best_reach_distance_m": r.best_reach_m,
        },
        gesture_check=r.gesture_check.as_dict(),
        motion=motion_check(*r.trajectory).as_dict(),
        trajectory_file=csv,
        joint_trajectory_file=ros_file_name(csv),
    )
