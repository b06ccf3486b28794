"""Output-folder swaps in a loop, for the signal test (``test_swap_signals.py``).

Run as ``python swap_harness.py OUT KIND``: it swaps a new version of KIND's files
(KIND: what a command writes, :data:`KIND`)
into OUT again and again through :func:`~drake_imit.util.output_folder.staged_output`,
exactly as the commands do (``experiment`` writes "experiment results",
``demonstrate`` and ``import`` a "demonstration set"). It prints ``ready`` once,
then, for each SIGINT or SIGTERM it receives, checks OUT and prints one line:
``ok VERSION PHASE`` (PHASE: ``writing`` if the signal came while the files were
being written, ``swap`` if it came after, in the swap) or ``bad WHY``. A SIGKILL
ends it at any instant; the test then checks OUT itself with :func:`check`.
"""

from __future__ import annotations

import gc
import signal
import sys
from pathlib import Path

from drake_imit.util import interrupts
from drake_imit.util.output_folder import FILE_LIST, STAGING_MARK, staged_output

FILES = {
    "experiment results": [
        "results.json",
        "table1.md",
        "table2.md",
        "table2.csv",
        "replay.html",
        "figures/table2.png",
        "figures/hand_paths.png",
        "reproductions/left.csv",
    ],
    "demonstration set": [
        "manifest.toml",
        *(f"demo_{i:03d}_{stream}.csv" for i in range(4) for stream in ("joints", "vision")),
    ],
}
"""The files each kind of run writes (their layout, not their contents)."""

KIND = {
    "experiment": "experiment results",
    "demonstrate": "demonstration set",
    "import": "demonstration set",
}
"""What each command that stages its output writes."""

USER_FILES = {
    "notes.txt": "my own notes\n",
    "mine/deep/er/data.bin": "\x00\x01 raw\n",
    "mine/readme.md": "# kept\n",
    **{f"mine/many/{i}.txt": f"{i}\n" for i in range(12)},
}
"""Files of the user's in the output folder, which every swap must carry over intact."""


def write_version(folder: Path, kind: str, version: int) -> None:
    """KIND's files in ``folder``, each stating ``version``."""
    for name in FILES[kind]:
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(f"version {version}\n{name}\n")


def write_user_files(out: Path) -> None:
    for name, text in USER_FILES.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)


def check(out: Path, kind: str) -> int:
    """The version OUT holds; ValueError unless it holds one version whole, the user's
    files intact, and nothing else (no staging folder is checked here)."""
    found = {
        str(p.relative_to(out)): p.read_text()
        for p in out.rglob("*")
        if p.is_file() and p.name not in (FILE_LIST, STAGING_MARK)
    }
    for name, text in USER_FILES.items():
        if found.pop(name, None) != text:
            raise ValueError(f"user's file {name} lost or changed")
    versions = {text.split("\n")[0] for text in found.values()}
    if sorted(found) != sorted(FILES[kind]) or len(versions) != 1:
        raise ValueError(f"not one version whole: {sorted(found)} {sorted(versions)}")
    return int(versions.pop().split()[1])


def _interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _report(out: Path, kind: str, version: int, phase: str) -> int | None:
    """Check OUT after a signal and print the line; the version it holds (None: bad).

    A signal that lands in ``contextlib``'s own code, before it resumes a context
    manager's generator, leaves the generator suspended: its ``finally`` (removing the
    staging folder, letting go of the lock) runs when it is collected. A command exits
    after an interrupt, so that is at once; this loop goes on, so it collects first.
    """
    gc.collect()
    try:
        now = check(out, kind)
    except ValueError as exc:
        print(f"bad {exc}", flush=True)
        return None
    stale = [p.name for p in out.parent.iterdir() if ".staging-" in p.name]
    if now not in (version, version + 1) or stale:
        print(f"bad version {now} after {version}, staging folders left: {stale}", flush=True)
        return None
    print(f"ok {now} {phase}", flush=True)
    return now


def main(out: Path, kind: str) -> None:
    # between swaps too, a signal is an interrupt (inside, interrupts.handled() takes over)
    for sig in interrupts.SIGNALS:
        signal.signal(sig, _interrupt)
    version = check(out, kind)
    print("ready", flush=True)
    phase = None  # where the last signal came, until it is reported
    while True:
        try:
            if phase is not None:
                reported, phase = _report(out, kind, version, phase), "between"
                if reported is None:
                    return
                version, phase = reported, None
            phase = "writing"
            with interrupts.handled(), staged_output(out, kind=kind) as staging:
                write_version(staging, kind, version + 1)
                phase = "swap"
            phase = None
            version += 1
        except KeyboardInterrupt:
            phase = phase or "between"


if __name__ == "__main__":
    main(Path(sys.argv[1]), sys.argv[2])
