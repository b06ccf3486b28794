"""Checks of a run that the scenario loader cannot make: the robot set-up and the results.

The loader (:mod:`drake_imit.io.scenario`) checks each field on its own. Some
set-ups pass every field check and still cannot work, e.g. the demonstrator's
arms (``human_arms.urdf``) as the robot at the HOAP-2's base: the rest hands lie
under the table top and no posture reaches a dot. The run would still end in a
normal-looking table. Hence, before any work:

- :func:`check_sensors`: a sensor accuracy > 0 (the encoding's noise floor);
- :func:`check_robot_setup`: each rest hand above the table top, the rest
  posture inside every joint's limits, each dot reachable by at least one arm
  (Drake IK, :meth:`~drake_imit.robot.robot_model.ArmKinematics.closest_reach`);
  and :func:`robot_setup_warnings`: what it repaired or doubts without refusing
  (link inertias, hand points behind other geometry of the hand);
- :func:`check_demonstrations`: recorded demonstrations that name the
  scenario's dots and give each demonstration's gesture, a gesture the hand makes
  (it ends nearer its gesture's dot than the other);

and after the run, :func:`result_warnings`: real problems with the outcome (every
solver failing, no candidate near its dot, a chosen solve stopped by its time cap, a
chosen motion that collides or presses on the table implausibly hard), kept in
``results.json`` as ``warnings`` records and printed. A gesture that eq. 4 prefers not
to make is an expected outcome of the method, not a problem
(``gesture_check.gesture_notes``).
"""

from __future__ import annotations

import contextlib
import itertools
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from drake_imit.io.results import ConditionResult, Record, Results, SettingResult
from drake_imit.io.scenario import ARMS, GESTURES, BodySpec, Dot, Sensors, TableScene
from drake_imit.robot.clearance import MIN_DISTANCE_M as MIN_CLEARANCE_M
from drake_imit.robot.hand_contact import hand_point_warnings
from drake_imit.robot.model_source import inertia_repairs
from drake_imit.util.errors import InputError
from drake_imit.util.results_input import outcome_record

DOT_REACH_TOLERANCE_M = 0.01
"""A dot is reachable by an arm if a posture within the limits puts the hand this close."""
LIMIT_TOLERANCE_RAD = 1e-9
MAX_PLAUSIBLE_TABLE_FORCE_N = 200.0
"""Larger table forces are reported: about three times the HOAP-2's weight (7 kg); the
shipped experiment stays under 60 N."""
MISSED_DOT_M = 0.10
"""A dots condition in which no candidate's hand ends this close to its target is reported."""


def check_sensors(sensors: Sensors, source: Path | None = None) -> None:
    """Refuse sensor noise of 0 for a run: the encoding needs the sensors' accuracy.

    The keypoint prominence and the HMMs' smallest standard deviation are the
    sensor accuracy (``sensors.joint_noise_deg``, ``sensors.vision_noise_m``); 0
    is fine for synthesising noise-free demonstrations, not for encoding them.

    Raises
    ------
    InputError
        Naming ``source`` (the scenario file) and the field.
    """
    for field, value in (
        ("sensors.joint_noise_deg", math.degrees(sensors.joint_noise)),
        ("sensors.vision_noise_m", sensors.vision_noise_m),
    ):
        if not value > 0.0:
            raise InputError.at(
                source, field, value, "> 0 to run the experiment (the encoding's accuracy)"
            )


