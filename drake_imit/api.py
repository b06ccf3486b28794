"""The Python API for a notebook: run the experiment, read its tables, trajectories and figures.

::

    import drake_imit as di

    r = di.run("bekkering", overrides={"solver.knots": 50})
    r.table2()                # pandas DataFrame: Table II, one row per candidate
    r.candidates()            # every candidate with its goal costs, solve and gesture check
    traj = r.trajectory("right-contralateral-dots", "goal_directed")
    traj.value(0.0)           # Drake PiecewisePolynomial: both arms' URDF joints, rad
    r.figure("fig45")         # shows in a notebook (a PNG)

:func:`run` is the command line's ``drake-imit experiment`` without the files:
the scenario is loaded and its overrides validated by the one scenario loader
(a bad key or value is the usual one-line :class:`~drake_imit.util.errors.InputError`),
the stages run in order (:func:`drake_imit.experiment.run_experiment`), and
:meth:`Run.write` writes what the command writes. pandas is an optional extra
(``pip install 'drake-imit[notebook]'``); Drake and matplotlib load only when a
trajectory or a figure is asked for.
"""

from __future__ import annotations

import copy
import dataclasses
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from drake_imit.io.scenario import ARMS, Scenario
from drake_imit.io.scenario_files import load_scenario, scenario_from_dict
from drake_imit.util.errors import InputError

if TYPE_CHECKING:
    import pandas
    from matplotlib.figure import Figure
    from pydrake.trajectories import PiecewisePolynomial

    from drake_imit.experiment import Experiment
    from drake_imit.outcomes import CandidateOutcome
    from drake_imit.reproduction.trajectory import JointTrajectory

FIGURES = ("fig45", "fig6", "table2", "table1", "preference_map")
"""The figures :meth:`Run.figure` draws (``fig6`` and ``preference_map`` per condition)."""


def _as_file_value(value: Any) -> Any:
    """A typed section (a scenario dataclass, or a sequence of them: ``dots``) as the file
    table(s) it loads from, to be checked like a file's; any other value as it is."""
    from drake_imit.util.schema import as_table

    def typed(item: Any) -> bool:
        return dataclasses.is_dataclass(item) and not isinstance(item, type)

    if typed(value):
        return as_table(value)
    if isinstance(value, tuple | list) and value and all(typed(item) for item in value):
        return [as_table(item) for item in value]
    return value


def scenario_with(
    scenario: str | Path | Scenario | None, overrides: Mapping[str, Any] | None = None
) -> Scenario:
    """A scenario with some fields changed, validated like a scenario file.

    Parameters
    ----------
    scenario : str, Path, Scenario or None
        A scenario file, the name of one in ``problems/`` (None: ``bekkering``), or a
        loaded scenario.
    overrides : mapping, optional
        Dotted field paths of the scenario file and their new values, in the file's
        units: ``{"solver.knots": 50, "sensors.joint_noise_deg": 1.0,
        "dots[0].position_m": [0.3, 0.1, 0.0]}`` (``"dots.y_m"`` moves both dots to
        +-y, as in a sweep); or a section and a typed value of it, in the class's units:
        ``{"solver": dataclasses.replace(scenario.solver, knots=50)}``.

    Raises
    ------
    InputError
        One line naming the scenario file, the field and the value.
    """
    from drake_imit.analysis.sweep_grid import apply_edit

    loaded = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if not overrides:
        return loaded
    data = copy.deepcopy(dict(loaded.raw))
    where = loaded.source or loaded.name
    for key, value in overrides.items():
        value = _as_file_value(value)
        try:
            apply_edit(data, str(key), value, loaded.source)
        except InputError:
            raise InputError.at(
                where,
                f"overrides[{key!r}]",
                value,
                "a dotted path of scenario fields, e.g. 'solver.knots' or 'dots[0].position_m'",
            ) from None
    try:
        return scenario_from_dict(data, source=loaded.source)
    except InputError as error:
        given = ", ".join(f"{k}={v!r}" for k, v in overrides.items())
        raise InputError(f"{error} (with overrides {given})") from None


