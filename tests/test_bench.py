"""The bench and compare-solvers reports: their summaries are computed from their rows."""

from __future__ import annotations

import numpy as np
import pytest

from drake_imit.analysis.bench import bench_summary, fitted_growth
from drake_imit.analysis.compare import RELAXED, compare_summary


def _row(solver, knots, seconds, J, success=True, start="warm"):
    return {
        "solver": solver,
        "knots": knots,
        "start": start,
        "median_s": seconds,
        "J_tot": J,
        "success": success,
    }


def test_bench_summary_compares_the_fastest_successful_drake_solver_with_scipy():
    rows = [
        _row("snopt", 50, 0.004, 0.0101, success=False),  # fastest, but failed
        _row("gauss_newton_surrogate", 50, 0.009, 0.0100),
        _row("ipopt", 50, 0.5, 0.0102),
        _row("scipy", 50, 0.012, 0.0099),
        _row("gauss_newton_surrogate", 50, 0.001, 0.5, start="cold"),  # cold: not compared
        _row("gauss_newton_surrogate", 100, 0.02, 0.0100),
        _row("ipopt", 100, 1.0, 0.0100),
    ]
    summary = bench_summary({"rows": rows})
    assert summary["fastest_drake_at_50"] == {"solver": "gauss_newton_surrogate", "median_s": 0.009}
    assert summary["ratio_to_scipy"] == pytest.approx(0.75)
    # K = 50: gauss_newton_surrogate, ipopt and scipy succeeded; snopt did not
    assert summary["agreement"]["50"]["solvers"] == 3
    assert summary["agreement"]["50"]["spread"] == pytest.approx(0.0003)
    assert summary["agreement"]["100"]["spread"] == pytest.approx(0.0)


def test_like_for_like_summary_times_the_gauss_newton_sqp_against_scipy_on_one_problem():
    def row(solver, seconds, surrogate, knots=50):
        return {**_row(solver, knots, seconds, 0.01), "surrogate": surrogate}

    rows = [
        row("gauss_newton_surrogate", 0.008, 0.0040004),
        row("gauss_newton", 0.015, 0.0090),
        row("scipy", 0.010, 0.0040),
        row("scipy", 0.001, 0.0040, knots=25),  # another K: not compared
    ]
    like = {"rows": rows, "scaling": {"gauss_newton_surrogate": 0.6}, "scaling_knots": {}}
    summary = bench_summary({"rows": [], "like_for_like": like})["like_for_like_at_50"]
    assert summary["gauss_newton_surrogate"]["ratio_to_scipy"] == pytest.approx(0.8)
    assert summary["gauss_newton_surrogate"]["growth"] == 0.6
    assert summary["gauss_newton"]["ratio_to_scipy"] == pytest.approx(1.5)
    assert summary["surrogate_difference"] == pytest.approx(1e-4)


def test_the_like_for_like_program_is_the_problem_scipy_solves(case):
    """On ``BOUNDS_ONLY`` scipy's answer meets every constraint (on the full program it breaks
    the motion rows), and the Gauss-Newton SQP on the same objective finds the same optimum."""
    from drake_imit.analysis.bench import BOUNDS_ONLY, baseline_of, warm_knots
    from drake_imit.reproduction.solvers import solve_program

    candidate = case.candidates[0]
    baseline = baseline_of(case, candidate)
    answers = {}
    for name, options in (("full", {}), ("bounds", BOUNDS_ONLY)):
        program = case.program(candidate, 25, **options)
        warm = warm_knots(program, baseline)
        answers[name] = [
            solve_program(program, solver, warm) for solver in ("scipy", "gauss_newton_surrogate")
        ]
    scipy_full, _ = answers["full"]
    scipy_bounds, gauss_newton = answers["bounds"]
    assert not scipy_full.success  # its answer is not one of the full program
    assert scipy_bounds.success and gauss_newton.success, gauss_newton.status
    assert gauss_newton.solution_surrogate == pytest.approx(
        scipy_bounds.solution_surrogate, rel=1e-5
    )


