"""Motion-capture files written by the tests from known motions (the synthetic demonstrator's).

The truth is a noise-free demonstration set (the default scenario with its
sensor noise set to 0: the same draws, so the same reaches). Markers are put
on the demonstrator's own model by FK, independently of the importer: the
acromion 4 cm above the shoulder joint centre, the epicondyles and styloids
either side of the elbow and wrist along the elbow's axis (lateral = away from
the body at anatomical zero), the fingertip at the hand frame.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from drake_imit.capture.mocap_c3d import require
from drake_imit.capture.mocap_markers import LabFrame, sample_times
from drake_imit.encoding.demonstration import Demonstration
from drake_imit.encoding.demonstrations import (
    BodyMotion,
    BodyTrack,
    body_kinematics,
    synthesise_demonstrations,
    synthesise_with_bodies,
)
from drake_imit.io.scenario import ARMS, Scenario
from drake_imit.io.scenario_files import load_scenario, scenario_from_dict
from drake_imit.robot.robot_model import ArmKinematics

UPPER_ARM_M, FOREARM_M, HAND_M = 0.326, 0.256, 0.189  # models/human_arms.urdf
ELBOW_WIDTH_M, WRIST_WIDTH_M, ACROMION_DROP_M = 0.07, 0.055, 0.04
LAB = LabFrame(up="z", yaw=math.radians(30.0), origin_m=(1.0, -0.5, 0.0), unit_m=1e-3)
"""The C3D files' lab frame: millimetres, 30 deg about z, origin elsewhere."""
LAB_TOML = "[lab]\nup = 'z'\nyaw_deg = 30.0\norigin_m = [1.0, -0.5, 0.0]\n"


def noise_free_scenario(seed: int | None = None) -> Scenario:
    base = load_scenario()
    data = dict(base.raw)
    data["sensors"] = {
        **data["sensors"],
        "joint_noise_deg": 0.0,
        "vision_noise_m": 0.0,
        "missed_detection_probability": 0.0,
    }
    if seed is not None:
        data["seed"] = seed
    return scenario_from_dict(data, source=base.source)


def true_demonstrations(scenario: Scenario) -> tuple[Demonstration, ...]:
    return synthesise_demonstrations(scenario)


MOVING_BODY = BodyMotion(girdle_protraction_m=0.04, trunk_lean=math.radians(6.0))
"""A demonstrator unlike the project's: the moving arm's girdle protracts 4 cm towards the
target and the trunk leans 6 deg forward about the hip during the reach."""


def moving_body_demonstrations(
    scenario: Scenario, motion: BodyMotion = MOVING_BODY
) -> tuple[tuple[Demonstration, BodyTrack], ...]:
    """The scenario's demonstrations made by a demonstrator whose girdle and trunk move,
    each with its body's track (the truth: angles relative to the moving trunk)."""
    return synthesise_with_bodies(scenario, motion=motion)


def joints_at(demo: Demonstration, time_s: np.ndarray) -> np.ndarray:
    """Joint angles (n, 2, 4) at ``time_s`` (a cubic spline through the 100 Hz samples)."""
    spline = CubicSpline(demo.joint_time_s, demo.joint_angles.reshape(-1, 8), axis=0)
    return spline(np.clip(time_s, 0.0, demo.joint_time_s[-1])).reshape(-1, 2, 4)


def arm_markers(kin: ArmKinematics, arm: str, q: np.ndarray) -> dict[str, np.ndarray]:
    """The six markers of one arm (W, metres) at anatomical angles q (4,)."""
    side = arm[0].upper()
    lateral = 1.0 if arm == "left" else -1.0
    kin.hand_position(arm, q)  # sets the state
    plant, context = kin.plant, kin._context
    X_WF = plant.GetFrameByName(f"{arm}_forearm").CalcPoseInWorld(context)
    R, p = X_WF.rotation().matrix(), X_WF.translation()
    y = R[:, 1] * lateral
    elbow, wrist = p, p + R[:, 0] * FOREARM_M
    return {
        f"{side}_ACROMION": kin.shoulder_position(arm) + np.array([0.0, 0.0, ACROMION_DROP_M]),
        f"{side}_ELBOW_LAT": elbow + y * ELBOW_WIDTH_M / 2,
        f"{side}_ELBOW_MED": elbow - y * ELBOW_WIDTH_M / 2,
        f"{side}_WRIST_RAD": wrist + y * WRIST_WIDTH_M / 2,
        f"{side}_WRIST_ULN": wrist - y * WRIST_WIDTH_M / 2,
        f"{side}_FINGERTIP": kin.hand_position(arm, q).copy(),
    }


