"""What ``drake-imit import`` tells a lab about its session, beyond the trials written.

:func:`session_report` gathers, per session (labels file):

- **where each reach with dots ends**: the distance from the moving hand's
  path, averaged over the trial's last ``hand_contact.CONTACT_WINDOW_S``, to
  the nearest dot (:func:`reach_end`). A fingertip marker touching the dot
  gives a few millimetres; a marker that sits elsewhere on the hand shows at
  once as a distance of that offset in every reach;
- **how a hand without a fingertip marker is followed**: its contact point
  (``hand_contact``), the method, the reaches it was calibrated on and
  their spread;
- **the markers ignored**: labels of the files that no marker of the set
  uses, listed once for the session: extra markers (head, pelvis, a second
  set) and ghost or unlabelled ones (``*12``, ``Unlabeled 3``, an empty
  label: :func:`unlabelled`);
- **trials without motion**: a trial whose moving hand is never seen, or
  never moves :data:`MIN_MOTION_M` from where it was first seen (the command
  refuses it, naming it: ``mocap_sessions``).
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from drake_imit.capture.hand_contact import CONTACT_WINDOW_S, HandContact, nearest_dot
from drake_imit.encoding.demonstration import Demonstration

__all__ = [
    "MIN_MOTION_M",
    "SessionReport",
    "motion_m",
    "reach_end",
    "session_report",
    "unlabelled",
]

MIN_MOTION_M = 0.05
"""A trial whose moving hand travels less than this from where it was first seen has no
motion (a reach to the dots travels 20 to 40 cm), metres."""
_UNLABELLED = re.compile(r"^(\*\d*|unlabel+ed.*|unnamed.*|unidentified.*|c3d_point.*|)$", re.I)


def unlabelled(label: str) -> bool:
    """Whether a C3D point label is a ghost or unlabelled marker (Vicon's ``*12``,
    Qualisys' ``Unidentified 3``, Motive's ``Unlabeled 1003``, an empty label)."""
    return bool(_UNLABELLED.match(label.strip()))


def reach_end(demo: Demonstration) -> tuple[str, float] | None:
    """(nearest dot's name, distance in m) of a reach's end, or None (no dots, or the
    hand unseen at the end): the moving hand's mean over the last
    ``CONTACT_WINDOW_S``, to the dots' median positions."""
    if not demo.dots_present:
        return None
    t = demo.vision_time_s
    last = t >= t[-1] - CONTACT_WINDOW_S - 1e-9
    hand = demo.hand_positions[last, demo.arm_index]
    hand = hand[np.all(np.isfinite(hand), axis=1)]
    dots = demo.dot_positions
    seen = np.all(np.isfinite(dots), axis=2)
    if not hand.size or not seen.any(axis=0).all():
        return None
    medians = np.array([np.median(dots[seen[:, k], k], axis=0) for k in range(dots.shape[1])])
    k, distance = nearest_dot(hand.mean(axis=0), medians)
    return demo.dot_names[k], distance


def motion_m(demo: Demonstration) -> float:
    """How far the moving hand gets from where it was first seen, metres (0 if never seen)."""
    hand = demo.hand_positions[:, demo.arm_index]
    hand = hand[np.all(np.isfinite(hand), axis=1)]
    if not len(hand):
        return 0.0
    return float(np.max(np.linalg.norm(hand - hand[0], axis=1)))


@dataclass(frozen=True)
class SessionReport:
    """The report of one session (module docstring).

    Attributes
    ----------
    labels : str
        The labels file.
    ends : tuple of (trial, dot, distance m)
    contacts : tuple of HandContact
    extra, ghosts : tuple of str
        File labels no marker uses: named, and ghost or unlabelled.
    still : tuple of (trial, travel m)
    """

    labels: str
    ends: tuple[tuple[str, str, float], ...]
    contacts: tuple[HandContact, ...]
    extra: tuple[str, ...]
    ghosts: tuple[str, ...]
    still: tuple[tuple[str, float], ...]

    def lines(self) -> list[str]:
        """The report as lines for people (distances in mm)."""
        out = [f"session {self.labels}:"]
        if self.ends:
            mm = np.array([1e3 * d for _, _, d in self.ends])
            each = ", ".join(f"{trial} {1e3 * d:.0f}" for trial, _, d in self.ends)
            out.append(
                f"  reaches with dots end {np.median(mm):.0f} mm from their dot (median; "
                f"max {mm.max():.0f} mm): {each}"
            )
        for contact in self.contacts:
            out.append("  " + _contact_line(contact))
        if self.extra:
            out.append(f"  ignored {len(self.extra)} extra marker(s): {', '.join(self.extra)}")
        if self.ghosts:
            shown = ", ".join(repr(g) for g in self.ghosts)
            out.append(f"  ignored {len(self.ghosts)} ghost / unlabelled marker(s): {shown}")
        return out


def _contact_line(contact: HandContact) -> str:
    if contact.p_HC is None:
        return (
            f"{contact.arm} hand: no fingertip marker and no reach with dots; its path is "
            f"{1e3 * contact.hand_length_m:.0f} mm from the wrist centre along the knuckle "
            "line ([subject] hand_length_m)"
        )
    return (
        f"{contact.arm} hand: no fingertip marker; its path is the contact point "
        f"{1e3 * float(np.linalg.norm(contact.p_HC)):.0f} mm from the knuckle marker, from "
        f"the dot contacts of {contact.reaches} reach(es) (spread {1e3 * contact.spread_m:.1f} "
        "mm)"
    )


def session_report(
    labels: str,
    trials: Sequence[str],
    demos: Sequence[Demonstration],
    contacts: Mapping[str, HandContact],
    ignored: Iterable[str],
) -> SessionReport:
    """The report of one session: its trials' names and demonstrations (in order), the
    contact points of its hands without a fingertip, and its files' unused labels."""
    ends = []
    still = []
    for trial, demo in zip(trials, demos, strict=True):
        end = reach_end(demo)
        if end is not None:
            ends.append((trial, *end))
        travel = motion_m(demo)
        if travel < MIN_MOTION_M:
            still.append((trial, travel))
    names = sorted(set(ignored))
    return SessionReport(
        labels=labels,
        ends=tuple(ends),
        contacts=tuple(contacts[arm] for arm in sorted(contacts)),
        extra=tuple(n for n in names if not unlabelled(n)),
        ghosts=tuple(n for n in names if unlabelled(n)),
        still=tuple(still),
    )
