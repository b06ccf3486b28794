"""3D replay: one self-contained Meshcat HTML page of the chosen reproductions.

:func:`write_replay` builds one Drake plant with the robot, the demonstrator
(both from the scenario's URDFs, at their poses), the table and the dots. Each
:class:`ReplayClip` is one condition under one goal-preference setting: the
robot performs its reproduction while, across the table, the demonstrator
performs the generalised demonstration on the same time base. The clips play
one after the other, a short pause between them, recorded into one Meshcat
animation; the page is ``meshcat.StaticHtml()``, which embeds the viewer's
scripts and the whole scene, so it opens offline.

On screen:

- both hands leave a trace (a trail of small spheres, one colour for the
  robot's hand, one for the demonstrator's), drawn as the hand moves and
  cleared when the clip ends;
- a compact legend (top left): a selector of the clip (every clip in turn, or
  one clip looped), the clock (time within the clip), the condition, the
  setting, which arm each body moves, and the colours of the traces;
- the dots are discs on the table, faint in the clips of a condition without dots;
- the camera looks down across the table from the robot's right, the robot in front,
  its hands and the dots in the open, the whole demonstrator in view.

The page also reads its address's fragment: ``replay.html#clip=3&t=0.8``
opens clip 3 (0-based) paused 0.8 s into it (for screenshots and links);
``#clip=3`` loops clip 3.

The replay is kinematic (positions set per frame, no physics): fast, and it
accepts either a commanded trajectory or a :class:`~drake_imit.checks.simulation.SimulationRecord`'s
simulated angles.
"""

from __future__ import annotations