KNUCKLE_ON_FOREARM_M = np.array([FOREARM_M + 0.45 * HAND_M, 0.02, 0.015])
"""Plug-in Gait's FIN marker (head of the second metacarpal) on the model's forearm frame:
45 % along the hand, 2 cm to the radial side, 1.5 cm off the axis (the back of the hand);
x-y of the left arm (y is mirrored on the right)."""


def knuckle(kin: ArmKinematics, arm: str, q: np.ndarray) -> np.ndarray:
    """The knuckle marker (3,) in W at anatomical angles q (4,), metres."""
    kin.hand_position(arm, q)
    X_WF = kin.plant.GetFrameByName(f"{arm}_forearm").CalcPoseInWorld(kin._context)
    lateral = 1.0 if arm == "left" else -1.0
    p = KNUCKLE_ON_FOREARM_M * np.array([1.0, lateral, 1.0])
    return X_WF.rotation().matrix() @ p + X_WF.translation()


def trunk_markers(kin: ArmKinematics) -> dict[str, np.ndarray]:
    """Thorax, head and pelvis markers (Plug-in Gait's names) on the still body, W, m."""
    left, right = kin.shoulder_position("left"), kin.shoulder_position("right")
    mid, across = 0.5 * (left + right), left - right
    up = np.array([0.0, 0.0, 1.0])
    side = across / np.linalg.norm(across)
    forward = np.cross(side, up)
    at = {
        "C7": (-0.09, 0.0, 0.06),
        "T10": (-0.11, 0.0, -0.20),
        "CLAV": (0.07, 0.0, 0.0),
        "STRN": (0.09, 0.0, -0.15),
        "RBAK": (-0.10, -0.08, -0.10),
        "LFHD": (0.07, 0.05, 0.25),
        "RFHD": (0.07, -0.05, 0.25),
        "LBHD": (-0.07, 0.05, 0.23),
        "RBHD": (-0.07, -0.05, 0.23),
    }
    out = {name: mid + f * forward + s * side + u * up for name, (f, s, u) in at.items()}
    return out


PELVIS = ("LASI", "RASI", "LPSI", "RPSI")
HEAD_AND_BACK = ("RBAK", "LFHD", "RFHD", "LBHD", "RBHD")
"""Markers a Plug-in Gait upper-body session has that the import does not use."""


def pelvis_markers(hip: np.ndarray, kin: ArmKinematics) -> dict[str, np.ndarray]:
    """The pelvis markers about the hip (the trunk leans about it; the pelvis stays)."""
    left, right = kin.shoulder_position("left"), kin.shoulder_position("right")
    side = (left - right) / np.linalg.norm(left - right)
    forward = np.cross(side, [0.0, 0.0, 1.0])
    return {
        "LASI": hip + 0.12 * side + 0.1 * forward,
        "RASI": hip - 0.12 * side + 0.1 * forward,
        "LPSI": hip + 0.05 * side - 0.08 * forward,
        "RPSI": hip - 0.05 * side - 0.08 * forward,
    }


def _moved(points: np.ndarray, R: np.ndarray, hip: np.ndarray, shift: np.ndarray | None):
    """Points (n, 3) of the still body where the moving body puts them (BodyMotion)."""
    out = np.einsum("nij,nj->ni", R, points - hip) + hip
    return out if shift is None else out + shift


