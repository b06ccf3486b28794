"""Tests of drake_imit.replay: a self-contained Meshcat page that renders in headless chromium."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import numpy as np
import pytest

from drake_imit.errors import InputError
from drake_imit.replay import write_replay
from drake_imit.robot_model import ArmKinematics
from drake_imit.scenario import Scenario, load_scenario

CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario()


@pytest.fixture(scope="module")
def replay_path(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> Path:
    kin = ArmKinematics(scenario.robot.model, base_position_m=scenario.robot.base_position_m)
    rest = np.asarray(scenario.robot.rest_posture)
    t = np.linspace(0.0, 1.5, 40)
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    motions = []
    for arm, dot in zip(("left", "right"), scenario.dots, strict=True):
        q_touch, _ = kin.closest_reach(arm, dot.position_m)
        motions.append((f"{arm}-to-{dot.name}", arm, t, rest + s[:, None] * (q_touch - rest)))
    both = np.broadcast_to(rest, (len(t), 2, 4)).copy()  # (T, 2, 4): both arms given
    motions.append(("both-at-rest", "left", t, both))
    return write_replay(scenario, motions, tmp_path_factory.mktemp("replay") / "replay.html")


def test_replay_is_one_self_contained_page(replay_path: Path):
    page = replay_path.read_text(encoding="utf-8")
    assert page.lstrip().lower().startswith("<!doctype html") or "<html" in page[:2000].lower()
    assert not re.search(r"<script[^>]*\bsrc\s*=", page, re.IGNORECASE)  # scripts inline
    assert not re.search(r"<link[^>]*href\s*=\s*[\"']https?:", page, re.IGNORECASE)
    assert "left-to-red" in page and "right-to-green" in page and "both-at-rest" in page
    assert "animation" in page.lower()  # the recording is embedded
    assert not list(replay_path.parent.glob(".*.tmp"))  # atomic write left no temp file


def test_malformed_motion_names_its_index(scenario: Scenario, tmp_path: Path):
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(InputError, match=r"motions\[1\]\.joint_angles"):
        write_replay(
            scenario,
            [("ok", "left", t, np.zeros((5, 4))), ("bad", "left", t, np.zeros((5, 3)))],
            tmp_path / "r.html",
        )
    with pytest.raises(InputError, match="motions"):
        write_replay(scenario, [], tmp_path / "r.html")
    assert not (tmp_path / "r.html").exists()


@pytest.mark.browser
@pytest.mark.slow
def test_replay_renders_in_headless_chromium(replay_path: Path, tmp_path: Path):
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} missing: apt-get install -y chromium")
    from PIL import Image  # matplotlib's dependency

    screenshot = tmp_path / "replay.png"
    command = [
        str(CHROMIUM),
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--user-data-dir={tmp_path / 'profile'}",
        "--enable-logging=stderr",
        "--v=0",
        "--window-size=800,600",
        "--virtual-time-budget=3000",
        f"--screenshot={screenshot}",
        replay_path.resolve().as_uri(),
    ]
    run = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    log = run.stdout + run.stderr
    assert run.returncode == 0, log[-2000:]
    console = [line for line in log.splitlines() if "CONSOLE" in line]
    assert not [line for line in console if "Uncaught" in line], console
    pixels = np.asarray(Image.open(screenshot).convert("RGB"), dtype=float)
    assert pixels.shape[:2] == (600, 800)
    assert pixels.std() > 10.0  # not blank: table, robot and dots drawn
    # The dots are drawn: some strongly red pixels (the red dot; nothing else is red).
    red = (pixels[..., 0] > 150) & (pixels[..., 1] < 80) & (pixels[..., 2] < 80)
    assert red.sum() > 5
