"""The hand choices' robustness over drawn demonstrators (``analysis.robustness``)."""

from __future__ import annotations

import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli

from drake_imit.analysis.robustness import (
    FAMILY,
    cells_of,
    draw_demonstrators,
    scaled_body,
    summarise,
)
from drake_imit.encoding.demonstrations import BodyMotion, synthesise_demonstrations
from drake_imit.io.scenario_files import load_scenario, scenario_from_dict
from drake_imit.robot.model_source import resolve_model
from drake_imit.robot.robot_model import body_kinematics


def test_draws_are_reproducible_and_inside_the_family() -> None:
    first, again = draw_demonstrators(30, seed=3), draw_demonstrators(30, seed=3)
    assert first == again and draw_demonstrators(30, seed=4) != first
    for draw in first:
        for name, (low, high) in FAMILY.items():
            assert low <= draw.parameters[name] <= high
    spread = np.ptp([d.parameters["girdle_protraction_m"] for d in first])
    assert spread > 0.03  # the family is explored, not one point


@pytest.mark.parametrize("draws", ["0", "-3", "1001"])
def test_a_draw_count_out_of_range_exits_2(tmp_path: Path, draws: str, capsys) -> None:
    assert run_cli("robustness", "--draws", draws, "--out", str(tmp_path / "r")) == 2
    assert "--draws" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_a_scaled_body_reaches_as_far_as_its_scaled_segments() -> None:
    """Each segment (shoulder-elbow, elbow-wrist, wrist-fingertip) is lengthened by its own
    scale: the straight arm's reach is the scaled lengths' sum (an independent sum of the
    URDF's joint offsets)."""
    scenario = load_scenario()
    text = resolve_model(scenario.demonstrator.model).read_text()
    scales = {"upper_arm_scale": 1.1, "forearm_scale": 0.9, "hand_scale": 1.05}
    lengths = (0.326, 0.256, 0.189)  # the packaged human model's segment offsets (m)
    expected = sum(s * n for s, n in zip(scales.values(), lengths, strict=True))
    with_scaled = scenario_from_dict(dict(scenario.raw), source=scenario.source)
    base = body_kinematics(with_scaled.demonstrator, "demonstrator")
    assert base.reach("left") == pytest.approx(sum(lengths), abs=1e-6)
    with tempfile.TemporaryDirectory() as tmp:
        model = Path(tmp) / "scaled.urdf"
        model.write_text(scaled_body(text, scales, "test"))
        data = dict(scenario.raw)
        data["demonstrator"] = {**data["demonstrator"], "model": str(model)}
        scaled = scenario_from_dict(data, source=scenario.source)
        kin = body_kinematics(scaled.demonstrator, "demonstrator")
        for arm in ("left", "right"):
            assert kin.reach(arm) == pytest.approx(expected, abs=1e-6)


def _noise_free(scenario):
    data = json.loads(json.dumps(scenario.raw))
    data["sensors"].update(joint_noise_deg=0.0, vision_noise_m=0.0)
    data["demonstrations"].update(per_condition=2, arms=["right"], gestures=["contralateral"],
                                  dots=[True])  # fmt: skip
    return scenario_from_dict(data, source=scenario.source)


def test_a_protracting_girdle_and_a_leaning_trunk_are_unseen_by_the_joint_sensors() -> None:
    """With the girdle and trunk moving, the hand still ends at the dot (the camera sees
    it there), while the joint sensors' angles put a fixed-trunk hand short of it by about
    the body's movement: the shoulder carried the hand part of the way."""
    scenario = _noise_free(load_scenario())
    still = synthesise_demonstrations(scenario)
    moving = synthesise_demonstrations(
        scenario, motion=BodyMotion(girdle_protraction_m=0.05, trunk_lean=math.radians(6.0))
    )
    kin = body_kinematics(scenario.demonstrator, "demonstrator")
    for a, b in zip(still, moving, strict=True):
        arm = ("left", "right").index(a.arm)
        seen_a, seen_b = a.hand_positions[-1, arm], b.hand_positions[-1, arm]
        assert np.linalg.norm(seen_a - seen_b) < 0.01  # both end at the dot
        fixed_trunk_end = kin.hand_position(b.arm, b.joint_angles[-1, arm])
        carried = np.linalg.norm(fixed_trunk_end - seen_b)
        assert 0.05 < carried < 0.05 + 0.45 * math.radians(6.0) + 0.02
        assert np.abs(a.joint_angles[-1, arm] - b.joint_angles[-1, arm]).max() > 0.05


def test_the_summary_counts_each_cells_shares_and_margins() -> None:
    """Two synthetic records: the shares and the margin statistics are those of the cells."""

    def results(margin: float) -> dict:
        candidates = [
            {"arm": "left", "J_tot": 0.1,
             "gesture_check": {"made": True, "final_to_target_m": 0.0}},
            {"arm": "right", "J_tot": 0.1 + margin,
             "gesture_check": {"made": False, "final_to_target_m": 0.1}},
        ]  # fmt: skip
        chosen = "left" if margin > 0 else "right"
        return {"conditions": [{"id": "right-contralateral-dots", "demonstrated_arm": "right",
                                "gesture": "contralateral", "dots": True, "preferences": {
                                    "goal_directed": {"candidates": candidates,
                                                      "chosen": {"arm": chosen}}}}]}  # fmt: skip

    records = [{"cells": cells_of(results(m))} for m in (0.05, -0.02)]
    (row,) = summarise(records)
    assert row["paper_arm"] == "right" and row["draws"] == 2
    assert row["mirror_share"] == 0.5 and row["paper_share"] == 0.5
    assert row["made_share"] == 0.5
    assert row["margin_median"] == pytest.approx(0.015)
    assert row["margin_p5"] == pytest.approx(-0.02 + 0.05 * 0.07)


@pytest.mark.slow
def test_the_robustness_command_runs_draws_on_dask_and_reports_every_cell(
    tmp_path: Path, capsys
) -> None:
    out = tmp_path / "robustness"
    assert run_cli("robustness", "--draws", "2", "--out", str(out), "--quiet") == 0
    report = json.loads((out / "robustness.json").read_text())
    assert len(report["records"]) == 2 and not report["failures"]
    assert (out / "robustness.png").read_bytes()[:4] == b"\x89PNG"
    assert "| right-contralateral-dots | goal_directed |" in (out / "robustness.md").read_text()
    assert len(report["summary"]) == 16
    for record in report["records"]:
        for cell in record["cells"]:  # the margin's sign is the choice
            assert (cell["margin"] > 0) == (cell["chosen_arm"] == cell["mirror_arm"])
    assert "robustness.md" in capsys.readouterr().out
