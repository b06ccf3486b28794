"""BVH skeleton files read with ``bvhio``; the skeleton's arm becomes virtual markers.

A BVH file gives each joint's rotation per frame; forward kinematics
(:func:`skeleton_positions`, in numpy on ``bvhio``'s parsed channels: ``p_child =
p_parent + G_parent offset``, ``G_child = G_parent R_child``) gives the joint
centres. Per arm four joints are used, by role:

    upper_arm   the shoulder joint (its rotation moves the humerus)   e.g. LeftArm
    forearm     the elbow                                              LeftForeArm
    hand        the wrist                                              LeftHand
    fingertip   the index fingertip (``JOINT/end``: a joint's End Site) LeftHandIndex1/end

:data:`SKELETONS` maps the roles for the CMU database's skeleton and
Mixamo's (any ``prefix:`` such as ``mixamorig:`` is accepted); the labels
file's ``[bvh] preset`` picks one (default: the one whose joints the file has)
and ``[bvh.joints]`` renames single roles (``left_forearm = "L_Elbow"``).

The trunk is the joint both upper arms hang from (their nearest common
ancestor: ``Spine2`` in Mixamo's rig, ``Spine1`` in CMU's); its position and
orientation become the virtual trunk markers of ``mocap_trunk``, so the arms'
angles are relative to the moving trunk, and the shoulder centre is the
upper_arm joint in every frame.

The skeleton's shoulder and elbow rotations become the anatomical angles
through the same IK as markers (:mod:`drake_imit.capture.mocap_ik`), on virtual
markers: the shoulder, elbow and wrist centres, the fingertip (the hand path),
and the elbow's flexion axis carried by the forearm joint's rotation, which
fixes the humeral rotation even with the arm straight. That axis, in the
forearm joint's frame, is calibrated per file from the frames in which the
elbow bends more than :data:`AXIS_CALIBRATION_DEG`: the normal of the
upper-arm / forearm plane, rotated back by the forearm's rotation and
averaged. Then the skeleton's own rest pose and bone axes (T-pose, A-pose,
whatever the exporter chose) do not matter.

``bvhio`` is an optional dependency (``pip install drake-imit[mocap]``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from drake_imit.capture.mocap_c3d import MarkerRecording, require
from drake_imit.capture.mocap_markers import LabFrame, arm_marker
from drake_imit.io.scenario import ARMS
from drake_imit.util.errors import InputError
from drake_imit.util.input_limits import MAX_RATE_HZ, MIN_RATE_HZ

__all__ = [
    "DEFAULT_BVH_UNIT_M",
    "ROLES",
    "SKELETONS",
    "read_bvh",
    "skeleton_map",
    "skeleton_positions",
]

ROLES = ("upper_arm", "forearm", "hand", "fingertip")
DEFAULT_BVH_UNIT_M = 0.01
"""A BVH file's length unit unless ``[lab] bvh_unit_m`` says otherwise: centimetres, metres."""
AXIS_CALIBRATION_DEG = 20.0
"""Frames whose elbow bends more than this calibrate the elbow axis, degrees."""


def _skeleton(fingertip: str) -> dict[str, str]:
    """The arm joints of a skeleton named ``LeftArm``, ``LeftForeArm``, ``LeftHand`` (CMU and
    Mixamo both), with its own name of the index fingertip (``Left`` + ``fingertip``)."""
    return {
        f"{arm}_{role}": name
        for arm, side in (("left", "Left"), ("right", "Right"))
        for role, name in zip(
            ROLES,
            (f"{side}Arm", f"{side}ForeArm", f"{side}Hand", f"{side}{fingertip}"),
            strict=True,
        )
    }


SKELETONS: dict[str, dict[str, str]] = {
    "cmu": _skeleton("HandIndex1/end"),
    "mixamo": _skeleton("HandIndex4"),
}
"""Role (``left_forearm``) -> joint name (``JOINT/end`` = that joint's End Site)."""


