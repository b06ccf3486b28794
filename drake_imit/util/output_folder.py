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

The output folder may not be the current working folder or contain it (the swap
would leave the shell in a deleted folder); :func:`check_output_folder` says why a
folder cannot be written (a file on its path, a file system that takes no files)
before any work starts.

:func:`locked` serialises runs on one folder with an advisory ``flock`` on a
lock file (``.DIR.lock`` beside the folder): a second run fails at once with a
clear message instead of mixing its files in. A run removes its lock file when it
ends; the kernel drops the lock when a process ends, however it ends, so a killed
run leaves at most an empty, unlocked file, never a stale lock.
"""

from __future__ import annotations

import contextlib
import errno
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
    fd = _acquire(lock_file, target)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            lock_file.unlink()  # while held: a run that opened it before finds it gone
        os.close(fd)  # releases the lock


def _acquire(lock_file: Path, target: Path) -> int:
    """The descriptor of ``lock_file``, locked. The holder removes the file before it lets
    go, so a lock taken on a file no longer at that path (removed between this open and
    this flock) is let go and taken again on the new one."""
    while True:
        try:
            lock_file.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(lock_file, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as exc:
            raise InputError(
                f"{target}: cannot lock the output folder ({exc.strerror or exc})"
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise InputError(
                f"{target}: another drake-imit run is writing this output folder "
                f"(lock {lock_file}); wait for it to finish or choose another --out"
            ) from None
        try:
            current = os.stat(lock_file, follow_symlinks=False).st_ino
        except OSError:
            current = None
        if current == os.fstat(fd).st_ino:
            return fd
        os.close(fd)


_REASONS = {
    errno.ENOENT: "its file system takes no new files: a virtual one, such as /proc?",
    errno.EACCES: "permission denied",
    errno.EPERM: "permission denied",
    errno.EROFS: "a read-only file system",
    errno.ENOSPC: "no space left on the device",
}
"""Why a folder that exists takes no new file, by the probe's errno."""


def _nearest_existing(path: Path) -> Path:
    """``path`` or the nearest of its parents that exists (a broken link counts)."""
    for candidate in (path, *path.parents):
        if candidate.exists() or candidate.is_symlink():
            return candidate
    return Path(path.anchor or ".")


def check_output_folder(out: str | Path) -> None:
    """Refuse, saying why, an output folder that cannot be created or written in.

    Nothing is created: the folder, or the nearest folder on its path that exists
    (where it would be created), is probed with a temporary file.

    Raises
    ------
    InputError
        The folder or a folder on its path is a file, or the existing folder takes no
        new file (permissions, a read-only or virtual file system such as ``/proc``).
    """
    _check_creatable(out, Path(out), Path(out))


def _check_creatable(out: str | Path, target: Path, folder: Path) -> None:
    """``folder`` (``target`` or its parent) can be created and written in; else an
    InputError about the output folder ``out`` (``target``) saying why not."""
    existing = _nearest_existing(folder)
    if not existing.is_dir():
        kind = "a file, not a folder" if existing.is_file() else "not a folder"
        if existing == target:
            raise InputError(f"{out}: output folder is {kind}")
        if existing == target.parent:
            raise InputError(f"{out}: output folder's parent {existing} is {kind}")
        raise InputError(f"{out}: {existing}, on the output folder's path, is {kind}")
    try:
        with tempfile.NamedTemporaryFile(dir=existing, prefix=".write-probe-"):
            pass
    except OSError as exc:
        reason = _REASONS.get(exc.errno, exc.strerror or str(exc))
        inside = "files in it" if existing == target else f"the output folder in {existing}"
        raise InputError(f"{out}: cannot create {inside} ({reason})") from None


def _refuse_the_working_folder(out: str | Path, target: Path) -> None:
    """Refuse an output folder that is the current working folder or contains it.

    The folder is replaced as a whole when the run ends: the shell (or the
    process) working in it would be left in a deleted folder.
    """
    try:
        cwd, real = Path.cwd().resolve(), target.resolve()
    except (OSError, RuntimeError):  # the working folder is gone already, or a link loop
        return
    if real != cwd and real not in cwd.parents:
        return
    what = "is the current folder" if real == cwd else f"contains the current folder {cwd}"
    raise InputError(
        f"{out}: output folder {what}; it is replaced as a whole when the run ends (which "
        "would leave the shell in a deleted folder): choose another --out, e.g. results"
    )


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
    _refuse_replacing_foreign_files(target, new_names, ours)
    for entry in target.iterdir():  # the user's own files move over to the new folder
        if entry.name == FILE_LIST or entry.name in new_names:
            continue
        if ours is None or entry.name not in ours:
            os.rename(entry, staging / entry.name)
    previous = target.with_name(f".{target.name}.previous-{uuid.uuid4().hex[:8]}")
    os.rename(target, previous)
    os.rename(staging, target)
    shutil.rmtree(previous, ignore_errors=True)


def _refuse_replacing_foreign_files(target: Path, new_names: set, ours: set | None) -> None:
    """Refuse a swap that would replace a file no drake-imit run wrote (one not in the
    previous run's ``FILE_LIST``, or any, in a folder without one): a demonstration set
    recorded by hand, or a user's own ``results.json``, is not ours to delete."""
    for name in sorted(new_names):
        if (target / name).exists() and (ours is None or name not in ours):
            raise InputError(
                f"{target / name}: not written by a drake-imit run, and this run would replace"
                " it; move it away or choose another --out (nothing was changed)"
            )


@contextlib.contextmanager
def staged_output(out: str | Path) -> Iterator[Path]:
    """Lock ``out``, yield a fresh staging folder to write into, swap it in on success.

    On an exception (an interrupt included) the staging folder is removed and
    ``out`` is left as it was.

    Raises
    ------
    InputError
        ``out`` is not a folder, is or contains the current working folder, its
        parent cannot be created or written, or another run holds the lock.
    """
    target = Path(out).absolute()
    _refuse_the_working_folder(out, target)
    if target.is_symlink() and target.is_dir():
        target = target.resolve()  # the folder it names is swapped; the link stays
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise InputError(f"{out}: output folder is not a folder (refusing to replace it)")
    _check_creatable(out, target, target.parent)  # the staging folder is made beside it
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
