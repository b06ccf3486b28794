"""The Bekkering experiment, end to end: the one place that knows the order of the stages.

Read :func:`run_experiment` top to bottom to follow the demonstrations from
file (or synthesis) to the robot's chosen, simulated motion:

1. models          the robot and the demonstrator as Drake plants (``robot_model``)
2. demonstrations  synthetic (``demonstrations``) or recorded (``recordings``)
3. calibration     ramp limits from a minute of random motion (``condition_model``)
4. encoding        HMMs, generalisation and weights per condition (``condition_model``)
5. candidates      per robot arm, mirrored and rescaled (``candidates``)
6. baseline        pseudo-inverse IK + gamma descent (``baseline``)
7. program         the Drake MathematicalProgram, warm-started (``program``/``solvers``)
                   (6 and 7 run per candidate on the machine's cores; ``timings_s``
                   holds their CPU seconds, ``reproduction`` the wall time)
8. choice          lowest exact J_tot per preference setting (``cost``)
9. simulation      the chosen motion on a simulated HOAP-2 (``simulation``)

It writes nothing: ``report.write_outputs`` turns the outcome into
``results.json``, the tables and the figures, and ``cli.run_experiment_command``
(``drake-imit experiment``) runs both into a staged output folder.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import cache, partial
from typing import TYPE_CHECKING, Any

import numpy as np

from drake_imit.checks.setup_checks import (
    check_arm_chains,
    check_arm_drives,
    check_demonstrations,
    check_robot_setup,
    check_sensors,
    result_warnings,
    robot_setup_warnings,
)
from drake_imit.encoding.condition import (
    EncodedCondition,
    Ramps,
    calibrate_ramps,
    encode_condition,
    needs_calibration,
)
from drake_imit.io.results import Record, Results
from drake_imit.io.scenario import ARMS, BodySpec, Scenario, SolverSettings, TableScene
from drake_imit.outcomes import (
    CandidateOutcome,
    ConditionOutcome,
    PreferenceOutcome,
    Timings,
    experiment_results,
    reproduction_trajectory,
)
from drake_imit.reproduction.baseline import (
    BaselineResult,
    Rollouts,
    other_starts,
    reach_motion,
    reproduce_baseline,
)
from drake_imit.reproduction.candidates import Candidate
from drake_imit.reproduction.condition_model import robot_reference
from drake_imit.reproduction.gesture_check import (
    gesture_notes,
    other_dot,
    reproduce_with_gesture_check,
)
from drake_imit.reproduction.reference import ConditionReference
from drake_imit.robot.robot_model import ArmLimits
from drake_imit.util.errors import InputError
from drake_imit.util.progress import bar

if TYPE_CHECKING:
    from drake_imit.reproduction.solvers import ReproductionRequest


@dataclass(frozen=True, eq=False)
class Experiment:
    """The outcome of :func:`run_experiment`: every stage's outcome per condition, and the
    results (``results.json`` is ``results.to_dict()``)."""

    scenario: Scenario
    conditions: tuple[ConditionOutcome, ...]
    results: Results


Progress = Callable[[str], None]


@dataclass(frozen=True, eq=False)
class RobotSetup:
    """The robot of a scenario, ready for the reproduction stages.

    Attributes
    ----------
    kinematics : robot_model.ArmKinematics
        At the scenario's base pose.
    rest_posture : array, shape (4,)
        Anatomical rest posture of both arms, radians.
    limits : dict arm -> ArmLimits
    rest_hand_m : dict arm -> array (3,)
        Hand positions at rest in W, metres.
    """

    kinematics: Any
    rest_posture: np.ndarray
    limits: dict[str, ArmLimits]
    rest_hand_m: dict[str, np.ndarray]


def robot_setup(robot: BodySpec) -> RobotSetup:
    """The robot's kinematics, rest posture, joint limits and rest hand positions
    (``robot``: the scenario's ``[robot]``)."""
    from drake_imit.robot.scene import RobotScene

    kinematics = RobotScene.of_body(robot, "robot").kinematics
    rest = np.asarray(robot.rest_posture, dtype=float)
    return RobotSetup(
        kinematics=kinematics,
        rest_posture=rest,
        limits={arm: ArmLimits(*kinematics.joint_limits(arm)) for arm in ARMS},
        rest_hand_m={arm: kinematics.hand_position(arm, rest).copy() for arm in ARMS},
    )


def checked_robot_setup(scenario: Scenario) -> tuple[RobotSetup, BestReach]:
    """The robot's set-up, refused (InputError naming the scenario) unless it can perform
    the experiment (:func:`check_setup`); with the memoised closest reach it measured.
    ``experiment`` and ``kinematics`` both check so."""
    setup = robot_setup(scenario.robot)
    best_reach = BestReach(setup.kinematics, setup.rest_posture)
    check_arm_chains(setup.kinematics, scenario.source)  # the best reach needs a chain
    check_setup(scenario, setup, best_reach)
    check_arm_drives(setup.kinematics, scenario.robot, scenario.source)
    return setup, best_reach


def check_setup(scenario: Scenario, setup: RobotSetup, best_reach: BestReach) -> None:
    """Refuse a scenario whose robot, at this set-up, cannot perform the experiment
    (:func:`~drake_imit.checks.setup_checks.check_robot_setup`: rest hands, limits,
    the dots within reach, the arms clear at rest)."""
    check_robot_setup(
        scenario.robot,
        scenario.scene,
        setup.rest_hand_m,
        setup.limits,
        best_reach,
        best_reach.rest_clearance,
        source=scenario.source,
    )


REACH_START_HEIGHT_M = 0.01
"""The closest-reach solve starts from the posture that reaches this far (m) above the
target (within the solve's 2 cm): a fingertip on the table top often lays the forearm
on it too, a start the restoration could not always free."""


class BestReach:
    """The closest any posture of an arm comes to a target (Drake IK), memoised: within
    the joint limits, clear of the torso and the other arm at rest, and with the arm's
    geometry above the table as in the reproduction program (``robot.best_reach``)."""

    def __init__(self, kinematics: Any, rest_posture: np.ndarray) -> None:
        self.kinematics = kinematics
        self.rest_posture = rest_posture
        self.cache: dict[tuple, tuple[np.ndarray, float]] = {}
        self.clear: dict[str, Callable] = {}
        self.above: dict[str, Callable] = {}

    def posture(self, arm: str, target_m: np.ndarray) -> tuple[np.ndarray, float]:
        """The posture (4,) rad within the limits, clear of the torso and the other arm at
        rest and above the table, whose hand comes closest to ``target_m``, and that
        distance (m)."""
        key = self._key(arm, target_m)
        if key not in self.cache:
            self.cache[key] = self.kinematics.closest_reach(
                arm, target_m, keep_clear=self._keep_clear(arm), keep_above=self._keep_above(arm)
            )
        return self.cache[key]

    def __call__(self, arm: str, target_m: np.ndarray) -> float:
        return float(self.posture(arm, target_m)[1])

    def prefetch(self, targets: Sequence[tuple[str, np.ndarray]]) -> None:
        """Solve the best reach of every (arm, target) not yet known, in parallel."""
        from drake_imit.util.parallel import fork_map

        todo = {self._key(arm, t): (arm, np.asarray(t, dtype=float)) for arm, t in targets}
        todo = {key: job for key, job in todo.items() if key not in self.cache}
        jobs = [partial(self.posture, arm, target) for arm, target in todo.values()]
        for key, result in zip(todo, fork_map(jobs, stage="best reach"), strict=True):
            self.cache[key] = result

    @staticmethod
    def _key(arm: str, target_m: np.ndarray) -> tuple:
        return (arm, *np.round(np.asarray(target_m, dtype=float), 6))

    def rest_clearance(self, arm: str) -> float:
        """The minimum-distance penalty of ``arm`` at rest (<= 1: clear)."""
        return float(self._keep_clear(arm)(np.asarray(self.rest_posture, dtype=float))[0])

    def _keep_clear(self, arm: str) -> Callable:
        """The minimum-distance constraint of ``arm``, the other at rest (built once)."""
        from drake_imit.robot.clearance import torso_clearance

        if arm not in self.clear:
            self.clear[arm] = torso_clearance(self.kinematics, arm, self.rest_posture)
        return self.clear[arm]

    def _keep_above(self, arm: str) -> Callable:
        """The table rows of ``arm`` (built once: their row subsets are shared by every
        target)."""
        from drake_imit.robot.clearance import table_rows

        if arm not in self.above:
            self.above[arm] = table_rows(self.kinematics, arm)
        return self.above[arm]


def _quiet(_: str) -> None:
    pass


def run_experiment(
    scenario: Scenario,
    *,
    demonstrations: Sequence[Any] | None = None,
    solver: str | None = None,
    preferences: Sequence[str] | None = None,
    simulate: bool = True,
    progress: Progress = _quiet,
) -> Experiment:
    """Run the whole experiment on one scenario.

    Parameters
    ----------
    scenario : Scenario
    demonstrations : sequence of Demonstration, optional
        Recorded demonstrations; synthesised from the scenario when ``None``.
    solver : str, optional
        Try this solver first (default: the scenario's order).
    preferences : sequence of str, optional
        Names of the goal-preference settings to run (default: all).
    simulate : bool
        Check each chosen reproduction in a Drake simulation.
    progress : callable
        Receives one line per step of long work.

    Solves stop on iteration caps (the clock is a safety net) and BLAS runs on one
    thread: the same inputs give the same results under any load and worker count.
    """
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        return _run_experiment(scenario, demonstrations, solver, preferences, simulate, progress)


def _run_experiment(
    scenario: Scenario,
    demonstrations: Sequence[Any] | None,
    solver: str | None,
    preferences: Sequence[str] | None,
    simulate: bool,
    progress: Progress,
) -> Experiment:
    """:func:`run_experiment`'s stages, in order."""
    timings = Timings()
    settings = [
        (name, np.asarray(scenario.preference(name)))
        for name in (preferences or [n for n, _ in scenario.preferences])
    ]

    with timings.stage("models"):
        check_sensors(scenario.sensors, scenario.source)
        setup, best_reach = checked_robot_setup(scenario)
    setup_warnings = robot_setup_warnings(setup.kinematics)
    for record in setup_warnings:  # before any solve; in results.json and printed at the end
        progress(f"warning: {record['message']}")

    with timings.stage("demonstrations"):
        demonstrations = _demonstrations(scenario, demonstrations, progress)

    with timings.stage("calibration"):
        ramps = calibrated_ramps(scenario)

    encode = partial(encode_condition, **encoding_inputs(scenario))
    prepared = _encode_and_map(
        scenario.conditions, demonstrations, encode, ramps, setup, timings, progress
    )
    with timings.stage("candidates"):
        prepared = _with_best_reaches(prepared, best_reach)

    reproduced = _reproduce_candidates(
        prepared, setup, scenario.solver, settings, solver, timings, progress
    )
    outcomes = _choose_all(prepared, reproduced, settings, timings)

    if simulate:
        progress(f"simulating the {2 * len(outcomes)} chosen reproductions")
        with timings.stage("simulation"):
            _simulate_choices(
                scenario.robot, scenario.scene, setup.kinematics.description, outcomes
            )

    results = experiment_results(scenario, outcomes, timings.as_dict(), ramps)
    # the real problems (the set-up's first; printed) and the outcomes of eq. 4 (in table2.md)
    warnings = (*(Record(**w) for w in setup_warnings), *result_warnings(results))
    results = results.with_records(warnings, gesture_notes(results))
    return Experiment(scenario=scenario, conditions=tuple(outcomes), results=results)


def _with_best_reaches(prepared: list[_Prepared], best_reach: BestReach) -> list[_Prepared]:
    """Each candidate's best reach (solved on every core), into its condition."""
    best_reach.prefetch([(c.arm, c.target_m) for p in prepared for c in p.candidates])
    return [
        replace(p, best_reach_m=tuple(best_reach(c.arm, c.target_m) for c in p.candidates))
        for p in prepared
    ]


def _demonstrations(
    scenario: Scenario, demonstrations: Sequence[Any] | None, progress: Progress
) -> tuple[Any, ...]:
    """The recorded demonstrations, or synthetic ones; checked against the scenario."""
    from drake_imit.encoding.demonstrations import synthesise_demonstrations

    synthetic = demonstrations is None
    if synthetic:
        progress("synthesising demonstrations")
        demonstrations = synthesise_demonstrations(scenario)
    demonstrations = tuple(demonstrations)
    try:
        check_demonstrations(
            scenario.dots,
            demonstrations,
            "<demonstrations>",
            scenario_source=scenario.source,
            conditions=scenario.conditions,
        )
    except InputError as error:
        if not synthetic:
            raise
        # the set is the scenario's own making: its settings are at fault, not a label
        detail = str(error).removeprefix("<demonstrations>: ")
        raise InputError(
            f"{scenario.source or scenario.name}: the demonstrator this scenario sets up does"
            f" not make its gestures ({detail}); check [demonstrator] base_position_m,"
            " [sensors] vision_rate_hz and vision_noise_m, [demonstrations] duration_s and"
            " hold_s"
        ) from None
    return demonstrations


def calibrated_ramps(scenario: Scenario) -> Ramps:
    """The paper's one ramp f: the scenario's ``[ramp]``, a sigma_max given as
    ``"calibrate"`` measured on the demonstrator's random motion (``random_motion``, the
    ramp's ``calibration_duration_s``)."""
    from drake_imit.encoding.random_motion import random_motion

    motion = random_motion(scenario, "demonstrator") if needs_calibration(scenario.ramp) else None
    return calibrate_ramps(scenario.ramp, motion)


def encoding_inputs(scenario: Scenario) -> dict[str, Any]:
    """What ``encode_condition`` takes of a scenario besides the demonstrations and the
    ramps: the sensors' accuracy, the dots, the seed (keyword arguments)."""
    return {"sensors": scenario.sensors, "dots": scenario.dots, "seed": scenario.seed}


@dataclass(frozen=True, eq=False)
class _Prepared:
    """One condition encoded, and its candidates mapped into the robot's space.

    ``best_reach_m`` holds, per candidate, the closest its arm comes to its
    target (metres, Drake IK).
    """

    encoded: EncodedCondition
    reference: ConditionReference
    candidates: tuple[Candidate, ...]
    best_reach_m: tuple[float, ...]


def _encode_and_map(
    conditions: Sequence[Any],
    demonstrations: Sequence[Any],
    encode: Callable[..., EncodedCondition],
    ramps: Ramps,
    setup: RobotSetup,
    timings: Timings,
    progress: Progress,
) -> list[_Prepared]:
    """Sections II-III for each condition: HMMs and weights (``encode``: ``encode_condition``
    with the scenario's sensors, dots and seed; the conditions on the machine's cores, each
    from its own seed), then the robot's candidates."""
    from drake_imit.util.parallel import fork_map

    for condition in conditions:
        progress(f"{condition.id}: encoding")
    with timings.stage("encoding"), bar(len(conditions), "encoding", unit="conditions") as done:
        jobs = [partial(encode, condition, demonstrations, ramps) for condition in conditions]
        encoded_all = fork_map(jobs, stage="encoding", on_done=done)
    prepared = []
    with timings.stage("candidates"):
        for encoded in encoded_all:
            reference, candidates = robot_reference(
                encoded, setup.rest_hand_m, setup.rest_posture, ramps
            )
            prepared.append(_Prepared(encoded, reference, tuple(candidates), ()))
    return prepared


def _reproduce_candidates(
    prepared: Sequence[_Prepared],
    setup: RobotSetup,
    solver_settings: SolverSettings,
    settings: Sequence[tuple[str, np.ndarray]],
    solver: str | None,
    timings: Timings,
    progress: Progress,
) -> list[_Reproduced]:
    """Section IV: baseline and program of every candidate under every setting.

    Independent jobs on the machine's cores (only their plain results come
    back), in the order of ``prepared`` and its candidates.
    """
    from drake_imit.reproduction.solvers import ReproductionRequest
    from drake_imit.util.parallel import fork_map

    def request(reference: ConditionReference, candidate: Candidate) -> ReproductionRequest:
        return ReproductionRequest(
            setup.kinematics,
            candidate,
            reference,
            setup.rest_posture,
            setup.limits[candidate.arm],
            solver_settings,
            solver=solver,
        )

    jobs = [
        partial(
            reproduce_candidate,
            request(c.reference, cand),
            settings,
            reach_m,
            other_dot(cand.target_m, c.reference.dot_positions),
        )
        for c in prepared
        for cand, reach_m in zip(c.candidates, c.best_reach_m, strict=True)
    ]
    progress(f"reproducing {len(jobs)} candidates under {len(settings)} settings")
    with timings.stage("reproduction"), bar(len(jobs), "reproduction", unit="candidates") as done:
        return fork_map(jobs, stage="reproduction", on_done=done)


def _choose_all(
    prepared: Sequence[_Prepared],
    reproduced: Sequence[_Reproduced],
    settings: Sequence[tuple[str, np.ndarray]],
    timings: Timings,
) -> list[ConditionOutcome]:
    """:func:`_choose` per condition; the candidates' CPU seconds counted to their stages."""
    remaining = iter(reproduced)
    outcomes = []
    for condition in prepared:
        per_candidate = [next(remaining) for _ in condition.candidates]
        for done in per_candidate:
            timings.add("baseline", done.baseline_s)
            timings.add("program", done.program_s)
            timings.add("optimisation", done.solve_s)
            timings.add("gesture_check", done.check_s)
        outcomes.append(_choose(condition, per_candidate, settings))
    return outcomes


def _choose(
    prepared: _Prepared,
    per_candidate: Sequence[_Reproduced],
    settings: Sequence[tuple[str, np.ndarray]],
) -> ConditionOutcome:
    """Table II for one condition: per setting, the candidate of lowest exact J_tot."""
    reference = prepared.reference
    per_preference = {}
    for name, alpha in settings:
        results = tuple(
            CandidateOutcome(
                candidate=candidate,
                baseline=done.results[name][0],
                program=done.results[name][1],
                goal_costs=np.asarray(done.results[name][1].goal_costs),
                J_tot=float(done.results[name][1].J_tot),
                joint_angles=done.results[name][1].joint_angles,
                hand_path=done.results[name][1].hand_path,
                best_reach_m=reach_m,
                gesture_check=done.results[name][2],
                trajectory=reproduction_trajectory(reference, done.results[name][1]),
            )
            for candidate, done, reach_m in zip(
                prepared.candidates, per_candidate, prepared.best_reach_m, strict=True
            )
        )
        chosen = int(np.argmin([r.J_tot for r in results]))
        per_preference[name] = PreferenceOutcome(
            name=name, alpha=alpha, candidates=results, chosen=chosen
        )
    return ConditionOutcome(
        encoded=prepared.encoded, reference=reference, preferences=per_preference
    )


@dataclass(frozen=True, eq=False)
class _Reproduced:
    """One candidate reproduced under every setting, with the CPU time of each method."""

    results: dict[str, tuple[BaselineResult, Any, Any]]  # baseline, program, gesture check
    baseline_s: float
    program_s: float
    solve_s: float  # inside the solvers: the candidate's own solve
    check_s: float  # inside the solvers: the gesture check's closest-reach solves


def reproduce_candidate(
    request: ReproductionRequest,
    settings: Sequence[tuple[str, np.ndarray]],
    best_reach_m: float,
    other_dot_m: np.ndarray | None,
) -> _Reproduced:
    """The baseline (the warm start), then the program and its gesture check, for each
    preference setting (``gesture_check.reproduce_with_gesture_check``: a candidate that
    stops short of its best reach is also solved with its end held there).

    The baseline's roll-outs do not depend on alpha and are shared by the settings.
    """
    from drake_imit.reproduction.solvers import reproduce

    kinematics, candidate, reference = request.kinematics, request.candidate, request.reference
    rollouts = Rollouts(kinematics, candidate, reference, request.rest_posture, request.limits)
    results, baseline_s, program_s = {}, 0.0, 0.0
    solve_s = [0.0, 0.0]  # the candidate's own solves, the gesture check's

    @cache
    def reach_start() -> np.ndarray:
        """A motion to the arm's best-reach posture (the closest-reach solve's start)."""
        above = np.asarray(candidate.target_m) + np.array([0.0, 0.0, REACH_START_HEIGHT_M])
        posture, _ = BestReach(kinematics, request.rest_posture).posture(candidate.arm, above)
        return reach_motion(reference.time_s, request.rest_posture, posture)

    for name, alpha in settings:  # CPU seconds of this process (BLAS on one thread)
        begin = time.process_time()
        base = reproduce_baseline(rollouts, alpha)
        middle = time.process_time()
        capped = []  # per solve: stopped by the wall-clock safety net

        def solve(end_reach=None, starts=None, initial=None, alpha=alpha, base=base, capped=capped):
            if starts is None:  # the baseline's gamma = 0 roll-out
                starts = other_starts(rollouts, base)
            cpu = time.process_time()
            result = reproduce(
                request,
                alpha,
                base,
                end_reach=end_reach,
                initial=initial,
                other_starts=starts,
            )
            gesture_check = end_reach is not None or initial is not None
            solve_s[1 if gesture_check else 0] += time.process_time() - cpu
            capped.append(result.time_capped)
            return result

        program, check = reproduce_with_gesture_check(
            solve, solve(), candidate.target_m, other_dot_m, best_reach_m, reach_start
        )
        program = replace(program, time_capped=any(capped))  # the gesture check's solves too
        baseline_s += middle - begin
        program_s += time.process_time() - middle
        results[name] = (base, program, check)
    return _Reproduced(results, baseline_s, program_s, *solve_s)


def _simulation_check(
    robot: BodySpec,
    scene: TableScene,
    description: Any,
    outcome: ConditionOutcome,
    preference: PreferenceOutcome,
) -> Any:
    """The simulation check (``simulation.SimulationCheck``) of one chosen reproduction."""
    from drake_imit.checks.simulation import simulate_exported
    from drake_imit.reproduction.trajectory import exported_trajectory

    best = preference.candidates[preference.chosen]
    dot = best.candidate.target_m if outcome.encoded.condition.dots else None
    exported = exported_trajectory(robot, best.candidate.arm, *best.trajectory)  # as written
    check, _ = simulate_exported(
        robot, scene, best.candidate.arm, exported, target_dot_m=dot, description=description
    )
    return check


def _simulate_choices(
    robot: BodySpec, scene: TableScene, description: Any, outcomes: Sequence[ConditionOutcome]
) -> None:
    """Check every chosen reproduction in simulation, on the machine's cores.

    Each simulation builds its own Drake diagram in the process that runs it;
    only the plain check comes back (:func:`drake_imit.util.parallel.fork_map`).
    """
    from drake_imit.util.parallel import fork_map

    pairs = [(o, name) for o in outcomes for name in o.preferences]
    jobs = [
        partial(_simulation_check, robot, scene, description, o, o.preferences[name])
        for o, name in pairs
    ]
    with bar(len(jobs), "simulation", unit="reproductions") as done:
        checks = fork_map(jobs, stage="simulation", on_done=done)
    for (outcome, name), check in zip(pairs, checks, strict=True):
        outcome.preferences[name] = replace(outcome.preferences[name], simulation=check)
