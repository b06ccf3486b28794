"""The paper's result, from a real run of ``drake-imit experiment`` (issue 5).

One run of the default scenario (and one of the close-dots variant) per test
session; the tests read its ``results.json`` like any outside script would.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from cli_run import run_cli

from drake_imit.io.results import Results

pytestmark = pytest.mark.slow


@pytest.fixture(scope="session")
def close_results(tmp_path_factory: pytest.TempPathFactory) -> dict:
    out = tmp_path_factory.mktemp("dots_close")
    code = run_cli(
        "experiment", "dots_close", "--out", str(out), "--quiet", "--preference", "goal_directed"
    )
    assert code == 0
    return json.loads((out / "results.json").read_text())


def chosen(results: dict, condition_id: str, preference: str) -> tuple[str, str]:
    for condition in results["conditions"]:
        if condition["id"] == condition_id:
            choice = condition["preferences"][preference]["chosen"]
            return choice["arm"], choice["gesture"]
    raise AssertionError(f"no condition {condition_id}")


MIRROR = {"right": "left", "left": "right"}


@pytest.mark.parametrize("arm", ["right", "left"])
def test_contralateral_demonstration_is_imitated_like_bekkerings_children(
    results: dict, arm: str
) -> None:
    mirror = MIRROR[arm]
    # No preference: mirror imitation, with and without dots.
    assert chosen(results, f"{arm}-contralateral-dots", "no_preference") == (
        mirror,
        "contralateral",
    )
    assert chosen(results, f"{arm}-contralateral-nodots", "no_preference") == (
        mirror,
        "contralateral",
    )
    # Goal-directed: with dots, the closest hand reaches the dot; without, mirror imitation.
    assert chosen(results, f"{arm}-contralateral-dots", "goal_directed") == (arm, "ipsilateral")
    assert chosen(results, f"{arm}-contralateral-nodots", "goal_directed") == (
        mirror,
        "contralateral",
    )


@pytest.mark.parametrize("arm", ["right", "left"])
@pytest.mark.parametrize("dots", ["dots", "nodots"])
@pytest.mark.parametrize("preference", ["no_preference", "goal_directed"])
def test_ipsilateral_demonstrations_are_imitated_in_mirror_fashion(
    results: dict, arm: str, dots: str, preference: str
) -> None:
    assert chosen(results, f"{arm}-ipsilateral-{dots}", preference) == (MIRROR[arm], "ipsilateral")


def test_choice_follows_reachability_not_a_rule(close_results: dict) -> None:
    # With the dots near the mid-line the crossing arm can touch the far dot,
    # so mirror imitation wins under the goal-directed setting too.
    for arm in ("right", "left"):
        assert chosen(close_results, f"{arm}-contralateral-dots", "goal_directed") == (
            MIRROR[arm],
            "contralateral",
        )


def test_j_tot_is_linear_in_alpha_and_goal_costs_lie_in_the_unit_interval(results: dict) -> None:
    for condition in results["conditions"]:
        for pref in condition["preferences"].values():
            alpha = np.array(pref["alpha"])
            for cand in pref["candidates"]:
                G = np.array(cand["goal_costs"])
                assert np.all((G >= 0.0) & (G <= 1.0))
                assert cand["J_tot"] == pytest.approx(float(alpha @ G), abs=1e-12)


def test_each_candidates_per_variable_terms_weighted_by_w_give_its_goal_costs(
    results: dict,
) -> None:
    """results.json alone explains every J_tot: G_g = mean(w_g * J_g) over its 4 + 3 + 6 + 1
    per-variable terms (eq. 4), with the condition's weights."""
    for condition in results["conditions"]:
        w = condition["weights"]
        for pref in condition["preferences"].values():
            for cand in pref["candidates"]:
                J = cand["J_terms"]
                assert len(J["joint"]) == 4 and len(J["hand"]) == 3
                assert np.shape(J["dot"]) == (2, 3)
                G = [
                    np.mean(np.multiply(w["joint"], J["joint"])),
                    np.mean(np.multiply(w["hand"], J["hand"])),
                    np.mean(np.multiply(w["dot"], J["dot"])),
                    w["laterality"] * J["laterality"],
                ]
                np.testing.assert_allclose(G, cand["goal_costs"], rtol=1e-12, atol=1e-15)


