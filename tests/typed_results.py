"""Hand-made results for the readers' tests: a partial ``results.json`` dict completed with
neutral values and read as ``io.results.Results``."""

from __future__ import annotations

from typing import Any

from drake_imit.io.results import Results
from drake_imit.util.results_input import RESULTS_FORMAT, RESULTS_FORMAT_VERSION

CANDIDATE = {
    "arm": "left",
    "gesture": "ipsilateral",
    "goal_costs": [0.0, 0.0, 0.0, 0.0],
    "J_terms": {},
    "J_tot": 0.0,
    "baseline": {"J_tot": 0.0, "feasible": False},
    "program": {"success": True, "status": "converged"},
    "final_hand_m": [0.0, 0.0, 0.0],
    "target_m": [0.0, 0.0, 0.0],
    "target": {},
    "gesture_check": {"made": True},
    "motion": {},
    "trajectory_file": "reproductions/a.csv",
    "joint_trajectory_file": "reproductions/a.joint_trajectory.json",
}
TOP = {
    "format": RESULTS_FORMAT,
    "format_version": RESULTS_FORMAT_VERSION,
    "scenario": "hand-made",
    "scenario_file": None,
    "seed": 0,
    "drake_version": "unknown",
    "timings_s": {"total": 1.0},
    "ramps": {},
    "solver": {},
    "conditions": [],
}


def typed(results: dict[str, Any]) -> Results:
    """``results`` with every field it leaves out given a neutral value, as Results."""
    conditions = []
    for condition in results.get("conditions", []):
        arm, gesture, _ = condition["id"].split("-")
        preferences = {
            name: {
                "alpha": [0.25] * 4,
                "simulation": None,
                **pref,
                "candidates": [{**CANDIDATE, **c} for c in pref["candidates"]],
            }
            for name, pref in condition["preferences"].items()
        }
        conditions.append(
            {
                "demonstrated_arm": arm,
                "gesture": gesture,
                "weights": {},
                **condition,
                "preferences": preferences,
            }
        )
    return Results.from_dict({**TOP, **results, "conditions": conditions})
