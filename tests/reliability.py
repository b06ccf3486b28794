"""Counting what the reliability tests tried, for the report at the end of the run.

Every fuzzed input goes through :func:`attempt`, which runs it with a hard time
bound and sorts the outcome into ``valid`` (accepted), ``rejected`` (a one-line
:class:`~drake_imit.errors.InputError`), ``crash`` (any other exception) or
``hang`` (over the bound). Every injected fault is recorded with
:meth:`Ledger.fault`. ``conftest.py`` prints :meth:`Ledger.report` in the
terminal summary.
"""

from __future__ import annotations

import signal
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import timedelta
from typing import Any

from hypothesis import HealthCheck, settings

from drake_imit.errors import InputError

OUTCOMES = ("valid", "rejected", "crash", "hang")

settings.register_profile(
    "reliability",
    derandomize=True,
    deadline=timedelta(seconds=5),
    database=None,
    print_blob=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
"""A reproducible profile for the fuzz tests (the same examples on every CI run).
Not loaded globally -- other test modules keep their settings; used as a parent."""


class Hang(Exception):
    """Raised inside a bounded call that ran past its time bound."""


@contextmanager
def bounded(seconds: float) -> Iterator[None]:
    """Raise :class:`Hang` in the main thread if the block runs over ``seconds``."""

    def on_alarm(signum: int, frame: object) -> None:
        raise Hang(f"over {seconds:g} s")

    previous = signal.signal(signal.SIGALRM, on_alarm)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


@dataclass
class Ledger:
    """Counts of fuzzed inputs per target and outcome, and of injected faults."""

    inputs: Counter = field(default_factory=Counter)
    faults: Counter = field(default_factory=Counter)
    faults_misbehaved: Counter = field(default_factory=Counter)

    def tried(self, target: str, outcome: str) -> None:
        """Record one generated input to ``target`` that ended in ``outcome``."""
        if outcome not in OUTCOMES:
            raise ValueError(f"unknown outcome {outcome!r}")
        self.inputs[(target, outcome)] += 1

    def fault(self, name: str, *, behaved: bool) -> None:
        """Record one injected fault; ``behaved``: it ended in the documented behaviour."""
        self.faults[name] += 1
        if not behaved:
            self.faults_misbehaved[name] += 1

    def count(self, outcome: str | None = None, target: str | None = None) -> int:
        """Inputs tried, optionally only those of one outcome and/or target."""
        return sum(
            n
            for (t, o), n in self.inputs.items()
            if (outcome is None or o == outcome) and (target is None or t == target)
        )

    def report(self) -> list[str]:
        """The reliability report, one line per entry."""
        targets = sorted({t for t, _ in self.inputs})
        lines = [f"generated bad inputs tried: {self.count()}"]
        for target in targets:
            parts = ", ".join(f"{o} {self.count(o, target)}" for o in OUTCOMES)
            lines.append(f"  {target}: {self.count(target=target)} ({parts})")
        lines.append(f"tracebacks (crashes): {self.count('crash')}")
        lines.append(f"hangs: {self.count('hang')}")
        lines.append(f"faults injected: {sum(self.faults.values())}")
        for name in sorted(self.faults):
            bad = self.faults_misbehaved[name]
            verdict = "documented behaviour" if not bad else f"{bad} NOT as documented"
            lines.append(f"  {name}: {self.faults[name]} ({verdict})")
        return lines


LEDGER = Ledger()
"""The session's ledger (one per pytest process)."""


def attempt(
    target: str,
    call: Callable[[], Any],
    *,
    seconds: float,
    classify: Callable[[Any], str] | None = None,
) -> tuple[str, Any]:
    """Run ``call()`` within ``seconds``; record and return ``(outcome, value or error)``.

    ``classify`` maps a returned value to its outcome (e.g. an exit status 2 is
    ``rejected``); by default a return is ``valid``.
    """
    try:
        with bounded(seconds):
            value = call()
    except InputError as error:
        LEDGER.tried(target, "rejected")
        return "rejected", error
    except Hang as error:
        LEDGER.tried(target, "hang")
        return "hang", error
    except Exception as error:  # what the ledger counts as a crash
        LEDGER.tried(target, "crash")
        return "crash", error
    outcome = classify(value) if classify is not None else "valid"
    LEDGER.tried(target, outcome)
    return outcome, value
