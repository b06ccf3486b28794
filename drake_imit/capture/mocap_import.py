"""Motion-capture files -> a demonstration set: ``drake-imit import c3d|bvh``.

For every file (a :class:`~drake_imit.capture.mocap_c3d.MarkerRecording`, from C3D
markers or from a BVH skeleton's virtual markers):

1. short marker gaps are filled (``mocap_markers.fill_gaps``);
2. the trunk's rotation and the shoulder centres are followed frame by frame
   and the arms' markers carried into the body frame (``mocap_trunk``); the
   subject's segments are measured there (medians over the file) and the
   demonstrator's model is scaled to them, its torso welded at the subject's
   shoulders (``mocap_ik``);
3. both arms' anatomical angles are solved frame by frame (``mocap_ik``),
   relative to the moving trunk;
4. the file is one trial, or is cut into trials (``mocap_trials.cut_trials``,
   or its C3D events) when its labels name trials ``stem:k``;
5. each trial is resampled to the scenario's rates: angles by a cubic spline
   at ``joint_rate_hz``, the hand paths (the fingertip markers, or the contact
   points of a knuckle-only set, ``hand_contact``, calibrated over the whole
   session) and the dot markers linearly at ``vision_rate_hz`` (a longer gap
   stays a missed detection);
6. trials without a gesture are recognised (``mocap_trials.recognise_gestures``).

The set is written by :func:`drake_imit.encoding.recordings_write.write_demonstrations`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from drake_imit.capture.hand_contact import HandContact, ReachEnd, calibrate_contact, end_window
from drake_imit.capture.mocap_c3d import MarkerRecording
from drake_imit.capture.mocap_ik import SegmentLengths, scaled_kinematics, solve_arm_angles
from drake_imit.capture.mocap_markers import (
    MARKER_MEANING,
    arm_marker,
    dot_marker,
    fill_gaps,
    resample_angles,
    resample_points,
    resolve_names,
    sample_times,
)
from drake_imit.capture.mocap_trials import (
    Labels,
    TrialLabel,
    cut_trials,
    event_trials,
    recognise_gestures,
)
from drake_imit.capture.mocap_trunk import body_frames
from drake_imit.encoding.demonstration import Demonstration
from drake_imit.io.scenario import ARMS, Scenario
from drake_imit.util.errors import InputError

__all__ = [
    "check_rates",
    "import_recordings",
    "prepare_recording",
    "read_recordings",
    "recording_demonstrations",
    "session_trials",
]

RECOGNITION_NOISE_FLOOR = np.radians(1.0)
"""The keypoints of recognition take the joints' noise as at least this, radians (the IK
fits markers to about this; a noise-free scenario would otherwise give 0)."""


def _median_distance(a: NDArray, b: NDArray) -> float:
    d = np.linalg.norm(a - b, axis=1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else float("nan")


def _side_point(
    markers: Mapping[str, NDArray], arm: str, pair: tuple[str, str], width: float
) -> tuple[NDArray, float, float]:
    """A joint's best point (n, 3), its offset across the forearm, metres, and the width used.

    Both markers of the pair: their mid-point (offset 0) and their measured
    distance; one of them: that marker, at +-width / 2.
    """
    first, second = (markers.get(arm_marker(arm, name)) for name in pair)
    if first is not None and second is not None:
        return 0.5 * (first + second), 0.0, _median_distance(first, second)
    if first is not None:
        return first, width / 2, width
    return second, width / 2, width


def _required(recording: MarkerRecording, names: Mapping[str, str | None]) -> None:
    """Each arm needs a shoulder, an elbow and a wrist marker, and its fingertip (or
    knuckle: the hand path is then the contact point, ``hand_contact``)."""
    markers = recording.markers
    for arm in ARMS:
        groups = [
            ("ACROMION", "SHOULDER"),
            ("ELBOW_LAT", "ELBOW_MED", "ELBOW"),
            ("WRIST_RAD", "WRIST_ULN", "WRIST"),
            ("FINGERTIP", "KNUCKLE"),
        ]
        for group in groups:
            if any(arm_marker(arm, m) in markers for m in group):
                continue
            wanted = [names.get(arm_marker(arm, m)) or arm_marker(arm, m) for m in group[:2]]
            meaning = " or ".join(MARKER_MEANING.get(m, m.lower()) for m in group[:2])
            have = ", ".join(recording.file_names[:12])
            more = ", ..." if len(recording.file_names) > 12 else ""
            raise InputError(
                f"{recording.source}: missing markers: {' / '.join(wanted)} ({arm} {meaning}) "
                f"not in the file (it has {have}{more}); map names in the labels file's [markers]"
            )


def segment_lengths(
    markers: Mapping[str, NDArray], shoulders: NDArray, labels: Labels, source: Path
) -> dict[str, SegmentLengths]:
    """Each arm's segment lengths, metres, medians over the file's frames."""
    subject = labels.subject
    lengths = {}
    for a, arm in enumerate(ARMS):
        elbow, e_off, e_width = (
            (markers[arm_marker(arm, "ELBOW")], 0.0, subject.elbow_width_m)
            if arm_marker(arm, "ELBOW") in markers
            else _side_point(markers, arm, ("ELBOW_LAT", "ELBOW_MED"), subject.elbow_width_m)
        )
        wrist, w_off, w_width = (
            (markers[arm_marker(arm, "WRIST")], 0.0, subject.wrist_width_m)
            if arm_marker(arm, "WRIST") in markers
            else _side_point(markers, arm, ("WRIST_RAD", "WRIST_ULN"), subject.wrist_width_m)
        )
        tip = markers.get(arm_marker(arm, "FINGERTIP"))
        upper = _median_distance(elbow, np.broadcast_to(shoulders[a], elbow.shape))
        fore = _median_distance(elbow, wrist)
        # without a fingertip marker the model's hand is the subject's (no marker sits on it)
        hand = subject.hand_length_m if tip is None else _median_distance(wrist, tip)
        lengths[arm] = SegmentLengths(
            upper_arm_m=float(np.sqrt(max(upper**2 - e_off**2, 1e-6))),
            forearm_m=float(np.sqrt(max(fore**2 - (e_off - w_off) ** 2, 1e-6))),
            hand_m=float(np.sqrt(max(hand**2 - w_off**2, 1e-6))),
            elbow_width_m=e_width,
            wrist_width_m=w_width,
        )
        for name, value in vars(lengths[arm]).items():
            if not np.isfinite(value):
                raise InputError(
                    f"{source}: {arm} arm: {name} cannot be measured (its markers are never "
                    "seen together)"
                )
            low, high = HUMAN_SEGMENT_M.get(name, (0.0, np.inf))
            if not low <= value <= high:
                raise InputError(
                    f"{source}: {arm} arm: {name} = {value:.4g} m measured from the markers: "
                    f"expected {low:g} to {high:g} m for a human arm (are the file's units, "
                    "POINT:UNITS or [lab] bvh_unit_m, right? are marker labels swapped?)"
                )
    return lengths


HUMAN_SEGMENT_M = {"upper_arm_m": (0.12, 0.6), "forearm_m": (0.1, 0.5), "hand_m": (0.03, 0.35)}
"""The segment lengths of a human arm (m), from a child's to the tallest adult's: a length
outside shows units or labels that are wrong (a file in metres read as millimetres gives
0.3 mm)."""


def _trial_slices(
    recording: MarkerRecording, labels: Labels, cut: Callable
) -> list[tuple[TrialLabel, int, int]]:
    """(label, first frame, last frame) of each labelled trial of one file."""
    stem = recording.source.stem
    mine = [label for label in labels.trials if label.stem == stem]
    whole = [label for label in mine if label.index is None]
    parts = [label for label in mine if label.index is not None]
    n = len(recording.time_s)
    out = [(label, 0, n - 1) for label in whole]
    if not parts:
        return out
    rule = labels.cut
    if rule.events:
        found = event_trials(recording.events, recording.time_s, rule)
        how = f"by its C3D events {rule.start_event!r} to {rule.end_event!r}"
    else:
        hands = [recording.markers[hand_marker(recording.markers, arm)] for arm in ARMS]
        found = cut(recording.time_s, np.stack(hands, axis=1))
        how = "by the rest / motion / hold rule"
    for label in parts:
        if label.index > len(found):
            raise InputError(
                f"{labels.source}: {label.where}.trial = {label.trial!r}: no such trial: "
                f"{recording.source.name} cuts into {len(found)} trial(s) {how} "
                f"({stem}:1 ... {stem}:{len(found)})"
            )
        first, last = found[label.index - 1]
        out.append((label, first, last))
    return out


def hand_marker(markers: Mapping[str, NDArray], arm: str) -> str:
    """The marker an arm's hand path comes from: its fingertip, else its knuckle."""
    tip = arm_marker(arm, "FINGERTIP")
    return tip if tip in markers else arm_marker(arm, "KNUCKLE")