def check_robot_setup(
    robot: BodySpec,
    scene: TableScene,
    rest_hand_m: Mapping[str, np.ndarray],
    limits: Mapping[str, Any],
    best_reach: Callable[[str, np.ndarray], float],
    rest_clearance: Callable[[str], float] | None = None,
    *,
    source: Path | None = None,
) -> None:
    """Refuse a robot set-up that cannot perform the experiment.

    Parameters
    ----------
    robot : BodySpec
        The scenario's ``[robot]``: model, base pose, rest posture.
    scene : TableScene
        The table and the dots.
    rest_hand_m : dict arm -> array (3,)
        The hands at the rest posture, in W, metres.
    limits : dict arm -> ArmLimits
        Anatomical joint limits (``lower``, ``upper``, radians).
    best_reach : callable
        ``best_reach(arm, p_W_target) -> distance_m``: the closest any posture
        within the limits brings the hand to the target.
    rest_clearance : callable, optional
        ``rest_clearance(arm)``: the minimum-distance penalty of that arm at rest
        (<= 1: clear of the torso and the other arm; every reproduction starts there).
    source : Path, optional
        The scenario file, for the messages.

    Raises
    ------
    InputError
        Naming ``source``, the ``[robot]`` field and the value.
    """
    rest = np.asarray(robot.rest_posture)
    for arm in ARMS:
        lower, upper = np.asarray(limits[arm].lower), np.asarray(limits[arm].upper)
        outside = (rest < lower - LIMIT_TOLERANCE_RAD) | (rest > upper + LIMIT_TOLERANCE_RAD)
        if outside.any():
            low, high = np.degrees(lower).round(1).tolist(), np.degrees(upper).round(1).tolist()
            raise InputError.at(
                source,
                "robot.rest_posture_deg",
                np.degrees(rest).round(3).tolist(),
                f"a posture inside the {arm} arm's limits of {robot.model} ({low} to {high} deg)",
            )
    for arm in ARMS:
        if rest_clearance is not None and rest_clearance(arm) > 1.0:
            raise InputError.at(
                source,
                "robot.rest_posture_deg",
                np.degrees(rest).round(3).tolist(),
                f"a rest posture whose {arm} arm clears the torso and the other arm (it is "
                f"within {100 * MIN_CLEARANCE_M:.1f} cm of them; overlapping links by "
                "construction go into [robot.arms] ignore_collisions)",
            )
    for arm in ARMS:
        hand = np.asarray(rest_hand_m[arm])
        if hand[2] <= 0.0 and scene.table.contains(hand[0], hand[1]):
            raise InputError.at(
                source,
                "robot.model",
                robot.model,
                f"a robot whose rest hands are above the table top at base_position_m "
                f"{list(robot.base_position_m)} (the {arm} hand is "
                f"{-100 * hand[2]:.1f} cm under it)",
            )
    for index, dot in enumerate(scene.dots):
        target = np.asarray(dot.position_m, dtype=float)
        # the arm whose rest hand is nearer first: it usually reaches, and the other IK is skipped
        arms = sorted(ARMS, key=lambda arm: float(np.linalg.norm(rest_hand_m[arm] - target)))
        distances: dict[str, float] = {}
        for arm in arms:
            distances[arm] = best_reach(arm, target)
            if distances[arm] <= DOT_REACH_TOLERANCE_M:
                break
        else:
            raise InputError.at(
                source,
                f"dots[{index}].position_m",
                list(dot.position_m),
                f"a dot that one arm of {robot.model} reaches (the closest hand stays "
                f"{100 * min(distances.values()):.1f} cm away)",
            )


def robot_setup_warnings(kin: Any, field: str = "robot") -> list[dict[str, Any]]:
    """What the set-up check tells about a model before any solve, without refusing it
    (``results.json``'s ``warnings`` records, each ``results_input.outcome_record``).

    - ``inertia_repaired``: a link inertia no body could have, and what it became
      (:mod:`~drake_imit.robot.inertia_repair`);
    - ``hand_point``: other collision geometry of a hand reaching beyond its hand
      point, which then touches the table first
      (:func:`~drake_imit.robot.hand_contact.hand_point_warnings`).
    """
    records = [
        outcome_record("inertia_repaired", f"{field}.model: {line}")
        for line in inertia_repairs(kin.description)
    ]
    records += [outcome_record("hand_point", line) for line in hand_point_warnings(kin, field)]
    return records


DRIVE_PROBE_RAD = 0.05
"""The step of each anatomical angle with which :func:`check_arm_drives` probes the hand."""


