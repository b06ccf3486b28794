"""The ``drake-imit`` command line.

Exit status: 0 on success, 2 on bad input (one line on stderr naming the file,
field and value), 1 on an internal failure or a result that failed (sweep points
that failed, feedback labels no alpha reproduces), 130 when interrupted. Stage modules
are imported inside the commands so that ``--help`` and input errors are fast.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from drake_imit.cli_arguments import (
    DEFAULT_RESULTS,
    EXAMPLES,
    add_common_scenario,
    bench_arguments,
    compare_solvers_arguments,
    demonstrate_arguments,
    experiment_arguments,
    import_arguments,
    learn_preference_arguments,
    preference_map_arguments,
    robustness_arguments,
    sweep_arguments,
)
from drake_imit.util import interrupts
from drake_imit.util.errors import DrakeImitError, InputError

EXIT_OK, EXIT_INTERNAL, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def _cmd_kinematics(args: argparse.Namespace) -> int:
    from drake_imit.checks.setup_checks import (
        check_arm_chains,
        naming_the_scenario,
        robot_setup_warnings,
    )
    from drake_imit.experiment import checked_robot_setup
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.robot.clearance import table_rows, torso_clearance
    from drake_imit.robot.description import describe_body
    from drake_imit.robot.model_source import check_scenario_models
    from drake_imit.robot.robot_model import ArmKinematics, kinematics_summary
    from drake_imit.robot.shoulder_map import suggestion_lines

    scenario = load_scenario(args.scenario)
    check_scenario_models(scenario)
    dots = [(f"the {dot.name} dot", dot.position_m) for dot in scenario.dots]
    for field in ("robot", "demonstrator"):
        body = getattr(scenario, field)
        kin = ArmKinematics(
            describe_body(body, field),
            base_position_m=body.base_position_m,
            base_yaw_rad=body.base_yaw,
        )
        rest = np.asarray(body.rest_posture)
        clear = (
            (lambda arm, kin=kin, rest=rest: torso_clearance(kin, arm, rest))
            if field == "robot"
            else None
        )
        above = None
        if field == "robot":  # the table rows measure the arm as a chain
            check_arm_chains(kin, scenario.source)
            above = lambda arm, kin=kin: table_rows(kin, arm)  # noqa: E731
        print(f"{field}: " + kinematics_summary(kin, body.rest_posture, dots, clear, above))
        if field == "robot":  # a start for a new robot's [robot.arms]
            print("\n".join(suggestion_lines(kin, rest)))
        for record in robot_setup_warnings(kin, field) if field == "robot" else ():
            print(f"drake-imit: warning: {record['message']}", file=sys.stderr)
    sys.stdout.flush()  # the report helps find what is wrong; then the experiment's checks
    with naming_the_scenario(scenario.source):
        checked_robot_setup(scenario)
    return EXIT_OK


def run_experiment_command(
    scenario_path: str | Path | None,
    *,
    demos: Path | None,
    out: Path,
    solver: str | None,
    preferences: Sequence[str] | None,
    quiet: bool,
    workers: int = 2,
) -> int:
    """``drake-imit experiment``: run, print the summary, write the outputs atomically.

    The experiment (:func:`drake_imit.experiment.run_experiment`) writes
    nothing; its outputs (:func:`drake_imit.analysis.report.write_outputs`) go into a
    staging folder beside ``out``, swapped in whole at the end and locked
    against a second run. ``workers`` bounds its worker processes
    (:func:`drake_imit.util.parallel.worker_limit`); the results do not depend on it.
    """
    from drake_imit import experiment
    from drake_imit.analysis import report
    from drake_imit.checks.setup_checks import naming_the_scenario
    from drake_imit.io.scenario import SOLVER_NAMES
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.robot.model_source import check_scenario_models
    from drake_imit.util.output_folder import refuse_input_inside, staged_output
    from drake_imit.util.parallel import worker_limit

    if workers < 1:
        raise InputError.at(None, "--workers", workers, "a whole number of at least 1")
    scenario = load_scenario(scenario_path)
    inputs = [("--demos", demos), ("scenario", scenario.source)]
    refuse_input_inside(out, inputs)  # before any work
    check_scenario_models(scenario)
    scenario.refuse_unknown_preferences(preferences or (), None, "--preference")  # before work
    if solver is not None and solver not in SOLVER_NAMES:
        raise InputError.at(None, "--solver", solver, "one of " + ", ".join(SOLVER_NAMES))
    demonstrations = None if demos is None else _checked_demonstrations(scenario, demos)

    def progress(line: str) -> None:
        if not quiet:
            print(f"  {line}", file=sys.stderr, flush=True)

    staged = staged_output(out, kind="experiment results", inputs=inputs)
    with staged as staging, naming_the_scenario(scenario.source), worker_limit(workers):
        outcome = experiment.run_experiment(
            scenario,
            demonstrations=demonstrations,
            solver=solver,
            preferences=preferences,
            progress=progress,
        )
        written = report.write_outputs(outcome, staging)
    written = [out / Path(p).relative_to(staging) for p in written]
    print(report.summary_text(outcome.results))
    for warning in outcome.results.warnings:
        print(f"drake-imit: warning: {warning.message}", file=sys.stderr)
    print("\n" + report.outputs_text(written, out))
    return EXIT_OK


def _checked_demonstrations(scenario: Any, demos: Path) -> list:
    """The set in ``demos``, checked against ``scenario`` (its dots and conditions)."""
    from drake_imit.checks.setup_checks import check_demonstrations
    from drake_imit.encoding.recordings import load_demonstrations

    demonstrations = load_demonstrations(demos)
    check_demonstrations(
        scenario.dots,
        demonstrations,
        demos / "manifest.toml",
        scenario_source=scenario.source,
        conditions=scenario.conditions,
    )
    return demonstrations


def _cmd_experiment(args: argparse.Namespace) -> int:
    return run_experiment_command(
        args.scenario,
        demos=args.demos,
        out=args.out,
        solver=args.solver,
        preferences=args.preference,
        quiet=args.quiet,
        workers=args.workers,
    )


def _cmd_demonstrate(args: argparse.Namespace) -> int:
    from drake_imit.encoding.demonstrations import synthesise_demonstrations
    from drake_imit.encoding.recordings_write import write_demonstrations
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.util.output_folder import check_output_folder, staged_output

    scenario = load_scenario(args.scenario)
    check_output_folder(args.out)  # before the synthesis
    demos = synthesise_demonstrations(scenario)
    inputs = [("scenario", scenario.source)]
    with staged_output(args.out, kind="demonstration set", inputs=inputs) as staging:
        write_demonstrations(demos, staging, scenario=scenario)
    print(f"wrote {len(demos)} demonstrations to {args.out}")
    return EXIT_OK


def _cmd_import(args: argparse.Namespace) -> int:
    from drake_imit.capture.mocap_sessions import import_command
    from drake_imit.util.output_folder import check_output_folder

    check_output_folder(args.out)

    return import_command(
        args.kind,
        args.files,
        args.labels,
        args.out,
        scenario_path=args.scenario,
        reference=args.reference,
    )


def _cmd_compare_solvers(args: argparse.Namespace) -> int:
    from drake_imit.analysis.compare import compare_solvers_command
    from drake_imit.util.output_folder import check_output_folder

    check_output_folder(args.out)

    return compare_solvers_command(args.scenarios or [None], args.out)


def _cmd_bench(args: argparse.Namespace) -> int:
    from drake_imit.util.output_folder import check_output_folder

    check_output_folder(args.out)
    if args.sweep:
        return _bench_sweep(args.out, args.sweep_points)
    from drake_imit.analysis.bench_report import bench_command

    return bench_command(args.out)


def _bench_sweep(out: Path, max_points: int) -> int:
    """``drake-imit bench --sweep``: the shipped sweep's throughput on 1 and 2 workers."""
    from drake_imit.analysis.sweep_grid import load_sweep
    from drake_imit.analysis.sweep_runner import bench_sweep
    from drake_imit.util import atomic_io

    if max_points < 1:  # a slice [:0] would run every point, [:-3] all but three
        raise InputError.at(None, "--sweep-points", max_points, "at least 1 point")
    folder = atomic_io.ensure_writable_dir(out)
    report = bench_sweep(load_sweep(), (1, 2), max_points=max_points)
    atomic_io.write_json(folder / "sweep_bench.json", report)
    for run in report["runs"]:
        print(f"{run['n_workers']} worker(s): {run['scenarios_per_minute']:.2f} scenarios/min")
    print(f"speed-up: {report['speed_up']:.2f}x ({report['cpu_count']} cores)")
    print(f"wrote {folder / 'sweep_bench.json'}")
    return EXIT_OK