@dataclass(frozen=True, eq=False)
class PreparedRecording:
    """One file's gap-filled markers, both arms' angles and its trials (steps 1-4).

    Attributes
    ----------
    recording : MarkerRecording
    markers : mapping canonical marker -> array, shape (n, 3)
        Gap-filled positions in W, metres.
    angles : array, shape (n, 2, 4)
        Anatomical angles of both arms, radians (relative to the moving trunk).
    misfits : mapping marker -> array, shape (n,)
        Each marker's distance from its place on the fitted arm, metres.
    slices : list of (TrialLabel, first frame, last frame)
    """

    recording: MarkerRecording
    markers: Mapping[str, NDArray]
    angles: NDArray
    misfits: Mapping[str, NDArray]
    slices: list[tuple[TrialLabel, int, int]]


def prepare_recording(
    recording: MarkerRecording, labels: Labels, scenario: Scenario
) -> PreparedRecording:
    """Steps 1-4 of the module docstring for one file."""
    t = recording.time_s
    markers = {name: fill_gaps(t, p) for name, p in recording.markers.items()}
    angles, misfits = _recording_angles(recording, markers, labels, scenario)

    def cut(time_s: NDArray, tips: NDArray) -> list[tuple[int, int]]:
        return cut_trials(time_s, tips, labels.cut)

    slices = _trial_slices(recording, labels, cut)
    for label, first, last in slices:
        _check_misfit(recording, label, misfits, slice(first, last + 1))
    return PreparedRecording(recording, markers, angles, misfits, slices)


