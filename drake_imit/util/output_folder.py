"""Output folders that stay consistent: one run's files as a whole, one run at a time.

``drake-imit experiment --out DIR`` writes its files into a fresh staging
folder beside ``DIR`` (``.DIR.staging-*`` in the same parent, so on the same
file system) and swaps it in at the end (:func:`staged_output`):

1. the user's own files in ``DIR`` (those no drake-imit run wrote: not in the
previous run's list, ``.drake-imit-files.json``) are hard-linked into the staging
folder (copied where the file system takes no link) -- never moved, so no failure
can take them; 2. the staging folder and ``DIR`` trade names in one step
(``renameat2(RENAME_EXCHANGE)``); 3. the previous folder is discarded, file by
file: the previous run's files, and the user's files only where another link
holds them (:func:`_discard`).

So ``DIR`` holds either the previous run's complete set of files or the new
one's, never a mix, at every instant: SIGINT and SIGTERM are held during the
swap, and a SIGKILL finds ``DIR`` whole on one side of step 2. An interrupted or
failed run leaves ``DIR`` untouched and removes its staging folder; the next run
into ``DIR`` discards what a killed one left by the same rules. An input of the
run may not be in ``DIR`` (:func:`refuse_input_inside`), and a run does not
replace the output of another kind of run (results over a demonstration set).
Without ``RENAME_EXCHANGE`` step 2 is two renames; a kill between them leaves
the previous files in ``.DIR.previous-*``, put back by the next run.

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
import ctypes
import errno
import fcntl
import json
import os
import shutil
import tempfile
import uuid
from collections.abc import Iterable, Iterator
from pathlib import Path

from drake_imit.util import atomic_io, interrupts
from drake_imit.util.errors import InputError

FILE_LIST = ".drake-imit-files.json"
"""In each staged output folder: what the run wrote, ``{"written_by": kind, "files":
[top-level names]}`` (a plain list of names in older versions)."""
STAGING_MARK = ".drake-imit-staging"
"""In a staging folder until it is swapped in: the folder's own name (so a folder at a
staging name that does not hold it is a previous output swapped out)."""


@contextlib.contextmanager
def locked(lock_file: Path, target: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``lock_file`` (created if needed) for ``target``'s run.

    Raises
    ------
    InputError
        If another process holds it (a run into the same folder is under way),
        or the lock file cannot be created.
    """
    fd = None
    try:
        with interrupts.deferred():  # an interrupt cannot leave the descriptor open
            fd = _acquire(lock_file, target)
        yield
    finally:
        interrupted = False
        while fd is not None:  # an interrupt as the holding begins: let go again
            try:
                with interrupts.deferred():
                    with contextlib.suppress(OSError):
                        lock_file.unlink()  # while held: a run that opened it finds it gone
                    os.close(fd)  # releases the lock
                    fd = None
            except KeyboardInterrupt:
                interrupted = True
        if interrupted:
            raise KeyboardInterrupt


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
    return {entry.name for entry in folder.iterdir()} - {STAGING_MARK}


