"""A machine under load, for the determinism tests, and results compared without timings."""

from __future__ import annotations

import contextlib
import subprocess
import sys
from collections.abc import Iterator
from typing import Any

HOG_SECONDS = 900
"""A hog process ends by itself after this long (s), should the test that started it die."""

_HOG = (
    f"import time\nend = time.monotonic() + {HOG_SECONDS}\n"
    "while time.monotonic() < end:\n    pass\n"
)


@contextlib.contextmanager
def cpu_hog(processes: int = 2) -> Iterator[list[subprocess.Popen]]:
    """Busy Python processes that saturate the machine's cores (two here) while the block runs."""
    hogs = [subprocess.Popen([sys.executable, "-c", _HOG]) for _ in range(processes)]
    try:
        yield hogs
    finally:
        for hog in hogs:
            hog.kill()
        for hog in hogs:
            hog.wait()


TIMING_KEYS = frozenset({"timings_s", "time_s", "solve_time_s", "wall_time_s"})
"""results.json's measured times: the stages', and the solvers', the baseline's and the
simulation's wall times, which it keeps by contract (``docs/design.md``)."""


def without_timings(value: Any) -> Any:
    """A results.json value without its measured times (``TIMING_KEYS``)."""
    if isinstance(value, dict):
        return {key: without_timings(item) for key, item in value.items() if key not in TIMING_KEYS}
    if isinstance(value, list):
        return [without_timings(item) for item in value]
    return value