def test_growth_is_fitted_over_the_runs_that_stopped_before_their_cap():
    cap = 5.0
    rows = [_row("gauss_newton", K, 0.01 * (K / 25) ** 0.6, 0.01) for K in (25, 50, 100, 200)]
    rows += [_row("gauss_newton", 25, 9.0, 0.01, start="cold")]  # cold: not fitted
    rows += [_row("snopt", K, 0.5 * (K / 25) ** 2.5, 0.01) for K in (25, 50)]
    rows += [_row("snopt", 100, cap, 0.02, success=False)]  # stopped by the cap
    rows += [_row("ipopt", 25, 1.0, 0.01), _row("ipopt", 50, 5.02, 0.03, success=False)]
    rows += [_row("scipy", K, 0.005 * K / 25, 0.01, success=False) for K in (25, 100)]
    solvers = ("gauss_newton", "snopt", "ipopt", "scipy")
    slopes, knots = fitted_growth(rows, solvers, cap)
    assert slopes["gauss_newton"] == pytest.approx(0.6)
    assert slopes["snopt"] == pytest.approx(2.5) and knots["snopt"] == [25, 50]
    assert "ipopt" not in slopes  # under its cap at one K only
    assert slopes["scipy"] == pytest.approx(1.0)  # unconstrained, so never "successful"
    assert knots["gauss_newton"] == [25, 50, 100, 200]


def test_compare_summary_counts_successes_gaps_and_feasible_baselines():
    from drake_imit.analysis.compare import MULTI_START, _with_gaps

    def row(case, solver, own, base, feasible, success=True, start="warm"):
        return {
            "case": case,
            "arm": "left",
            "mirror": case == "a",
            "solver": solver,
            "start": start,
            "solution_J_tot": own,
            "baseline_J_tot": base,
            "solution_ratio": own / base,
            "baseline_feasible": feasible,
            "time_s": 0.01,
            "success": success,
            "gap": float("nan"),
        }

    rows = _with_gaps([
        row("a", "gauss_newton", 0.5, 1.0, False),
        row("b", "gauss_newton", 2.0, 1.0, True),
        row("a", "snopt", 0.6, 1.0, False),
        row("b", "snopt", 9.0, 1.0, True, success=False),
        row("a", RELAXED, 0.4, 1.0, True),  # another program: not the best of "a"
        row("b", RELAXED, 0.8, 1.0, True),
        row("a", "nlopt", 0.7, 1.0, False, success=False),
        row("a", MULTI_START, 0.5, 1.0, False, start="10 starts"),
        row("b", MULTI_START, 1.6, 1.0, True, start="10 starts"),
    ])  # fmt: skip
    gaps = {(r["case"], r["solver"]): r["gap"] for r in rows}
    assert gaps["a", "gauss_newton"] == 0.0  # ties with the multi-start
    assert gaps["a", "snopt"] == pytest.approx(0.2)
    assert gaps["b", "gauss_newton"] == pytest.approx(0.25)
    assert np.isnan(gaps["b", "snopt"]) and np.isnan(gaps["a", RELAXED])
    text = "\n".join(compare_summary(rows))
    assert "| nlopt | warm | 0/1 | - | - | - | - |" in text  # no success: nothing to average
    assert f"`{RELAXED}`: mirror arm 0.400 (1), other arm 0.800 (1)." in text
    assert "| gauss_newton | warm | 2/2 | 12.50 % | 25.00 % | 1/2 | 1.250 |" in text
    assert "| snopt | warm | 1/2 | 20.00 % | 20.00 % | 0/2 | 0.600 |" in text
    assert f"| {RELAXED} | warm | 2/2 | - | - | - | 0.600 |" in text
    assert "on 1 of 2 candidates" in text