def _check_text(path: Path) -> None:
    """Reject a file ``bvhio`` would loop on: no MOTION section, or fewer frames than announced."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise InputError(f"{path}: BVH file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read BVH file ({exc.strerror or exc})") from None
    if not text.lstrip().startswith("HIERARCHY"):
        raise InputError(f"{path}: not a BVH file (it does not start with HIERARCHY)")
    head, motion, tail = text.partition("\nMOTION")
    if not motion:
        raise InputError(f"{path}: truncated BVH file: no MOTION section")
    if head.count("{") != head.count("}"):
        raise InputError(f"{path}: malformed BVH file: unbalanced braces in the HIERARCHY")
    lines = [line.split() for line in tail.splitlines() if line.strip()]
    if len(lines) < 2 or lines[0][:1] != ["Frames:"] or lines[1][:2] != ["Frame", "Time:"]:
        raise InputError(f"{path}: malformed BVH file: MOTION needs 'Frames:' and 'Frame Time:'")
    try:
        frames, frame_time = int(lines[0][1]), float(lines[1][2])
    except (IndexError, ValueError):
        raise InputError(f"{path}: malformed BVH file: bad 'Frames:' or 'Frame Time:'") from None
    if not (math.isfinite(frame_time) and frame_time > 0):
        raise InputError.at(path, "Frame Time", frame_time, "a positive time in s")
    if frames < 2:
        raise InputError.at(path, "Frames", frames, "at least 2 frames")
    if len(lines) - 2 < frames:
        raise InputError(
            f"{path}: truncated BVH file: {frames} frames announced, {len(lines) - 2} present"
        )
    if len(lines) - 2 > frames:
        raise InputError(
            f"{path}: Frames = {frames}, but the MOTION section has {len(lines) - 2} frame lines"
        )
    rate = 1.0 / frame_time
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:
        raise InputError.at(
            path, "Frame Time", frame_time, f"a frame rate of {MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} Hz"
        )
    n_channels = _check_hierarchy(path, head)
    _check_motion(path, lines[2:], n_channels)


MAX_BVH_JOINTS = 1_000
"""Joints of one BVH skeleton (CMU's has 31, Mixamo's about 65 with the fingers)."""
MAX_BVH_DEPTH = 100
"""Nesting of one BVH hierarchy (a human skeleton: about 10 from the hips to a fingertip)."""
_CHANNEL_NAMES = {f"{axis}{kind}" for axis in "XYZ" for kind in ("position", "rotation")}


def _check_hierarchy(path: Path, head: str) -> int:
    """The channel count the HIERARCHY declares, after checking it in one pass: joint names
    unique, at most :data:`MAX_BVH_JOINTS` joints nested at most :data:`MAX_BVH_DEPTH`
    deep, each CHANNELS a count of known channel names."""
    tokens = head.split()
    names: set[str] = set()
    depth, total, i = 0, 0, 0
    while i < len(tokens):
        token = tokens[i]
        if token in ("ROOT", "JOINT"):
            name = tokens[i + 1] if i + 1 < len(tokens) else ""
            if name in names:
                raise InputError.at(path, "JOINT", name, "unique joint names (it appears twice)")
            names.add(name)
            if len(names) > MAX_BVH_JOINTS:
                raise InputError.at(
                    path, "joints", f"over {MAX_BVH_JOINTS}", f"at most {MAX_BVH_JOINTS} joints"
                )
        elif token == "{":
            depth += 1
            if depth > MAX_BVH_DEPTH:
                raise InputError.at(
                    path,
                    "HIERARCHY",
                    f"nested over {MAX_BVH_DEPTH} deep",
                    f"at most {MAX_BVH_DEPTH} levels",
                )
        elif token == "}":
            depth -= 1
        elif token == "CHANNELS":
            count = tokens[i + 1] if i + 1 < len(tokens) else ""
            listed = tokens[i + 2 : i + 2 + int(count)] if count.isdigit() else []
            if not count.isdigit() or int(count) > 6 or not set(listed) <= _CHANNEL_NAMES:
                raise InputError.at(
                    path,
                    "CHANNELS",
                    " ".join(tokens[i + 1 : i + 8]),
                    "a count up to 6, then that many channel names",
                )
            total += int(count)
            i += 1 + int(count)
        i += 1
    return total


def _check_motion(path: Path, frames: list[list[str]], n_channels: int) -> None:
    """Every frame line holds ``n_channels`` finite numbers (what the HIERARCHY declares)."""
    for index, values in enumerate(frames):
        if len(values) != n_channels:
            raise InputError(
                f"{path}: frame {index} has {len(values)} values, but the HIERARCHY's CHANNELS "
                f"declare {n_channels}"
            )
        try:
            finite = all(math.isfinite(float(v)) for v in values)
        except ValueError:
            finite = False
        if not finite:
            raise InputError.at(path, f"frame {index}", " ".join(values[:8]), "finite numbers")


def _joints(root: Any) -> dict[str, Any]:
    out, stack = {}, [root]
    while stack:
        joint = stack.pop()
        out[joint.Name] = joint
        stack.extend(joint.Children)
    return out


def _matches(wanted: str, names: Mapping[str, Any]) -> str | None:
    """The file's joint for ``wanted`` (exact, or after any ``prefix:``), or None."""
    if wanted in names:
        return wanted
    hits = [name for name in names if name.rsplit(":", 1)[-1] == wanted]
    return hits[0] if len(hits) == 1 else None


