"""The bounds every input is held to, and reading input files safely.

Every number here is a bound the pipeline really handles, checked when a file
is loaded (``docs/scenarios.md``, "Limits, checks and output folders", lists
them). Inputs are read through :func:`read_regular`: it refuses anything that is
not a regular file (a FIFO would block forever, ``/dev/zero`` never ends, a device
may have side effects) before opening it for reading, opens it without blocking,
and reads at most a cap of bytes.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from drake_imit.util.errors import InputError

# -- file sizes (bytes) -------------------------------------------------------------
MAX_TOML_BYTES = 1_000_000
"""Scenario, ``extends`` base, manifest, feedback and sweep files."""
MAX_CSV_BYTES = 100_000_000
"""One demonstration CSV file."""
MAX_RESULTS_BYTES = 200_000_000
"""A ``results.json`` given to ``preference-map --results``."""
MAX_JSONL_BYTES = 1_000_000_000
"""A sweep's ``results.jsonl`` or ``failures.jsonl``."""
MAX_MODEL_BYTES = 50_000_000
"""A robot or demonstrator model file (URDF, SDFormat, MJCF)."""
MAX_MESH_BYTES = 200_000_000
"""One mesh file a model names (collision or visual)."""
MAX_JSON_DEPTH = 64
"""Nesting of a ``results.json`` (the package writes at most 8 levels)."""

# -- scenario and recording values --------------------------------------------------
MIN_RATE_HZ, MAX_RATE_HZ = 1.0, 10_000.0
"""Sample rates of the sensors and of recorded demonstrations, Hz."""
MAX_ANGLE_DEG = 360.0
"""Largest joint angle magnitude in a recording, degrees."""
MAX_POSITION_M = 10.0
"""Largest coordinate magnitude in a recording, metres (the scenario's world is +-10 m)."""
MAX_VISION_START_S = 1.0
"""The first camera frame of a recording comes at most this long after the first joint sample."""
MAX_KNOTS = 200
"""Knots of the reproduction program (the Gauss-Newton cost grows ~K; 25 by default)."""
MAX_CALIBRATION_SAMPLES = 200_000
"""``calibration_duration_s`` x the larger sensor rate (the default: 60 s x 100 Hz = 6000)."""
MAX_DEMONSTRATION_SAMPLES = 2_000_000
"""Joint samples over all synthetic demonstrations (default 7600)."""

# -- work -----------------------------------------------------------------------------
MAX_GRID_POINTS = 10_000
"""Points of one sweep grid (the product of its value lists), counted before expanding."""
MAX_MAP_CANDIDATES = 50
"""Candidates of one preference setting in a ``preference-map --results`` file (the
experiment writes 2; the map's slices enumerate vertices exactly, O(n^3) per region)."""
MAX_FEEDBACK_LABELS = 1_000
"""Labels of one feedback file (each is a row of the preference LP)."""


def check_regular(path: str | Path, *, kind: str) -> None:
    """Refuse, naming the file, a ``kind`` file that is missing, a folder, not a regular
    file (a FIFO, a device, a socket) or that cannot be looked at (before it is opened)."""
    source = Path(path)
    try:
        info = source.stat()
    except FileNotFoundError:
        raise InputError(f"{source}: {kind} not found") from None
    except OSError as exc:
        raise InputError(f"{source}: cannot read {kind} ({exc.strerror or exc})") from None
    except ValueError:  # a NUL in the name
        name = str(source).encode("unicode_escape").decode("ascii")
        raise InputError(f"{name}: not a possible {kind} name (it holds a NUL)") from None
    if stat.S_ISDIR(info.st_mode):
        raise InputError(f"{source}: {kind} is a folder, expected a file")
    if not stat.S_ISREG(info.st_mode):
        raise InputError(f"{source}: {kind} is not a regular file (a FIFO or a device?)")


def read_regular(path: str | Path, *, kind: str, limit: int) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes.

    Raises
    ------
    InputError
        One line naming the file: not found, a folder, not a regular file (a
        FIFO, a device, a socket), unreadable, or over ``limit`` bytes.
    """
    source = Path(path)
    check_regular(source, kind=kind)
    try:
        # O_NONBLOCK: a FIFO swapped in after the check cannot block the open
        fd = os.open(source, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    except OSError as exc:
        raise InputError(f"{source}: cannot read {kind} ({exc.strerror or exc})") from None
    with os.fdopen(fd, "rb") as handle:
        if not stat.S_ISREG(os.fstat(handle.fileno()).st_mode):
            raise InputError(f"{source}: {kind} is not a regular file (a FIFO or a device?)")
        try:
            blob = handle.read(limit + 1)
        except OSError as exc:
            raise InputError(f"{source}: cannot read {kind} ({exc.strerror or exc})") from None
    if len(blob) > limit:
        size = f"{limit // 1_000_000} MB" if limit % 1_000_000 == 0 else f"{limit} bytes"
        raise InputError(f"{source}: {kind} is over {limit} bytes; expected < {size}")
    return blob


def check_replaceable(path: str | Path) -> None:
    """Refuse to write over ``path`` unless it is absent or a regular file (not a symlink).

    Every output is committed with ``os.replace``, which would replace a device
    node (``/dev/null``), a FIFO or a symlink itself.

    Raises
    ------
    InputError
        Naming the path and what it is.
    """
    target = Path(path)
    try:
        info = target.lstat()
    except FileNotFoundError:
        return
    except OSError as exc:
        raise InputError(f"{target}: cannot write ({exc.strerror or exc})") from None
    if stat.S_ISLNK(info.st_mode):
        raise InputError(f"{target}: is a symbolic link; refusing to replace it")
    if not stat.S_ISREG(info.st_mode):
        kind = "a folder" if stat.S_ISDIR(info.st_mode) else "not a regular file"
        raise InputError(f"{target}: is {kind}; refusing to replace it")
