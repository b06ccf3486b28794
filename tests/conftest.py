"""Shared pytest hooks and fixtures."""

from __future__ import annotations

import pytest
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
    from drake_imit.bench import synthetic_case  # (Drake loads only for the tests that use it)

    return synthetic_case()


@pytest.fixture(scope="module")
def left(case):
    """(program, warm-start knots, baseline) of the reachable mirror candidate."""
    from drake_imit.bench import baseline_of, warm_knots

    candidate = case.candidates[0]
    program = case.program(candidate, LEFT_KNOTS)
    baseline = baseline_of(case, candidate)
    warm = warm_knots(program, baseline)
    return program, warm, baseline


@pytest.fixture(scope="module")
def scenario_reach():
    """(program, warm-start knots) of the default scenario's goal-directed mirror reach of a
    left ipsilateral demonstration: a reference with a real (Viterbi) alignment."""
    from drake_imit.bench import baseline_of, prepare_cases, warm_knots
    from drake_imit.scenario import load_scenario

    cases = dict((label, case) for case, label in prepare_cases(load_scenario()))
    case = cases["left-ipsilateral-dots/goal_directed"]
    candidate = case.candidates[0]
    program = case.program(candidate, 25)
    return program, warm_knots(program, baseline_of(case, candidate))
