"""What the command line shows a person: help, version, progress bars, which results it uses."""

from __future__ import annotations

import fcntl
import json
import os
import pty
import select
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from drake_imit import __version__
from drake_imit.cli import build_parser, main
from drake_imit.cli_arguments import DEFAULT_RESULTS, EXAMPLES
from drake_imit.io.scenario_files import load_scenario
from drake_imit.util import progress


def _exit_status(args: list[str]) -> int:
    try:
        return main(args)
    except SystemExit as exit_:
        return int(exit_.code or 0)


def test_version_names_the_package_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert _exit_status(["--version"]) == 0
    assert capsys.readouterr().out.strip() == f"drake-imit {__version__}"


def test_every_command_has_an_example_and_its_out_default_in_its_help(
    capsys: pytest.CaptureFixture[str],
) -> None:
    commands = build_parser()._subparsers._group_actions[0].choices  # the registered commands
    assert set(commands) == set(EXAMPLES)
    for name, parser in commands.items():
        text = parser.format_help()
        assert "example:" in text and f"  drake-imit {name}" in text, name
        out = next((a for a in parser._actions if "--out" in a.option_strings), None)
        if out is not None:  # every --out says its default, or that there is none
            expected = f"default: {out.default}" if out.default else "(required)"
            if not out.required and out.default is None:
                expected = "default: no file"
            assert expected in " ".join(out.help.split()), name
    assert _exit_status(["--help"]) == 0
    top = capsys.readouterr().out
    assert all(f"  {lines[0]}\n" in top for lines in EXAMPLES.values())


# -- preference-map: the results it uses ---------------------------------------------


def _hand_made_results(condition_id: str, *, seed: int = 7) -> dict:
    scenario = load_scenario()
    candidates = [
        {"arm": "left", "gesture": "contralateral", "goal_costs": [0.1, 0.2, 0.6, 0.0]},
        {"arm": "right", "gesture": "ipsilateral", "goal_costs": [0.3, 0.3, 0.05, 1.0]},
    ]
    return {
        "scenario": scenario.name,
        "scenario_file": str(scenario.source),
        "seed": seed,
        "conditions": [
            {
                "id": condition_id,
                "preferences": {
                    name: {
                        "alpha": list(alpha),
                        "candidates": candidates,
                        "chosen": {"arm": "left", "gesture": "contralateral"},
                    }
                    for name, alpha in scenario.preferences
                },
            }
        ],
    }