def _read_results(results_file: Path) -> dict:
    """A checked ``results.json`` (``results_input.load_results``)."""
    from drake_imit.util.results_input import load_results

    return load_results(results_file)


def _stale_reason(results: dict, results_file: Path, scenario: Any) -> str | None:
    """Why ``results`` (read from ``results_file``) are not the scenario's; None if they are."""
    if results.get("scenario") != scenario.name or results.get("seed") != scenario.seed:
        return (
            f"it is for scenario {results.get('scenario')!r} seed {results.get('seed')},"
            f" not {scenario.name!r} seed {scenario.seed}"
        )
    source = scenario.source
    if source is not None and results.get("scenario_file") not in (None, str(source)):
        return f"it was computed from {results.get('scenario_file')}, not {source}"
    if source is not None and source.stat().st_mtime > results_file.stat().st_mtime:
        return f"{source} changed after it was written"
    return None


def _check_results_scenario(results: dict, results_file: Path, scenario: Any) -> None:
    """``preference-map SCENARIO --results FILE``: the file holds that scenario's results.

    Raises
    ------
    InputError
        Naming the results file, its ``scenario`` field and both names.
    """
    if results.get("scenario") != scenario.name:
        raise InputError.at(
            results_file,
            "scenario",
            results.get("scenario"),
            f"{scenario.name!r}, the SCENARIO given (give no SCENARIO to map the file's own)",
        )


