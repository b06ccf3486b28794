"""Motion-capture trials: the labels file, the cutting rule, and gesture recognition.

The labels file (TOML) says what each trial is, and how to read the files::

    [[trial]]
    trial = "s01_reach03"       # a file's stem (one trial per file), or "stem:k" for the
    arm = "right"               #   k-th trial (from 1) cut from that file by the [cut] rule
    gesture = "contralateral"   # optional: recognised by the HMMs when omitted
    dots = true                 # were the dots on the table

    [markers]                   # optional: the name map (drake_imit.capture.mocap_markers)
    preset = "plug-in-gait"     # "drake-imit" (default) or "plug-in-gait"
    L_FINGERTIP = "LIDX"        # single names: canonical = name in the file
    [lab]                       # optional: the capture frame -> W
    up = "z"                    # the lab's vertical axis: "z" (C3D default) or "y" (BVH default)
    yaw_deg = 0.0               # rotation about the vertical from lab axes to W
    origin_m = [0.0, 0.0, 0.0]  # the lab origin in W, metres
    bvh_unit_m = 0.01           # BVH length unit (C3D files state theirs)
    [subject]                   # optional
    acromion_drop_m = 0.04      # shoulder joint centre below the acromion marker
    elbow_width_m = 0.07        # used when one marker of a pair is missing
    wrist_width_m = 0.055
    hand_length_m = 0.19        # wrist centre to fingertip (a knuckle-only arm, no dots)
    [dots]                      # optional: dot positions in W (else DOT_<name> markers)
    red = [0.0, 0.07, 0.0]
    [cut]                       # optional: the cutting rule's thresholds
    rest_speed_m_s = 0.05
    move_speed_m_s = 0.15
    hold_s = 0.4
    events = false              # true: cut a C3D file by its events instead
    start_event = "Start"
    end_event = "End"
    [bvh]                       # optional: BVH joint names (drake_imit.capture.mocap_bvh)
    preset = "cmu"              # "cmu" or "mixamo"; default: the one whose joints the file has
    [bvh.joints]
    left_upper_arm = "LeftArm"

**The cutting rule** (:func:`cut_trials`), on the faster of the two fingertips
(speed from positions smoothed over 0.1 s): a trial is *rest, then motion,
then hold*. A motion is a run of speeds above ``rest_speed_m_s`` that rises
above ``move_speed_m_s``; it starts where the speed was last below a fifth of
``rest_speed_m_s`` before it (where the hand rested), and ends where the speed
first falls below that fifth after it (the hand has arrived); it is a reach when
the hand then holds (no next motion) for ``hold_s``, or until the file ends at
least 0.1 s later. The trial runs from the motion's start to the end of the hold. A motion that
brings the hand back nearer where the last reach started than where it ended
is the return, not a trial. With ``[cut] events`` the C3D events cut instead
(:func:`event_trials`).

**Recognition** (:func:`recognise_gestures`): a trial without a gesture is given
the gesture whose left-right HMMs (``encoding.encode_variable`` on the moving
arm's four joint angles) score it highest; the models are fitted on the
labelled trials of the same arm and dots condition (this import's, and a
reference set's if given), at least 2 per gesture and both gestures. Without
such models the import stops and says which trial's gesture is missing.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drake_imit.capture.hand_contact import DEFAULT_HAND_LENGTH_M
from drake_imit.capture.mocap_markers import ACROMION_DROP_M, DEFAULT_WIDTHS_M, LabFrame
from drake_imit.encoding.demonstration import Demonstration
from drake_imit.io.scenario import ARMS, GESTURES
from drake_imit.util.errors import InputError
from drake_imit.util.toml_input import read_entries, refuse_unknown_keys

__all__ = [
    "CutRule",
    "Labels",
    "Subject",
    "TrialLabel",
    "cut_trials",
    "event_trials",
    "load_labels",
    "recognise_gestures",
]

SPEED_SMOOTHING_S = 0.1
"""Fingertip positions are averaged over this window before the speed is taken, seconds."""
ONSET_FRACTION = 0.2
"""A motion starts where the speed was last below this fraction of ``rest_speed_m_s``."""
MIN_HOLD_AT_END_S = 0.1
"""A file may end during the hold, at least this long after the motion, seconds."""


@dataclass(frozen=True)
class TrialLabel:
    """What one trial is: ``trial`` = file stem, or ``stem:k`` (the k-th cut trial)."""

    trial: str
    arm: str
    gesture: str | None
    dots: bool
    where: str

    @property
    def stem(self) -> str:
        return self.trial.rsplit(":", 1)[0] if self.index is not None else self.trial

    @property
    def index(self) -> int | None:
        head, _, tail = self.trial.rpartition(":")
        return int(tail) if head and tail.isdigit() else None


@dataclass(frozen=True)
class CutRule:
    """Thresholds of the rest / motion / hold rule (m/s, s), or the C3D events that cut.

    With ``events`` true, a C3D file is cut by its events instead: trial k runs from
    its k-th ``start_event`` to the first ``end_event`` after it (with the two the
    same label, to the next such event, the last one to the file's end).
    """

    rest_speed_m_s: float = 0.05
    move_speed_m_s: float = 0.15
    hold_s: float = 0.4
    events: bool = False
    start_event: str = "Start"
    end_event: str = "End"


@dataclass(frozen=True)
class Subject:
    """Subject measures the markers cannot give (metres)."""

    acromion_drop_m: float = ACROMION_DROP_M
    elbow_width_m: float = DEFAULT_WIDTHS_M["elbow"]
    wrist_width_m: float = DEFAULT_WIDTHS_M["wrist"]
    hand_length_m: float = DEFAULT_HAND_LENGTH_M


@dataclass(frozen=True)
class Labels:
    """A parsed labels file (see the module docstring)."""

    source: Path
    trials: tuple[TrialLabel, ...]
    marker_preset: str = "drake-imit"
    marker_names: Mapping[str, str | None] = field(default_factory=dict)
    lab: Mapping[str, Any] = field(default_factory=dict)
    subject: Subject = Subject()
    dots: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    cut: CutRule = CutRule()
    bvh_preset: str | None = None
    bvh_joints: Mapping[str, str] = field(default_factory=dict)

    def lab_frame(self, *, default_up: str, unit_m: float = 1.0) -> LabFrame:
        """The lab frame, with the file kind's default vertical axis."""
        return LabFrame(
            up=self.lab.get("up", default_up),
            yaw=math.radians(self.lab.get("yaw_deg", 0.0)),
            origin_m=tuple(self.lab.get("origin_m", (0.0, 0.0, 0.0))),
            unit_m=unit_m,
        )


_TOP = {"trial", "markers", "lab", "subject", "dots", "cut", "bvh"}
_TRIAL = {"trial", "arm", "gesture", "dots"}
_LAB = {"up", "yaw_deg", "origin_m", "bvh_unit_m"}
_SUBJECT = {"acromion_drop_m", "elbow_width_m", "wrist_width_m", "hand_length_m"}
_CUT = {"rest_speed_m_s", "move_speed_m_s", "hold_s", "events", "start_event", "end_event"}


def _table(data: Mapping[str, Any], key: str, known: set[str] | None, source: Path) -> dict:
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise InputError.at(source, key, value, "a table")
    if known is not None:
        refuse_unknown_keys(value, known, source, f"{key}.")
    return value


_HIGHEST = {
    "lab.bvh_unit_m": 1.0,
    "subject.": 1.0,
    "cut.rest_speed_m_s": 10.0,
    "cut.move_speed_m_s": 10.0,
    "cut.hold_s": 60.0,
}
"""The largest value a positive field of the labels file takes (by name, or prefix ending
in "."): lengths of a human arm in m, hand speeds in m/s, a hold no longer than the
longest demonstration, 60 s."""


def _positive(value: Any, source: Path, where: str) -> float:
    high = _HIGHEST.get(where, _HIGHEST.get(where.split(".")[0] + ".", math.inf))
    if isinstance(value, bool) or not isinstance(value, int | float) or not 0 < value <= high:
        raise InputError.at(source, where, value, f"a positive number up to {high:g}")
    return float(value)


def _point(value: Any, source: Path, where: str) -> tuple[float, float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 3
        or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)
        or not all(math.isfinite(v) for v in value)
    ):
        raise InputError.at(source, where, value, "3 finite numbers in m")
    return (float(value[0]), float(value[1]), float(value[2]))


