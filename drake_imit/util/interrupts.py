"""SIGINT and SIGTERM as an interrupt that cannot be lost.

The command line turns both signals into :class:`KeyboardInterrupt`, raised where
the main thread happens to be. Python swallows an exception raised in some
places: in an at-fork hook (``multiprocessing`` forks the figure and
simulation workers, and ``logging`` releases its lock after every fork), in a
``__del__`` or in a weakref callback. It prints "Exception ignored in ..." and
goes on, so an interrupted run would finish and write its results. Hence the
signal is also recorded: :func:`check` raises again at the places where
something is committed (every atomic write, every parallel map), and the
swallowed exception is not printed.
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

SIGNALS = (signal.SIGINT, signal.SIGTERM)

_RECEIVED: list[int] = []
"""Signals received within :func:`handled` (emptied on entry and on exit)."""


def _on_signal(signum: int, frame: object) -> None:
    _RECEIVED.append(signum)
    raise KeyboardInterrupt


def _unraisable(hook: Any) -> Any:
    """``sys.unraisablehook`` that is silent on a swallowed interrupt (it is recorded)."""

    def quiet(unraisable: Any) -> None:
        if not (_RECEIVED and isinstance(unraisable.exc_value, KeyboardInterrupt)):
            hook(unraisable)

    return quiet


class InterruptedAfterWriting(KeyboardInterrupt):
    """An interrupt held while a run's outputs were swapped in, raised once they were:
    the outputs are whole and in place, only the rest of the run was not done."""


def received() -> bool:
    """Whether an interrupt arrived, whether or not its exception was swallowed."""
    return bool(_RECEIVED)


def check() -> None:
    """Raise :class:`KeyboardInterrupt` if an interrupt arrived (call before committing)."""
    if _RECEIVED:
        raise KeyboardInterrupt


@contextmanager
def deferred() -> Iterator[None]:
    """Within: SIGINT and SIGTERM are held, not acted on; on leaving, a held one is raised
    again, to the handler then in force.

    For a step that must finish once begun (the swap of an output folder). Python runs
    signal handlers in the main thread, so holding them there holds them for the
    process, whichever thread the kernel picked; elsewhere this holds nothing.
    """
    held: list[int] = []

    def hold(signum: int, frame: object) -> None:
        held.append(signum)

    try:
        previous = {sig: signal.signal(sig, hold) for sig in SIGNALS}
    except ValueError:  # not the main thread: it cannot set handlers
        previous = {}
    try:
        yield
    finally:
        _restore(list(previous.items()))
        if held:
            signal.raise_signal(held[0])


def _restore(handlers: list[tuple[int, Any]]) -> None:
    """Set each (signal, handler); every one, even if a signal raises in between."""
    if handlers:
        try:
            signal.signal(*handlers[0])
        finally:
            _restore(handlers[1:])


@contextmanager
def handled() -> Iterator[None]:
    """Within: SIGINT and SIGTERM raise :class:`KeyboardInterrupt` and are recorded."""
    _RECEIVED.clear()
    previous_hook = sys.unraisablehook
    sys.unraisablehook = _unraisable(previous_hook)
    previous = {sig: signal.signal(sig, _on_signal) for sig in SIGNALS}
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        sys.unraisablehook = previous_hook
        _RECEIVED.clear()