def run(
    scenario: str | Path | Scenario | None = None,
    *,
    overrides: Mapping[str, Any] | None = None,
    demos: str | Path | None = None,
    solver: str | None = None,
    preferences: Sequence[str] | None = None,
    simulate: bool = True,
    progress: bool = False,
) -> Run:
    """Run the experiment of a scenario, in this process, and keep everything it computed.

    Parameters
    ----------
    scenario : str, Path, Scenario or None
        As :func:`scenario_with` (None: ``bekkering``).
    overrides : mapping, optional
        Dotted field paths and values (:func:`scenario_with`).
    demos : str or Path, optional
        A recorded demonstration folder (``drake-imit experiment --demos``).
    solver : str, optional
        Try this solver first (default: the scenario's order).
    preferences : sequence of str, optional
        Only these goal-preference settings (default: all of the scenario's).
    simulate : bool
        Check each chosen reproduction in a Drake simulation.
    progress : bool
        Print a line per stage on stderr.

    Raises
    ------
    InputError
        A bad scenario, override, folder, solver or setting name, before any work.
    """
    from drake_imit.experiment import run_experiment
    from drake_imit.io.scenario import SOLVER_NAMES
    from drake_imit.robot.model_source import check_scenario_models

    loaded = scenario_with(scenario, overrides)
    check_scenario_models(loaded)
    loaded.refuse_unknown_preferences(preferences or (), None, "preferences")
    if solver is not None and solver not in SOLVER_NAMES:
        raise InputError.at(None, "solver", solver, "one of " + ", ".join(SOLVER_NAMES))
    demonstrations = None
    if demos is not None:
        from drake_imit.encoding.recordings import load_demonstrations

        demonstrations = load_demonstrations(demos)

    def say(line: str) -> None:
        if progress:
            print(f"  {line}", file=sys.stderr, flush=True)

    outcome = run_experiment(
        loaded,
        demonstrations=demonstrations,
        solver=solver,
        preferences=preferences,
        simulate=simulate,
        progress=say,
    )
    return Run(outcome)


class Picture:
    """A figure that shows itself in a notebook (its PNG) and can be saved.

    Attributes
    ----------
    figure : matplotlib.figure.Figure
    """

    def __init__(self, figure: Figure) -> None:
        self.figure = figure

    def _repr_png_(self) -> bytes:
        from drake_imit.analysis.figure_style import figure_png

        return figure_png(self.figure)

    def save(self, path: str | Path) -> Path:
        """Write the PNG to ``path`` atomically."""
        from drake_imit.util.atomic_io import write_bytes

        return write_bytes(path, self._repr_png_())


def _pandas() -> Any:
    try:
        import pandas
    except ModuleNotFoundError:
        raise ModuleNotFoundError(
            "DataFrames need pandas: pip install 'drake-imit[notebook]'"
        ) from None
    return pandas