def check_arm_drives(kin: Any, body: BodySpec, source: Path | None, field: str = "robot") -> None:
    """Refuse an arm description whose anatomical angles do not drive the arm as named.

    ``kin`` is ``body``'s ArmKinematics. From the rest posture (inside the limits), a
    small positive step of each angle must move the hand: shoulder flexion forward or
    up, abduction and humeral (outward) rotation away from the body's mid-line, elbow
    flexion towards the shoulder. A
    flipped sign, a joint of the other arm, or joints listed hand to shoulder fail
    one of these (the shipped robots pass each by a wide margin).

    Raises
    ------
    InputError
        Naming ``source``, ``<field>.arms.<arm>`` and the joint.
    """
    yaw, rest = float(body.base_yaw), np.asarray(body.rest_posture, dtype=float)
    forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    check_arm_chains(kin, source, field)
    for arm in ARMS:
        outward = np.array([-math.sin(yaw), math.cos(yaw), 0.0]) * (1.0 if arm == "left" else -1.0)
        lower, upper = kin.joint_limits(arm)
        q0 = np.clip(rest, lower + DRIVE_PROBE_RAD, upper - DRIVE_PROBE_RAD)
        shoulder, hand = kin.shoulder_position(arm), kin.hand_position(arm, q0)
        layout = kin.layout(arm)
        for k, (drive, wanted) in enumerate(_DRIVE_MOTIONS):
            q = q0.copy()
            q[k] += DRIVE_PROBE_RAD
            moved = kin.hand_position(arm, q)
            step = float(np.linalg.norm(moved - hand))
            along = {
                "forward or up": float((moved - hand) @ (forward + np.array([0.0, 0.0, 1.0]))),
                "outward": float((moved - hand) @ outward),
                "towards the shoulder": float(
                    np.linalg.norm(hand - shoulder) - np.linalg.norm(moved - shoulder)
                ),
            }[wanted]
            if drive == "humeral_rotation" and step < 1e-4:
                continue  # a straight elbow at rest: the rotation does not move the hand
            if step < 1e-4 or along < 0.1 * step:
                joint = layout.joints[layout.driven[k]]
                raise InputError(
                    f"{source}: {field}.arms.{arm}: {drive} (joint {joint!r}) moves the hand "
                    f"{'not at all' if step < 1e-4 else 'the other way'}; expected {wanted} "
                    "for a positive angle (check its sign, that the joints are listed shoulder "
                    f"to hand, and that they are the {arm} arm's)"
                )


def check_arm_chains(kin: Any, source: Path | None, field: str = "robot") -> None:
    """Refuse an arm whose joints are not listed shoulder to hand (each must move the
    next), before anything measures the arm as a chain (the best reach, the table rows).

    Raises
    ------
    InputError
        Naming ``source``, ``<field>.arms.<arm>`` and the two joints.
    """
    for arm in ARMS:
        _check_chain_order(kin, arm, source, field)


def _check_chain_order(kin: Any, arm: str, source: Path | None, field: str) -> None:
    """Refuse an arm whose joints are not listed shoulder to hand: each joint must move
    the next one (the probes below measure from the shoulder-flexion joint, wherever the
    list puts it, so they do not see the order)."""
    plant, joints = kin.plant, kin.layout(arm).joints
    for here, after in itertools.pairwise(joints):
        joint = plant.GetJointByName(here, kin.model_instance)
        moved = plant.GetBodiesKinematicallyAffectedBy([joint.index()])
        if plant.GetJointByName(after, kin.model_instance).child_body().index() not in moved:
            raise InputError(
                f"{source}: {field}.arms.{arm}: joint {after!r} does not follow {here!r} "
                "towards the hand; expected the joints listed shoulder to hand"
            )


_DRIVE_MOTIONS = (
    ("shoulder_flexion", "forward or up"),
    ("shoulder_abduction", "outward"),
    ("humeral_rotation", "outward"),
    ("elbow_flexion", "towards the shoulder"),
)
"""Each anatomical angle, in order, and where a positive step of it moves the hand."""


def check_demonstrations(
    dots: Sequence[Dot],
    demonstrations: Sequence[Any],
    source: str | Path | None,
    *,
    scenario_source: Path | None = None,
    conditions: Sequence[Any] = (),
) -> None:
    """Refuse recorded demonstrations the scenario's conditions cannot use.

    The dots of the set must be the scenario's dots, by name (a dot the scenario does
    not have, or a missing one, would silently weigh 0) and by place
    (:func:`_check_dot_places`). Every
    demonstration must state its gesture: the experiment groups demonstrations
    into the scenario's conditions by arm, gesture and dots; and its hand must
    make it (:func:`_gesture_mismatch`): a mislabelled demonstration would be
    encoded into the other condition's model without a sign. Each of ``conditions`` (the
    scenario's) needs ``MIN_DEMONSTRATIONS`` of them to be encoded.

    ``dots`` are the scenario's, ``scenario_source`` its file (named in the message).

    Raises
    ------
    InputError
        Naming ``source`` (the manifest), the field and the value.
    """
    expected = sorted(dot.name for dot in dots)
    where = scenario_source.name if scenario_source else "the scenario"
    for index, demo in enumerate(demonstrations):
        if demo.dots_present and sorted(demo.dot_names) != expected:
            raise InputError.at(
                source, "dot_names", list(demo.dot_names), f"the dots of {where}: {expected}"
            )
        if demo.dots_present:
            _check_dot_places(index, demo, dots, source, where)
        if demo.gesture not in GESTURES:
            raise InputError.at(
                source,
                f"demonstrations[{index}].gesture",
                demo.gesture,
                "'ipsilateral' or 'contralateral' (experiment --demos needs every gesture)",
            )
        why = _gesture_mismatch(demo, dots)
        if why is not None:
            other = next(g for g in GESTURES if g != demo.gesture)
            raise InputError.at(
                source, f"demonstrations[{index}].gesture", demo.gesture, f"{other!r} ({why})"
            )
    _check_counts(demonstrations, conditions, source, where)


