"""The report's program-against-baseline summary, on hand-made results."""

from __future__ import annotations

from dataclasses import replace

import pytest
from typed_results import typed

from drake_imit.analysis.report import (
    program_against_baseline,
    program_against_baseline_text,
    table2_markdown,
)


def _candidate(arm: str, j: float, baseline_j: float, feasible: bool, solved=True) -> dict:
    return {
        "arm": arm,
        "gesture": "ipsilateral",
        "J_tot": j,
        "baseline": {"J_tot": baseline_j, "feasible": feasible},
        "program": {"success": solved},
        "gesture_check": {
            "final_to_target_m": 0.012 if arm == "right" else 0.09,
            "final_to_other_dot_m": 0.14,
            "best_reach_m": 0.0 if arm == "right" else 0.047,
            "made": arm == "right",
            "closest_reach_J_tot": None if arm == "right" else j + 0.05,
        },
    }


def _results():
    """Two settings of one right-arm demonstration: the left arm is the mirror arm."""
    candidates = {
        "no_preference": [
            _candidate("left", 0.1, 0.2, False),  # mirror, ratio 0.5
            _candidate("right", 0.3, 0.3, True),  # other, ratio 1.0, no worse
        ],
        "goal_directed": [
            _candidate("left", 0.3, 0.2, False),  # mirror, ratio 1.5, worse
            _candidate("right", 0.2, 0.4, False, solved=False),  # other, ratio 0.5
        ],
    }
    return typed(
        {
            "conditions": [
                {
                    "id": "right-contralateral-dots",
                    "demonstrated_arm": "right",
                    "dots": True,
                    "preferences": {
                        name: {
                            "candidates": cands,
                            "chosen": {
                                k: min(cands, key=lambda c: c["J_tot"])[k]
                                for k in ("arm", "gesture")
                            },
                        }
                        for name, cands in candidates.items()
                    },
                }
            ]
        }
    )


def test_program_against_baseline_splits_mirror_and_other_arm() -> None:
    summary = program_against_baseline(_results())
    assert summary["candidates"] == 4
    assert summary["mean_ratio"] == pytest.approx((0.5 + 1.0 + 1.5 + 0.5) / 4)
    assert summary["mean_ratio_mirror"] == pytest.approx(1.0)
    assert summary["mean_ratio_other"] == pytest.approx(0.75)
    assert summary["at_most_baseline"] == 3
    assert summary["baseline_feasible"] == 1
    assert summary["at_most_feasible_baseline"] == 1
    assert summary["program_feasible"] == 3


def test_table_two_reports_the_program_against_the_baseline() -> None:
    text = table2_markdown(_results())
    assert "## The program against the baseline" in text
    assert program_against_baseline_text(_results())[1:] in text
    assert (
        "The program's reproductions meet every constraint on 3 of 4 candidates, the"
        " baseline's on 1; they cost 12% less than the baseline's on average (J_tot ratio"
        " 0.875; mirror arm about the same, other arm 25% less); they cost no more than the"
        " baseline's on 3 of 4 candidates, and on 1 of the 1 whose baseline meets the program's"
        " constraints."
    ) in text


def test_table_two_says_what_the_robot_does() -> None:
    text = table2_markdown(_results())
    assert "## What the robot does" in text
    # no_preference chose the left arm (J 0.1): 9.0 cm from its target, best reach 4.7 cm
    assert (
        "| right-contralateral-dots | no_preference | left arm, ipsilateral | 9.0 | 4.7 |" in text
    )
    assert (
        "| right-contralateral-dots | goal_directed | right arm, ipsilateral | 1.2 | 0.0 |" in text
    )
    # a gesture not made shows its two costs: the choice's and the motion ending at the reach
    assert "| 14.0 | no | 0.1 / 0.15 |" in text
    assert "| 14.0 | yes | - |" in text


def test_gesture_notes_give_one_summary_line_and_none_when_every_gesture_is_made() -> None:
    from drake_imit.analysis.report import gesture_summary, summary_text
    from drake_imit.reproduction.gesture_check import gesture_notes

    results = _results()
    notes = gesture_notes(results)
    assert [(n.kind, n.setting) for n in notes] == [("gesture_not_made", "no_preference")]
    assert notes[0].numbers["J_tot"] == 0.1
    assert notes[0].numbers["closest_reach_J_tot"] == pytest.approx(0.15)
    results = replace(results.with_records((), notes), scenario="s", seed=1)
    line = gesture_summary(results)
    assert line is not None and line.startswith("gestures: 1 of 2 chosen reproductions")
    printed = summary_text(results)
    assert sum("gesture" in row.lower() for row in printed.splitlines()) == 1
    results = results.with_records((), ())
    assert gesture_summary(results) is None
    assert "gesture" not in summary_text(results).lower()


def test_summary_without_candidates_says_so() -> None:
    empty = typed({"conditions": []})
    assert program_against_baseline(empty)["mean_ratio"] is None
    assert "no candidates" in program_against_baseline_text(empty)


def test_outputs_text_lists_every_file_and_where_to_look_first(tmp_path) -> None:
    from drake_imit.analysis.report import outputs_text

    names = ["figures/fig6_a.png", "figures/fig45_hand_paths.png", "replay.html",
             "table1.md", "table2.md", "table2.csv", "results.json", "extra.txt"]  # fmt: skip
    text = outputs_text([tmp_path / n for n in names], tmp_path)
    lines = text.splitlines()
    assert lines[0] == f"wrote 8 files into {tmp_path}/:"
    assert "figures/" in text and ": 2 files" in text
    for name in (
        "replay.html",
        "table1.md",
        "table2.md",
        "table2.csv",
        "results.json",
        "extra.txt",
    ):
        assert any(line.split()[0].startswith(name) for line in lines[1:-1]), name
    assert lines[-1] == (
        f"look first at {tmp_path}/table2.md, then {tmp_path}/figures/fig45_hand_paths.png,"
        f" then {tmp_path}/replay.html"
    )