def skeleton_map(
    joints: Mapping[str, Any], preset: str | None, overrides: Mapping[str, str], path: Path
) -> dict[str, tuple[str, bool]]:
    """Role -> (file joint name, End Site?) for a file's joints.

    Raises
    ------
    InputError
        An unknown preset or role, or a joint the file does not have (naming the
        closest map's first missing joint and the file's joints).
    """
    if preset is not None and preset not in SKELETONS:
        raise InputError.at(path, "bvh.preset", preset, "one of " + ", ".join(SKELETONS))
    for role in overrides:
        if role not in SKELETONS["cmu"]:
            raise InputError.at(
                path,
                f"bvh.joints.{role}",
                overrides[role],
                "a role: " + ", ".join(SKELETONS["cmu"]),
            )
    candidates = [preset] if preset is not None else list(SKELETONS)
    best: tuple[int, str, str, str] | None = None
    for name in candidates:
        wanted = {**SKELETONS[name], **overrides}
        found, missing = {}, []
        for role, joint in wanted.items():
            base, _, end = joint.partition("/")
            hit = _matches(base, joints)
            if hit is None:
                missing.append((role, joint))
            else:
                found[role] = (hit, end == "end")
        if not missing:
            return found
        if best is None or len(missing) < best[0]:
            best = (len(missing), name, *missing[0])
    assert best is not None
    _, name, role, joint = best
    shown = ", ".join(list(joints)[:10]) + (", ..." if len(joints) > 10 else "")
    raise InputError(
        f"{path}: unknown joints: {role} is {joint!r} in the {name} map, not in the file "
        f"(its joints: {shown}); name them in the labels file's [bvh.joints]"
    )


def _channels(joint: Any) -> tuple[NDArray, NDArray]:
    """Local positions (n, 3) and rotations as quaternions (n, 4, x y z w) of one joint."""
    keys = joint.Keyframes
    p = np.array([[k.Position.x, k.Position.y, k.Position.z] for k in keys], dtype=float)
    q = np.array([[k.Rotation.x, k.Rotation.y, k.Rotation.z, k.Rotation.w] for k in keys])
    return p, q


def skeleton_positions(root: Any) -> tuple[dict[str, NDArray], dict[str, Rotation], dict]:
    """Forward kinematics of a parsed BVH skeleton (``bvhio.readAsBvh(...).Root``).

    Returns
    -------
    positions : joint name -> (n, 3), file units, in the file's frame
    rotations : joint name -> scipy Rotation of n global orientations G_j
    end_sites : joint name -> (n, 3), the End Site of each leaf joint
    """
    positions, rotations, ends = {}, {}, {}
    stack = [(root, None)]
    while stack:
        joint, parent = stack.pop()
        p_local, q_local = _channels(joint)
        R_local = Rotation.from_quat(q_local)
        if parent is None:
            p, G = p_local, R_local
        else:
            p = positions[parent] + rotations[parent].apply(p_local)
            G = rotations[parent] * R_local
        positions[joint.Name], rotations[joint.Name] = p, G
        if not joint.Children:
            site = np.array([joint.EndSite.x, joint.EndSite.y, joint.EndSite.z], dtype=float)
            ends[joint.Name] = p + G.apply(np.tile(site, (len(p), 1)))
        stack.extend((child, joint.Name) for child in joint.Children)
    return positions, rotations, ends


def elbow_axis(
    shoulder: NDArray, elbow: NDArray, wrist: NDArray, G_forearm: Rotation, path: Path, arm: str
) -> NDArray[np.float64]:
    """The elbow's flexion axis (n, 3) in the positions' frame, unit (see the module docstring)."""
    upper, fore = elbow - shoulder, wrist - elbow
    normal = np.cross(upper, fore)
    size = np.linalg.norm(normal, axis=1)
    cosine = np.einsum("ij,ij->i", upper, fore) / (
        np.linalg.norm(upper, axis=1) * np.linalg.norm(fore, axis=1)
    )
    bent = np.degrees(np.arccos(np.clip(cosine, -1.0, 1.0))) > AXIS_CALIBRATION_DEG
    if not bent.any():
        raise InputError(
            f"{path}: the {arm} elbow never bends more than {AXIS_CALIBRATION_DEG:g} deg; "
            "its flexion axis cannot be found"
        )
    local = G_forearm[bent].inv().apply(normal[bent] / size[bent, None])
    axis = local.mean(axis=0)
    axis /= np.linalg.norm(axis)
    return G_forearm.apply(np.tile(axis, (len(elbow), 1)))


