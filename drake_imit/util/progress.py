"""Progress bars (tqdm) of the long loops, on stderr, only where a person watches.

A bar is drawn when stderr is a terminal and the command was not given
``--quiet`` (:func:`configure`); in a pipe, a CI log or a file it is silent,
so logs keep their stage lines only. Library calls (tests, notebooks) draw no
bar unless they ask for one (``configure(quiet=False)``).

Usage::

    with progress.bar(len(jobs), "reproduction", unit="candidate") as advance:
        for job in jobs:
            ...
            advance()

:func:`bar` yields a callable that advances the bar by one step (or ``n``);
without a bar it does nothing, so callers need no branch.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

_QUIET = True
"""No bars until a command line turns them on (:func:`configure`)."""

Advance = Callable[..., None]
"""``advance(n=1)``: count ``n`` more steps done."""


def configure(*, quiet: bool) -> None:
    """Turn the bars off (``quiet=True``) or on where stderr is a terminal."""
    global _QUIET
    _QUIET = bool(quiet)


def enabled(stream: TextIO | None = None) -> bool:
    """Whether a bar would be drawn on ``stream`` (default: stderr) now.

    ``DRAKE_IMIT_PROGRESS=0`` in the environment turns the bars off too.
    """
    stream = sys.stderr if stream is None else stream
    if _QUIET or os.environ.get("DRAKE_IMIT_PROGRESS", "1") == "0":
        return False
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def _nothing(n: int = 1) -> None:
    pass


@contextmanager
def bar(total: int, description: str, *, unit: str = "step") -> Iterator[Advance]:
    """A bar of ``total`` steps with its rate and ETA on stderr (when :func:`enabled`).

    Parameters
    ----------
    total : int
        Number of steps (>= 0).
    description : str
        What is counted, shown left of the bar ("reproduction").
    unit : str
        The name of one step ("candidate").

    Yields
    ------
    callable
        ``advance(n=1)``.
    """
    if not enabled() or total <= 0:
        yield _nothing
        return
    from tqdm import tqdm

    tqdm.monitor_interval = 0  # no monitor thread: the bars' owners fork worker processes
    with tqdm(
        total=total,
        desc=description,
        unit=unit,
        file=sys.stderr,
        dynamic_ncols=True,
        leave=False,
        mininterval=0.2,
        bar_format="{desc}: {percentage:3.0f}%|{bar}| {n}/{total} {unit} "
        "[{elapsed}<{remaining}, {rate_fmt}]",
    ) as shown:
        yield shown.update


def write(line: str) -> None:
    """Print a line on stderr above any bar under way (``tqdm.write``), or plainly."""
    if enabled():
        from tqdm import tqdm

        tqdm.write(line, file=sys.stderr)
    else:
        print(line, file=sys.stderr, flush=True)