def _experiment_results(scenario: str | None, results_file: Path | None) -> dict:
    """Results of a run: read from ``results_file``; else from ``results/results.json`` when
    it exists and belongs to the scenario; else computed (without simulation). Says which
    on stderr."""
    from drake_imit.io.scenario_files import load_scenario

    if results_file is not None:
        results = _read_results(results_file)
        if scenario is not None:
            _check_results_scenario(results, results_file, load_scenario(scenario))
        return results
    loaded = load_scenario(scenario)
    reason = "it does not exist"
    if DEFAULT_RESULTS.is_file():
        results = _read_results(DEFAULT_RESULTS)
        reason = _stale_reason(results, DEFAULT_RESULTS, loaded)
        if reason is None:
            print(
                f"drake-imit: using {DEFAULT_RESULTS} (scenario {loaded.name}, seed"
                f" {loaded.seed}); --results FILE reads another",
                file=sys.stderr,
            )
            return results
    print(
        f"drake-imit: not using {DEFAULT_RESULTS} ({reason}); running the experiment on"
        f" {loaded.name} without simulation (about a minute)",
        file=sys.stderr,
    )
    from drake_imit.experiment import run_experiment

    return run_experiment(loaded, simulate=False).results.to_dict()


def _cmd_preference_map(args: argparse.Namespace) -> int:
    from drake_imit.analysis.preference_plots import (
        preference_markdown,
        preference_summary,
        write_preference_report,
    )
    from drake_imit.util import atomic_io
    from drake_imit.util.output_folder import check_output_folder

    check_output_folder(args.out)
    results = _experiment_results(args.scenario, args.results)  # refused input: no folder
    out = atomic_io.ensure_writable_dir(args.out)
    written = write_preference_report(results, out)
    print(preference_markdown(preference_summary(results)))
    pictures = sum(path.suffix == ".png" for path in written)
    print(
        f"wrote {len(written)} files into {out}/: preference_map.json, preference_map.md"
        f" and {pictures} maps (PNG)"
    )
    return EXIT_OK