def hand_contacts(
    prepared: Sequence[PreparedRecording], labels: Labels, dot_names: Sequence[str]
) -> dict[str, HandContact]:
    """Per arm without a fingertip marker, its contact point (``hand_contact``), calibrated
    on the ends of that arm's reaches with dots in all the files of ``labels``."""
    contacts = {}
    for arm in ARMS:
        if all(arm_marker(arm, "FINGERTIP") in p.markers for p in prepared):
            continue
        ends = [
            ReachEnd(
                p.markers,
                end_window(p.recording.time_s, first, last),
                static_dots(p, labels, label, first, last, dot_names),
                p.recording.time_s,
            )
            for p in prepared
            for label, first, last in p.slices
            if label.dots and label.arm == arm
        ]
        contacts[arm] = calibrate_contact(arm, ends, labels.subject.hand_length_m)
    return contacts


def hand_paths(
    prepared: PreparedRecording, contacts: Mapping[str, HandContact]
) -> NDArray[np.float64]:
    """Both hands' paths (n, 2, 3) in W, metres: the fingertip, or the contact point."""
    paths = []
    for arm in ARMS:
        tip = arm_marker(arm, "FINGERTIP")
        has_tip = tip in prepared.markers
        paths.append(
            prepared.markers[tip]
            if has_tip
            else contacts[arm].path(prepared.markers, prepared.recording.time_s)
        )
    return np.stack(paths, axis=1)


def recording_demonstrations(
    prepared: PreparedRecording,
    labels: Labels,
    scenario: Scenario,
    contacts: Mapping[str, HandContact],
) -> list[tuple[TrialLabel, Demonstration]]:
    """The labelled trials of one file as demonstrations (step 5 of the module docstring)."""
    recording, markers, angles = prepared.recording, prepared.markers, prepared.angles
    t = recording.time_s
    sensors = scenario.sensors
    dot_names = tuple(dot.name for dot in scenario.dots)
    paths = hand_paths(prepared, contacts)
    out = []
    for label, first, last in prepared.slices:
        local = t[first : last + 1] - t[first]
        duration = float(local[-1])
        joint_t = sample_times(duration, sensors.joint_rate_hz)
        vision_t = sample_times(duration, sensors.vision_rate_hz)
        q = resample_angles(local, angles[first : last + 1].reshape(-1, 8), joint_t)
        hands = resample_points(local, paths[first : last + 1], vision_t)
        if label.dots:
            dot_positions = _trial_dots(
                recording, markers, labels, label, first, last, local, vision_t, dot_names
            )
        else:
            _refuse_seen_dots(recording, label, first, last, dot_names)
            dot_positions = np.empty((len(vision_t), 0, 3))
        demo = Demonstration(
            arm=label.arm,
            gesture=label.gesture,
            dots_present=label.dots,
            joint_time_s=joint_t,
            joint_angles=q.reshape(-1, 2, 4),
            vision_time_s=vision_t,
            hand_positions=hands,
            dot_positions=dot_positions,
            dot_names=dot_names if label.dots else (),
        )
        out.append((label, demo))
    return out