def test_chosen_candidate_has_the_lowest_j_tot(results: dict) -> None:
    for condition in results["conditions"]:
        for pref in condition["preferences"].values():
            best = min(pref["candidates"], key=lambda c: c["J_tot"])
            assert best["arm"] == pref["chosen"]["arm"]


def test_baseline_gamma_stays_in_range_and_program_never_loses_to_a_valid_baseline(
    results: dict,
) -> None:
    for condition in results["conditions"]:
        for pref in condition["preferences"].values():
            for cand in pref["candidates"]:
                assert 0.0 <= cand["baseline"]["gamma"] <= 1.0
                if cand["baseline"]["feasible"]:  # one through the table is no reproduction
                    assert cand["J_tot"] <= cand["baseline"]["J_tot"] + 1e-12
                else:  # (none ends at rest: the held end is a constraint of the program)
                    assert not cand["program"]["used_warm_start"], cand["program"]


def test_table_one_weights_match_the_paper_within_tolerance(results: dict) -> None:
    from drake_imit.encoding.weights import PAPER_TABLE_I, mean_weights

    ours = mean_weights(Results.from_dict(results).conditions, dots=True)
    for kind in ("joint", "hand"):
        np.testing.assert_allclose(ours[kind], PAPER_TABLE_I[kind], atol=0.15)
    np.testing.assert_allclose(ours["dot"], 1.0, atol=0.01)
    assert ours["laterality"] == [1.0]
    without = mean_weights(Results.from_dict(results).conditions, dots=False)
    assert without["dot"] == [0.0] * 6


def test_goal_directed_reach_touches_the_dot(results: dict) -> None:
    for arm in ("right", "left"):
        condition = next(c for c in results["conditions"] if c["id"] == f"{arm}-contralateral-dots")
        pref = condition["preferences"]["goal_directed"]
        best = min(pref["candidates"], key=lambda c: c["J_tot"])
        # The program's reach ends within 1.5 cm of the dot (issue 17: eq. 4's dead zone
        # is 1 cm per coordinate, so it does not aim closer) ...
        reach_error = np.linalg.norm(np.subtract(best["final_hand_m"], best["target_m"]))
        assert reach_error < 0.015
        # ... and the simulated robot ends within 2 cm of it (issue 7).
        sim = pref["simulation"]
        assert sim["final_hand_dot_distance_m"] < 0.02
        assert sim["collision_free"] and sim["joint_limits_respected"]


def test_every_output_is_written(default_run: Path, results: dict) -> None:
    for name in ("results.json", "table1.md", "table2.md", "table2.csv"):
        assert (default_run / name).stat().st_size > 0
    assert not list(default_run.glob("**/.*.tmp"))
    assert set(results["timings_s"]) >= {"total", "encoding", "baseline", "program"}
    from importlib.metadata import version

    assert results["drake_version"] == version("drake")  # pydrake has no __version__
    from drake_imit.experiment import calibrated_ramps
    from drake_imit.io.scenario_files import load_scenario

    scenario = load_scenario()
    ramps = calibrated_ramps(scenario)  # the file alone says what the costs were made with
    assert results["ramps"]["position_m"]["sigma_max"] == ramps.position.sigma_max
    assert results["ramps"]["joint_rad"]["sigma_min"] == ramps.joint.sigma_min
    assert results["solver"]["knots"] == scenario.solver.knots
    # the shipped set-up works: no real problem; the gestures eq. 4 prefers not to make are
    # notes, each with its two costs
    assert results["warnings"] == [], results["warnings"]
    assert (results["format"], results["format_version"]) == ("drake-imit-results", 3)
    for note in results["gesture_notes"]:
        assert note["kind"] == "gesture_not_made", note
        condition = Results.from_dict(results).condition(note["condition"])
        chosen = condition.preferences[note["setting"]].chosen_candidate
        assert not chosen.gesture_check["made"]
        assert note["numbers"]["J_tot"] == chosen.J_tot
        stored = chosen.gesture_check["closest_reach_J_tot"]
        assert note["numbers"]["closest_reach_J_tot"] in (None, stored)


