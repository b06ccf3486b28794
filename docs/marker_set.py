"""Draw docs/marker_set.png: the upper-body marker set of `drake-imit import c3d`.

Run: .venv/bin/python docs/marker_set.py (writes docs/marker_set.png beside this file).
The arm is the demonstrator's model (models/human_arms.urdf) at a reaching posture,
seen from the front; the markers are where drake_imit.capture.mocap_ik puts them on the model.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from drake_imit.capture.mocap_ik import ArmPoints, SegmentLengths
from drake_imit.capture.mocap_markers import ACROMION_DROP_M, PRESETS, arm_marker
from drake_imit.robot.robot_model import ArmKinematics


def main() -> Path:
    kin = ArmKinematics("human_arms.urdf")  # torso at the origin, facing +x
    lengths = SegmentLengths(0.326, 0.256, 0.189, 0.07, 0.055)
    posture = np.radians([0.0, 35.0, 0.0, 20.0])  # both arms: abducted, elbows a little bent
    fig, ax = plt.subplots(figsize=(8.0, 4.6))
    ax.add_patch(plt.Rectangle((-0.13, -0.56), 0.26, 0.56, color="0.85", zorder=0))
    ax.add_patch(plt.Circle((0.0, 0.2), 0.1, color="0.85", zorder=0))
    pig = PRESETS["plug-in-gait"]
    for arm in ("left", "right"):
        q = posture
        shoulder = kin.shoulder_position(arm)
        points = ArmPoints.of(arm, lengths).points
        names = ["ELBOW_LAT", "ELBOW_MED", "WRIST_RAD", "WRIST_ULN", "FINGERTIP"]
        p = kin.points_and_jacobian(arm, q, [(f"{arm}_forearm", [points[n] for n in names])])[0]
        elbow = kin.elbow_position(arm, q)
        wrist = 0.5 * (p[2] + p[3])
        chain = np.array([shoulder, elbow, wrist, p[4]])
        # front view: the viewer faces the person (from +x), whose left (+y) is on the right
        ax.plot(chain[:, 1], chain[:, 2], "-", color="0.4", lw=6, solid_capstyle="round")
        acromion = shoulder + np.array([0.0, 0.0, ACROMION_DROP_M])
        marks = {"ACROMION": acromion, **dict(zip(names, p, strict=True))}
        for name, point in marks.items():
            canonical = arm_marker(arm, name)
            ax.plot(point[1], point[2], "o", ms=8, color="tab:red", mec="k", zorder=3)
            other = pig.get(canonical)
            text = canonical + (f" ({other})" if other else "")
            row = names.index(name) + 1 if name in names else 0
            column = 0.62 if arm == "left" else -0.62  # the subject's left is the viewer's right
            ax.annotate(text, (point[1], point[2]), (column, 0.12 - 0.1 * row), fontsize=8,
                        ha="left" if arm == "left" else "right", va="center",
                        arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.6})  # fmt: skip
        ax.plot(shoulder[1], shoulder[2], "+", ms=12, color="k")
        # Plug-in Gait's FIN: on the back of the hand, at the head of the 2nd metacarpal
        knuckle = wrist + 0.45 * (p[4] - wrist)
        ax.plot(knuckle[1], knuckle[2], "s", ms=7, color="tab:blue", mec="k", zorder=3)
        column = 0.62 if arm == "left" else -0.62
        ax.annotate(f"{arm_marker(arm, 'KNUCKLE')} ({pig[arm_marker(arm, 'KNUCKLE')]})",
                    (knuckle[1], knuckle[2]), (column, 0.12 - 0.1 * 6), fontsize=8,
                    ha="left" if arm == "left" else "right", va="center", color="tab:blue",
                    arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.6})  # fmt: skip
    mid = 0.5 * (kin.shoulder_position("left") + kin.shoulder_position("right"))
    thorax = {"C7": (0.06, False), "CLAV": (0.0, True), "STRN": (-0.15, True),
              "T10": (-0.2, False)}  # fmt: skip
    for k, (name, (height, front)) in enumerate(thorax.items()):
        y, z = mid[1] + (0.0 if front else 0.03), mid[2] + height
        ax.plot(y, z, "D", ms=6, mfc="tab:green" if front else "white", mec="tab:green")
        ax.annotate(name, (y, z), (0.2, 0.1 - 0.1 * k), fontsize=8, color="tab:green",
                    va="center", arrowprops={"arrowstyle": "-", "color": "0.6", "lw": 0.6})  # fmt: skip
    ax.text(0, -0.72, "front view of the subject; + = shoulder joint centre "
            f"({ACROMION_DROP_M * 100:.0f} cm below the acromion); (Plug-in Gait name); "
            "square: knuckle (instead of a fingertip); diamonds: thorax (hollow: on the back)",
            ha="center", fontsize=8)  # fmt: skip
    ax.set_aspect("equal")
    ax.set_xlim(-1.05, 1.05)
    ax.set_ylim(-0.76, 0.33)
    ax.axis("off")
    ax.set_title("drake-imit marker set (per arm: acromion, epicondyles, styloids, fingertip"
                 " or knuckle; optional thorax)")  # fmt: skip
    out = Path(__file__).with_name("marker_set.png")
    fig.savefig(out, dpi=110, bbox_inches="tight")
    return out


if __name__ == "__main__":
    print(main())