def _feedback_labels(args: argparse.Namespace) -> list:
    """The labels of ``learn-preference``: a feedback file's, then those of ``--label`` on the
    goal costs of ``--results``."""
    from drake_imit.analysis.preference_learning import labels_from_choices, load_feedback
    from drake_imit.io.results import Results

    if (args.results is None) != (not args.label):
        given = "--label" if args.label else "--results"
        raise InputError.at(
            None,
            given,
            args.label or str(args.results),
            "--results FILE and at least one --label, together",
        )
    if args.feedback is None and args.results is None:
        raise InputError.at(None, "FEEDBACK", None, "a feedback file, or --results with --label")
    labels = [] if args.feedback is None else load_feedback(args.feedback)
    if args.results is not None:
        results = _read_results(args.results)
        labels += labels_from_choices(Results.from_dict(results), args.label, args.results)
    return labels


def _cmd_learn_preference(args: argparse.Namespace) -> int:
    from drake_imit.analysis.preference_geometry import GOAL_NAMES
    from drake_imit.analysis.preference_learning import learn_preference
    from drake_imit.util import atomic_io

    labels = _feedback_labels(args)
    learned = learn_preference(labels)
    alpha = ", ".join(f"{name} {a:.4f}" for name, a in zip(GOAL_NAMES, learned.alpha, strict=True))
    if learned.feasible:
        print(f"alpha: {alpha}")
        print(f"margin: {learned.margin:.6f} (every label is chosen by at least this J_tot gap)")
    else:
        names = [
            f"label[{i}]" + (f" ({labels[i].condition})" if labels[i].condition else "")
            for i in learned.conflicting
        ]
        print("no alpha makes every label the robot's choice; these labels conflict:")
        for name in names:
            print(f"  {name}")
    if args.out is not None:
        atomic_io.write_json(
            args.out,
            {
                "feasible": learned.feasible,
                "alpha": [float(a) for a in learned.alpha],
                "margin": float(learned.margin),
                "conflicting": [int(i) for i in learned.conflicting],
                "status": learned.status,
            },
        )
    return EXIT_OK if learned.feasible else EXIT_INTERNAL  # a result that failed, not bad input


def _cmd_sweep(args: argparse.Namespace) -> int:
    from drake_imit.analysis.sweep_runner import sweep_command

    return sweep_command(args.sweep, args.out, args.scheduler, args.workers)


def _cmd_robustness(args: argparse.Namespace) -> int:
    from drake_imit.analysis.robustness import robustness_command

    return robustness_command(
        args.scenario, args.draws, args.out, workers=args.workers, seed=args.seed
    )


