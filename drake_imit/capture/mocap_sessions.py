"""``drake-imit import c3d|bvh FILE... --labels L [--labels L2 ...] --out DIR``.

One labels file is one session: one subject (its ``[subject]``), one lab frame,
one marker map, the trials of the files it names. Several sessions, say
different subjects, are imported in one command by giving ``--labels`` once per
session; each capture file belongs to the one session whose labels name its
stem. Each session is imported on its own (``mocap_import.session_trials``:
its subject's measures, its hands' contact points); a trial without a gesture
is then recognised on models fitted to the labelled trials of every session
and of ``--reference``. The set holds the trials in the order the labels files
list them, session after session, and the command prints the report of each
session (``import_report``).
"""

from __future__ import annotations

import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path

from drake_imit.capture.import_report import MIN_MOTION_M, SessionReport, session_report
from drake_imit.capture.mocap_import import (
    check_rates,
    read_recordings,
    recognise,
    session_trials,
)
from drake_imit.capture.mocap_trials import Labels, TrialLabel, load_labels
from drake_imit.encoding.demonstration import Demonstration
from drake_imit.io.scenario import Scenario
from drake_imit.util.errors import InputError
from drake_imit.util.input_limits import check_regular

__all__ = ["import_command", "sessions_of"]


def _check_files(kind: str, files: Sequence[Path]) -> None:
    """Each capture file given exists and is a regular file (before the labels name them).

    Raises
    ------
    InputError
        Naming the first file that is missing, a folder or not a regular file.
    """
    for f in files:
        check_regular(f, kind=f"{kind.upper()} file")


def _check_labels(labels: Labels, stems: set[str]) -> None:
    """Every trial of ``labels`` names a file given (by its stem)."""
    for label in labels.trials:
        if label.stem not in stems:
            shown = ", ".join(sorted(stems)[:8])
            raise InputError(
                f"{labels.source}: {label.where}.trial = {label.trial!r}: no such trial "
                f"(the files given are {shown}{', ...' if len(stems) > 8 else ''})"
            )


def sessions_of(sessions: Sequence[Labels], files: Sequence[Path]) -> list[list[Path]]:
    """The files of each session: those whose stems its labels name.

    Raises
    ------
    InputError
        Two files sharing a stem, a trial naming no file given, a file no labels
        file names, or one that two labels files name.
    """
    stems = {Path(f).stem for f in files}
    if len(stems) != len(files):
        raise InputError(
            f"{sessions[0].source}: two files given share a stem; trials are named by it"
        )
    owner: dict[str, Labels] = {}
    for labels in sessions:
        _check_labels(labels, stems)
        for stem in {label.stem for label in labels.trials}:
            if stem in owner:
                raise InputError(
                    f"{labels.source}: trials of {stem!r} are labelled here and in "
                    f"{owner[stem].source}; a file belongs to one session"
                )
            owner[stem] = labels
    for f in files:
        if Path(f).stem not in owner:
            where = " or ".join(str(labels.source) for labels in sessions)
            stem = Path(f).stem
            raise InputError(f"{f}: no trial of this file in {where} ([[trial]] trial = {stem!r})")
    return [[f for f in files if owner[Path(f).stem] is labels] for labels in sessions]


def _check_readable(
    folder: Path,
    trials: Sequence[tuple[Demonstration, TrialLabel, Path]],
    scenario: Scenario,
) -> None:
    """Load the set written in ``folder`` as the experiment will; a refusal names the capture
    file and trial it came from (each trial is then tried alone to find it), not the set.

    Parameters
    ----------
    trials : sequence of (demonstration, its label, its capture file or labels file)

    Raises
    ------
    InputError
        ``<capture file>: <trial>: ...`` with the loader's reason.
    """
    from drake_imit.encoding.recordings import load_demonstrations
    from drake_imit.encoding.recordings_write import write_demonstrations

    try:
        load_demonstrations(folder)
        return
    except InputError as whole:
        error = whole
    for demo, label, source in trials:
        with tempfile.TemporaryDirectory(prefix="drake-imit-check-") as alone:
            write_demonstrations([demo], alone, scenario=scenario)
            try:
                load_demonstrations(alone)
            except InputError as exc:
                reason = str(exc).replace(f"{alone}/", "")
                raise InputError(
                    f"{source}: {label.where} ({label.trial}): "
                    f"imported, it is not a demonstration the experiment can read: {reason}"
                ) from None
    raise InputError(
        "the set imported is not one the experiment can read: "
        + str(error).replace(f"{folder}/", "")
    )