def marker_motion(
    scenario: Scenario,
    demo: Demonstration,
    rate_hz: float,
    *,
    body: BodyTrack | None = None,
    trunk: bool = False,
    with_knuckle: bool = False,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Frame times (n,) and markers name -> (n, 3) in W of one demonstration at ``rate_hz``.

    ``body``: the demonstrator's trunk and girdle moved (its track from
    ``synthesise_with_bodies``); ``trunk``: thorax, head and pelvis markers too;
    ``with_knuckle``: a ``<S>_KNUCKLE`` marker per arm.
    """
    kin = body_kinematics(scenario.demonstrator, "demonstrator")
    t = sample_times(demo.duration_s, rate_hz)
    q = joints_at(demo, t)
    markers: dict[str, list] = {}
    for i in range(len(t)):
        for a, arm in enumerate(ARMS):
            for name, point in arm_markers(kin, arm, q[i, a]).items():
                markers.setdefault(name, []).append(point)
            if with_knuckle:
                markers.setdefault(f"{arm[0].upper()}_KNUCKLE", []).append(
                    knuckle(kin, arm, q[i, a])
                )
    out = {name: np.array(points) for name, points in markers.items()}
    still = trunk_markers(kin) if trunk else {}
    out |= {name: np.broadcast_to(p, (len(t), 3)).copy() for name, p in still.items()}
    if body is not None:
        R, hip, shift = body.poses(kin, t)
        moving = body.arm[0].upper() + "_"
        out = {
            name: _moved(p, R, hip, shift if name.startswith(moving) else None)
            for name, p in out.items()
        }
    else:
        hip = 0.5 * (kin.shoulder_position("left") + kin.shoulder_position("right"))
        hip = hip - np.array([0.0, 0.0, 0.45])
    if trunk:
        out |= {
            name: np.broadcast_to(p, (len(t), 3)).copy()
            for name, p in pelvis_markers(hip, kin).items()
        }
    if demo.dots_present:
        for dot in scenario.dots:
            out[f"DOT_{dot.name}"] = np.broadcast_to(dot.position_m, (len(t), 3)).copy()
    return t, out


def spoil(
    t: np.ndarray,
    markers: dict[str, np.ndarray],
    rng: np.random.Generator,
    *,
    noise_m: float = 0.002,
    dropout: float = 0.05,
    gap: tuple[str, float, float] | None = None,
) -> dict[str, np.ndarray]:
    """Markers with Gaussian noise, random single-frame dropouts, and one long gap.

    ``gap`` = (marker, start s, length s): that marker is missing over the span.
    """
    out = {}
    for name, p in markers.items():
        p = p + rng.normal(0.0, noise_m, size=p.shape)
        p[rng.random(len(p)) < dropout] = np.nan
        if gap is not None and gap[0] == name:
            p[(t >= gap[1]) & (t < gap[1] + gap[2])] = np.nan
        out[name] = p
    return out


def write_c3d(
    path: Path,
    markers: dict[str, np.ndarray],
    rate_hz: float,
    *,
    lab: LabFrame = LAB,
    names: dict[str, str] | None = None,
    analogs: int = 0,
    events: Sequence[tuple[str, float]] = (),
) -> Path:
    """A C3D file (ezc3d) of markers given in W, metres, written in the lab frame in mm;
    ``analogs`` channels of random signal at 10 samples per frame (EMG, force plates), and
    ``events`` (label, time s) in the EVENT group."""
    import ezc3d

    names = names or {}
    labels = [names.get(name, name) for name in markers]
    points = np.stack([lab.to_lab(p) for p in markers.values()], axis=1)  # (n, k, 3)
    c3d = ezc3d.c3d()
    c3d["parameters"]["POINT"]["RATE"]["value"] = [float(rate_hz)]
    c3d["parameters"]["POINT"]["LABELS"]["value"] = labels
    c3d["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    data = np.ones((4, points.shape[1], points.shape[0]))
    data[:3] = np.transpose(points, (2, 1, 0))
    c3d["data"]["points"] = data
    if analogs:
        c3d["parameters"]["ANALOG"]["RATE"]["value"] = [10.0 * rate_hz]
        c3d["parameters"]["ANALOG"]["LABELS"]["value"] = [f"EMG{k}" for k in range(analogs)]
        rng = np.random.default_rng(0)
        c3d["data"]["analogs"] = rng.normal(size=(1, analogs, 10 * points.shape[0]))
    if events:
        c3d.add_parameter("EVENT", "USED", [len(events)])
        c3d.add_parameter("EVENT", "LABELS", [label for label, _ in events])
        c3d.add_parameter("EVENT", "CONTEXTS", ["General"] * len(events))
        times = np.array([[0.0] * len(events), [at for _, at in events]])
        c3d.add_parameter("EVENT", "TIMES", times)
    c3d.write(str(path))
    return path


def session_markers(
    motions: Sequence[dict[str, np.ndarray]], rate_hz: float
) -> tuple[dict[str, np.ndarray], list[tuple[float, float]]]:
    """One session file's markers from single reaches' (name -> (n, 3)): before each, a
    0.5 s rest; after it, 0.8 s back to the next one's start. And the (start, end) times
    of each reach with its hold, seconds."""
    s = np.linspace(0, 1, int(0.8 * rate_hz))[:, None]
    s = s**3 * (10 - 15 * s + 6 * s**2)
    pieces, spans, at = [], [], 0.0
    for n, m in enumerate(motions):
        following = motions[min(n + 1, len(motions) - 1)]
        rest = {k: np.repeat(v[:1], int(0.5 * rate_hz), axis=0) for k, v in m.items()}
        back = {k: v[-1] + s * (following[k][0] - v[-1]) for k, v in m.items()}
        pieces.append({k: np.concatenate([rest[k], m[k], back[k]]) for k in m})
        length = len(next(iter(m.values())))
        start = at + int(0.5 * rate_hz) / rate_hz
        spans.append((start, start + (length - 1) / rate_hz))
        at = start + (length + len(s)) / rate_hz
    markers = {k: np.concatenate([p[k] for p in pieces]) for k in pieces[0]}
    return markers, spans


def labels_toml(entries: Sequence[dict], extra: str = LAB_TOML) -> str:
    lines = [extra]
    for entry in entries:
        lines.append("[[trial]]")
        for key, value in entry.items():
            shown = ("true" if value else "false") if isinstance(value, bool) else f'"{value}"'
            lines.append(f"{key} = {shown}")
    return "\n".join(lines) + "\n"


def label_of(stem: str, demo: Demonstration, *, gesture: bool = True) -> dict:
    entry = {"trial": stem, "arm": demo.arm, "dots": demo.dots_present}
    if gesture:
        entry["gesture"] = demo.gesture
    return entry


def rms_angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    return float(np.degrees(np.sqrt(np.mean((a[:n] - b[:n]) ** 2))))


def rms_distance_m(a: np.ndarray, b: np.ndarray) -> float:
    n = min(len(a), len(b))
    d = np.linalg.norm(a[:n] - b[:n], axis=-1)
    return float(np.sqrt(np.nanmean(d**2)))


BVH_LAB = LabFrame(up="y", yaw=0.0, origin_m=(0.0, 0.0, 0.0), unit_m=0.01)
"""The BVH files' frame: y up, centimetres (the BVH defaults of the labels file)."""


