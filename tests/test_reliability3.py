"""Issue 37's command-line defects, each a test recorded in the reliability ledger.

Every test here failed at ``ac711b5``: a traceback, a silent result, or a check that
``experiment`` makes and another command did not.
"""

from __future__ import annotations

import contextlib
import io
import subprocess
import sys
from pathlib import Path

import pytest
from reliability import LEDGER, bounded, classify_exit

from drake_imit import cli

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
ENTRY = Path(sys.executable).with_name("drake-imit")


def run_cli(argv: list[str], seconds: float = 120) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with bounded(seconds), contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = cli.main(argv)
        except SystemExit as exit_:
            status = int(exit_.code or 0)
    return status, out.getvalue(), err.getvalue()


def rejected(kind: str, argv: list[str], *names: str) -> str:
    """``argv`` is exit 2 with one line naming each of ``names``; the line."""
    status, _out, err = run_cli(argv)
    outcome = classify_exit(status, err)
    LEDGER.attack(kind, outcome)
    assert outcome == "rejected", err
    line = err.strip().splitlines()[-1]
    assert all(name in line for name in names), line
    return line


def test_kinematics_into_a_closed_pipe_ends_quietly() -> None:
    process = subprocess.Popen(
        [str(ENTRY), "kinematics"], stdout=subprocess.PIPE, stderr=subprocess.PIPE
    )
    process.stdout.close()  # the reader is gone before the first line, as `| true` does
    err = process.stderr.read().decode()
    process.stderr.close()
    status = process.wait(timeout=300)
    behaved = status == 0 and err == ""
    LEDGER.attack("kinematics | head (closed pipe)", "handled" if behaved else "crash")
    assert behaved, (status, err)


REST = "rest_posture_deg = [-25.0, 10.0, 0.0, 115.0]"


@pytest.mark.parametrize(
    ("old", "new", "field"),
    [
        (REST, REST.replace("115.0]", "170.0]"), "robot.rest_posture_deg"),
        ("base_position_m = [-0.30, 0.0, -0.032]", "base_position_m = [-1.5, 0.0, -0.032]", "dots"),
    ],
    ids=["rest past a limit", "no dot reached"],
)
def test_kinematics_refuses_what_the_experiment_refuses(
    tmp_path: Path, old: str, new: str, field: str
) -> None:
    text = (PROBLEMS / "g1.toml").read_text()
    assert old in text
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace(old, new).replace(
            'extends = "bekkering.toml"', f'extends = "{PROBLEMS / "bekkering.toml"}"'
        )
    )
    rejected("kinematics of a set-up experiment refuses", ["kinematics", str(bad)], str(bad), field)