def static_dots(
    prepared: PreparedRecording,
    labels: Labels,
    label: TrialLabel,
    first: int,
    last: int,
    dot_names: Sequence[str],
) -> NDArray[np.float64]:
    """The dots (k, 3) in W, metres, during one trial: their markers' medians, else the
    labels file's ``[dots]``."""
    t = prepared.recording.time_s
    local = t[first : last + 1] - t[first]
    trial = (label, first, last, local, local, tuple(dot_names))
    seen = _trial_dots(prepared.recording, prepared.markers, labels, *trial)
    dots = []
    for k, name in enumerate(dot_names):
        ok = np.all(np.isfinite(seen[:, k]), axis=1)
        if ok.any():
            dots.append(np.median(seen[ok, k], axis=0))
        elif name in labels.dots:
            dots.append(np.asarray(labels.dots[name], dtype=float))
        else:
            raise InputError(
                f"{prepared.recording.source}: {label.where} ({label.trial}) has dots = true, "
                f"but its {dot_marker(name)} marker is never seen during the trial"
            )
    return np.array(dots)


def _recording_angles(
    recording: MarkerRecording,
    markers: dict[str, NDArray],
    labels: Labels,
    scenario: Scenario,
) -> tuple[NDArray, dict[str, NDArray]]:
    """Anatomical angles of both arms at every frame, (n, 2, 4) rad (steps 2-3), and each
    marker's misfit to the fitted arm, (n,) m (NaN where unseen).

    The demonstrator model is scaled to the segment lengths measured from the
    (gap-filled) ``markers``, and each arm is solved by IK from rest.
    """
    t = recording.time_s
    names = resolve_names(labels.marker_preset, labels.marker_names, labels.source)
    _required(recording, names)
    body = body_frames(t, markers, labels.subject.acromion_drop_m)
    in_body = {
        name: body.to_body(arm, p)
        for arm in ARMS
        for name, p in markers.items()
        if name.startswith(f"{arm[0].upper()}_")
    }
    shoulders = body.reference
    lengths = segment_lengths(in_body, shoulders, labels, recording.source)
    kin = scaled_kinematics(scenario.demonstrator.model, lengths, shoulders)
    rest = np.asarray(scenario.demonstrator.rest_posture, dtype=float)
    angles = np.empty((len(t), 2, 4))
    misfits = {}
    for a, arm in enumerate(ARMS):
        own = {
            name.split("_", 1)[1]: p
            for name, p in in_body.items()
            if name.startswith(f"{arm[0].upper()}_")
        }
        angles[:, a], _, misfit = solve_arm_angles(
            kin, arm, own, lengths[arm], start=rest, rate_hz=recording.rate_hz
        )
        misfits.update({f"{arm[0].upper()}_{name}": m for name, m in misfit.items()})
    return angles, misfits


MAX_MARKER_MISFIT_M = 0.04
"""The largest median distance (m) over a trial between a marker and its place on the
fitted arm model: 2 mm marker noise gives about 2 mm; a marker labelled on the wrong
landmark (lateral epicondyle and radial styloid swapped) about 150 mm."""


def _check_misfit(
    recording: MarkerRecording, label: TrialLabel, misfits: Mapping[str, NDArray], span: slice
) -> None:
    """Refuse a trial whose markers the arm model cannot fit (one line naming the marker)."""
    for name, misfit in misfits.items():
        seen = misfit[span][np.isfinite(misfit[span])]
        if seen.size and float(np.median(seen)) > MAX_MARKER_MISFIT_M:
            raise InputError(
                f"{recording.source}: {label.where} ({label.trial}): marker {name} is "
                f"{1000 * float(np.median(seen)):.0f} mm from its place on the fitted arm "
                f"(median over the trial; at most {1000 * MAX_MARKER_MISFIT_M:.0f} mm): is it "
                "labelled on the wrong landmark, or are two labels swapped?"
            )


def _refuse_seen_dots(
    recording: MarkerRecording, label: TrialLabel, first: int, last: int, names: Sequence[str]
) -> None:
    """A trial labelled ``dots = false`` in which a dot marker is seen (in over half its
    frames) contradicts its label: refused, rather than the dots dropped unsaid."""
    for name in names:
        marker = recording.markers.get(dot_marker(name))
        if marker is None:
            continue
        seen = np.isfinite(marker[first : last + 1]).all(axis=1)
        if seen.mean() > 0.5:
            raise InputError(
                f"{recording.source}: {label.where} ({label.trial}) has dots = false, but the "
                f"{dot_marker(name)} marker is seen in {100 * seen.mean():.0f} % of its frames; "
                "label it dots = true, or leave the dot markers out of the file"
            )


