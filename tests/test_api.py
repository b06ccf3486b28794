"""The Python API a notebook uses (``drake_imit.api``, ``docs/api.md``), as a notebook does."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import drake_imit as di
from drake_imit.util.errors import InputError

KNOTS = 15
"""The override of the notebook-style run (the default scenario has more)."""


def test_importing_the_package_loads_neither_drake_nor_matplotlib_nor_pandas() -> None:
    code = (
        "import sys, drake_imit as di; di.run; di.Run; "
        "print(sorted(m for m in ('pydrake', 'matplotlib', 'pandas') if m in sys.modules))"
    )
    shown = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                           check=True).stdout  # fmt: skip
    assert shown.strip() == "[]"


def test_an_override_is_validated_by_the_scenario_loader() -> None:
    assert di.scenario_with("bekkering", {"solver.knots": 50}).solver.knots == 50
    assert di.scenario_with(None, {"seed": 3}).seed == 3
    with pytest.raises(InputError, match=r"solver\.knots = 0: expected .*200.*overrides"):
        di.scenario_with("bekkering", {"solver.knots": 0})
    with pytest.raises(InputError, match=r"solver\.knotz"):
        di.scenario_with("bekkering", {"solver.knotz": 20})
    with pytest.raises(InputError, match=r"overrides\['dots\[7\]\.position_m'\]"):
        di.scenario_with("bekkering", {"dots[7].position_m": [0.1, 0.1, 0.0]})
    with pytest.raises(InputError, match="preferences"):
        di.run("bekkering", preferences=["no_such_setting"])


@pytest.fixture(scope="module")
def run() -> di.Run:
    """A notebook's run: an override, one setting, no simulation."""
    return di.run("bekkering", overrides={"solver.knots": KNOTS}, preferences=["goal_directed"],
                  simulate=False)  # fmt: skip


@pytest.mark.slow
def test_a_typed_section_overrides_like_its_dotted_keys_and_is_validated_alike() -> None:
    """A section given as its dataclass (class units: radians) is the same scenario as the
    dotted keys of the file (file units: degrees), and a bad value is refused alike."""
    import dataclasses
    import math

    base = di.scenario_with("bekkering")
    for section in ("robot", "sensors", "demonstrations", "ramp", "solver", "dots"):
        assert getattr(di.scenario_with(base, {section: getattr(base, section)}), section) == (
            getattr(base, section)
        ), section
    rest = (math.radians(-20.0), math.radians(10.0), 0.0, math.radians(100.0))
    robot = dataclasses.replace(base.robot, rest_posture=rest)
    typed = di.scenario_with(
        base, {"robot": robot, "solver": dataclasses.replace(base.solver, knots=40)}
    )
    dotted = di.scenario_with(base, {"robot.rest_posture_deg": [-20.0, 10.0, 0.0, 100.0],
                                     "solver.knots": 40})  # fmt: skip
    assert typed.robot == dotted.robot and typed.solver == dotted.solver
    with pytest.raises(InputError, match=r"solver\.knots = 3: expected a whole number"):
        di.scenario_with(base, {"solver": dataclasses.replace(base.solver, knots=3)})


def test_a_notebook_run_gives_table_two_as_a_dataframe(run: di.Run) -> None:
    assert run.results["solver"]["knots"] == KNOTS
    table = run.table2()
    assert len(table) == 16 and set(table["preference"]) == {"goal_directed"}
    for (_condition, _setting), group in table.groupby(["condition", "preference"]):
        assert group["chosen"].sum() == 1
        assert group.loc[group["chosen"], "J_tot"].item() == group["J_tot"].min()
    wide = run.table2(wide=True)
    assert wide.shape == (16, 1)
    candidates = run.candidates()
    assert len(candidates) == 16
    np.testing.assert_allclose(candidates["J_tot"], table["J_tot"])
    alpha = np.asarray(run.scenario.preference("goal_directed"))
    goal_costs = candidates[["G1", "G2", "G3", "G4"]].to_numpy()
    np.testing.assert_allclose(goal_costs @ alpha, candidates["J_tot"], rtol=1e-9)


@pytest.mark.slow
def test_a_trajectory_is_a_piecewise_polynomial_of_both_arms_matching_the_csv(
    run: di.Run, tmp_path: Path
) -> None:
    from drake_imit.reproduction.trajectory import read_trajectory

    condition, setting = "right-contralateral-dots", "goal_directed"
    curve = run.trajectory(condition, setting)
    names = run.joint_names()
    assert curve.rows() == len(names) and curve.start_time() == 0.0
    written = run.write(tmp_path / "out")
    assert tmp_path / "out" / "results.json" in written
    chosen = run.candidate(condition, setting)
    row = next(
        c
        for c in run.results["conditions"]
        if c["id"] == condition
        for c in c["preferences"][setting]["candidates"]
        if c["arm"] == chosen.candidate.arm
    )
    header, data = read_trajectory(tmp_path / "out" / row["trajectory_file"])
    columns = [names.index(h.removesuffix("_rad")) for h in header[1:]]
    np.testing.assert_allclose(curve.value(0.0)[columns, 0], data[0, 1:], atol=1e-6)
    end = curve.end_time()
    assert end == pytest.approx(data[-1, 0])
    np.testing.assert_allclose(curve.value(end)[columns, 0], data[-1, 1:], atol=1e-6)
    # the anatomical curve is the same motion (the URDF map is linear)
    anatomical = run.trajectory(condition, setting, urdf=False)
    assert anatomical.rows() == 8 and run.joint_names(urdf=False)[4] == "right_shoulder_flexion"
    arm = 0 if chosen.candidate.arm == "left" else 1
    np.testing.assert_allclose(anatomical.value(end)[4 * arm : 4 * arm + 4, 0],
                               chosen.trajectory[1][-1], atol=1e-9)  # fmt: skip
    with pytest.raises(InputError, match="condition"):
        run.trajectory("no-such-condition", setting)


@pytest.mark.slow
def test_a_figure_shows_itself_as_a_png(run: di.Run, tmp_path: Path) -> None:
    picture = run.figure("fig45")
    assert picture._repr_png_().startswith(b"\x89PNG")
    assert run.figure("fig6", "left-ipsilateral-dots").save(tmp_path / "f.png").stat().st_size
    with pytest.raises(InputError, match="figure"):
        run.figure("fig99")


@pytest.mark.slow
def test_the_example_of_docs_api_runs(
    run: di.Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """docs/api.md's example, with this module's run standing in for its own (its overrides
    still go through the scenario loader)."""
    import re

    text = (Path(__file__).resolve().parents[1] / "docs" / "api.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, flags=re.DOTALL)
    asked = {}

    def stand_in(scenario=None, **options):
        asked.update(options, scenario=di.scenario_with(scenario, options.get("overrides")))
        return run

    monkeypatch.setattr(di, "run", stand_in)
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/api.md", "exec"), {})
    assert asked["scenario"].solver.knots == 50
    assert (tmp_path / "fig6.png").stat().st_size > 0
    assert (tmp_path / "results_k50" / "results.json").is_file()
