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
from drake_imit.encoding.demonstrations import (
    Demonstration,
    body_kinematics,
    synthesise_demonstrations,
)
from drake_imit.io.scenario import ARMS, Scenario, load_scenario, scenario_from_dict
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


def marker_motion(
    scenario: Scenario, demo: Demonstration, rate_hz: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Frame times (n,) and markers name -> (n, 3) in W of one demonstration at ``rate_hz``."""
    kin = body_kinematics(scenario.demonstrator, "demonstrator")
    t = sample_times(demo.duration_s, rate_hz)
    q = joints_at(demo, t)
    markers: dict[str, list] = {}
    for i in range(len(t)):
        for a, arm in enumerate(ARMS):
            for name, point in arm_markers(kin, arm, q[i, a]).items():
                markers.setdefault(name, []).append(point)
    out = {name: np.array(points) for name, points in markers.items()}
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
) -> Path:
    """A C3D file (ezc3d) of markers given in W, metres, written in the lab frame in mm."""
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
    c3d.write(str(path))
    return path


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
              rotation_noise_deg: float = 0.0, seed: int = 0) -> Path:  # fmt: skip
    """A CMU-like BVH skeleton (bvhio) whose arms make the demonstration's motion.

    T-pose rest (arms straight out), Hips at the shoulders' mid-point; each arm
    joint's global rotation is the model link's, composed with the constant
    rotation that takes the rest bone direction to the link's x axis;
    ``rotation_noise_deg`` jitters each arm joint's global rotation per frame
    (a random rotation vector of that standard deviation per axis).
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
    identity = np.tile([0.0, 0.0, 0.0, 1.0], (len(t), 1))
    hips = joint("Hips", BVH_LAB.to_lab(torso), ["Xposition", "Yposition", "Zposition", *rot],
                 identity)  # fmt: skip
    spine = joint("Spine1", (0.0, 0.0, 0.0), rot, identity)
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