@dataclass(frozen=True, eq=False)
class Run:
    """One experiment run in this process (:func:`run`).

    Attributes
    ----------
    experiment : drake_imit.experiment.Experiment
        Every stage's outcome; ``experiment.results`` the run's results (``io.results``).
    """

    experiment: Experiment

    @property
    def results(self) -> dict[str, Any]:
        """``results.json`` as a dict (``docs/results.schema.json``)."""
        return self.experiment.results.to_dict()

    @property
    def scenario(self) -> Scenario:
        return self.experiment.scenario

    def table2(self, *, wide: bool = False) -> pandas.DataFrame:
        """Table II: one row per condition, setting and candidate (``table2.csv``'s columns:
        J_tot, the goal costs G1..G4, the baseline's J_tot, chosen); ``wide=True``: J_tot
        with a column per setting and a row per condition and candidate, as in the paper."""
        from drake_imit.analysis.report import table2_rows

        frame = _pandas().DataFrame(table2_rows(self.experiment.results))
        if not wide:
            return frame
        return frame.pivot_table(
            index=["condition", "arm", "gesture"],
            columns="preference",
            values="J_tot",
            sort=False,
        )

    def candidates(self) -> pandas.DataFrame:
        """Every candidate of every condition and setting: what it cost, how it was solved,
        where it ends (gesture check, metres) and its trajectory files."""
        rows = []
        for condition in self.results["conditions"]:
            for name, pref in condition["preferences"].items():
                for cand in pref["candidates"]:
                    rows.append(_candidate_row(condition, name, pref, cand))
        return _pandas().DataFrame(rows)

    def candidate(self, condition: str, setting: str, arm: str | None = None) -> CandidateOutcome:
        """The outcome of one candidate (default: the chosen one) of a condition and setting.

        Raises
        ------
        InputError
            An unknown condition, setting or arm, naming what there is.
        """
        by_id = {c.encoded.condition.id: c for c in self.experiment.conditions}
        if condition not in by_id:
            raise InputError.at(None, "condition", condition, "one of " + ", ".join(by_id))
        preferences = by_id[condition].preferences
        if setting not in preferences:
            raise InputError.at(None, "setting", setting, "one of " + ", ".join(preferences))
        pref = preferences[setting]
        if arm is None:
            return pref.candidates[pref.chosen]
        for outcome in pref.candidates:
            if outcome.candidate.arm == arm:
                return outcome
        raise InputError.at(None, "arm", arm, "one of " + ", ".join(ARMS))

    def exported(self, condition: str, setting: str, arm: str | None = None) -> JointTrajectory:
        """The ``JointTrajectory`` export of a candidate (default: the chosen one): both
        arms' URDF joints every 10 ms, what the simulation check runs."""
        from drake_imit.reproduction.trajectory import exported_trajectory

        outcome = self.candidate(condition, setting, arm)
        return exported_trajectory(self.scenario.robot, outcome.candidate.arm, *outcome.trajectory)

    def trajectory(
        self, condition: str, setting: str, arm: str | None = None, *, urdf: bool = True
    ) -> PiecewisePolynomial:
        """A candidate's reproduction (default: the chosen one) as a Drake curve of time (s).

        Parameters
        ----------
        condition, setting : str
            A condition id (``"right-contralateral-dots"``) and a setting name.
        arm : {"left", "right"}, optional
            The candidate's arm (default: the chosen candidate's).
        urdf : bool
            True: every URDF joint of both arms (:meth:`joint_names`), radians, the curve
            the simulation check tracks (cubic Hermite through the export's positions and
            velocities). False: the anatomical angles, left arm then right (8 rows).

        Returns
        -------
        pydrake.trajectories.PiecewisePolynomial
            ``value(t)`` has shape (n_joints, 1); from 0 to the end of the motion.
        """
        from pydrake.trajectories import PiecewisePolynomial

        from drake_imit.reproduction.trajectory import clamped_velocities

        if urdf:
            exported = self.exported(condition, setting, arm)
            t, q, v = exported.time_s, exported.positions, exported.velocities
        else:
            outcome = self.candidate(condition, setting, arm)
            t, Q = outcome.trajectory
            rest = np.broadcast_to(np.asarray(self.scenario.robot.rest_posture), Q.shape)
            q = np.hstack([Q if a == outcome.candidate.arm else rest for a in ARMS])
            t = t - t[0]
            v = clamped_velocities(t, q)
        return PiecewisePolynomial.CubicHermite(t, q.T, v.T)

    def joint_names(self, *, urdf: bool = True) -> tuple[str, ...]:
        """The rows of :meth:`trajectory`: URDF joint names, or ``<arm>_<anatomical angle>``."""
        from drake_imit.robot.description import describe_body
        from drake_imit.robot.robot_model import ANATOMICAL_JOINTS

        if not urdf:
            return tuple(f"{arm}_{name}" for arm in ARMS for name in ANATOMICAL_JOINTS)
        description = describe_body(self.scenario.robot)
        return tuple(name for arm in ARMS for name in description.arm(arm).joints)

    def figure(self, name: str, condition: str | None = None) -> Picture:
        """One figure of the run (as ``drake-imit experiment`` writes it), shown in a notebook.

        Parameters
        ----------
        name : {"fig45", "fig6", "table2", "table1", "preference_map"}
            The hand paths (Figs. 4-5), one condition's Fig. 6, the Table II heat map, the
            Table I weights, one condition's preference map.
        condition : str, optional
            The condition of ``fig6`` and ``preference_map``.
        """
        from drake_imit.analysis import condition_figures, figures

        if name not in FIGURES:
            raise InputError.at(None, "figure", name, "one of " + ", ".join(FIGURES))
        if name == "fig45":
            return Picture(figures.plot_hand_paths(self.experiment))
        if name == "table2":
            return Picture(figures.plot_table2_heatmap(self.experiment))
        if name == "table1":
            return Picture(figures.plot_table1_weights(self.experiment.results))
        by_id = {c.encoded.condition.id: c for c in self.experiment.conditions}
        if condition not in by_id:
            raise InputError.at(None, "condition", condition, "one of " + ", ".join(by_id))
        if name == "fig6":
            limits = condition_figures.robot_limits(self.scenario.robot)
            return Picture(
                figures.plot_condition(by_id[condition], self.scenario.dots, limits=limits)
            )
        return Picture(figures.plot_preference_maps(by_id[condition]))

    def write(self, out: str | Path) -> list[Path]:
        """Write every output of ``drake-imit experiment`` into the folder ``out`` (staged:
        the folder holds the previous complete set or this one); the files written."""
        from drake_imit.analysis.report import write_outputs
        from drake_imit.util.output_folder import staged_output

        out = Path(out)
        with staged_output(out) as staging:
            written = write_outputs(self.experiment, staging)
        return [out / Path(p).relative_to(staging) for p in written]


def _candidate_row(
    condition: Mapping[str, Any], setting: str, pref: Mapping[str, Any], cand: Mapping[str, Any]
) -> dict[str, Any]:
    """One row of :meth:`Run.candidates`."""
    check, program = cand["gesture_check"], cand["program"]
    return {
        "condition": condition["id"],
        "demonstrated_arm": condition["demonstrated_arm"],
        "dots": condition["dots"],
        "setting": setting,
        "arm": cand["arm"],
        "gesture": cand["gesture"],
        "chosen": (cand["arm"], cand["gesture"])
        == (pref["chosen"]["arm"], pref["chosen"]["gesture"]),
        "J_tot": cand["J_tot"],
        **{f"G{g + 1}": cost for g, cost in enumerate(cand["goal_costs"])},
        "baseline_J_tot": cand["baseline"]["J_tot"],
        "solver": program["solver"],
        "success": program["success"],
        "status": program["status"],
        "iterations": program["iterations"],
        "time_s": program["time_s"],
        "gesture_made": check["made"],
        "final_to_target_m": check["final_to_target_m"],
        "best_reach_m": check["best_reach_m"],
        "closest_reach_J_tot": check["closest_reach_J_tot"],
        "trajectory_file": cand["trajectory_file"],
        "joint_trajectory_file": cand["joint_trajectory_file"],
    }