def write_bvh(path: Path, scenario: Scenario, demo: Demonstration, rate_hz: float,
              *, prefix: str = "", names: dict[str, str] | None = None,
              rotation_noise_deg: float = 0.0, seed: int = 0,
              body: BodyTrack | None = None) -> Path:  # fmt: skip
    """A CMU-like BVH skeleton (bvhio) whose arms make the demonstration's motion.

    T-pose rest (arms straight out), Hips at the shoulders' mid-point; each arm
    joint's global rotation is the model link's, composed with the constant
    rotation that takes the rest bone direction to the link's x axis;
    ``rotation_noise_deg`` jitters each arm joint's global rotation per frame
    (a random rotation vector of that standard deviation per axis). With a
    moving ``body``, Hips sits at its hip and turns with the trunk's lean, and
    the moving arm's clavicle joint (``LeftShoulder``) carries the girdle's
    shift in position channels.
    """
    from pyglm import glm
    from scipy.spatial.transform import Rotation

    bvhio = require("bvhio")
    BvhContainer, BvhJoint, writeBvh = bvhio.BvhContainer, bvhio.BvhJoint, bvhio.writeBvh
    Pose = bvhio.Pose

    names = names or {}
    spec = scenario.demonstrator
    kin = body_kinematics(spec, "demonstrator")
    t = sample_times(demo.duration_s, rate_hz)
    q = joints_at(demo, t)
    R_LW = BVH_LAB.rotation().T
    torso = np.asarray(spec.base_position_m)
    unit = BVH_LAB.unit_m

    def joint(name, offset, channels, rotations):
        j = BvhJoint(prefix + names.get(name, name), glm.vec3(*offset))
        j.Channels = channels
        for k in range(len(t)):
            x, y, z, w = rotations[k]
            j.Keyframes.append(Pose(glm.vec3(*offset), glm.quat(w, x, y, z)))
        return j

    rot = ["Zrotation", "Xrotation", "Yrotation"]
    pos = ["Xposition", "Yposition", "Zposition"]
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    lean = Rotation.identity(len(t))
    hip, shift = torso, np.zeros((len(t), 3))
    if body is not None:
        R, hip, shift = body.poses(kin, t)
        lean = Rotation.from_matrix(R_LW @ R @ R_LW.T)
    hips = joint("Hips", BVH_LAB.to_lab(hip), [*pos, *rot], lean.as_quat())
    spine = joint("Spine1", R_LW @ (torso - hip) / unit, rot, identity)
    hips.Children.append(spine)
    for arm, side in (("left", "Left"), ("right", "Right")):
        out = R_LW @ (kin.shoulder_position(arm) - torso) / unit  # lab units
        d_rest = out / np.linalg.norm(out)
        C = Rotation.align_vectors([[1.0, 0.0, 0.0]], [d_rest])[0]
        G = {"upper": [], "fore": []}
        for k in range(len(t)):
            kin.hand_position(arm, q[k, ARMS.index(arm)])
            for key, link in (("upper", f"{arm}_upper_arm"), ("fore", f"{arm}_forearm")):
                R_WB = kin.plant.GetFrameByName(link).CalcPoseInWorld(kin._context).rotation()
                G[key].append(Rotation.from_matrix(R_LW @ R_WB.matrix()) * C)
        G_upper = Rotation.concatenate(G["upper"])
        G_fore = Rotation.concatenate(G["fore"])
        if rotation_noise_deg:
            rng = np.random.default_rng([seed, ARMS.index(arm)])
            sigma = np.radians(rotation_noise_deg)
            G_upper = Rotation.from_rotvec(rng.normal(0, sigma, (len(t), 3))) * G_upper
            G_fore = Rotation.from_rotvec(rng.normal(0, sigma, (len(t), 3))) * G_fore
        if body is not None and body.arm == arm:  # the girdle's shift, in the trunk's axes
            girdle = 0.3 * out + lean.inv().apply(shift @ R_LW.T / unit)
            clavicle = joint(f"{side}Shoulder", 0.3 * out, [*pos, *rot], identity)
            for k, key in enumerate(clavicle.Keyframes):
                key.Position = glm.vec3(*girdle[k])
        else:
            clavicle = joint(f"{side}Shoulder", 0.3 * out, rot, identity)
        upper = joint(f"{side}Arm", 0.7 * out, rot, G_upper.as_quat())
        fore = joint(f"{side}ForeArm", UPPER_ARM_M / unit * d_rest, rot,
                     (G_upper.inv() * G_fore).as_quat())  # fmt: skip
        hand = joint(f"{side}Hand", FOREARM_M / unit * d_rest, rot, identity)
        base = joint(f"{side}FingerBase", 0.4 * HAND_M / unit * d_rest, rot, identity)
        index = joint(f"{side}HandIndex1", 0.3 * HAND_M / unit * d_rest, rot, identity)
        index.EndSite = glm.vec3(*(0.3 * HAND_M / unit * d_rest))
        spine.Children.append(clavicle)
        clavicle.Children.append(upper)
        upper.Children.append(fore)
        fore.Children.append(hand)
        hand.Children.append(base)
        base.Children.append(index)
    writeBvh(str(path), BvhContainer(hips, len(t), 1.0 / rate_hz))
    return path
