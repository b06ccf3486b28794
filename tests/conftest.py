"""Shared pytest hooks and fixtures."""

from __future__ import annotations

import contextlib
import io
import json
from pathlib import Path

import pytest
from cli_run import run_cli
from reliability import LEDGER, Ledger

LEFT_KNOTS = 15
"""Knots of the ``left`` fixture's program."""

# -- reliability (issue 9): the ledger and its report (tests/reliability.py) --------


@pytest.fixture(scope="session")
def reliability() -> Ledger:
    """The session's ledger of fuzzed inputs and injected faults."""
    return LEDGER


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """Print the reliability report when any reliability test ran."""
    if not LEDGER.inputs and not LEDGER.faults and not LEDGER.attacks:
        return
    terminalreporter.section("reliability report")
    for line in LEDGER.report():
        terminalreporter.write_line(line)


# -- shared reproduction cases (the program, Gauss-Newton, solver and clearance tests) ---
@pytest.fixture(scope="module")
def case():
    """The synthetic benchmark case (``bench.synthetic_case``)."""
    from drake_imit.analysis.bench import synthetic_case  # Drake loads only for its tests

    return synthetic_case()


@pytest.fixture(scope="module")
def left(case):
    """(program, warm-start knots, baseline) of the reachable mirror candidate."""
    from drake_imit.analysis.bench import baseline_of, warm_knots

    candidate = case.candidates[0]
    program = case.program(candidate, LEFT_KNOTS)
    baseline = baseline_of(case, candidate)
    warm = warm_knots(program, baseline)
    return program, warm, baseline


@pytest.fixture(scope="session")
def default_cases() -> dict:
    """The default scenario's bench cases by label (``bench.prepare_cases``)."""
    from drake_imit.analysis.bench import prepare_cases
    from drake_imit.io.scenario_files import load_scenario

    return dict((label, case) for case, label in prepare_cases(load_scenario()))


@pytest.fixture(scope="module")
def scenario_reach(default_cases):
    """(program, warm-start knots) of the default scenario's goal-directed mirror reach of a
    left ipsilateral demonstration: a reference with a real (Viterbi) alignment."""
    from drake_imit.analysis.bench import baseline_of, warm_knots

    case = default_cases["left-ipsilateral-dots/goal_directed"]
    candidate = case.candidates[0]
    program = case.program(candidate, 25)
    return program, warm_knots(program, baseline_of(case, candidate))


# -- one run of the default experiment per test session (the end-to-end tests) ----------
@pytest.fixture(scope="session")
def default_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The output folder of ``drake-imit experiment --out DIR`` on the default scenario."""
    out = tmp_path_factory.mktemp("bekkering")
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        assert run_cli("experiment", "--out", str(out), "--quiet") == 0
    DEFAULT_RUN_TERMINAL.update(stdout=stdout.getvalue(), stderr=stderr.getvalue())
    return out


DEFAULT_RUN_TERMINAL: dict[str, str] = {}
"""What the default run printed: ``stdout`` and ``stderr``."""


@pytest.fixture(scope="session")
def default_terminal(default_run: Path) -> dict[str, str]:
    """What ``drake-imit experiment`` printed on the default scenario (``stdout``, ``stderr``)."""
    return DEFAULT_RUN_TERMINAL


@pytest.fixture(scope="session")
def results(default_run: Path) -> dict:
    """Its ``results.json``."""
    return json.loads((default_run / "results.json").read_text())