TRUNK_AXIS_M = 0.1
"""The virtual trunk markers lie this far along the trunk joint's axes, metres."""


def _trunk_joint(joints: Mapping[str, Any], left: str, right: str) -> str:
    """The trunk: the joint both arms hang from (the nearest common ancestor of the two
    upper-arm joints: ``Spine2`` in Mixamo's skeleton, ``Spine1`` in CMU's)."""
    parent = {child.Name: joint.Name for joint in joints.values() for child in joint.Children}

    def ancestors(name: str) -> list[str]:
        chain = []
        while name in parent:
            name = parent[name]
            chain.append(name)
        return chain

    on_right = set(ancestors(right))
    return next(name for name in ancestors(left) if name in on_right)


def _trunk_markers(p: NDArray, G: Rotation, lab: LabFrame) -> dict[str, NDArray]:
    """The virtual trunk markers (``mocap_trunk``) of a trunk joint at ``p`` (n, 3), file
    units, with global orientations ``G``: its centre and a point along each axis, in W."""
    step = TRUNK_AXIS_M / lab.unit_m
    out = {"TRUNK_O": lab.to_world(p)}
    for name, axis in zip(("TRUNK_X", "TRUNK_Y", "TRUNK_Z"), np.eye(3), strict=True):
        out[name] = lab.to_world(p + G.apply(np.tile(step * axis, (len(p), 1))))
    return out


def read_bvh(path: str | Path, labels: Any, lab: LabFrame) -> MarkerRecording:
    """The virtual markers of one BVH file, in W (see the module docstring).

    Parameters
    ----------
    path : str or Path
    labels : mocap_trials.Labels
        Its ``bvh_preset``, ``bvh_joints`` and ``subject.elbow_width_m`` are used.
    lab : LabFrame
        The file's frame and length unit (``[lab] bvh_unit_m``).

    Raises
    ------
    InputError
        A truncated or malformed file, unknown joints, an elbow that never bends.
    """
    source = Path(path)
    _check_text(source)
    bvhio = require("bvhio")
    try:
        bvh = bvhio.readAsBvh(str(source))
    except (SyntaxError, ValueError, IndexError, TypeError) as exc:
        detail = exc.msg if isinstance(exc, SyntaxError) else str(exc)
        raise InputError(f"{source}: malformed BVH file ({detail})") from None
    joints = _joints(bvh.Root)
    roles = skeleton_map(joints, labels.bvh_preset, labels.bvh_joints, source)
    positions, rotations, ends = skeleton_positions(bvh.Root)
    R_WL = lab.rotation()
    markers: dict[str, NDArray] = {}
    for arm in ARMS:
        points = {}
        for role in ROLES:
            name, end = roles[f"{arm}_{role}"]
            if end and name not in ends:
                raise InputError(f"{source}: {arm}_{role}: joint {name!r} has no End Site")
            points[role] = lab.to_world(ends[name] if end else positions[name])
        forearm = Rotation.from_matrix(R_WL) * rotations[roles[f"{arm}_forearm"][0]]
        axis = elbow_axis(
            points["upper_arm"], points["forearm"], points["hand"], forearm, source, arm
        )
        lateral = -axis if arm == "left" else axis  # (upper x fore) points medially on the left
        half = 0.5 * labels.subject.elbow_width_m
        markers[arm_marker(arm, "SHOULDER")] = points["upper_arm"]
        markers[arm_marker(arm, "ELBOW_LAT")] = points["forearm"] + half * lateral
        markers[arm_marker(arm, "ELBOW_MED")] = points["forearm"] - half * lateral
        markers[arm_marker(arm, "WRIST")] = points["hand"]
        markers[arm_marker(arm, "FINGERTIP")] = points["fingertip"]
    trunk = _trunk_joint(joints, roles["left_upper_arm"][0], roles["right_upper_arm"][0])
    markers |= _trunk_markers(positions[trunk], rotations[trunk], lab)
    rate = 1.0 / float(bvh.FrameTime)
    n_frames = len(next(iter(positions.values())))
    return MarkerRecording.sampled(source, rate, n_frames, markers, tuple(joints))