def import_sessions(
    kind: str,
    sessions: Sequence[Labels],
    files: Sequence[Path],
    scenario: Scenario,
    reference: Sequence[Demonstration] = (),
) -> tuple[list[tuple[Demonstration, TrialLabel, Path]], list[SessionReport]]:
    """Every session's trials (module docstring): (demonstration, label, its capture file)
    in order, and each session's report."""
    dot_names = [dot.name for dot in scenario.dots]
    grouped = sessions_of(sessions, files)
    read = [
        read_recordings(kind, mine, labels, dot_names)
        for labels, mine in zip(sessions, grouped, strict=True)
    ]
    check_rates([recording for recordings in read for recording in recordings])
    imported = [
        session_trials(recordings, labels, scenario)
        for labels, recordings in zip(sessions, read, strict=True)
    ]
    known = [demo for demos, _ in imported for demo in demos if demo.gesture is not None]
    trials, reports = [], []
    for labels, mine, recordings, (demos, contacts) in zip(
        sessions, grouped, read, imported, strict=True
    ):
        others = [demo for demo in known if demo not in demos]
        demos = recognise(demos, labels, scenario, [*reference, *others])
        by_stem = {Path(f).stem: Path(f) for f in mine}
        trials += [
            (demo, label, by_stem.get(label.stem, labels.source))
            for demo, label in zip(demos, labels.trials, strict=True)
        ]
        ignored = [name for recording in recordings for name in recording.ignored]
        names = [label.trial for label in labels.trials]
        report = session_report(str(labels.source), names, demos, contacts, ignored)
        _refuse_still(report, labels, by_stem)
        reports.append(report)
    return trials, reports


def _refuse_still(report: SessionReport, labels: Labels, files: dict[str, Path]) -> None:
    """A trial without motion is no demonstration (the loader could not tell which arm
    moved): refused, naming its file and trial."""
    for trial, travel in report.still:
        label = next(label for label in labels.trials if label.trial == trial)
        raise InputError(
            f"{files.get(label.stem, labels.source)}: {label.where} ({trial}): no motion: its "
            f"{label.arm} hand moves {1e3 * travel:.0f} mm (a reach moves over "
            f"{1e3 * MIN_MOTION_M:.0f} mm); is its arm right, its hand marker stuck, or is it "
            "not a reach?"
        )


def import_command(
    kind: str,
    files: Sequence[Path],
    labels_paths: Path | Sequence[Path],
    out: Path,
    *,
    scenario_path: str | Path | None = None,
    reference: Path | None = None,
) -> int:
    """``drake-imit import c3d|bvh FILE... --labels LABELS [--labels ...] --out DIR``."""
    from drake_imit.encoding.recordings import load_demonstrations
    from drake_imit.encoding.recordings_write import write_demonstrations
    from drake_imit.io.scenario_files import load_scenario
    from drake_imit.util.output_folder import refuse_input_inside, staged_output

    started = time.perf_counter()
    files = [Path(f) for f in files]
    paths = [Path(labels_paths)] if isinstance(labels_paths, str | Path) else list(labels_paths)
    _check_files(kind, files)
    scenario = load_scenario(scenario_path)
    inputs = [*((f"{kind.upper()} file", f) for f in files)]
    inputs += [("--labels", path) for path in paths]
    inputs += [("--scenario", scenario.source), ("--reference", reference)]
    refuse_input_inside(out, inputs)  # before any work
    sessions = [load_labels(path) for path in paths]
    extra = load_demonstrations(reference) if reference is not None else ()
    trials, reports = import_sessions(kind, sessions, files, scenario, extra)
    demos = [demo for demo, _, _ in trials]
    with staged_output(out, kind="demonstration set", inputs=inputs) as staging:
        write_demonstrations(demos, staging, scenario=scenario)
        _check_readable(staging, trials, scenario)
    recognised = sum(label.gesture is None for _, label, _ in trials)
    note = f" ({recognised} gesture(s) recognised)" if recognised else ""
    elapsed = time.perf_counter() - started
    print(
        f"imported {len(demos)} trials from {len(files)} {kind.upper()} file(s) into {out}"
        f"{note} in {elapsed:.1f} s ({len(demos) / elapsed:.1f} trials/s)",
        file=sys.stdout,
    )
    for report in reports:
        print("\n".join(report.lines()), file=sys.stdout)
    return 0
