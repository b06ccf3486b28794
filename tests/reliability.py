"""Counting what the reliability tests tried, for the report at the end of the run.

Every fuzzed input goes through :func:`attempt`, which runs it with a hard time
bound and sorts the outcome into ``valid`` (accepted), ``rejected`` (a one-line
:class:`~drake_imit.util.errors.InputError`), ``crash`` (any other exception) or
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

from drake_imit.util.errors import InputError

OUTCOMES = ("valid", "rejected", "crash", "hang")
ATTACK_OUTCOMES = ("rejected", "handled", "crash", "hang", "blow-up", "data lost")
"""Outcomes of a hostile input or fault (issue 18): a clean rejection (exit 2, one line),
handled as documented (e.g. the sweep runs, a dead worker is exit 1 naming the stage),
or one of the four failures the report must show at 0."""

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
    attacks: Counter = field(default_factory=Counter)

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

    def attack(self, kind: str, outcome: str) -> None:
        """Record one hostile input or fault of class ``kind`` that ended in ``outcome``."""
        if outcome not in ATTACK_OUTCOMES:
            raise ValueError(f"unknown outcome {outcome!r}")
        self.attacks[(kind, outcome)] += 1

    def attack_count(self, outcome: str | None = None) -> int:
        """Attacks tried, optionally only those that ended in ``outcome``."""
        return sum(n for (_, o), n in self.attacks.items() if outcome is None or o == outcome)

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
        if self.attacks:
            lines.append(f"attacks tried: {self.attack_count()}")
            for outcome in ATTACK_OUTCOMES:
                lines.append(f"  {outcome}: {self.attack_count(outcome)}")
            for kind in sorted({k for k, _ in self.attacks}):
                parts = ", ".join(
                    f"{o} {self.attacks[(kind, o)]}"
                    for o in ATTACK_OUTCOMES
                    if self.attacks[(kind, o)]
                )
                lines.append(f"    {kind}: {parts}")
        return lines


LEDGER = Ledger()
"""The session's ledger (one per pytest process)."""


def classify_exit(status: int, stderr: str, *, expect: int = 2) -> str:
    """The attack outcome of a command-line run: ``expect`` 2 is a clean rejection."""
    lines = stderr.strip().splitlines()
    if "internal error" in stderr or "Traceback" in stderr:
        return "crash"
    # progress lines may come first; the error is the last line, and one line
    if status == expect == 2 and lines and lines[-1].startswith("drake-imit: error:"):
        return "rejected"
    if status == expect:
        return "handled"
    return "crash"


def hostile(kind: str, call: Callable[[], Any], *, seconds: float, hang: str = "hang") -> str:
    """Run ``call()`` within ``seconds`` and record its attack outcome under ``kind``.

    An :class:`InputError` is a clean rejection; a return is ``handled``; running
    over the bound is ``hang`` (or ``hang="blow-up"`` for work that should be
    refused at once); a MemoryError is a blow-up; any other exception a crash.
    """
    try:
        with bounded(seconds):
            call()
    except InputError:
        outcome = "rejected"
    except Hang:
        outcome = hang
    except MemoryError:
        outcome = "blow-up"
    except Exception:  # what the ledger counts as a crash
        outcome = "crash"
    else:
        outcome = "handled"
    LEDGER.attack(kind, outcome)
    return outcome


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
