"""Output-folder swaps under signals (issue 37): all or nothing, and no file of the user's lost.

201 signals at random instants of the swaps that ``experiment`` ("experiment
results"), ``demonstrate`` and ``import`` ("demonstration set") make: per command, 50
SIGINT/SIGTERM to one process swapping in a loop (``swap_harness.py``, which checks
the folder after each), and 17 SIGKILLs, each to a fresh process, after which this
test checks the folder and the next process cleans up what the killed one left.
Afterwards ``--out`` holds the previous complete files or the new ones, and every
file of the user's is intact. The instants are drawn from a fixed seed.
"""

from __future__ import annotations

import contextlib
import io
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import swap_harness as harness
from reliability import LEDGER

from drake_imit import cli
from drake_imit.util import output_folder
from drake_imit.util.errors import InputError

HARNESS = Path(__file__).with_name("swap_harness.py")
INTERRUPTS_PER_KIND = 50
KILLS_PER_KIND = 17


def _start(out: Path, kind: str) -> subprocess.Popen:
    process = subprocess.Popen(
        [sys.executable, str(HARNESS), str(out), kind],
        stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert process.stdout.readline().strip() == "ready", process.stderr.read()
    return process


def _folder_with_a_first_version(tmp_path: Path, kind: str) -> Path:
    out = tmp_path / "out"
    with output_folder.staged_output(out, kind=kind) as staging:
        harness.write_version(staging, kind, 0)
    harness.write_user_files(out)
    return out


def _set_up(tmp_path: Path, command: str, base_seed: int) -> tuple[str, Path, random.Random]:
    """The command's output kind, a folder holding a first version of it, and a seeded
    random source (its seed printed)."""
    kind = harness.KIND[command]
    out = _folder_with_a_first_version(tmp_path, kind)
    seed = base_seed + sorted(harness.KIND).index(command)
    print(f"seed {seed}, {command}: {kind}")
    return kind, out, random.Random(seed)


def _beside(out: Path) -> list[str]:
    return sorted(p.name for p in out.parent.iterdir() if p.name.startswith(f".{out.name}."))


@pytest.mark.parametrize("command", sorted(harness.KIND))
def test_sigint_and_sigterm_at_random_instants_leave_one_whole_version(
    tmp_path: Path, command: str
) -> None:
    kind, out, rng = _set_up(tmp_path, command, 37)
    process = _start(out, kind)
    phases, lines = [], []
    try:
        for i in range(INTERRUPTS_PER_KIND):
            # 0-8 ms: a swap takes a few ms, so the instants fall all over it
            time.sleep(rng.uniform(0.0, 0.008))
            process.send_signal(signal.SIGINT if i % 2 else signal.SIGTERM)
            line = process.stdout.readline().strip()
            lines.append(line)
            behaved = line.startswith("ok ")
            LEDGER.attack(
                "SIGINT/SIGTERM during an output swap", "handled" if behaved else "data lost"
            )
            if not behaved:  # the harness's own account of what went wrong
                line += "\n" + process.communicate(timeout=30)[1]
            assert behaved, line
            phases.append(line.split()[2])
    finally:
        process.kill()
        process.communicate()
    assert harness.check(out, kind) >= 0
    # the signals fell both while the files were written and during the swap itself
    assert phases.count("swap") >= 5 and phases.count("writing") >= 5, lines


@pytest.mark.parametrize("command", sorted(harness.KIND))
def test_sigkill_at_random_instants_leaves_one_whole_version_and_the_users_files(
    tmp_path: Path, command: str
) -> None:
    kind, out, rng = _set_up(tmp_path, command, 370)
    versions = []
    for _ in range(KILLS_PER_KIND):
        process = _start(out, kind)
        time.sleep(rng.uniform(0.0, 0.05))
        process.kill()
        process.communicate()
        try:
            versions.append(harness.check(out, kind))
            behaved = True
        except ValueError:
            behaved = False
        LEDGER.attack("SIGKILL during an output swap", "handled" if behaved else "data lost")
        assert behaved, harness.check(out, kind)
    assert versions == sorted(versions) and versions[-1] > 0  # swaps were made, none undone
    # the next run cleans up what the killed ones left, and still keeps the user's files
    with output_folder.staged_output(out, kind=kind) as staging:
        harness.write_version(staging, kind, versions[-1] + 1)
    assert harness.check(out, kind) == versions[-1] + 1
    assert _beside(out) == []


def test_a_stale_previous_folder_gives_back_a_users_file_it_holds_alone(tmp_path: Path) -> None:
    kind = "demonstration set"
    out = _folder_with_a_first_version(tmp_path, kind)
    # as a kill just after the exchange leaves it: the previous output under a staging
    # name, holding a file of the user's that no other link holds (added late)
    stale = out.with_name(f".{out.name}.staging-killed")
    stale.mkdir()
    harness.write_version(stale, kind, 0)
    (stale / output_folder.FILE_LIST).write_text(
        '{"written_by": "demonstration set", "files": ' + str(harness.FILES[kind]).replace("'", '"')
        + "}"
    )  # fmt: skip
    (stale / "late.txt").write_text("only copy\n")
    with output_folder.staged_output(out, kind=kind) as staging:
        harness.write_version(staging, kind, 1)
    assert (out / "late.txt").read_text() == "only copy\n"
    (out / "late.txt").unlink()
    assert harness.check(out, kind) == 1 and _beside(out) == []


def test_a_failed_swap_never_deletes_a_users_file_it_had_carried(tmp_path: Path) -> None:
    kind = "experiment results"
    out = _folder_with_a_first_version(tmp_path, kind)
    real = output_folder._exchange

    def fail(staging: Path, target: Path) -> Path:
        raise OSError("exchange failed")

    output_folder._exchange = fail
    try:
        with pytest.raises(OSError), output_folder.staged_output(out, kind=kind) as staging:
            harness.write_version(staging, kind, 1)
    finally:
        output_folder._exchange = real
    assert harness.check(out, kind) == 0 and _beside(out) == []


def _run(argv: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        status = cli.main(argv)
    return status, err.getvalue()


def test_an_experiment_whose_demos_folder_is_its_out_is_refused(tmp_path: Path) -> None:
    demos = tmp_path / "demos"
    with output_folder.staged_output(demos, kind="demonstration set") as staging:
        harness.write_version(staging, "demonstration set", 0)
    before = sorted(p.name for p in demos.iterdir())
    for out in (demos, tmp_path):
        status, err = _run(["experiment", "--demos", str(demos), "--out", str(out), "--quiet"])
        LEDGER.attack("--demos D --out D", "rejected" if status == 2 else "data lost")
        assert status == 2 and "an input folder is never an output folder" in err, err
        assert len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in demos.iterdir()) == before


def test_results_never_replace_a_demonstration_set(tmp_path: Path) -> None:
    demos = tmp_path / "demos"
    with output_folder.staged_output(demos, kind="demonstration set") as staging:
        harness.write_version(staging, "demonstration set", 0)
    with (
        pytest.raises(InputError, match="demonstration set of an earlier drake-imit run"),
        output_folder.staged_output(demos, kind="experiment results") as staging,
    ):
        harness.write_version(staging, "experiment results", 1)
    assert sorted(p.name for p in demos.iterdir() if p.name != output_folder.FILE_LIST) == sorted(
        harness.FILES["demonstration set"]
    )