def _trial(entry: Any, index: int, source: Path) -> TrialLabel:
    where = f"trial[{index}]"
    if not isinstance(entry, dict):
        raise InputError.at(source, where, entry, "a table")
    refuse_unknown_keys(entry, _TRIAL, source, f"{where}.")
    trial = entry.get("trial")
    if not isinstance(trial, str) or not trial.strip():
        raise InputError.at(source, f"{where}.trial", trial, "a file stem or 'stem:k'")
    head, sep, tail = trial.rpartition(":")
    if sep and head and tail.isdigit() and int(tail) < 1:
        raise InputError.at(source, f"{where}.trial", trial, "k >= 1 in 'stem:k'")
    arm = entry.get("arm")
    if arm not in ARMS:
        raise InputError.at(source, f"{where}.arm", arm, "'left' or 'right'")
    gesture = entry.get("gesture")
    if gesture is not None and gesture not in GESTURES:
        raise InputError.at(source, f"{where}.gesture", gesture, "'ipsilateral' or 'contralateral'")
    dots = entry.get("dots")
    if not isinstance(dots, bool):
        raise InputError.at(source, f"{where}.dots", dots, "true or false")
    return TrialLabel(trial=trial, arm=arm, gesture=gesture, dots=dots, where=where)


def _unique_trials(trials: tuple[TrialLabel, ...], source: Path) -> tuple[TrialLabel, ...]:
    """``trials``, refused when two label the same trial."""
    seen: dict[str, str] = {}
    for label in trials:
        if label.trial in seen:
            raise InputError.at(
                source,
                f"{label.where}.trial",
                label.trial,
                f"a trial not already in {seen[label.trial]}",
            )
        seen[label.trial] = label.where
    return trials


