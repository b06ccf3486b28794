"""The ``drake-imit`` sub-commands' arguments, and an example command line of each.

Each ``<command>_arguments(parser)`` adds one sub-command's positional arguments and
options to its parser; :data:`EXAMPLES` are shown by its ``--help``.
:mod:`drake_imit.cli` pairs each with its handler.
"""

from __future__ import annotations

import argparse
from pathlib import Path

DEFAULT_RESULTS = Path("results/results.json")
"""Where ``drake-imit experiment`` writes its results by default (``preference-map`` reads it)."""


def robustness_arguments(p: argparse.ArgumentParser) -> None:
    add_common_scenario(p)
    p.add_argument("--draws", type=int, default=20, help="demonstrators to draw (default: 20)")
    add_out_folder(p, "results/robustness")
    p.add_argument("--workers", type=int, default=2, help="local Dask workers (default: 2)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draws (default: 0)")
    add_quiet(p)


def path_argument(text: str) -> Path:
    """A path option's value; an empty one (``Path("")`` is the current folder) is refused."""
    if not text:
        raise argparse.ArgumentTypeError("'': expected a path, not an empty one")
    return Path(text)


def add_common_scenario(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scenario",
        nargs="?",
        default=None,
        help="scenario TOML file, or a name in problems/ (default: bekkering)",
    )


EXAMPLES = {
    "experiment": [
        "drake-imit experiment",
        "drake-imit experiment dots_close --out results/close",
        "drake-imit experiment --demos my_recordings --preference goal_directed",
    ],
    "demonstrate": ["drake-imit demonstrate --out demos"],
    "compare-solvers": [
        "drake-imit compare-solvers --out results/solvers",
        "drake-imit compare-solvers bekkering dots_close --out results/solvers",
    ],
    "bench": ["drake-imit bench", "drake-imit bench --sweep --out results/bench"],
    "preference-map": [
        "drake-imit preference-map",
        "drake-imit preference-map --results results/results.json",
    ],
    "learn-preference": [
        "drake-imit learn-preference feedback.toml --out alpha.json",
        "drake-imit learn-preference --results results/results.json"
        " --label right-contralateral-dots:goal_directed=right"
        " --label left-contralateral-dots:goal_directed=left",
    ],
    "sweep": ["drake-imit sweep problems/sweeps/dot_distance.toml --out results/sweep"],
    "kinematics": ["drake-imit kinematics", "drake-imit kinematics dots_close"],
    "robustness": ["drake-imit robustness --draws 20 --out results/robustness"],
    "import": [
        "drake-imit import c3d trials/*.c3d --labels labels.toml --out demos",
        "drake-imit import bvh takes/*.bvh --labels labels.toml --out demos",
    ],
}
"""An example command line (or a few) per sub-command, shown by its ``--help``."""


def add_out_folder(
    parser: argparse.ArgumentParser, default: str | None = None, *, what: str = "output folder"
) -> None:
    """``--out``: the folder a command writes, ``default`` when not given (required when
    None); ``what`` says what it is in the help."""
    if default is None:
        parser.add_argument("--out", type=path_argument, required=True, help=f"{what} (required)")
    else:
        parser.add_argument(
            "--out", type=path_argument, default=Path(default), help=f"{what} (default: {default})"
        )


def add_quiet(parser: argparse.ArgumentParser, what: str = "print no progress bars") -> None:
    parser.add_argument("--quiet", action="store_true", help=what)


def experiment_arguments(p: argparse.ArgumentParser) -> None:
    from drake_imit.io.scenario import SOLVER_NAMES

    add_common_scenario(p)
    p.add_argument("--demos", type=path_argument, help="a recorded demonstration folder to use")
    add_out_folder(p, "results")
    p.add_argument(
        "--solver",
        choices=SOLVER_NAMES,
        help="reproduce with this solver first (default: scenario order)",
    )
    p.add_argument(
        "--preference",
        action="append",
        help="only this goal-preference setting (repeatable; default: all in the scenario)",
    )
    p.add_argument(
        "--workers",
        type=int,
        default=2,
        help="worker processes, at most 2 (default: 2); the results do not depend on it",
    )
    add_quiet(p, "print only the summary (no stage lines, no progress bars)")


def demonstrate_arguments(p: argparse.ArgumentParser) -> None:
    add_common_scenario(p)
    add_out_folder(p)


def import_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("kind", choices=("c3d", "bvh"), help="file format")
    p.add_argument(
        "files", nargs="+", type=path_argument, help="capture files (trials named by stem)"
    )
    p.add_argument(
        "--labels",
        type=path_argument,
        required=True,
        action="append",
        help="labels TOML file, one per session (docs/mocap.md)",
    )
    add_out_folder(p, what="output demonstration folder")
    p.add_argument("--scenario", help="scenario (rates, dots, demonstrator model)")
    p.add_argument(
        "--reference", type=path_argument, help="a labelled set to recognise gestures with"
    )


def compare_solvers_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("scenarios", nargs="*", help="scenario files (default: bekkering)")
    add_out_folder(p)
    add_quiet(p)


def bench_arguments(p: argparse.ArgumentParser) -> None:
    add_out_folder(p, "results/bench")
    p.add_argument(
        "--sweep", action="store_true", help="instead: sweep throughput, 1 and 2 workers"
    )
    p.add_argument(
        "--sweep-points", type=int, default=4, help="grid points of the sweep bench (default: 4)"
    )
    add_quiet(p)


def preference_map_arguments(p: argparse.ArgumentParser) -> None:
    add_common_scenario(p)
    p.add_argument(
        "--results",
        type=path_argument,
        help=f"read this results.json (default: {DEFAULT_RESULTS} when it belongs"
        " to the scenario, else the experiment is run without simulation)",
    )
    add_out_folder(p, "results/preference")
    add_quiet(p)


def learn_preference_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "feedback",
        type=path_argument,
        nargs="?",
        default=None,
        help="feedback TOML (docs/preferences.md); optional with --results",
    )
    p.add_argument(
        "--results",
        type=path_argument,
        help="a results.json whose goal costs the --label choices use",
    )
    p.add_argument(
        "--label",
        action="append",
        default=[],
        metavar="COND:SETTING=ARM",
        help="the arm a person would choose for a condition and setting of --results (repeatable)",
    )
    p.add_argument(
        "--out",
        type=path_argument,
        help="also write the learned alpha to this JSON file (default: no file)",
    )


def sweep_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("sweep", type=path_argument, help="sweep TOML file")
    add_out_folder(p, what="output folder, resumable")
    p.add_argument("--scheduler", help="address of an existing Dask scheduler")
    p.add_argument("--workers", type=int, default=2, help="local workers (default: 2)")
    add_quiet(p)