def test_the_default_run_prints_no_warning_and_one_line_about_gestures(
    default_terminal: dict[str, str], results: dict
) -> None:
    printed = default_terminal["stdout"] + default_terminal["stderr"]
    assert "warning" not in printed.lower(), printed
    about_gestures = [  # (the timings line names the stage gesture_check)
        line for line in printed.splitlines()
        if "gesture" in line.lower() and not line.startswith("time ")
    ]  # fmt: skip
    assert len(about_gestures) <= 1, about_gestures
    if results["gesture_notes"]:
        assert f"{len(results['gesture_notes'])} of 16 chosen" in about_gestures[0]
    assert "wrote " in default_terminal["stdout"]  # the list of files follows at once


def test_a_real_problem_is_printed_as_a_warning_and_stored_as_a_record(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from drake_imit.checks import setup_checks

    # every chosen motion now presses on the table "too hard": a problem the run must show
    monkeypatch.setattr(setup_checks, "MAX_PLAUSIBLE_TABLE_FORCE_N", -1.0)
    out = tmp_path / "out"
    assert run_cli("experiment", "--out", str(out), "--quiet", "--preference", "goal_directed") == 0
    err = capsys.readouterr().err
    stored = json.loads((out / "results.json").read_text())["warnings"]
    assert len(stored) == 8 and {w["kind"] for w in stored} == {"table_force"}
    for warning in stored:
        assert warning["setting"] == "goal_directed" and warning["condition"]
        assert warning["numbers"]["limit_n"] == -1.0
        assert f"drake-imit: warning: {warning['message']}" in err


@pytest.mark.parametrize(
    "args",
    [
        ["experiment", "no/such/scenario.toml"],
        ["experiment", "--preference", "goal_directd"],
        ["experiment", "--solver", "magic"],
        ["experiment", "--demos", "no/such/folder"],
    ],
)
def test_bad_cli_input_exits_2_with_one_line(
    args: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    code = run_cli(*args, "--out", str(tmp_path / "out"))
    err = capsys.readouterr().err.strip()
    assert code == 2
    assert len(err.splitlines()) == 1 and err.startswith("drake-imit: error:")
    assert not (tmp_path / "out" / "results.json").exists()


def test_unwritable_output_folder_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    code = run_cli("experiment", "--out", str(blocker / "out"))
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "output folder's parent" in err and "is a file, not a folder" in err


def _without_timings(obj):
    """A results dict with its wall-clock fields removed (they differ run to run)."""
    if isinstance(obj, dict):
        return {
            k: _without_timings(v)
            for k, v in obj.items()
            if k not in ("timings_s", "time_s", "solve_time_s", "wall_time_s", "scenario_file")
        }
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


def test_recorded_demonstrations_give_the_same_results_as_synthesised_ones(
    tmp_path: Path,
) -> None:
    from drake_imit.io.scenario import default_scenario_path

    small = tmp_path / "small.toml"
    small.write_text(
        f'extends = "{default_scenario_path()}"\nname = "small"\n'
        '[demonstrations]\narms = ["right"]\ngestures = ["contralateral"]\n'
    )
    demos, direct, recorded = tmp_path / "demos", tmp_path / "direct", tmp_path / "recorded"
    assert run_cli("demonstrate", str(small), "--out", str(demos)) == 0
    assert run_cli("experiment", str(small), "--out", str(direct), "--quiet") == 0
    args = ("experiment", str(small), "--demos", str(demos), "--out", str(recorded), "--quiet")
    assert run_cli(*args) == 0
    a = json.loads((direct / "results.json").read_text())
    b = json.loads((recorded / "results.json").read_text())
    assert _without_timings(a) == _without_timings(b)


def test_alpha_learned_from_the_goal_directed_choices_reproduces_them(
    results: dict, tmp_path: Path
) -> None:
    from drake_imit.analysis.preference_geometry import choose
    from drake_imit.analysis.preference_learning import labels_from_results

    labels = labels_from_results(Results.from_dict(results), "goal_directed")
    lines = []
    for label in labels:
        lines += [f'[[label]]\ncondition = "{label.condition}"\nchosen = {label.chosen}']
        for costs in label.goal_costs:
            lines += ["[[label.candidates]]", f"goal_costs = {[float(g) for g in costs]}"]
    feedback = tmp_path / "feedback.toml"
    feedback.write_text("\n".join(lines) + "\n")
    out = tmp_path / "alpha.json"
    assert run_cli("learn-preference", str(feedback), "--out", str(out)) == 0
    learned = json.loads(out.read_text())
    alpha = np.array(learned["alpha"])
    assert learned["feasible"] and learned["margin"] > 0
    assert np.all(alpha >= -1e-12) and abs(alpha.sum() - 1.0) < 1e-9
    for label in labels:
        assert choose(label.goal_costs, alpha) == label.chosen


def test_alpha_is_learned_from_labels_on_the_stored_goal_costs(
    default_run: Path, results: dict, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """``learn-preference --results FILE --label COND:SETTING=ARM``: the goal-directed
    choices, labelled by arm only, are learned back from the file's own G."""
    from drake_imit.analysis.preference_geometry import choose

    results_file = str(default_run / "results.json")
    labels = [
        f"{c['id']}:goal_directed={c['preferences']['goal_directed']['chosen']['arm']}"
        for c in results["conditions"]
    ]
    out = tmp_path / "alpha.json"
    args = ["learn-preference", "--results", results_file, "--out", str(out)]
    assert run_cli(*args, *(x for label in labels for x in ("--label", label))) == 0
    alpha = np.array(json.loads(out.read_text())["alpha"])
    for condition in results["conditions"]:
        pref = condition["preferences"]["goal_directed"]
        costs = [c["goal_costs"] for c in pref["candidates"]]
        chosen = [c["arm"] for c in pref["candidates"]].index(pref["chosen"]["arm"])
        assert choose(costs, alpha) == chosen, condition["id"]
    capsys.readouterr()
    # a label no candidate has, and a label without --results, are one-line input errors
    bad = labels[0].rsplit("=", 1)[0] + "=middle"
    assert run_cli("learn-preference", "--results", results_file, "--label", bad) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--label" in err and "middle" in err
    assert run_cli("learn-preference", "--label", labels[0]) == 2
    assert "--results FILE and at least one --label" in capsys.readouterr().err
    assert run_cli("learn-preference", "--results", results_file, "--label", "x:y=left") == 2
    assert "a condition of the file" in capsys.readouterr().err


def test_preference_map_command_writes_the_margins(default_run: Path, tmp_path: Path) -> None:
    out = tmp_path / "map"
    args = ("preference-map", "--results", str(default_run / "results.json"), "--out", str(out))
    assert run_cli(*args) == 0
    summary = json.loads((out / "preference_map.json").read_text())
    assert len(summary["conditions"]) == 8
    from drake_imit.analysis.preference_geometry import flip_margin

    results = json.loads((default_run / "results.json").read_text())
    for condition, stored in zip(summary["conditions"], results["conditions"], strict=True):
        for name, setting in condition["settings"].items():
            assert setting["flip_margin"] is None or setting["flip_margin"] >= 0.0
            # the margin follows from the goal costs stored beside it, the setting's own
            own = [c["goal_costs"] for c in stored["preferences"][name]["candidates"]]
            assert setting["goal_costs"] == own
            again = flip_margin(np.asarray(own), np.asarray(setting["alpha"])).distance
            assert (None if np.isinf(again) else again) == setting["flip_margin"]  # inf: null
    assert (out / "preference_map_right-contralateral-dots.png").stat().st_size > 10_000


def test_hand_choice_is_invariant_to_a_rigid_shift_of_the_whole_scene() -> None:
    from drake_imit.experiment import run_experiment
    from drake_imit.io.scenario_files import load_scenario, scenario_from_dict

    base = load_scenario()
    data = dict(base.raw)
    data["demonstrations"] = {
        **data["demonstrations"],
        "arms": ["right"],
        "gestures": ["contralateral"],
    }
    shift = np.array([0.13, -0.07, 0.0])
    moved = dict(data)
    for body in ("robot", "demonstrator"):
        position = np.array(data[body]["base_position_m"]) + shift
        moved[body] = {**data[body], "base_position_m": position.tolist()}
    moved["table"] = {
        **data["table"],
        "centre_m": (np.array(data["table"].get("centre_m", [0.0, 0.0])) + shift[:2]).tolist(),
    }
    moved["dots"] = [
        {**dot, "position_m": (np.array(dot["position_m"]) + shift).tolist()}
        for dot in data["dots"]
    ]
    runs = [
        run_experiment(scenario_from_dict(d, source=base.source), simulate=False).results.to_dict()
        for d in (data, moved)
    ]
    for a, b in zip(runs[0]["conditions"], runs[1]["conditions"], strict=True):
        for name in a["preferences"]:
            pa, pb = a["preferences"][name], b["preferences"][name]
            assert pa["chosen"] == pb["chosen"], (a["id"], name)
            for ca, cb in zip(pa["candidates"], pb["candidates"], strict=True):
                np.testing.assert_allclose(ca["goal_costs"], cb["goal_costs"], atol=0.02)


TRACKING_BOUND_RAD = 0.2
"""Largest tracking error of a simulated reproduction. A reach that ends on the table
has its fingertip commanded up to 2 mm into the table top; while the hand rests or slides
there (the goal-directed reproduction of left-contralateral-dots slides 8 cm along the
table top at about 6 N) the contact and its friction hold the arm back, so the error is
the contact's deflection, not drift: away from the table it is under
``FREE_TRACKING_BOUND_RAD``."""

FREE_TRACKING_BOUND_RAD = 0.01
"""Largest tracking error of a simulated reproduction away from table contact
(``max_free_tracking_error_rad``): the controller's own error, 0.6 deg."""


def test_every_chosen_reproduction_passes_the_simulation_checks(results: dict) -> None:
    for condition in results["conditions"]:
        for name, pref in condition["preferences"].items():
            sim = pref["simulation"]
            where = f"{condition['id']}/{name}"
            assert sim["collision_free"], where
            assert sim["joint_limits_respected"], where
            assert sim["max_tracking_error_rad"] < TRACKING_BOUND_RAD, (where, sim)
            assert sim["max_free_tracking_error_rad"] < FREE_TRACKING_BOUND_RAD, (where, sim)
            if condition["dots"] and pref["chosen"]["gesture"] == "ipsilateral":
                chosen = next(c for c in pref["candidates"] if c["arm"] == pref["chosen"]["arm"])
                check = chosen["gesture_check"]
                if check["made"]:  # the motion touches the dot: so must its simulation
                    assert sim["touched_table_near_dot"], (where, sim)
                else:  # eq. 4 prefers stopping short (no preference): it says so, with costs
                    assert check["closest_reach_J_tot"] >= chosen["J_tot"], (where, check)