def _lab(data: dict, source: Path) -> dict:
    """The ``[lab]`` table, checked: ``up`` axis, ``yaw_deg``, ``origin_m``, ``bvh_unit_m``."""
    lab = _table(data, "lab", _LAB, source)
    if lab.get("up", "z") not in ("x", "y", "z"):
        raise InputError.at(source, "lab.up", lab["up"], "'x', 'y' or 'z'")
    if "yaw_deg" in lab and (
        isinstance(lab["yaw_deg"], bool)
        or not isinstance(lab["yaw_deg"], int | float)
        or not math.isfinite(lab["yaw_deg"])
    ):
        raise InputError.at(source, "lab.yaw_deg", lab["yaw_deg"], "a finite angle in degrees")
    if "origin_m" in lab:
        lab["origin_m"] = _point(lab["origin_m"], source, "lab.origin_m")
    if "bvh_unit_m" in lab:
        lab["bvh_unit_m"] = _positive(lab["bvh_unit_m"], source, "lab.bvh_unit_m")
    return lab


def _cut_rule(cut: dict, source: Path) -> CutRule:
    """The ``[cut]`` table, checked: positive thresholds, ``events`` a boolean, event labels."""
    values: dict[str, Any] = {}
    for key, value in cut.items():
        if key == "events":
            if not isinstance(value, bool):
                raise InputError.at(source, "cut.events", value, "true or false")
            values[key] = value
        elif key in ("start_event", "end_event"):
            if not isinstance(value, str) or not value.strip():
                raise InputError.at(source, f"cut.{key}", value, "a C3D event label")
            values[key] = value.strip()
        else:
            values[key] = _positive(value, source, f"cut.{key}")
    return CutRule(**values)


def event_trials(
    events: Sequence[tuple[str, float]], time_s: NDArray, rule: CutRule
) -> list[tuple[int, int]]:
    """The trials (first, last frame, inclusive) that a file's C3D events cut (CutRule).

    Parameters
    ----------
    events : sequence of (label, time s from the file's first frame)
    time_s : array, shape (n,)
        Frame times, seconds.
    """
    t = np.asarray(time_s, dtype=float)

    def frame(at: float) -> int:
        return int(np.clip(np.searchsorted(t, at - 1e-9), 0, len(t) - 1))

    starts = sorted(at for label, at in events if label == rule.start_event)
    ends = sorted(at for label, at in events if label == rule.end_event)
    trials = []
    for k, start in enumerate(starts):
        if rule.end_event == rule.start_event:
            stop = starts[k + 1] if k + 1 < len(starts) else t[-1]
        else:
            later = [at for at in ends if at > start]
            if not later:
                break
            stop = later[0]
        trials.append((frame(start), frame(stop)))
    return trials