def test_preference_map_reads_the_default_results_when_they_belong_to_the_scenario(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.chdir(tmp_path)
    DEFAULT_RESULTS.parent.mkdir(parents=True)
    DEFAULT_RESULTS.write_text(json.dumps(_hand_made_results("from-the-file")))
    assert _exit_status(["preference-map", "--out", "map"]) == 0
    assert f"using {DEFAULT_RESULTS}" in capsys.readouterr().err
    summary = json.loads((tmp_path / "map" / "preference_map.json").read_text())
    assert [c["id"] for c in summary["conditions"]] == ["from-the-file"]


def test_preference_map_says_it_reruns_when_the_default_results_are_another_scenarios(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import drake_imit.experiment

    class Rerun:  # an experiment whose results (io.results.Results) give this dict
        results = SimpleNamespace(to_dict=lambda: _hand_made_results("rerun"))

    monkeypatch.setattr(drake_imit.experiment, "run_experiment", lambda *a, **k: Rerun())
    monkeypatch.chdir(tmp_path)
    DEFAULT_RESULTS.parent.mkdir(parents=True)
    DEFAULT_RESULTS.write_text(json.dumps(_hand_made_results("stale", seed=8)))
    assert _exit_status(["preference-map", "--out", "map"]) == 0
    err = capsys.readouterr().err
    assert f"not using {DEFAULT_RESULTS} (it is for scenario 'bekkering' seed 8" in err
    assert "running the experiment on bekkering without simulation" in err
    summary = json.loads((tmp_path / "map" / "preference_map.json").read_text())
    assert [c["id"] for c in summary["conditions"]] == ["rerun"]


# -- progress bars: in a terminal, not in a pipe, not with --quiet ---------------------

BAR_SCRIPT = """
import sys, time
from drake_imit.util import progress
progress.configure(quiet="--quiet" in sys.argv)
with progress.bar(4, "work", unit="steps") as advance:
    for _ in range(4):
        time.sleep(0.3)
        advance()
print("finished", file=sys.stderr)
"""


def _run_on_terminal(command: list[str], timeout_s: float = 300.0) -> tuple[int, str]:
    """Run ``command`` with stderr (and stdout) on a pseudo-terminal; its status and output."""
    controller, terminal = pty.openpty()
    fcntl.ioctl(terminal, termios.TIOCSWINSZ, struct.pack("HHHH", 30, 110, 0, 0))  # 110 columns
    env = {**os.environ, "COLUMNS": "100", "DRAKE_IMIT_PROGRESS": "1"}
    process = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=terminal,
                               stderr=terminal, env=env)  # fmt: skip
    os.close(terminal)
    chunks, deadline = [], time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ready, _, _ = select.select([controller], [], [], 0.5)
        if ready:
            try:
                data = os.read(controller, 65536)
            except OSError:  # the terminal closed: the process is done
                break
            if not data:
                break
            chunks.append(data)
        elif process.poll() is not None:
            break
    os.close(controller)
    status = process.wait(timeout=30)
    return status, b"".join(chunks).decode(errors="replace")


def test_progress_bar_is_drawn_on_a_terminal_with_its_eta() -> None:
    status, output = _run_on_terminal([sys.executable, "-c", BAR_SCRIPT])
    assert status == 0, output
    assert "work:" in output and "4/4 steps" in output
    assert "<" in output and "steps/s" in output  # elapsed<remaining, and the rate
    assert "finished" in output


def test_progress_bar_is_silent_in_a_pipe_and_with_quiet() -> None:
    piped = subprocess.run([sys.executable, "-c", BAR_SCRIPT], capture_output=True, text=True,
                           check=True)  # fmt: skip
    assert piped.stderr == "finished\n"
    status, output = _run_on_terminal([sys.executable, "-c", BAR_SCRIPT, "--quiet"])
    assert status == 0 and "work:" not in output and "finished" in output


def test_library_calls_draw_no_bar_unless_asked() -> None:
    assert not progress.enabled()  # nothing configured a command line in this process


SMALL_SCENARIO = """
extends = "{base}"
[demonstrations]
arms = ["right"]
gestures = ["contralateral"]
[solver]
knots = 15
solvers = ["gauss_newton"]
max_time_s = 2.0
"""


@pytest.mark.slow
def test_experiment_shows_its_bars_on_a_terminal_only_and_ends_with_its_outputs(
    tmp_path: Path,
) -> None:
    scenario = tmp_path / "small.toml"
    scenario.write_text(SMALL_SCENARIO.format(base=load_scenario().source))
    command = [sys.executable, "-m", "drake_imit.cli", "experiment", str(scenario),
               "--preference", "goal_directed"]  # fmt: skip
    status, shown = _run_on_terminal([*command, "--out", str(tmp_path / "a")])
    assert status == 0, shown[-3000:]
    for stage in ("reproduction:", "simulation:", "figures:"):
        assert stage in shown, stage
    assert "candidates" in shown and "<" in shown  # count, elapsed<remaining
    # The last lines list the outputs and where to look first.
    tail = shown.strip().splitlines()
    assert tail[-1].startswith(f"look first at {tmp_path / 'a'}/table2.md")
    assert any(line.strip().startswith("replay.html") for line in tail[-8:])
    piped = subprocess.run([*command, "--out", str(tmp_path / "b")], capture_output=True,
                           text=True, check=True)  # fmt: skip
    assert "reproduction:" not in piped.stderr and "\r" not in piped.stderr
    assert piped.stdout.strip().splitlines()[-1].startswith("look first at")


def test_preference_map_refuses_results_of_another_scenario_than_the_one_given(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    results = tmp_path / "results.json"
    results.write_text(json.dumps(_hand_made_results("c")))  # the default scenario's
    args = ["--results", str(results), "--out", str(tmp_path / "map")]
    assert _exit_status(["preference-map", "dots_close", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (
        f"drake-imit: error: {results}: scenario = 'bekkering': expected 'dots_close', the "
        "SCENARIO given (give no SCENARIO to map the file's own)"
    )
    assert not (tmp_path / "map" / "preference_map.json").exists()
    assert _exit_status(["preference-map", "bekkering", *args]) == 0  # the same scenario
    assert _exit_status(["preference-map", *args]) == 0  # no scenario: the file's own


FEEDBACK = """
[[label]]
condition = "{name}"
chosen = {chosen}
[[label.candidates]]
goal_costs = [0.1, 0.1, 0.1, 0.0]
[[label.candidates]]
goal_costs = [0.2, 0.2, 0.2, 1.0]
"""


def test_learn_preference_exits_1_when_the_labels_conflict_and_still_says_which(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    feedback = tmp_path / "feedback.toml"
    feedback.write_text(FEEDBACK.format(name="a", chosen=0))
    assert _exit_status(["learn-preference", str(feedback)]) == 0
    capsys.readouterr()
    feedback.write_text(FEEDBACK.format(name="a", chosen=0) + FEEDBACK.format(name="b", chosen=1))
    out = tmp_path / "alpha.json"
    assert _exit_status(["learn-preference", str(feedback), "--out", str(out)]) == 1
    shown = capsys.readouterr()
    assert "no alpha makes every label the robot's choice" in shown.out
    assert "  label[1] (b)\n" in shown.out  # the index: a condition name may repeat
    assert shown.err == ""  # a result, not an error message
    learned = json.loads(out.read_text())
    assert learned["feasible"] is False and learned["conflicting"] == [1]


def test_preference_map_refused_at_its_input_leaves_no_output_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    not_results = tmp_path / "README.md"
    not_results.write_text("# not a results file\n")
    assert _exit_status(["preference-map", "--results", str(not_results), "--out",
                         str(tmp_path / "map")]) == 2  # fmt: skip
    assert not (tmp_path / "map").exists()
    assert capsys.readouterr().err.startswith(f"drake-imit: error: {not_results}")


def test_preference_map_names_the_results_file_and_the_setting_of_an_alpha_off_the_simplex(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    results = _hand_made_results("c")
    results["conditions"][0]["preferences"]["goal_directed"]["alpha"] = [0.9, 0.9, 0.0, 0.0]
    path = tmp_path / "results.json"
    path.write_text(json.dumps(results))
    assert _exit_status(["preference-map", "--results", str(path), "--out",
                         str(tmp_path / "map")]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert err.startswith(
        f"drake-imit: error: {path}: conditions[0].preferences.goal_directed.alpha = "
    )
    assert "alpha >= 0 with sum(alpha) = 1" in err