DOT_PLACE_TOLERANCE_M = 0.03
"""A recorded dot (the mean of the camera's detections) must lie within this distance (m)
of the scenario's dot of its name, and nearer it than any other of the scenario's dots."""


def _check_dot_places(index: int, demo: Any, dots: Sequence[Dot], source: Any, where: str) -> None:
    """Refuse a demonstration whose camera saw a dot somewhere else than the scenario puts it:
    the experiment reaches for the recorded dots and labels its results with the scenario,
    so a set recorded on another table would run, silently, as that scenario."""
    positions = np.array([dot.position_m for dot in dots], dtype=float)
    for k, name in enumerate(demo.dot_names):
        seen = demo.dot_positions[:, k]
        seen = seen[~np.isnan(seen).any(axis=1)]
        if not len(seen):
            continue
        mean = seen.mean(axis=0)
        distance = np.linalg.norm(positions - mean, axis=1)
        own = next(i for i, dot in enumerate(dots) if dot.name == name)
        if distance[own] > DOT_PLACE_TOLERANCE_M or np.argmin(distance) != own:
            raise InputError.at(
                source,
                f"demonstrations[{index}] dot {name!r}",
                f"at {np.round(mean, 3).tolist()} m (the camera's mean)",
                f"the place of {where}'s dot {name!r}, {list(dots[own].position_m)} m "
                f"(within {100 * DOT_PLACE_TOLERANCE_M:g} cm): recorded on another set-up?",
            )


MIN_DEMONSTRATIONS = 2
"""Demonstrations a condition needs to be encoded (``encoding.condition.encode_condition``)."""


def _check_counts(
    demonstrations: Sequence[Any], conditions: Sequence[Any], source: Any, where: str
) -> None:
    """Each condition has ``MIN_DEMONSTRATIONS`` in the set, else an InputError naming the
    set (``source``), the condition and its count, and the scenario (``where``)."""
    for condition in conditions:
        n = sum(demo.condition_id == condition.id for demo in demonstrations)
        if n < MIN_DEMONSTRATIONS:
            dots = "with" if condition.dots else "without"
            raise InputError.at(
                source,
                f"demonstrations[{condition.id}]",
                n,
                f"at least {MIN_DEMONSTRATIONS} demonstrations of this condition of {where} "
                f"({condition.arm} arm, {condition.gesture}, {dots} dots)",
            )


GESTURE_CHECK_SEPARATION_M = 0.05
"""A recorded demonstration's gesture label is checked against where its hand ends only
where the scenario's two dots lie at least this far apart across the demonstrator (the
default set-up: 13.4 cm; ``dots_close``: 1.9 cm, too close to tell the gestures apart)."""


