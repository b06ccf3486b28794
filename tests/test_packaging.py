"""An installed drake-imit (a wheel, not the source tree) finds its models and scenarios and
carries its compiled alignment."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

pytestmark = pytest.mark.slow

CHECK = """
import drake_imit, pathlib, sys
from drake_imit.robot.robot_model import ArmKinematics, model_path
from drake_imit.io.scenario_files import load_scenario
assert drake_imit.__file__.startswith(sys.argv[1]), drake_imit.__file__
for name in ("hoap2_arms.urdf", "human_arms.urdf", "package.xml"):
    assert model_path(name).is_file()
scenario = load_scenario()
assert load_scenario("dots_close").dots != scenario.dots
from drake_imit.analysis.sweep_grid import load_sweep
assert len(load_sweep().points) > 1
from drake_imit.encoding import weights
assert weights.fast_alignment is not None  # the wheel carries the compiled alignment
kin = ArmKinematics(scenario.robot.model, base_position_m=scenario.robot.base_position_m)
print(round(kin.reach("left"), 3))
"""


def test_wheel_installs_models_and_problems(tmp_path: Path) -> None:
    wheels, target = tmp_path / "wheels", tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(wheels), str(ROOT)],
        check=True,
        timeout=300,
    )
    (wheel,) = wheels.glob("drake_imit-*.whl")
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(target),
         str(wheel)],
        check=True,
        timeout=300,
    )  # fmt: skip
    # Run from an empty folder with only the installed copy on the path.
    result = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(target)!r})\n" + CHECK,
         str(target)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "0.248"