class _Parser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line, like input errors (status 2)."""

    def error(self, message: str) -> NoReturn:
        first = message.splitlines()[0] if message else "bad arguments"
        self.exit(EXIT_INPUT, f"drake-imit: error: {first} (see {self.prog} --help)\n")


COMMANDS = (
    (
        "experiment",
        "run the Bekkering experiment end to end",
        experiment_arguments,
        _cmd_experiment,
    ),
    (
        "demonstrate",
        "write synthetic demonstrations to a folder",
        demonstrate_arguments,
        _cmd_demonstrate,
    ),
    (
        "import",
        "motion-capture files (C3D, BVH) -> a demonstration set",
        import_arguments,
        _cmd_import,
    ),
    (
        "compare-solvers",
        "every solver on every candidate, cold and warm",
        compare_solvers_arguments,
        _cmd_compare_solvers,
    ),
    ("bench", "solver time and cost against the number of knots", bench_arguments, _cmd_bench),
    (
        "preference-map",
        "where in the alpha simplex each hand is chosen",
        preference_map_arguments,
        _cmd_preference_map,
    ),
    (
        "learn-preference",
        "the alpha that reproduces labelled choices",
        learn_preference_arguments,
        _cmd_learn_preference,
    ),
    ("sweep", "many scenarios through the pipeline, on Dask", sweep_arguments, _cmd_sweep),
    (
        "robustness",
        "Table II's hand choices over drawn demonstrators, on Dask",
        robustness_arguments,
        _cmd_robustness,
    ),
    (
        "kinematics",
        "print each arm's reach and rest hand position",
        add_common_scenario,
        _cmd_kinematics,
    ),
)
"""Each sub-command: name, one-line help, the function adding its arguments, its handler."""


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``drake-imit`` (sub-commands register their handler)."""
    from drake_imit import __version__

    every = "\n".join(f"  {lines[0]}" for lines in EXAMPLES.values())
    parser = _Parser(
        prog="drake-imit",
        description="Goal-directed imitation (Calinon et al., ICRA 2005) on Drake.",
        epilog=f"examples:\n{every}\n\n'drake-imit COMMAND --help' describes each command.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"drake-imit {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks of internal errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, help_text, add_arguments, handler in COMMANDS:
        examples = "\n".join(f"  {line}" for line in EXAMPLES[name])
        p = sub.add_parser(
            name,
            help=help_text,
            description=help_text[:1].upper() + help_text[1:] + ".",
            epilog=f"example:\n{examples}",
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        add_arguments(p)
        p.set_defaults(handler=handler)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    os.environ.setdefault("MPLBACKEND", "Agg")
    with interrupts.handled():  # first: an interrupt while the parser is built is one too
        try:
            args = build_parser().parse_args(argv)
        except KeyboardInterrupt:
            print("drake-imit: interrupted; nothing was written", file=sys.stderr)
            return EXIT_INTERRUPTED
        return _run(args)


def _quiet_stdout() -> None:
    """Point the standard output at /dev/null: its reader is gone, and the flush at exit
    would raise BrokenPipeError again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # not a real file (a test's StringIO)
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, fd)
    os.close(devnull)


def _interrupted_text(args: argparse.Namespace, interrupt: BaseException | None = None) -> str:
    """What an interrupt left: a sweep keeps its finished points; one that came during the
    swap of the outputs left them whole; the rest wrote nothing."""
    if isinstance(interrupt, interrupts.InterruptedAfterWriting):
        return "drake-imit: interrupted after the outputs were written (they are whole)"
    if getattr(args, "command", None) == "sweep":
        return "drake-imit: interrupted; the finished points are kept (a rerun resumes)"
    return "drake-imit: interrupted; no partial result was written"


def _run(args: argparse.Namespace) -> int:
    """The command's exit status; its failures as one line on stderr."""
    from drake_imit.util import progress

    progress.configure(quiet=getattr(args, "quiet", False))
    try:
        status = int(args.handler(args) or EXIT_OK)
        interrupts.check()  # an interrupt whose exception Python swallowed
        return status
    except BrokenPipeError:  # the reader went away (``drake-imit kinematics | head``)
        _quiet_stdout()
        return EXIT_OK
    except InputError as exc:
        print(f"drake-imit: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except DrakeImitError as exc:
        print(f"drake-imit: failed: {exc}", file=sys.stderr)
        return EXIT_INTERNAL
    except KeyboardInterrupt as interrupt:
        print(_interrupted_text(args, interrupt), file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # the last line of defence of a CLI
        if interrupts.received():  # one inside a C extension's import surfaces as ImportError
            print(_interrupted_text(args), file=sys.stderr)
            return EXIT_INTERRUPTED
        if args.debug:
            traceback.print_exc()
        first = str(exc).splitlines()[0] if str(exc) else ""
        print(
            f"drake-imit: internal error: {type(exc).__name__}: {first} (rerun with --debug)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL


if __name__ == "__main__":
    sys.exit(main())