def load_labels(path: str | Path) -> Labels:
    """Read and check a labels file (format: the module docstring).

    Raises
    ------
    InputError
        One line naming the file, the field and the value.
    """
    source = Path(path)
    data, entries = read_entries(source, kind="labels file", entries="trial", known=_TOP)
    trials = _unique_trials(
        tuple(_trial(entry, i, source) for i, entry in enumerate(entries)), source
    )
    markers = _table(data, "markers", None, source)
    preset = markers.pop("preset", "drake-imit")
    for key, value in markers.items():
        if not isinstance(value, str) or not value:
            raise InputError.at(source, f"markers.{key}", value, "a marker name in the file")
    lab = _lab(data, source)
    subject = _table(data, "subject", _SUBJECT, source)
    cut = _table(data, "cut", _CUT, source)
    dots = {
        name: _point(value, source, f"dots.{name}")
        for name, value in _table(data, "dots", None, source).items()
    }
    bvh = _table(data, "bvh", {"preset", "joints"}, source)
    joints = bvh.get("joints", {})
    if not isinstance(joints, dict) or not all(isinstance(v, str) for v in joints.values()):
        raise InputError.at(source, "bvh.joints", joints, "a table of role = joint name")
    return Labels(
        source=source,
        trials=trials,
        marker_preset=str(preset),
        marker_names=markers,
        lab=lab,
        subject=Subject(**{k: _positive(v, source, f"subject.{k}") for k, v in subject.items()}),
        dots=dots,
        cut=_cut_rule(cut, source),
        bvh_preset=bvh.get("preset"),
        bvh_joints=joints,
    )


# -- cutting -------------------------------------------------------------------


