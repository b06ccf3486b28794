"""Atomic file output: a file is either its previous complete version or the new one.

Every result file of the package is written through these helpers: the bytes go
to a temporary file in the same folder, are flushed to disk, and replace the
target with one ``os.replace`` (atomic on POSIX). A crash, a full disk or a
signal mid-write leaves the old file (or none), never half of a new one; after
an interrupt (:mod:`drake_imit.util.interrupts`) no file is replaced at all.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from drake_imit.util import interrupts
from drake_imit.util.errors import InputError
from drake_imit.util.input_limits import check_replaceable


def ensure_writable_dir(path: str | Path) -> Path:
    """Create ``path`` (and parents) and check that files can be written in it.

    Raises
    ------
    InputError
        If the folder cannot be created or written to.
    """
    out = Path(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out, prefix=".write-probe-"):
            pass
    except OSError as exc:
        raise InputError(f"{out}: output folder is not writable ({exc.strerror or exc})") from None
    return out


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()
"""Mode of the files written: what ``open()`` would give under the process umask."""


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path.

    Raises
    ------
    InputError
        If ``path`` exists and is not a regular file (a device, a FIFO, a
        folder, a symbolic link: never replaced), or the folder cannot be
        created or the file cannot be written (a full disk, a folder that
        became unwritable or vanished); ``path`` is then unchanged and no
        temporary file is left behind.
    """
    target = Path(path)
    check_replaceable(target)  # os.replace would replace a device node, a FIFO or a symlink
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    except OSError as exc:
        raise InputError(f"{target}: cannot write ({exc.strerror or exc})") from None
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes 0600; results are for everyone to read
        interrupts.check()  # nothing is committed after an interrupt, even a swallowed one
        os.replace(tmp, target)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(exc, OSError):
            raise InputError(f"{target}: cannot write ({exc.strerror or exc})") from None
        raise
    return target


def write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 ``text`` to ``path`` atomically; returns the path."""
    return write_bytes(path, text.encode("utf-8"))


def finite_or_none(obj: Any) -> Any:
    """Replace NaN and infinities by ``None`` so the JSON is standard JSON."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {key: finite_or_none(value) for key, value in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite_or_none(value) for value in obj]
    return obj


def write_json(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented standard JSON (NaN/inf become null), atomically."""
    text = json.dumps(finite_or_none(obj), indent=2, sort_keys=False, allow_nan=False)
    return write_text(path, text + "\n")
