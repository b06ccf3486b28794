"""Shared pytest hooks and fixtures."""

from __future__ import annotations

import pytest
from reliability import LEDGER, Ledger

# -- reliability (issue 9): the ledger and its report (tests/reliability.py) --------


@pytest.fixture(scope="session")
def reliability() -> Ledger:
    """The session's ledger of fuzzed inputs and injected faults."""
    return LEDGER


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """Print the reliability report when any reliability test ran."""
    if not LEDGER.inputs and not LEDGER.faults:
        return
    terminalreporter.section("reliability report")
    for line in LEDGER.report():
        terminalreporter.write_line(line)