def _written_before(folder: Path) -> tuple[str | None, set[str]] | None:
    """What the run that wrote ``folder`` listed in its ``FILE_LIST``: (its kind, its
    names); the kind is None in a list of an older version. None without a list."""
    try:
        listed = json.loads((folder / FILE_LIST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    kind = None
    if isinstance(listed, dict):
        kind, listed = listed.get("written_by"), listed.get("files")
    if not isinstance(listed, list) or not all(isinstance(n, str) for n in listed):
        return None
    return (kind if isinstance(kind, str) else None), set(listed)


def refuse_input_inside(out: str | Path, inputs: Iterable[tuple[str, str | Path | None]]) -> None:
    """Refuse an output folder that is an input folder or holds an input file.

    ``inputs`` are (what it is, e.g. ``"--demos"``, its path) pairs; None paths are
    skipped. The swap at the end replaces the output folder as a whole, so an input
    in it would be replaced or, if no run listed it, carried over as the user's.

    Raises
    ------
    InputError
        Naming ``out`` and the input.
    """
    try:
        real = Path(out).absolute().resolve()
    except (OSError, RuntimeError):
        return
    for what, path in inputs:
        if path is None:
            continue
        try:
            source = Path(path).absolute().resolve()
        except (OSError, RuntimeError):
            continue
        if source == real or real in source.parents:
            relation = "is" if source == real else "holds"
            raise InputError(
                f"{out}: output folder {relation} the input {what} {path}; an input folder is "
                "never an output folder (the run replaces it as a whole): choose another --out"
            )


def _linked_elsewhere(entry: Path) -> bool:
    """Whether every file of ``entry`` (a file, or every file under a folder) has another
    name (a hard link count above 1): removing ``entry`` then loses no data."""
    if not (entry.is_dir() and not entry.is_symlink()):
        return entry.lstat().st_nlink > 1
    for folder, _dirs, files in os.walk(entry):
        for name in files:
            if os.lstat(os.path.join(folder, name)).st_nlink <= 1:
                return False
    return True


def _remove(entry: Path) -> None:
    if entry.is_dir() and not entry.is_symlink():
        shutil.rmtree(entry)
    else:
        entry.unlink()


def _discard(folder: Path, target: Path) -> None:
    """Remove ``folder``, a staging folder or a previous output swapped out, never losing
    a file of the user's.

    A staging folder never swapped in (its ``STAGING_MARK`` names it) holds only the
    run's files and hard links to the user's: it is removed whole. A folder swapped out
    holds the previous run's files (its ``FILE_LIST``) and the user's, each also linked
    in ``target``; a user's file with no other link (one added to ``target`` while the
    swap was being prepared) is moved into ``target``, or, if ``target`` has that name,
    left where it is with the folder.
    """
    if not folder.is_dir() or folder.is_symlink():
        return
    unswapped = False
    with contextlib.suppress(OSError):
        unswapped = (folder / STAGING_MARK).read_text(encoding="utf-8") == folder.name
    listed = _written_before(folder)
    ours = listed[1] if listed else set()
    for entry in list(folder.iterdir()):
        if entry.name in (FILE_LIST, STAGING_MARK):
            continue  # removed last: a kill half-way leaves the folder readable as it was
        if unswapped or entry.name in ours or _linked_elsewhere(entry):
            _remove(entry)
        elif target.is_dir() and not os.path.lexists(target / entry.name):
            os.rename(entry, target / entry.name)
    for name in (FILE_LIST, STAGING_MARK):
        with contextlib.suppress(FileNotFoundError):
            (folder / name).unlink()
    with contextlib.suppress(OSError):
        folder.rmdir()  # not if a user's file is still in it


def _recover(parent: Path, target: Path) -> None:
    """Clean up after killed runs into ``target`` (the lock is held: none is under way).

    A run killed between the two renames of a swap without ``RENAME_EXCHANGE`` left
    ``target`` missing and its previous contents in ``.NAME.previous-*``: they are put
    back. Every staging or previous folder left is then discarded (:func:`_discard`).
    """
    name = target.name
    previous = sorted(parent.glob(f".{name}.previous-*"))
    if previous and not os.path.lexists(target):
        os.rename(previous.pop(0), target)
    for stale in [*parent.glob(f".{name}.staging-*"), *previous]:
        _discard(stale, target)


def _link_into(source: Path, copy: Path) -> None:
    """Make ``copy`` a copy of ``source`` (a file or a folder tree) whose files are hard
    links to ``source``'s (copied where the file system takes no link); nothing moves."""
    if not (source.is_dir() and not source.is_symlink()):
        _link_file(source, copy)
        return
    folders = []
    stack = [(source, copy)]
    while stack:
        here, there = stack.pop()
        os.mkdir(there)
        folders.append((here, there))
        for child in here.iterdir():
            if child.is_dir() and not child.is_symlink():
                stack.append((child, there / child.name))
            else:
                _link_file(child, there / child.name)
    for here, there in reversed(folders):
        shutil.copystat(here, there, follow_symlinks=False)


def _link_file(source: Path, copy: Path) -> None:
    try:
        os.link(source, copy, follow_symlinks=False)
    except OSError as exc:
        if not (source.is_symlink() or source.is_file()):
            raise InputError(
                f"{source}: cannot carry this file over to the new output ({exc.strerror}); "
                "move it away or choose another --out (nothing was changed)"
            ) from None
        shutil.copy2(source, copy, follow_symlinks=False)


_RENAME_EXCHANGE = 2
"""``renameat2``'s flag (Linux 3.15+): swap two paths in one step."""


def _exchange(staging: Path, target: Path) -> Path:
    """Swap ``staging`` in as ``target``; the path that now holds the previous ``target``.

    With ``renameat2(RENAME_EXCHANGE)`` the two folders trade names in one step, so no
    instant exists at which ``target`` is missing or mixed. Elsewhere, two renames, with
    :func:`_recover` putting the previous folder back after a kill between them.
    """
    try:
        renameat2 = ctypes.CDLL(None, use_errno=True).renameat2
    except (AttributeError, OSError):
        renameat2 = None
    if renameat2 is not None:
        at_cwd = -100
        done = renameat2(
            at_cwd, os.fsencode(staging), at_cwd, os.fsencode(target), _RENAME_EXCHANGE
        )
        if done == 0:
            return staging
        code = ctypes.get_errno()
        if code not in (errno.EINVAL, errno.ENOSYS, errno.EOPNOTSUPP):
            raise OSError(code, os.strerror(code), str(target))
    previous = target.with_name(f".{target.name}.previous-{uuid.uuid4().hex[:8]}")
    os.rename(target, previous)
    os.rename(staging, target)
    return previous


def _commit(staging: Path, target: Path, kind: str) -> None:
    """Swap ``staging`` in as ``target`` (see the module docstring)."""
    new_names = _top_level_names(staging)
    atomic_io.write_json(staging / FILE_LIST, {"written_by": kind, "files": sorted(new_names)})
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise InputError(f"{target}: output folder is not a folder; refusing to replace it")
    interrupts.check()  # nothing is committed after an interrupt
    if not target.exists():
        os.rename(staging, target)
        (target / STAGING_MARK).unlink()
        return
    listed = _written_before(target)
    _refuse_replacing_foreign_files(target, new_names, listed, kind)
    ours = listed[1] if listed else set()
    with contextlib.suppress(FileNotFoundError):
        (target / STAGING_MARK).unlink()  # left by a run killed just after its swap
    for entry in target.iterdir():  # the user's own files, linked into the new folder
        if entry.name not in new_names | ours | {FILE_LIST, STAGING_MARK}:
            try:
                _link_into(entry, staging / entry.name)
            except OSError as exc:
                raise InputError(
                    f"{entry}: cannot carry it over to the new output ({exc.strerror or exc});"
                    " move it away or choose another --out (nothing was changed)"
                ) from None
    previous = _exchange(staging, target)
    with contextlib.suppress(FileNotFoundError):
        (target / STAGING_MARK).unlink()
    _discard(previous, target)


def _refuse_replacing_foreign_files(
    target: Path, new_names: set, listed: tuple[str | None, set[str]] | None, kind: str
) -> None:
    """Refuse a swap that would replace a file no drake-imit run wrote (one not in the
    previous run's ``FILE_LIST``, or any, in a folder without one): a demonstration set
    recorded by hand, or a user's own ``results.json``, is not ours to delete. Refuse too
    a swap replacing the output of another kind of run (experiment results over a
    demonstration set that ``import`` wrote)."""
    if listed is not None and listed[0] not in (None, kind):
        raise InputError(
            f"{target}: holds the {listed[0]} of an earlier drake-imit run, and this run "
            f"would replace it with its {kind}; choose another --out (nothing was changed)"
        )
    ours = listed[1] if listed else None
    for name in sorted(new_names):
        if (target / name).exists() and (ours is None or name not in ours):
            raise InputError(
                f"{target / name}: not written by a drake-imit run, and this run would replace"
                " it; move it away or choose another --out (nothing was changed)"
            )


@contextlib.contextmanager
def staged_output(
    out: str | Path,
    *,
    kind: str = "results",
    inputs: Iterable[tuple[str, str | Path | None]] = (),
) -> Iterator[Path]:
    """Lock ``out``, yield a fresh staging folder to write into, swap it in on success.

    ``kind`` names what the run writes (``"experiment results"``, ``"demonstration
    set"``): a folder holding another kind is not replaced. ``inputs`` are the run's
    input files and folders, (what, path) pairs, none of which may be in ``out``. On an
    exception (an interrupt included) the staging folder is removed and ``out`` is left
    as it was; SIGINT and SIGTERM during the swap itself are held until it is done.

    Raises
    ------
    InputError
        ``out`` is not a folder, is or contains the current working folder, is or holds
        an input, its parent cannot be created or written, or another run holds the lock.
    """
    target = Path(out).absolute()
    _refuse_the_working_folder(out, target)
    refuse_input_inside(out, inputs)
    if target.is_symlink() and target.is_dir():
        target = target.resolve()  # the folder it names is swapped; the link stays
    if target.is_symlink() or (target.exists() and not target.is_dir()):
        raise InputError(f"{out}: output folder is not a folder (refusing to replace it)")
    _check_creatable(out, target, target.parent)  # the staging folder is made beside it
    parent = atomic_io.ensure_writable_dir(target.parent)
    with locked(parent / f".{target.name}.lock", Path(out)):
        staging = None
        try:  # every step that leaves something behind finishes once begun
            with interrupts.deferred():
                _recover(parent, target)
                staging = _make_staging(parent, target)
            yield staging
            try:
                with interrupts.deferred():
                    _commit(staging, target, kind)
            except KeyboardInterrupt:  # held during the swap, which is done: say so
                raise interrupts.InterruptedAfterWriting from None
        finally:
            if staging is not None:
                with interrupts.deferred():
                    _discard(staging, target)  # gone already after a commit


def _make_staging(parent: Path, target: Path) -> Path:
    """A fresh staging folder for ``target`` in ``parent``, holding its ``STAGING_MARK``."""
    staging = Path(tempfile.mkdtemp(dir=parent, prefix=f".{target.name}.staging-"))
    (staging / STAGING_MARK).write_text(staging.name, encoding="utf-8")
    os.chmod(staging, 0o777 & ~_umask())  # mkdtemp makes 0700; a results folder is shared
    return staging


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