def test_disagreeing_solvers_are_restarted_from_the_lowest_surrogate_answer(left, monkeypatch):
    """Where the surrogate solvers' answers differ on exact J_tot, each is restarted from the
    one with the lowest surrogate, and a solver of the same program stays at that optimum;
    where they agree, nothing is re-run."""
    from dataclasses import replace

    from drake_imit.analysis import compare
    from drake_imit.analysis.compare import AGREEMENT_TOLERANCE, cross_starts
    from drake_imit.reproduction.solvers import solve_program

    program, warm, _ = left
    starts = []

    def recorded(program, solver, initial_guess, **options):
        starts.append(initial_guess)
        return solve_program(program, solver, initial_guess, **options)

    monkeypatch.setattr(compare, "solve_program", recorded)
    optimum = solve_program(program, "gauss_newton_surrogate", warm)
    assert cross_starts(program, {"gauss_newton_surrogate": optimum, "snopt": optimum}) == []
    # a second answer 1 % higher on both costs (where another solver's run would have ended)
    worse = replace(
        optimum,
        solution_J_tot=optimum.solution_J_tot + 2 * AGREEMENT_TOLERANCE,
        solution_surrogate=1.01 * optimum.solution_surrogate,
        knot_angles=warm,
    )
    rerun = dict(cross_starts(program, {"gauss_newton_surrogate": worse, "snopt": optimum}))
    assert set(rerun) == {"gauss_newton_surrogate", "snopt"}
    assert len(starts) == 2 and all(X is optimum.knot_angles for X in starts)
    for solver, r in rerun.items():
        assert r.success, (solver, r.status)
        assert r.solution_surrogate <= optimum.solution_surrogate * (1 + AGREEMENT_TOLERANCE)


def test_the_experiment_row_is_the_experiments_own_reproduction(default_cases, results):
    """``compare-solvers``' ``EXPERIMENT`` row reproduces a candidate as ``drake-imit
    experiment`` does, gesture check and restart included: the J_tot of ``results.json``
    (here a candidate whose reproduction went on from its closest-reach motion, 34 % below
    the default path's own answer)."""
    from drake_imit.analysis.bench import baseline_of
    from drake_imit.analysis.compare import EXPERIMENT, _experiment_row
    from drake_imit.io.scenario_files import load_scenario

    label = "left-ipsilateral-nodots/no_preference"
    case = default_cases[label]
    candidate = next(c for c in case.candidates if c.arm == "right")
    row = _experiment_row(
        case, label, candidate, load_scenario().solver, baseline_of(case, candidate)
    )
    condition = next(c for c in results["conditions"] if c["id"] == label.split("/")[0])
    entry = next(
        c for c in condition["preferences"]["no_preference"]["candidates"] if c["arm"] == "right"
    )
    assert row["solver"] == EXPERIMENT
    assert row["solution_J_tot"] == pytest.approx(entry["J_tot"], rel=1e-12)
    assert entry["gesture_check"]["restarted"] == row["status"].startswith("went on from")


def test_the_default_path_and_the_experiment_are_measured_against_the_multi_start():
    from drake_imit.analysis.compare import (
        DEFAULT_STARTS,
        EXPERIMENT,
        MULTI_START,
        _against_the_multi_start,
    )

    def row(case, solver, J):
        return {"case": case, "arm": "left", "solver": solver, "solution_J_tot": J}

    rows = [row("a", MULTI_START, 1.0), row("b", MULTI_START, 2.0)]
    rows += [row("a", DEFAULT_STARTS, 1.005), row("b", DEFAULT_STARTS, 2.2)]
    rows += [row("a", EXPERIMENT, 0.9), row("b", EXPERIMENT, 2.0)]
    default, experiment = _against_the_multi_start(rows)
    assert "on 1 of 2, below it on 0, at most +10.00 %" in default
    assert "on 2 of 2, below it on 1, at most +0.00 %" in experiment


def _hand_written_bench_case():
    """The bench's reach written out by hand (the HOAP-2 set-up of problems/bench_hoap2.toml):
    the reference the scenario file must reproduce exactly."""
    from drake_imit.analysis.bench import Case
    from drake_imit.encoding.weights import GoalWeights, RampLimits
    from drake_imit.reproduction.candidates import make_candidates, mirror
    from drake_imit.reproduction.reference import ConditionReference
    from drake_imit.robot.robot_model import ARMS, ArmKinematics

    kin = ArmKinematics("hoap2_arms.urdf", base_position_m=(-0.106, 0.0, 0.03))
    rest = np.radians([20.0, 10.0, 0.0, 80.0])
    dots = np.array([[0.0, 0.09, 0.0], [0.0, -0.09, 0.0]])
    q_end, _ = kin.closest_reach("left", dots[0])
    t = np.linspace(0.0, 1.5, 151)
    s = 0.5 * (1.0 - np.cos(np.pi * t / 1.5))
    Q = rest + s[:, None] * (q_end - rest)
    H = kin.hand_positions("left", Q)
    H[:, 2] += 0.03 * np.sin(np.pi * s)
    reference = ConditionReference(
        condition_id="right-ipsilateral-dots",
        time_s=t,
        joint_reference=Q + s[:, None] * np.array([0.0, -0.08, 0.15, -0.1]),
        hand_reference=H,
        dot_positions=dots,
        dot_reference=H[-1] - dots,
        weights=GoalWeights(np.ones(4), np.ones(3), np.ones((2, 3)), 1.0),
        p_left=1.0,
        joint_ramp=RampLimits(np.radians(1.5), np.radians(40.0)),
        position_ramp=RampLimits(0.01, 0.06),
    )
    rest_hand = {arm: kin.hand_position(arm, rest) for arm in ARMS}
    candidates = make_candidates(mirror(H), "right", rest_hand, dots[0])
    return Case(kin, reference, candidates, rest, np.array([1 / 7, 2 / 7, 4 / 7, 0.0]))