def fingertip_speed(time_s: NDArray, fingertips: NDArray) -> NDArray[np.float64]:
    """Speed (n,) of the faster fingertip, m/s, from positions (n, k, 3) smoothed over
    :data:`SPEED_SMOOTHING_S` (missing samples interpolated)."""
    t = np.asarray(time_s, dtype=float)
    rate = 1.0 / float(np.median(np.diff(t)))
    width = max(1, round(SPEED_SMOOTHING_S * rate))
    kernel = np.ones(width) / width
    speeds = []
    for k in range(fingertips.shape[1]):
        p = np.array(fingertips[:, k], dtype=float)
        ok = np.all(np.isfinite(p), axis=1)
        if ok.sum() < 2:
            continue
        p = np.column_stack([np.interp(t, t[ok], p[ok, j]) for j in range(3)])
        padded = np.pad(p, ((width // 2, width - 1 - width // 2), (0, 0)), mode="edge")
        smooth = np.column_stack([np.convolve(padded[:, j], kernel, "valid") for j in range(3)])
        speeds.append(np.linalg.norm(np.gradient(smooth, t, axis=0), axis=1))
    if not speeds:
        return np.zeros(len(t))
    return np.max(speeds, axis=0)


def _mean_hand(fingertips: NDArray) -> NDArray[np.float64]:
    """The mean (n, 3) of the hands seen in each frame of (n, k, 3), NaN where none is
    (a frame in which every hand marker is in a gap is no hand, not a warning)."""
    p = np.asarray(fingertips, dtype=float)
    seen = np.all(np.isfinite(p), axis=2)
    count = seen.sum(axis=1)
    total = np.where(seen[..., None], p, 0.0).sum(axis=1)
    out = total / np.maximum(count, 1)[:, None]
    out[count == 0] = np.nan
    return out


def cut_trials(time_s: NDArray, fingertips: NDArray, rule: CutRule) -> list[tuple[int, int]]:
    """The trials of a recording by the rest / motion / hold rule (module docstring).

    Parameters
    ----------
    time_s : array, shape (n,)
        Frame times, seconds.
    fingertips : array, shape (n, k, 3)
        Fingertip positions (both hands), metres, NaN where missing.
    rule : CutRule

    Returns
    -------
    list of (first, last) frame indices, inclusive, in time order.
    """
    t = np.asarray(time_s, dtype=float)
    speed = fingertip_speed(t, fingertips)
    moving = speed > rule.rest_speed_m_s
    edges = np.diff(np.concatenate([[0], moving.astype(np.int8), [0]]))
    motions = [
        (int(a), int(b) - 1)
        for a, b in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True)
        if speed[a:b].max() > rule.move_speed_m_s
    ]
    hand = _mean_hand(fingertips)
    trials: list[tuple[int, int]] = []
    last: tuple[int, int] | None = None
    for number, (start, stop) in enumerate(motions):
        end = stop
        if last is not None:
            reach_start, reach_end = hand[last[0]], hand[last[1]]
            last = None
            if np.linalg.norm(hand[stop] - reach_start) < np.linalg.norm(hand[stop] - reach_end):
                continue  # the return to rest
        next_start = motions[number + 1][0] if number + 1 < len(motions) else len(t)
        still = np.flatnonzero(speed[stop:next_start] < ONSET_FRACTION * rule.rest_speed_m_s)
        arrived = stop + int(still[0]) if still.size else stop  # where the hand came to rest
        hold_end = arrived + round(rule.hold_s / (t[1] - t[0]))
        if hold_end < next_start and hold_end < len(t):
            end = hold_end
        elif next_start == len(t) and t[-1] - t[arrived] >= MIN_HOLD_AT_END_S:
            end = len(t) - 1
        else:
            continue  # no hold: not a reach
        floor = motions[number - 1][1] if number else 0
        quiet = np.flatnonzero(speed[floor : start + 1] < ONSET_FRACTION * rule.rest_speed_m_s)
        start = floor + int(quiet[-1]) if quiet.size else start  # back to where the hand rested
        trials.append((start, end))
        last = (start, stop)
    return trials


# -- recognition ---------------------------------------------------------------


def _joint_sequences(demo: Demonstration, noise: float) -> dict[str, NDArray]:
    from drake_imit.encoding.keypoints import find_keypoints

    a = demo.arm_index
    return {
        f"joint_{i}": find_keypoints(
            demo.joint_time_s, demo.joint_angles[:, a, i : i + 1], noise_std=noise
        ).as_sequence()
        for i in range(4)
    }


def recognise_gestures(
    demos: Sequence[Demonstration],
    labels: Sequence[TrialLabel],
    *,
    reference: Sequence[Demonstration] = (),
    joint_noise: float,
    source: Path,
) -> tuple[Demonstration, ...]:
    """Give every demonstration without a gesture the one its HMMs recognise.

    Parameters
    ----------
    demos : sequence of Demonstration
        This import's trials, some with ``gesture`` None.
    labels : sequence of TrialLabel
        The label of each demonstration (for the error message).
    reference : sequence of Demonstration
        More labelled demonstrations to fit the models on.
    joint_noise : float
        The joint sensors' noise, radians (the keypoints' threshold).
    source : Path
        The labels file (named in errors).

    Raises
    ------
    InputError
        A trial without a gesture and no models for its arm and dots condition.
    """
    known = [d for d in (*demos, *reference) if d.gesture is not None]
    out = []
    models_of: dict[tuple[str, bool], dict] = {}
    for demo, label in zip(demos, labels, strict=True):
        if demo.gesture is not None:
            out.append(demo)
            continue
        key = (demo.arm, demo.dots_present)
        if key not in models_of:
            groups = {
                g: [d for d in known if (d.arm, d.dots_present, d.gesture) == (*key, g)]
                for g in GESTURES
            }
            if all(len(group) >= 2 for group in groups.values()):
                from drake_imit.encoding.hmm import encode_variable

                a = ARMS.index(demo.arm)
                models_of[key] = {
                    g: {
                        f"joint_{i}": encode_variable(
                            [(d.joint_time_s, d.joint_angles[:, a, i : i + 1]) for d in group],
                            kind="joint",
                            noise_std=joint_noise,
                            random_state=0,
                        ).model
                        for i in range(4)
                    }
                    for g, group in groups.items()
                }
            else:
                models_of[key] = {}
        if not models_of[key]:
            dots = "with dots" if demo.dots_present else "without dots"
            raise InputError(
                f"{source}: {label.where}.gesture is missing for trial {label.trial!r}, and "
                f"there are no models to recognise it (need 2 labelled trials of each gesture, "
                f"{demo.arm} arm {dots}, here or in --reference)"
            )
        from drake_imit.encoding.hmm import recognise

        gesture = recognise(models_of[key], _joint_sequences(demo, joint_noise))
        out.append(replace(demo, gesture=gesture))
    return tuple(out)
