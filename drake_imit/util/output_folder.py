"""Output folders that stay consistent: one run's files as a whole, one run at a time.

``drake-imit experiment --out DIR`` writes its files into a fresh staging
folder beside ``DIR`` (``.DIR.staging-*`` in the same parent, so on the same
file system) and swaps it in at the end (:func:`staged_output`):

1. the previous ``DIR`` is renamed aside, 2. the staging folder is renamed to
``DIR``, 3. the previous one is deleted.

So ``DIR`` holds either the previous run's complete set of files or the new
one's, never a mix: an interrupted or failed run leaves ``DIR`` untouched and
removes its staging folder. Files in ``DIR`` that no drake-imit run wrote (they
are not in the previous run's list, ``.drake-imit-files.json``) are moved over
into the new folder, so a user's own files survive a rerun. Only a kill at the
instant between steps 1 and 2 leaves ``DIR`` missing; the previous files are
then in ``.DIR.previous-*`` beside it.

:func:`locked` serialises runs on one folder with an advisory ``flock`` on a
lock file (``.DIR.lock`` beside the folder): a second run fails at once with a
clear message instead of mixing its files in. The kernel drops the lock when a
process ends, however it ends, so a killed run leaves no stale lock.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

from drake_imit.util import atomic_io, interrupts
from drake_imit.util.errors import InputError

FILE_LIST = ".drake-imit-files.json"
"""In each staged output folder: the files and folders the run wrote (relative names)."""


@contextlib.contextmanager
def locked(lock_file: Path, target: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``lock_file`` (created if needed) for ``target``'s run.

    Raises
    ------
    InputError
        If another process holds it (a run into the same folder is under way),
        or the lock file cannot be created.
    """
    try:
        lock_file.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(lock_file, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
    except OSError as exc:
        raise InputError(
            f"{target}: cannot lock the output folder ({exc.strerror or exc})"
        ) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise InputError(
                f"{target}: another drake-imit run is writing this output folder "
                f"(lock {lock_file}); wait for it to finish or choose another --out"
            ) from None
        yield
    finally:
        os.close(fd)  # releases the lock


def _top_level_names(folder: Path) -> set[str]:
    return {entry.name for entry in folder.iterdir()}


def _written_before(target: Path) -> set[str] | None:
    """The names the previous run listed in its ``FILE_LIST``; None without a list."""
    try:
        names = json.loads((target / FILE_LIST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(names, list) or not all(isinstance(n, str) for n in names):
        return None
    return set(names)


def _remove_stale(parent: Path, name: str) -> None:
    """Staging folders of killed runs into ``name`` (the lock is held: none is in use)."""
    for stale in parent.glob(f".{name}.staging-*"):
        shutil.rmtree(stale, ignore_errors=True)


def _commit(staging: Path, target: Path) -> None:
    """Swap ``staging`` in as ``target`` (see the module docstring)."""
    new_names = _top_level_names(staging)
    atomic_io.write_json(staging / FILE_LIST, sorted(new_names))
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise InputError(f"{target}: output folder is not a folder; refusing to replace it")
    interrupts.check()  # nothing is committed after an interrupt
    if not target.exists():
        os.rename(staging, target)
        return
    ours = _written_before(target)
    for entry in target.iterdir():  # the user's own files move over to the new folder
        if entry.name == FILE_LIST or entry.name in new_names:
            continue
        if ours is None or entry.name not in ours:
            os.rename(entry, staging / entry.name)
    previous = target.with_name(f".{target.name}.previous-{uuid.uuid4().hex[:8]}")
    os.rename(target, previous)
    os.rename(staging, target)
    shutil.rmtree(previous, ignore_errors=True)


@contextlib.contextmanager
def staged_output(out: str | Path) -> Iterator[Path]:
    """Lock ``out``, yield a fresh staging folder to write into, swap it in on success.

    On an exception (an interrupt included) the staging folder is removed and
    ``out`` is left as it was.

    Raises
    ------
    InputError
        ``out`` is not a folder, its parent is not writable, or another run holds
        the lock.
    """
    target = Path(out).absolute()
    if target.is_symlink() and target.is_dir():
        target = target.resolve()  # the folder it names is swapped; the link stays
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise InputError(f"{out}: output folder is not a folder (refusing to replace it)")
    parent = atomic_io.ensure_writable_dir(target.parent)
    with locked(parent / f".{target.name}.lock", Path(out)):
        _remove_stale(parent, target.name)
        staging = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.staging-"))
        try:
            os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes 0700; a results folder is shared
            yield staging
            _commit(staging, target)
        finally:
            shutil.rmtree(staging, ignore_errors=True)  # gone already after a commit


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