import html
import json
import logging
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.geometry import (
    Box,
    Capsule,
    Cylinder,
    Meshcat,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from drake_imit.checks.simulation_plant import DOT_COLOURS, add_table_and_dots
from drake_imit.io.scenario import BodySpec, TableScene
from drake_imit.robot.description import describe_body
from drake_imit.robot.robot_model import ARMS, build_arms
from drake_imit.util.atomic_io import write_text
from drake_imit.util.errors import InputError

FRAME_RATE_HZ = 30.0
"""Frames per second of the recording."""

PAUSE_S = 0.5
"""Pause between two clips (the last postures are held), in seconds."""

TRACE_SPACING_M = {"robot": 0.005, "demonstrator": 0.01}
"""A trace gets a sphere each time its hand has moved this far (path length), metres
(closer on the small robot, whose hand moves a few centimetres)."""

TRACE_RADIUS_M = 0.005
"""Radius of a trace's spheres, metres."""

ROBOT_TRACE_RGBA = (0.85, 0.1, 0.85, 1.0)
"""Colour of the robot hand's trace (magenta: red and green are the dots', blue the arms)."""

DEMONSTRATOR_TRACE_RGBA = (0.95, 0.5, 0.0, 1.0)
"""Colour of the demonstrator hand's trace (orange)."""

TRACES_PATH = "/traces"
"""Meshcat path of the traces: ``/traces/<clip>/<robot|demonstrator>/<k>``."""

DOT_RADIUS_M = 0.03
"""Radius of a dot in the replay, metres (twice the simulation's marker: visible at the
camera's distance)."""

ABSENT_DOT_ALPHA = 0.18
"""Opacity of an absent dot: a faint disc where it would lie."""

DOTS_PATH = "/dots"
"""Meshcat path of the dots: ``/dots/<name>/present`` and ``/dots/<name>/absent``."""

VISUALIZER_PREFIX = "visualizer"
"""Meshcat prefix of the plant's geometry: ``/drake/visualizer/<model>/<body>``."""

Motion = tuple[str, str, ArrayLike, ArrayLike]
"""(label, moving arm, time_s (T,), joint_angles (T, 4) of that arm or (T, 2, 4) of both)."""


@dataclass(frozen=True)
class ReplayClip:
    """One clip of the replay: a robot reproduction and, optionally, the demonstration.

    Attributes
    ----------
    condition : str
        What is shown, e.g. the condition id ``"right-contralateral-dots"``.
    setting : str
        The goal-preference setting (``""`` when none).
    robot_arm : str
        The robot's moving arm, ``"left"`` or ``"right"``.
    time_s : array, shape (T,)
        Times of ``robot_angles``, seconds, strictly increasing.
    robot_angles : array, shape (T, 4) or (T, 2, 4)
        Anatomical angles of the moving arm (the other rests), or of both arms, radians.
    robot_gesture : str
        ``"ipsilateral"`` / ``"contralateral"`` (shown in the legend), or ``""``.
    demonstrator_arm : str, optional
        The demonstrator's moving arm; no demonstrator motion when ``None``.
    demonstrator_time_s : array, shape (T',), optional
        Times of ``demonstrator_angles``, seconds (from the same start as ``time_s``).
    demonstrator_angles : array, shape (T', 4) or (T', 2, 4), optional
        The demonstrator's anatomical angles, radians (e.g. the generalised demonstration).
    dots : bool
        Whether the dots are on the table in this clip (absent: faint discs).
    """

    condition: str
    setting: str
    robot_arm: str
    time_s: Any
    robot_angles: Any
    robot_gesture: str = ""
    demonstrator_arm: str | None = None
    demonstrator_time_s: Any = None
    demonstrator_angles: Any = None
    dots: bool = True


@dataclass(frozen=True)
class _Frames:
    """A clip resampled at the frame rate."""

    clip: ReplayClip
    time_s: NDArray[np.float64]  # (n,) s from the clip's start
    robot: NDArray[np.float64]  # (n, 2, 4) rad
    demonstrator: NDArray[np.float64]  # (n, 2, 4) rad


def _as_clip(index: int, motion: ReplayClip | Motion) -> ReplayClip:
    if isinstance(motion, ReplayClip):
        return motion
    if not isinstance(motion, tuple | list) or len(motion) != 4:
        raise InputError.at(
            None, f"motions[{index}]", motion, "a ReplayClip or (label, arm, time_s, joint_angles)"
        )
    label, arm, time_s, joint_angles = motion
    return ReplayClip(str(label), "", arm, time_s, joint_angles)


def _resample(
    where: str,
    body: str,
    arm: str,
    time_s: ArrayLike,
    angles: ArrayLike,
    rest: NDArray[np.float64],
    frames: NDArray[np.float64],
) -> NDArray[np.float64]:
    """Check one body's motion; its angles (n, 2, 4) at ``frames`` (held after its end).

    ``where`` is the clip (``"motions[3]"``), ``body`` the prefix of its fields
    (``"robot"`` or ``"demonstrator"``): errors name ``motions[3].robot_angles``.
    """
    if arm not in ARMS:
        raise InputError.at(None, f"{where}.{body}_arm", arm, f"one of {ARMS}")
    time_field = f"{where}.time_s" if body == "robot" else f"{where}.{body}_time_s"
    t = np.asarray(time_s, dtype=float)
    Q = np.asarray(angles, dtype=float)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError.at(None, time_field, t.shape, "strictly increasing finite times")
    if Q.shape == (len(t), 4):
        both = np.broadcast_to(rest, (len(t), 2, 4)).copy()
        both[:, ARMS.index(arm)] = Q
        Q = both
    if Q.shape != (len(t), 2, 4) or not np.all(np.isfinite(Q)):
        raise InputError.at(
            None, f"{where}.{body}_angles", Q.shape, f"finite angles of shape ({len(t)}, 4)"
        )
    flat = Q.reshape(len(t), 8)
    resampled = np.column_stack([np.interp(frames, t - t[0], flat[:, j]) for j in range(8)])
    return resampled.reshape(len(frames), 2, 4)


def _clip_frames(
    index: int,
    clip: ReplayClip,
    robot_rest: NDArray[np.float64],
    demonstrator_rest: NDArray[np.float64],
    frame_rate_hz: float,
) -> _Frames:
    """Check one clip; both bodies resampled to the frame rate, over the longer motion."""
    where = f"motions[{index}]"
    ends = [np.ptp(np.asarray(clip.time_s, dtype=float))]
    if clip.demonstrator_arm is not None:
        if clip.demonstrator_time_s is None or clip.demonstrator_angles is None:
            raise InputError.at(
                None, f"{where}.demonstrator_angles", None, "time and angles of the demonstrator"
            )
        ends.append(np.ptp(np.asarray(clip.demonstrator_time_s, dtype=float)))
    end = float(np.nanmax(ends)) if np.all(np.isfinite(ends)) else float("nan")
    if not np.isfinite(end) or end <= 0:
        raise InputError.at(None, f"{where}.time_s", end, "a motion of positive duration")
    frames = np.append(np.arange(0.0, end, 1.0 / frame_rate_hz), end)
    robot = _resample(
        where, "robot", clip.robot_arm, clip.time_s, clip.robot_angles, robot_rest, frames
    )
    if clip.demonstrator_arm is None:
        demonstrator = np.broadcast_to(demonstrator_rest, (len(frames), 2, 4)).copy()
    else:
        demonstrator = _resample(
            where,
            "demonstrator",
            clip.demonstrator_arm,
            clip.demonstrator_time_s,
            clip.demonstrator_angles,
            demonstrator_rest,
            frames,
        )
    return _Frames(clip, frames, robot, demonstrator)


def _bounding_radius(shape: Any) -> float:
    """The radius (m) of a sphere round a shape's centre that holds it (0 for a shape this
    does not know, e.g. a mesh: its centre then counts)."""
    if isinstance(shape, Sphere):
        return shape.radius()
    if isinstance(shape, Box):
        return 0.5 * float(np.linalg.norm([shape.width(), shape.depth(), shape.height()]))
    if isinstance(shape, Cylinder):
        return math.hypot(shape.radius(), 0.5 * shape.length())
    if isinstance(shape, Capsule):
        return shape.radius() + 0.5 * shape.length()
    return 0.0


class _Scene:
    """The robot, the demonstrator, the table and the dots in one plant (Drake objects)."""

    def __init__(
        self, bodies: dict[str, BodySpec], scene: TableScene, builder: DiagramBuilder
    ) -> None:
        plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.0)
        self.plant, self.scene_graph = plant, scene_graph
        self.instances = {}
        self.layouts = {}
        for body, spec in bodies.items():
            description = describe_body(spec, body)
            self.instances[body] = build_arms(
                plant, description, base_position_m=spec.base_position_m, base_yaw_rad=spec.base_yaw
            )
            self.layouts.update({(body, arm): description.arm(arm) for arm in ARMS})
        add_table_and_dots(plant, scene, dots=False)  # the replay's own, shown per clip
        plant.Finalize()
        self.q_index = {
            (body, arm): np.array(
                [
                    plant.GetJointByName(j, self.instances[body]).position_start()
                    for j in self.layouts[body, arm].joints
                ]
            )
            for body in self.instances
            for arm in ARMS
        }
        self.hand_frames = {
            body: {arm: plant.GetFrameByName(f"{arm}_hand", instance) for arm in ARMS}
            for body, instance in self.instances.items()
        }

    def positions(
        self, robot: NDArray[np.float64], demonstrator: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Plant q (nq,) from the anatomical angles (2, 4) of each body, radians."""
        q = np.zeros(self.plant.num_positions())
        for body, angles in (("robot", robot), ("demonstrator", demonstrator)):
            for i, arm in enumerate(ARMS):
                q[self.q_index[body, arm]] = self.layouts[body, arm].to_urdf(angles[i])
        return q

    def height_m(self, body: str) -> float:
        """How high a body reaches above the table top (z = 0) at rest, metres: the top of
        its highest visual geometry (each bounded by a sphere round its centre; a head
        sphere stands above the link it hangs on), or of its highest link origin."""
        context = self.plant.CreateDefaultContext()
        inspector = self.scene_graph.model_inspector()
        top = -math.inf
        for index in self.plant.GetBodyIndices(self.instances[body]):
            b = self.plant.get_body(index)
            X_WB = b.body_frame().CalcPoseInWorld(context)
            top = max(top, X_WB.translation()[2])
            for geometry in self.plant.GetVisualGeometriesForBody(b):
                centre = (X_WB @ inspector.GetPoseInFrame(geometry)).translation()
                top = max(top, centre[2] + _bounding_radius(inspector.GetShape(geometry)))
        return float(top)

    def model_name(self, body: str) -> str:
        return self.plant.GetModelInstanceName(self.instances[body])


CAMERA_FOV_DEG = 75.0
"""Meshcat's default vertical field of view, degrees."""


def camera_pose(
    robot: BodySpec,
    demonstrator: BodySpec,
    scene: TableScene,
    robot_height_m: float = 0.0,
    demonstrator_height_m: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Where the camera stands and what it looks at, in W, metres.

    From the robot's right, a little behind its shoulders and well above the table,
    it looks down across the table (the robot in front, nearer the camera; the
    demonstrator beyond): the robot's hands and the dots lie over the table, in the
    open, not behind its torso. It stands far enough back that the whole
    demonstrator, up to its highest link (``demonstrator_height_m`` above the table,
    its head's top), and the whole robot (``robot_height_m``) fit in Meshcat's
    :data:`CAMERA_FOV_DEG` with a margin.
    """
    p_robot = np.asarray(robot.base_position_m, dtype=float)
    p_human = np.asarray(demonstrator.base_position_m, dtype=float)
    dots = np.array([d.position_m for d in scene.dots], dtype=float).reshape(-1, 3)
    top = max(float(robot_height_m), float(demonstrator_height_m), float(p_human[2]))
    ground = np.vstack([p_robot[:2], p_human[:2], dots[:, :2]])
    centre = ground.mean(axis=0)
    target = np.array([centre[0], centre[1], 0.3 * top])
    extent = max(float(np.ptp(ground[:, 0])), float(np.ptp(ground[:, 1])), top) + 0.1
    distance = 0.85 * extent / math.tan(math.radians(CAMERA_FOV_DEG) / 2)
    yaw = robot.base_yaw
    right = np.array([np.sin(yaw), -np.cos(yaw), 0.0])  # the robot's right in W
    forward = np.array([np.cos(yaw), np.sin(yaw), 0.0])  # where the robot faces
    direction = 0.8 * right - 0.3 * forward + np.array([0.0, 0.0, 0.65])
    return target + distance * direction / np.linalg.norm(direction), target


def _add_dots(meshcat: Meshcat, recording: Any, scene: TableScene, shown: list[tuple]) -> None:
    """The dots, each as a disc shown where it is on the table and a faint one where it is
    absent; ``shown``: (start time s, dots present) of each clip, in order."""
    for dot in scene.dots:
        rgba = DOT_COLOURS.get(dot.name.lower(), (0.2, 0.2, 0.2, 1.0))
        x, y, z = dot.position_m
        for state, alpha in (("present", rgba[3]), ("absent", ABSENT_DOT_ALPHA)):
            where = f"{DOTS_PATH}/{dot.name}/{state}"
            meshcat.SetObject(where, Cylinder(DOT_RADIUS_M, 0.002), Rgba(*rgba[:3], alpha))
            meshcat.SetTransform(where, RigidTransform([x, y, z + 0.001]))
            for start_s, present in shown:
                recording.SetProperty(
                    recording.frame(start_s), where, "visible", present == (state == "present")
                )


def _trace_points(path_m: NDArray[np.float64], spacing_m: float) -> list[int]:
    """Frame indices where a trace of ``path_m`` (n, 3) gets its next sphere."""
    steps = np.linalg.norm(np.diff(path_m, axis=0), axis=1)
    travelled = np.concatenate([[0.0], np.cumsum(steps)])
    if travelled[-1] < spacing_m:
        return []
    marks = np.arange(spacing_m, travelled[-1] + 1e-12, spacing_m)
    return sorted({int(np.searchsorted(travelled, m)) for m in marks})


def _legend(clips: Sequence[dict[str, Any]], scenario_name: str) -> str:
    """The compact legend (selector, clock, what plays) and the script that updates it."""
    robot = "rgb({},{},{})".format(*(int(255 * c) for c in ROBOT_TRACE_RGBA[:3]))
    human = "rgb({},{},{})".format(*(int(255 * c) for c in DEMONSTRATOR_TRACE_RGBA[:3]))
    options = ['<option value="-1">every clip in turn</option>'] + [
        f'<option value="{k}">{k + 1}. {html.escape(c["title"])}</option>'
        for k, c in enumerate(clips)
    ]
    swatch = "display:inline-block;width:9px;height:9px;border-radius:50%;margin:0 3px 0 6px;"
    return f"""
<div id="drake-imit-legend" style="position:fixed;left:8px;top:8px;white-space:nowrap;
 background:rgba(255,255,255,0.88);font:12px/1.35 sans-serif;padding:5px 8px;
 border-radius:4px;z-index:10">
<div><b>{html.escape(scenario_name)}</b>
 <select id="drake-imit-clip" style="font:11px sans-serif;max-width:250px">
 {"".join(options)}</select></div>
<div><span id="drake-imit-clock" style="font-family:monospace">t = 0.00 s</span>
 &middot; <span id="drake-imit-what"></span></div>
<div id="drake-imit-arms"></div>
<div>traces:<span style="{swatch}background:{robot}"></span>robot hand
<span style="{swatch}background:{human}"></span>demonstrator hand</div>
</div>
<script>
(function () {{
  const clips = {json.dumps(list(clips))};
  const hash = new URLSearchParams(window.location.hash.slice(1));
  let selected = hash.has("clip") ? Math.min(clips.length - 1, parseInt(hash.get("clip"))) : -1;
  if (!(selected >= 0)) selected = -1;  // not a clip's number: every clip in turn
  let frozen = hash.has("t") ? parseFloat(hash.get("t")) : null;
  if (frozen !== null && !(frozen >= 0)) frozen = null;
  const select = document.getElementById("drake-imit-clip");
  const clock = document.getElementById("drake-imit-clock");
  const what = document.getElementById("drake-imit-what");
  const arms = document.getElementById("drake-imit-arms");
  select.value = String(selected);
  let started = false;
  function animator() {{ return window.viewer ? window.viewer.animator : null; }}
  function now(a) {{ return a.actions.reduce((m, x) => Math.max(m, x.time), 0); }}
  function jump(k, offset) {{
    const a = animator();
    a.seek(clips[k].start + offset);
    if (!a.playing) a.play();
  }}
  select.addEventListener("change", function () {{
    selected = parseInt(select.value);
    jump(Math.max(selected, 0), 0);
  }});
  function tick() {{
    const a = animator();
    if (a && a.actions.length > 0) {{
      if (!started) {{
        started = true;
        if (selected >= 0) jump(selected, frozen === null ? 0 : frozen);
        if (frozen !== null) {{
          if (selected < 0) a.seek(frozen);
          a.pause();
        }}
      }}
      let t = now(a);
      if (selected >= 0 && a.playing &&
          (t < clips[selected].start - 1e-6 || t > clips[selected].hold_end)) {{
        jump(selected, 0);
        t = now(a);
      }}
      let k = clips.findIndex(c => t <= c.hold_end);
      if (k < 0) k = clips.length - 1;
      const c = clips[k];
      const local = Math.min(Math.max(t - c.start, 0), c.end - c.start);
      clock.textContent = "t = " + local.toFixed(2) + " s / " + (c.end - c.start).toFixed(2) + " s";
      what.textContent = "clip " + (k + 1) + "/" + clips.length +
        (selected >= 0 ? ", looped" : ": " + c.title);
      arms.textContent = c.arms;
    }}
    window.requestAnimationFrame(tick);
  }}
  window.requestAnimationFrame(tick);
}})();
</script>
"""


def _quiet_meshcat() -> Meshcat:
    """A Meshcat server without its "Meshcat listening ..." line: nobody connects to it."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        return Meshcat(MeshcatParams(host="localhost", show_stats_plot=False))
    finally:
        drake_log.setLevel(level)


def _play(
    diagram: Any, context: Any, scene: _Scene, frames: _Frames, times: np.ndarray, offset: float
) -> dict[str, list[np.ndarray]]:
    """Publish one clip's frames at ``offset + times`` seconds (the last frame is held).

    Returns the hand positions (3,) in W, metres, of each moving arm at each of
    the clip's own frames, per body (``"robot"``, ``"demonstrator"``).
    """
    plant_context = scene.plant.GetMyMutableContextFromRoot(context)
    clip = frames.clip
    hands: dict[str, list[np.ndarray]] = {"robot": [], "demonstrator": []}
    for k, t in enumerate(times):
        i = min(k, len(frames.time_s) - 1)
        context.SetTime(offset + float(t))
        scene.plant.SetPositions(
            plant_context, scene.positions(frames.robot[i], frames.demonstrator[i])
        )
        diagram.ForcedPublish(context)
        if k < len(frames.time_s):
            for body, arm in (("robot", clip.robot_arm), ("demonstrator", clip.demonstrator_arm)):
                if arm is not None:
                    X_WH = scene.hand_frames[body][arm].CalcPoseInWorld(plant_context)
                    hands[body].append(X_WH.translation().copy())
    return hands


def _add_traces(
    meshcat: Meshcat,
    recording: Any,
    path: str,
    hands: dict[str, list[np.ndarray]],
    frames: _Frames,
    offset: float,
    clear_s: float,
) -> None:
    """Spheres along each hand's path, each shown from the moment the hand passes it.

    They appear in the recording from the clip's start (``offset``, s) and go
    at ``clear_s`` seconds.
    """
    sphere = Sphere(TRACE_RADIUS_M)
    start_frame = recording.frame(offset)
    clear_frame = recording.frame(clear_s)
    for body, rgba in (("robot", ROBOT_TRACE_RGBA), ("demonstrator", DEMONSTRATOR_TRACE_RGBA)):
        if not hands[body]:
            continue
        path_m = np.array(hands[body])
        for n, k in enumerate(_trace_points(path_m, TRACE_SPACING_M[body])):
            where = f"{path}/{body}/{n}"
            meshcat.SetObject(where, sphere, Rgba(*rgba))
            meshcat.SetTransform(where, RigidTransform(path_m[k]))
            meshcat.SetProperty(where, "visible", False)
            shown = recording.frame(offset + float(frames.time_s[k]))
            recording.SetProperty(0, where, "visible", False)
            recording.SetProperty(max(shown, start_frame), where, "visible", True)
            recording.SetProperty(clear_frame, where, "visible", False)


def _clip_entry(clip: ReplayClip, offset: float, end_s: float, hold_end_s: float) -> dict:
    """The legend's entry of one clip: title, arms, and its start, end and hold end (s)."""
    arms = f"robot: {clip.robot_arm} arm" + (
        f", {clip.robot_gesture}" if clip.robot_gesture else ""
    )
    if clip.demonstrator_arm is not None:
        arms += f"; demonstrator: {clip.demonstrator_arm} arm"
    title = clip.condition + (f" \u00b7 {clip.setting}" if clip.setting else "")
    return {
        "title": title,
        "arms": arms,
        "start": offset,
        "end": offset + end_s,
        "hold_end": offset + hold_end_s,
    }


def write_replay(
    robot: BodySpec,
    demonstrator: BodySpec,
    scene: TableScene,
    motions: Sequence[ReplayClip | Motion],
    out_path: str | Path,
    *,
    name: str = "replay",
    frame_rate_hz: float = FRAME_RATE_HZ,
    pause_s: float = PAUSE_S,
) -> Path:
    """Record the robot (and the demonstrator) performing each clip in turn; save one HTML page.

    Parameters
    ----------
    robot, demonstrator : BodySpec
        The two bodies: models, base poses, rest postures (``Scenario.robot``,
        ``Scenario.demonstrator``).
    scene : TableScene
        The table and the dots (``Scenario.scene``).
    motions : sequence of ReplayClip or (label, arm, time_s, joint_angles)
        Clips, or robot-only motions: ``time_s`` shape (T,), seconds, strictly
        increasing; ``joint_angles`` shape (T, 4) anatomical angles of ``arm``
        in radians (the other arm rests), or (T, 2, 4) for both arms.
    out_path : str or Path
        The HTML file, written atomically.
    name : str
        The title of the legend (the scenario's name).
    frame_rate_hz : float
        Recording frame rate, Hz (> 0).
    pause_s : float
        Hold between two clips, seconds (>= 0).

    Returns
    -------
    Path
        ``out_path``.

    Raises
    ------
    InputError
        No motion, or a malformed one (names its index and field).
    """
    if not motions:
        raise InputError.at(None, "motions", motions, "at least one (label, arm, t, q) motion")
    if not (np.isfinite(frame_rate_hz) and frame_rate_hz > 0):
        raise InputError.at(None, "frame_rate_hz", frame_rate_hz, "a positive rate in Hz")
    if not (np.isfinite(pause_s) and pause_s >= 0):
        raise InputError.at(None, "pause_s", pause_s, "a pause >= 0 in s")
    robot_rest = np.asarray(robot.rest_posture, dtype=float)
    human_rest = np.asarray(demonstrator.rest_posture, dtype=float)
    checked = [
        _clip_frames(i, _as_clip(i, m), robot_rest, human_rest, frame_rate_hz)
        for i, m in enumerate(motions)
    ]

    builder = DiagramBuilder()
    bodies = _Scene({"robot": robot, "demonstrator": demonstrator}, scene, builder)
    meshcat = _quiet_meshcat()
    params = MeshcatVisualizerParams(publish_period=1.0 / frame_rate_hz, prefix=VISUALIZER_PREFIX)
    visualizer = MeshcatVisualizer.AddToBuilder(builder, bodies.scene_graph, meshcat, params)
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    camera, target = camera_pose(
        robot, demonstrator, scene, bodies.height_m("robot"), bodies.height_m("demonstrator")
    )
    meshcat.SetCameraPose(camera, target)
    meshcat.SetProperty("/Axes", "visible", False)

    recording = visualizer.StartRecording(set_transforms_while_recording=False)
    offset, clips = 0.0, []
    for number, frames in enumerate(checked):
        hold = np.arange(0.0, pause_s, 1.0 / frame_rate_hz)[1:] if pause_s > 0 else []
        times = np.concatenate([frames.time_s, frames.time_s[-1] + hold])
        hands = _play(diagram, context, bodies, frames, times, offset)
        clear_s = offset + float(times[-1]) + 1.0 / frame_rate_hz
        _add_traces(
            meshcat, recording, f"{TRACES_PATH}/clip{number}", hands, frames, offset, clear_s
        )
        clips.append(_clip_entry(frames.clip, offset, float(frames.time_s[-1]), float(times[-1])))
        offset += float(times[-1]) + 1.0 / frame_rate_hz
    shown = [(c["start"], f.clip.dots) for c, f in zip(clips, checked, strict=True)]
    _add_dots(meshcat, recording, scene, shown)
    recording.set_loop_mode(recording.LoopMode.kLoopRepeat)
    recording.set_repetitions(1_000_000)  # loop until the page is closed
    visualizer.StopRecording()
    visualizer.PublishRecording()

    page = meshcat.StaticHtml()
    legend = _legend(clips, name)
    page = page.replace("</body>", legend + "</body>", 1) if "</body>" in page else page + legend
    return write_text(out_path, page)


def scene_paths(robot: BodySpec, demonstrator: BodySpec, scene: TableScene) -> dict[str, str]:
    """The Meshcat paths of the robot's and the demonstrator's geometry in a replay page."""
    bodies = _Scene({"robot": robot, "demonstrator": demonstrator}, scene, DiagramBuilder())
    return {
        body: f"/drake/{VISUALIZER_PREFIX}/{bodies.model_name(body)}"
        for body in ("robot", "demonstrator")
    }
