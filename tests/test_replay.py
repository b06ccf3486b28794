"""Tests of analysis.replay: a self-contained Meshcat page that renders in headless chromium."""

from __future__ import annotations

import html
import json
import re
import subprocess
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from drake_imit.analysis.replay import (
    DEMONSTRATOR_TRACE_RGBA,
    ROBOT_TRACE_RGBA,
    TRACES_PATH,
    ReplayClip,
    scene_paths,
    write_replay,
)
from drake_imit.io.scenario import Scenario
from drake_imit.io.scenario_files import load_scenario
from drake_imit.robot.robot_model import ArmKinematics
from drake_imit.util.errors import InputError

CHROMIUM = Path("/usr/bin/chromium")


@pytest.fixture(scope="module")
def scenario() -> Scenario:
    return load_scenario()


def set_up(scenario: Scenario) -> tuple:
    """What the replay takes of a scenario: the robot, the demonstrator, the table and dots."""
    return scenario.robot, scenario.demonstrator, scenario.scene


@pytest.fixture(scope="module")
def replay_path(scenario: Scenario, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two clips with the demonstrator reaching across the table, then two robot-only motions."""
    kin = ArmKinematics(scenario.robot.model, base_position_m=scenario.robot.base_position_m)
    human = ArmKinematics(
        scenario.demonstrator.model,
        base_position_m=scenario.demonstrator.base_position_m,
        base_yaw_rad=scenario.demonstrator.base_yaw,
    )
    rest = np.asarray(scenario.robot.rest_posture)
    human_rest = np.asarray(scenario.demonstrator.rest_posture)
    t = np.linspace(0.0, 1.5, 40)
    s = 0.5 - 0.5 * np.cos(np.pi * t / t[-1])
    motions: list = []
    for arm, dot, other in zip(("left", "right"), scenario.dots, scenario.dots[::-1], strict=True):
        q_touch, _ = kin.closest_reach(arm, dot.position_m)
        h_touch, _ = human.closest_reach(arm, other.position_m)  # the dot on its own side
        motions.append(
            ReplayClip(
                condition=f"{arm}-to-{dot.name}",
                setting="goal_directed",
                robot_arm=arm,
                robot_gesture="ipsilateral",
                time_s=t,
                robot_angles=rest + s[:, None] * (q_touch - rest),
                demonstrator_arm=arm,
                demonstrator_time_s=t,
                demonstrator_angles=human_rest + s[:, None] * (h_touch - human_rest),
            )
        )
    q_touch, _ = kin.closest_reach("left", scenario.dots[0].position_m)
    motions.append(("robot-only", "left", t, rest + s[:, None] * (q_touch - rest)))
    both = np.broadcast_to(rest, (len(t), 2, 4)).copy()  # (T, 2, 4): both arms given
    motions.append(("both-at-rest", "left", t, both))
    out = tmp_path_factory.mktemp("replay") / "replay.html"
    return write_replay(*set_up(scenario), motions, out, name=scenario.name)


def test_replay_is_one_self_contained_page(replay_path: Path):
    page = replay_path.read_text(encoding="utf-8")
    assert page.lstrip().lower().startswith("<!doctype html") or "<html" in page[:2000].lower()
    assert not re.search(r"<script[^>]*\bsrc\s*=", page, re.IGNORECASE)  # scripts inline
    assert not re.search(r"<link[^>]*href\s*=\s*[\"']https?:", page, re.IGNORECASE)
    assert "left-to-red" in page and "right-to-green" in page and "both-at-rest" in page
    assert "robot: left arm, ipsilateral; demonstrator: left arm" in page
    assert 'robot: left arm"' in page  # a robot-only motion names no demonstrator
    assert "animation" in page.lower()  # the recording is embedded
    assert not list(replay_path.parent.glob(".*.tmp"))  # atomic write left no temp file


def test_malformed_motion_names_its_index(scenario: Scenario, tmp_path: Path):
    t = np.linspace(0.0, 1.0, 5)
    with pytest.raises(InputError, match=r"motions\[1\]\.robot_angles"):
        write_replay(
            *set_up(scenario),
            [("ok", "left", t, np.zeros((5, 4))), ("bad", "left", t, np.zeros((5, 3)))],
            tmp_path / "r.html",
        )
    clip = ReplayClip("c", "s", "left", t, np.zeros((5, 4)), demonstrator_arm="right",
                      demonstrator_time_s=t, demonstrator_angles=np.zeros((4, 4)))  # fmt: skip
    with pytest.raises(InputError, match=r"motions\[0\]\.demonstrator_angles = \(4, 4\)"):
        write_replay(*set_up(scenario), [clip], tmp_path / "r.html")
    with pytest.raises(InputError, match=r"motions\[0\]\.demonstrator_arm = 'middle'"):
        write_replay(
            *set_up(scenario), [replace(clip, demonstrator_arm="middle")], tmp_path / "r.html"
        )
    with pytest.raises(InputError, match="motions"):
        write_replay(*set_up(scenario), [], tmp_path / "r.html")
    assert not (tmp_path / "r.html").exists()


def _chromium(page: str, tmp_path: Path, *extra: str) -> str:
    """Run headless chromium on ``page`` (a file URI with its fragment); its stdout."""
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
        *extra,
        page,
    ]
    run = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    log = run.stdout + run.stderr
    assert run.returncode == 0, log[-2000:]
    console = [line for line in log.splitlines() if "CONSOLE" in line]
    assert not [line for line in console if "Uncaught" in line], console
    return run.stdout


def _pixels(page: str, tmp_path: Path, name: str) -> np.ndarray:
    from PIL import Image  # matplotlib's dependency

    screenshot = tmp_path / f"{name}.png"
    _chromium(page, tmp_path, f"--screenshot={screenshot}")
    pixels = np.asarray(Image.open(screenshot).convert("RGB"), dtype=float)
    assert pixels.shape[:2] == (600, 800)
    return pixels


def _count(pixels: np.ndarray, rgb: tuple[float, ...], tolerance: float = 40.0) -> int:
    """Pixels within ``tolerance`` (0-255 per channel) of a colour given in 0-1."""
    target = 255.0 * np.asarray(rgb[:3])
    return int(np.all(np.abs(pixels - target) < tolerance, axis=-1).sum())


@pytest.mark.browser
@pytest.mark.slow
def test_replay_renders_demonstrator_robot_and_growing_traces(
    scenario: Scenario, replay_path: Path, tmp_path: Path
):
    """Screenshots 0.3 s, 0.9 s and 1.5 s into the first clip (paused there by the fragment)."""
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} missing: apt-get install -y chromium")
    uri = replay_path.resolve().as_uri()
    shots = [_pixels(f"{uri}#clip=0&t={t}", tmp_path, f"t{t}") for t in (0.3, 0.9, 1.5)]
    # The red dot (nothing else is red) before the robot's hand covers it.
    red = (shots[0][..., 0] > 150) & (shots[0][..., 1] < 80) & (shots[0][..., 2] < 80)
    assert red.sum() > 5
    for pixels in shots:
        assert pixels.std() > 10.0  # not blank
        # The demonstrator: its shirt and its skin.
        assert _count(pixels, (0.30, 0.55, 0.35)) > 2000  # the shirt: a large part of the view
        assert _count(pixels, (0.90, 0.72, 0.60), 30.0) > 500  # arms and hands
    # Both traces are drawn and grow as the hands move.
    robot = [_count(p, ROBOT_TRACE_RGBA, 60.0) for p in shots]
    human = [_count(p, DEMONSTRATOR_TRACE_RGBA, 50.0) for p in shots]
    # (the legend's swatch of each colour, a 9-pixel disc, is in every shot)
    assert robot[0] < robot[1] < robot[2] and robot[2] > robot[0] + 40, robot
    # (from the robot's side the demonstrator's forearm covers part of its own trace: a
    # smaller growth in pixels than from behind the robot, still over a hundred)
    assert human[0] < human[1] < human[2] and human[2] > human[0] + 100, human


SCENE_PROBE = """<script>
window.setTimeout(function probe() {
  // on a loaded machine the fragment's clip and time may land later: look again, briefly
  const shown = document.getElementById("drake-imit-clock").textContent;
  window.probeTries = (window.probeTries || 0) + 1;
  if (!shown.startsWith("t = 0.80") && window.probeTries < 12) {
    window.setTimeout(probe, 100);
    return;
  }
  function node(path) {
    let here = viewer.scene_tree;
    for (const name of path.split("/").filter(Boolean)) {
      here = here.children[name];
      if (here === undefined) return null;
    }
    return here;
  }
  function leaves(n) {
    const names = Object.keys(n.children);
    return names.length === 0 ? 1 : names.reduce((s, k) => s + leaves(n.children[k]), 0);
  }
  const legend = document.getElementById("drake-imit-legend").getBoundingClientRect();
  const found = {  // (not "probe": that name would shadow the function the retry calls)
    paths: PATHS.map(p => node(p) === null ? 0 : leaves(node(p))),
    legend_fraction: legend.width * legend.height / (window.innerWidth * window.innerHeight),
    clock: document.getElementById("drake-imit-clock").textContent,
    legend: document.getElementById("drake-imit-legend").innerText,
  };
  const out = document.createElement("pre");
  out.id = "probe";
  out.textContent = JSON.stringify(found);
  document.body.appendChild(out);
}, 1500);
</script>"""


@pytest.mark.browser
@pytest.mark.slow
def test_replay_scene_tree_holds_both_bodies_and_traces_and_legend_is_compact(
    scenario: Scenario, replay_path: Path, tmp_path: Path
):
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} missing: apt-get install -y chromium")
    bodies = scene_paths(*set_up(scenario))
    paths = [bodies["robot"], bodies["demonstrator"], f"{TRACES_PATH}/clip0/robot",
             f"{TRACES_PATH}/clip0/demonstrator", f"{TRACES_PATH}/clip2/demonstrator"]  # fmt: skip
    probed = tmp_path / "probed.html"
    probe = SCENE_PROBE.replace("PATHS", json.dumps(paths))
    probed.write_text(replay_path.read_text().replace("</body>", probe + "</body>", 1))
    dom = _chromium(probed.as_uri() + "#clip=1&t=0.8", tmp_path, "--dump-dom")
    found = re.search(r'<pre id="probe">(.*?)</pre>', dom, re.DOTALL)
    assert found, dom[-2000:]
    probe = json.loads(html.unescape(found.group(1)))
    robot, demonstrator, robot_trace, human_trace, robot_only = probe["paths"]
    assert robot >= 8 and demonstrator >= 8  # the bodies' links
    assert robot_trace >= 4 and human_trace >= 10  # a sphere every 5 mm (robot) or 1 cm of path
    assert robot_only == 0  # a robot-only motion has no demonstrator trace
    assert probe["clock"] == "t = 0.80 s / 1.50 s"
    assert probe["legend_fraction"] <= 0.2, probe
    legend = probe["legend"]
    assert "right-to-green" in legend and "goal_directed" in legend
    assert "robot: right arm, ipsilateral; demonstrator: right arm" in legend
    assert legend.count("right-to-green") == 1  # shown once: in the selector, not again


def _in_view(camera: np.ndarray, target: np.ndarray, point: np.ndarray, aspect: float) -> bool:
    """Whether ``point`` lies inside a perspective camera at ``camera`` looking at ``target``
    with Meshcat's vertical field of view and ``aspect`` (width / height), with 5 % to spare."""
    from drake_imit.analysis.replay import CAMERA_FOV_DEG

    look = (target - camera) / np.linalg.norm(target - camera)
    right = np.cross(look, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, look)
    d = point - camera
    depth = d @ look
    half = np.tan(np.radians(CAMERA_FOV_DEG) / 2) * 0.95
    return depth > 0 and abs(d @ up) / depth < half and abs(d @ right) / depth < half * aspect


def test_the_camera_frames_the_robot_in_front_the_dots_and_the_whole_demonstrator(
    scenario: Scenario,
) -> None:
    from pydrake.systems.framework import DiagramBuilder

    from drake_imit.analysis.replay import _Scene, camera_pose

    robot, demonstrator, scene = set_up(scenario)
    bodies = _Scene({"robot": robot, "demonstrator": demonstrator}, scene, DiagramBuilder())
    heights = bodies.height_m("robot"), bodies.height_m("demonstrator")
    camera, target = camera_pose(robot, demonstrator, scene, *heights)
    p_robot = np.asarray(robot.base_position_m)
    p_human = np.asarray(demonstrator.base_position_m)
    assert heights[1] > 0.6  # the demonstrator's head sphere's top, above its shoulders
    head = np.array([*p_human[:2], heights[1]])
    points = [head, p_human, p_robot, *(np.asarray(d.position_m) for d in scene.dots)]
    assert all(_in_view(camera, target, p, 800 / 600) for p in points)  # the test's window
    # the robot nearer the camera than the demonstrator (in front); the camera at its side
    # more than behind it, and above: its torso does not stand between it and its hands
    assert np.linalg.norm(camera - p_robot) < np.linalg.norm(camera - p_human)
    yaw = robot.base_yaw
    offset = camera - p_robot
    sideways = abs(offset @ np.array([np.sin(yaw), -np.cos(yaw), 0.0]))
    behind = -(offset @ np.array([np.cos(yaw), np.sin(yaw), 0.0]))
    assert sideways > 2 * max(behind, 0.0) and offset[2] > 0.5 * sideways


def test_dots_are_shown_in_clips_with_dots_and_faint_in_clips_without(scenario: Scenario) -> None:
    from drake_imit.analysis.replay import ABSENT_DOT_ALPHA, DOTS_PATH, _add_dots, _quiet_meshcat

    class Recording:
        def __init__(self) -> None:
            self.calls: list[tuple] = []

        def frame(self, t: float) -> int:
            return round(30 * t)

        def SetProperty(self, frame: int, path: str, prop: str, value: bool) -> None:
            self.calls.append((frame, path, prop, value))

    recording = Recording()
    meshcat = _quiet_meshcat()
    _add_dots(meshcat, recording, scenario.scene, [(0.0, True), (2.0, False), (4.0, True)])
    for dot in scenario.scene.dots:
        present = [
            (f, v) for f, p, _, v in recording.calls if p == f"{DOTS_PATH}/{dot.name}/present"
        ]
        absent = [(f, v) for f, p, _, v in recording.calls if p == f"{DOTS_PATH}/{dot.name}/absent"]
        assert present == [(0, True), (60, False), (120, True)]
        assert absent == [(0, False), (60, True), (120, False)]
        assert meshcat.HasPath(f"{DOTS_PATH}/{dot.name}/absent")
    assert 0.0 < ABSENT_DOT_ALPHA < 0.5