def _trial_dots(
    recording: MarkerRecording,
    markers: dict[str, NDArray],
    labels: Labels,
    label: TrialLabel,
    first: int,
    last: int,
    local: NDArray,
    vision_t: NDArray,
    dot_names: tuple[str, ...],
) -> NDArray:
    """The dots at the camera's times of one trial (n, n_dots, 3), m: from their markers,
    else from the labels file's ``[dots]``.

    Raises
    ------
    InputError
        A dot with neither a marker nor a position in the labels file.
    """
    dots = []
    for name in dot_names:
        if dot_marker(name) in markers:
            dots.append(
                resample_points(local, markers[dot_marker(name)][first : last + 1, None], vision_t)[
                    :, 0
                ]
            )
        elif name in labels.dots:
            dots.append(np.broadcast_to(labels.dots[name], (len(vision_t), 3)))
        else:
            raise InputError(
                f"{recording.source}: {label.where} ({label.trial}) has dots = true, but "
                f"the file has no {dot_marker(name)} marker and {labels.source} "
                f"gives no [dots] {name} position"
            )
    return np.stack(dots, axis=1)


def check_rates(recordings: Sequence[MarkerRecording]) -> None:
    """All recordings of one import share one frame rate (else one line naming the file)."""
    first = recordings[0]
    for recording in recordings[1:]:
        if abs(recording.rate_hz - first.rate_hz) > 1e-6 * first.rate_hz:
            raise InputError(
                f"{recording.source}: inconsistent frame rates: {recording.rate_hz:g} Hz, "
                f"but {first.source.name} has {first.rate_hz:g} Hz (one session, one rate: "
                "import files of other rates separately)"
            )


def session_trials(
    recordings: Sequence[MarkerRecording], labels: Labels, scenario: Scenario
) -> tuple[tuple[Demonstration, ...], dict[str, HandContact]]:
    """Every labelled trial of one session's recordings as a demonstration, in labels order
    (gestures not yet recognised), and the contact points of its hands without a
    fingertip marker."""
    check_rates(recordings)
    prepared = [prepare_recording(recording, labels, scenario) for recording in recordings]
    contacts = hand_contacts(prepared, labels, [dot.name for dot in scenario.dots])
    done: dict[str, Demonstration] = {}
    for one in prepared:
        for label, demo in recording_demonstrations(one, labels, scenario, contacts):
            done[label.trial] = demo
    return tuple(done[label.trial] for label in labels.trials), contacts


def recognise(
    demos: Sequence[Demonstration],
    labels: Labels,
    scenario: Scenario,
    reference: Sequence[Demonstration],
) -> tuple[Demonstration, ...]:
    """``demos`` of one session with every missing gesture recognised (step 6)."""
    return recognise_gestures(
        demos,
        labels.trials,
        reference=reference,
        joint_noise=max(scenario.sensors.joint_noise, RECOGNITION_NOISE_FLOOR),
        source=labels.source,
    )


def import_recordings(
    recordings: Sequence[MarkerRecording],
    labels: Labels,
    scenario: Scenario,
    *,
    reference: Sequence[Demonstration] = (),
) -> tuple[Demonstration, ...]:
    """Every labelled trial of the recordings as a demonstration, in labels order."""
    demos, _ = session_trials(recordings, labels, scenario)
    return recognise(demos, labels, scenario, reference)


def read_recordings(
    kind: str, files: Sequence[Path], labels: Labels, dot_names: Sequence[str]
) -> list[MarkerRecording]:
    """Read C3D or BVH files into marker recordings in W (``dot_names``: the scenario's dots)."""
    if kind == "c3d":
        from drake_imit.capture.mocap_c3d import read_c3d

        names = resolve_names(labels.marker_preset, labels.marker_names, labels.source)
        names |= {
            dot_marker(n): labels.marker_names.get(dot_marker(n), dot_marker(n)) for n in dot_names
        }
        lab = labels.lab_frame(default_up="z")
        return [read_c3d(f, names, lab) for f in files]
    if kind == "bvh":
        from drake_imit.capture.mocap_bvh import DEFAULT_BVH_UNIT_M, read_bvh

        unit = labels.lab.get("bvh_unit_m", DEFAULT_BVH_UNIT_M)
        lab = labels.lab_frame(default_up="y", unit_m=unit)
        return [read_bvh(f, labels, lab) for f in files]
    raise InputError.at(None, "kind", kind, "'c3d' or 'bvh'")