def _assert_same_value(a, b, where):
    """``a`` and ``b`` equal to the bit: arrays, numbers, strings, dataclasses, tuples."""
    import dataclasses

    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        assert type(a) is type(b), where
        for f in dataclasses.fields(a):
            _assert_same_value(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, tuple | list):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same_value(x, y, f"{where}[{i}]")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            _assert_same_value(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, np.ndarray | float | int | np.floating):
        assert np.array_equal(np.asarray(a), np.asarray(b)), where
    else:
        assert a == b, where


def test_the_bench_scenario_file_makes_the_hand_written_bench_case():
    from drake_imit.analysis.bench import synthetic_case

    made, written = synthetic_case(), _hand_written_bench_case()
    _assert_same_value(made.reference, written.reference, "reference")
    _assert_same_value(made.candidates, written.candidates, "candidates")
    _assert_same_value(made.rest_posture, written.rest_posture, "rest_posture")
    _assert_same_value(made.alpha, written.alpha, "alpha")
    assert made.kinematics.model_file == written.kinematics.model_file
    assert np.array_equal(made.kinematics.base_position_m, written.kinematics.base_position_m)
    assert made.kinematics.base_yaw_rad == written.kinematics.base_yaw_rad


def test_a_scenario_without_a_bench_section_is_refused_in_one_line():
    from drake_imit.analysis.bench import synthetic_case
    from drake_imit.util.errors import InputError

    with pytest.raises(InputError, match=r"bench.*\[bench\] section"):
        synthetic_case("bekkering")


@pytest.mark.parametrize(
    ("field", "value"),
    [("target_dot", "blue"), ("condition", "left-sideways-dots"), ("preference", "none")],
)
def test_a_bench_reach_naming_nothing_in_its_scenario_is_refused_by_its_field(field, value):
    from drake_imit.analysis.bench import synthetic_case
    from drake_imit.util.errors import InputError

    with pytest.raises(InputError, match=rf"bench_hoap2.toml: bench\.{field} = '{value}'"):
        synthetic_case(**{field: value})


def test_the_experiment_row_reads_every_stage_of_a_run_and_its_ratios(results):
    """The bench's experiment row from a real run's ``timings_s``: every stage with its
    clock (the CPU ones summed over workers), the totals, and the solves' CPU over the
    baseline's, each an independent division of the run's own numbers."""
    from drake_imit.analysis.bench_stages import RATIO_STAGES, stage_row, stages_markdown
    from drake_imit.outcomes import CPU_STAGES

    timings = results["timings_s"]
    row = stage_row(timings)
    assert set(row["stages"]) == set(timings) - {"total", "cpu_total"}
    for name in ("simulation", "figures", "replay", "optimisation", "gesture_check"):
        assert name in row["stages"], name
    assert {n for n, s in row["stages"].items() if s["clock"] == "cpu"} == CPU_STAGES & set(timings)
    assert row["wall_s"] == timings["total"] and row["cpu_s"] == timings["cpu_total"]
    for name in RATIO_STAGES:
        assert row["ratio_to_baseline_cpu"][name] == pytest.approx(
            timings[name] / timings["baseline"]
        )
    table = "\n".join(stages_markdown(row))
    assert table.count("\n| ") == len(row["stages"]) + 1  # the header and one line per stage
    assert f"| optimisation | {timings['optimisation']:.2f} | cpu |" in table
