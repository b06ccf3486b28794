"""Draw the pipeline's data flow (docs/data_flow.png): ``python docs/data_flow.py``.

One box per stage of ``drake_imit`` (subpackage.module), in the order
``experiment.run_experiment`` calls them, with what passes between them on the arrows.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
from matplotlib.patches import FancyBboxPatch

STAGES = (
    (
        "io.scenario",
        "problems/*.toml -> Scenario (one typed loader: util.schema; checks.setup_checks)",
    ),
    (
        "encoding.demonstrations / .recordings, capture.mocap_*",
        "synthetic demonstrator, a recorded set, or C3D/BVH",
    ),
    (
        "encoding.keypoints, encoding.hmm",
        "inflexion points; left-right HMMs (hmmlearn): fit, forward, Viterbi",
    ),
    (
        "encoding.weights, reproduction.condition_model",
        "ramp f, weights w (Table I), the robot-space reference",
    ),
    ("reproduction.candidates", "per robot arm: the mirrored, mapped hand path and its target"),
    ("reproduction.cost", "goal costs G1..G4, J_tot = alpha . G (eq. 4), Viterbi-aligned"),
    ("reproduction.baseline", "pseudo-inverse IK + null space, gamma descent: the warm start"),
    (
        "reproduction.evaluators, .program; robot.clearance",
        "the terms once; Drake MathematicalProgram: costs, limits, table, torso, end at rest",
    ),
    (
        "reproduction.gauss_newton, .solvers",
        "Gauss-Newton SQP (default, steps by Clarabel), SNOPT, IPOPT, NLopt, scipy",
    ),
    ("reproduction.gesture_check, .trajectory", "does it make its gesture; the 10 ms trajectory"),
    ("experiment: choice", "lowest exact J_tot per preference setting (Table II)"),
    ("checks.simulation", "Drake MultibodyPlant tracks the chosen trajectory"),
    (
        "analysis.report, .figures, .replay",
        "results.json, tables, figures, replay.html, reproductions/",
    ),
)
"""(modules, what the stage does), top to bottom."""

ARROWS = (
    "Scenario",
    "Demonstration (joint angles, hand and dot positions)",
    "EncodedVariable per joint and the hand",
    "EncodedCondition, ConditionReference",
    "Candidate (x2)",
    "J_tot of a joint trajectory",
    "BaselineResult",
    "ReproductionProgram",
    "ProgramResult (knots, exact J_tot)",
    "CandidateOutcome",
    "PreferenceOutcome",
    "SimulationCheck",
)
"""What passes from each stage to the next."""


def draw(path: Path) -> Path:
    """Draw the data flow into ``path`` (PNG)."""
    step = 1.0
    figure, ax = plt.subplots(figsize=(9.0, 0.62 * step * len(STAGES) + 0.6))
    ax.set_xlim(0.0, 10.0)
    ax.set_ylim(-step * len(STAGES) + 0.3, 0.9)
    ax.axis("off")
    for i, (modules, what) in enumerate(STAGES):
        y = -step * i
        box = FancyBboxPatch((0.3, y - 0.3), 9.4, 0.6, boxstyle="round,pad=0.02",
                             facecolor="#eef3fb", edgecolor="#3b6ea8", lw=1.0)  # fmt: skip
        ax.add_patch(box)
        ax.text(0.5, y + 0.08, modules, fontsize=9.5, fontweight="bold", va="center")
        ax.text(0.5, y - 0.16, what, fontsize=8.0, va="center", color="0.25")
        if i < len(ARROWS):
            ax.annotate("", xy=(5.0, y - 0.7), xytext=(5.0, y - 0.3),
                        arrowprops={"arrowstyle": "->", "color": "#3b6ea8"})  # fmt: skip
            ax.text(5.15, y - 0.5, ARROWS[i], fontsize=7.5, va="center", style="italic")
    ax.set_title("drake-imit: the data flow, one stage per box (experiment.py calls them)",
                 fontsize=10)  # fmt: skip
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)
    return path


if __name__ == "__main__":
    print(draw(Path(__file__).with_name("data_flow.png")))