def _first_and_last(points: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """The first and last detected points of a camera track (m, 3), or None."""
    seen = points[~np.isnan(points).any(axis=1)]
    return (seen[0], seen[-1]) if len(seen) >= 2 else None


def _gesture_mismatch(demo: Any, dots: Sequence[Dot]) -> str | None:
    """Why a demonstration's hand does not end at the dot its gesture names, or None.

    The demonstrator's sides come from the camera's first view of the two hands (at
    rest, each on its own side: the moving hand's side is its arm's); the gesture's dot
    is the scenario's dot on that side (ipsilateral) or on the other (contralateral),
    with or without the dots in view (the reach goes to where they are). A hand that
    ends nearer the other dot is a wrong label, or the wrong arm. Not checked with
    other than two dots, dots closer across than ``GESTURE_CHECK_SEPARATION_M``, or
    hands the camera saw fewer than twice.
    """
    if len(dots) != 2 or demo.gesture not in GESTURES:
        return None
    moving = _first_and_last(demo.hand_positions[:, demo.arm_index])
    idle = _first_and_last(demo.hand_positions[:, 1 - demo.arm_index])
    if moving is None or idle is None:
        return None
    across = (moving[0] - idle[0])[:2]  # towards the moving arm's side, on the table
    if not np.linalg.norm(across) > 0.0:
        return None
    across = across / np.linalg.norm(across)
    centre = 0.5 * (moving[0] + idle[0])[:2]
    positions = np.array([dot.position_m for dot in dots], dtype=float)
    lateral = (positions[:, :2] - centre) @ across
    if abs(lateral[0] - lateral[1]) < GESTURE_CHECK_SEPARATION_M:
        return None
    own_side = int(np.argmax(lateral))
    target = own_side if demo.gesture == "ipsilateral" else 1 - own_side
    to = np.linalg.norm(positions - moving[1], axis=1)
    if to[target] <= to[1 - target]:
        return None
    return (
        f"the {demo.arm} hand ends {100 * to[1 - target]:.1f} cm from the "
        f"{dots[1 - target].name} dot and {100 * to[target]:.1f} cm from the "
        f"{dots[target].name} dot, the {demo.gesture} one"
    )


def result_warnings(results: Results) -> tuple[Record, ...]:
    """One record per real problem with a run's outcome (``results.json``'s ``warnings``,
    each ``results_input.outcome_record``): every solver failing, no reproduction near
    its dot, a chosen motion stopped by its time cap, colliding or pressing on the table."""
    warnings: list[dict[str, Any]] = []
    failed = total = 0
    for condition in results.conditions:
        for name, pref in condition.preferences.items():
            candidates = pref.candidates
            total += len(candidates)
            failed += sum(not c.program.get("success", True) for c in candidates)
            warnings += _setting_warnings(condition, name, pref)
    if failed:
        share = f"all {total}" if failed == total else f"{failed} of {total}"
        warnings.insert(
            0,
            outcome_record(
                "solver_failed",
                f"every solver failed on {share} reproductions",
                failed=failed,
                total=total,
            ),
        )
    return tuple(Record(**w) for w in warnings)


def _setting_warnings(
    condition: ConditionResult, name: str, pref: SettingResult
) -> list[dict[str, Any]]:
    """The warnings of one condition under one setting (:func:`result_warnings`)."""
    where = f"{condition.id} ({name})"
    record = partial(outcome_record, condition=condition.id, setting=name)
    found = []
    if condition.dots:
        closest = min(math.dist(c.final_hand_m, c.target_m) for c in pref.candidates)
        if closest > MISSED_DOT_M:
            found.append(
                record(
                    "dot_missed",
                    f"{where}: no reproduction ends within {100 * MISSED_DOT_M:.0f} cm of its dot"
                    f" (closest {100 * closest:.1f} cm)",
                    closest_m=closest,
                    tolerance_m=MISSED_DOT_M,
                )
            )
    for c in pref.candidates:  # any candidate's: it is compared with the chosen one
        if c.program.get("time_capped"):
            found.append(
                record(
                    "time_cap",
                    f"{where}: a solve of the {c.arm} arm ({c.gesture}) stopped at"
                    " the wall-clock safety net ([solver] max_time_s), not on its iteration caps:"
                    " its answer depends on this machine's speed"
                    f" (status {c.program['status']!r})",
                    arm=c.arm,
                    status=c.program["status"],
                )
            )
    sim = pref.simulation or {}
    contacts = {
        "collision": sim.get("collision_free") is False,
        "torso contact": sim.get("torso_contact") is True,
        "arm-arm contact": sim.get("arm_arm_contact") is True,
    }
    if any(contacts.values()):
        found.append(
            record(
                "collision",
                f"{where}: the chosen motion has"
                f" {', '.join(k for k, bad in contacts.items() if bad)}",
                **{k.replace(" ", "_").replace("-", "_"): bad for k, bad in contacts.items()},
            )
        )
    force = sim.get("max_table_force_n")
    if force is not None and force > MAX_PLAUSIBLE_TABLE_FORCE_N:
        found.append(
            record(
                "table_force",
                f"{where}: the chosen motion presses on the table with {force:.0f} N"
                f" (over {MAX_PLAUSIBLE_TABLE_FORCE_N:.0f} N)",
                max_table_force_n=force,
                limit_n=MAX_PLAUSIBLE_TABLE_FORCE_N,
            )
        )
    return found


@contextlib.contextmanager
def naming_the_scenario(source: Path | None) -> Iterator[None]:
    """Late input errors (raised by a stage, about ``<input>``) name the scenario file.

    A stage checks its own arguments; when a scenario value gets past the
    loader and fails there, the one line then says which scenario it was.
    """
    try:
        yield
    except InputError as exc:
        text = str(exc)
        if source is None or not text.startswith("<input>"):
            raise
        detail = text.removeprefix("<input>").removeprefix(":").strip()
        raise InputError(f"{source}: {detail} (while running this scenario)") from None
