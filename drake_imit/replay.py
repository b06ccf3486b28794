"""3D replay: one self-contained Meshcat HTML page of the chosen reproductions.

:func:`write_replay` poses the robot of the scenario (with the table and the
dots, as in :mod:`drake_imit.simulation`) frame by frame along each given
motion, one motion after the other with a short pause between them, records
the frames into one Meshcat animation and saves ``meshcat.StaticHtml()``. The
page embeds the viewer's scripts and the whole scene, so it opens offline. A
small caption lists which motion plays when.

The replay is kinematic (positions set per frame, no physics): fast, and it
accepts either a commanded trajectory or a :class:`~drake_imit.simulation.SimulationRecord`'s
simulated angles.
"""

from __future__ import annotations

import html
import logging
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydrake.geometry import Meshcat, MeshcatParams, MeshcatVisualizer, MeshcatVisualizerParams
from pydrake.systems.framework import DiagramBuilder

from drake_imit.atomic_io import write_text
from drake_imit.errors import InputError
from drake_imit.robot_model import ARMS
from drake_imit.scenario import Scenario
from drake_imit.simulation import add_robot_scene

FRAME_RATE_HZ = 30.0
"""Frames per second of the recording."""

PAUSE_S = 0.5
"""Pause between two motions (the last posture is held), in seconds."""

CAMERA_IN_WORLD_M = (0.35, -0.45, 0.40)
"""Default camera position in W, metres: in front of the robot, to its right, above."""

CAMERA_TARGET_M = (-0.05, 0.0, 0.05)
"""Point the camera looks at, in W, metres (between the robot and the dots)."""

Motion = tuple[str, str, ArrayLike, ArrayLike]
"""(label, moving arm, time_s (T,), joint_angles (T, 4) of that arm or (T, 2, 4) of both)."""


def _motion_frames(
    index: int, motion: Motion, rest: NDArray[np.float64], frame_rate_hz: float
) -> tuple[str, str, NDArray[np.float64], NDArray[np.float64]]:
    """Check one motion; resample it to the frame rate.

    Returns
    -------
    label, arm : str
    time_s : array, shape (n,)
        Frame times from the motion's start, seconds.
    angles : array, shape (n, 2, 4)
        Anatomical angles of both arms, radians (the idle arm at ``rest``).
    """
    where = f"motions[{index}]"
    if not isinstance(motion, tuple | list) or len(motion) != 4:
        raise InputError.at(None, where, motion, "(label, arm, time_s, joint_angles)")
    label, arm, time_s, joint_angles = motion
    if arm not in ARMS:
        raise InputError.at(None, f"{where}.arm", arm, f"one of {ARMS}")
    t = np.asarray(time_s, dtype=float)
    Q = np.asarray(joint_angles, dtype=float)
    if t.ndim != 1 or len(t) < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise InputError.at(None, f"{where}.time_s", t.shape, "strictly increasing finite times")
    if Q.shape == (len(t), 4):
        both = np.broadcast_to(rest, (len(t), 2, 4)).copy()
        both[:, ARMS.index(arm)] = Q
        Q = both
    if Q.shape != (len(t), 2, 4) or not np.all(np.isfinite(Q)):
        raise InputError.at(
            None, f"{where}.joint_angles", Q.shape, f"finite angles of shape ({len(t)}, 4)"
        )
    t = t - t[0]
    frames = np.append(np.arange(0.0, t[-1], 1.0 / frame_rate_hz), t[-1])
    flat = Q.reshape(len(t), 8)
    resampled = np.column_stack([np.interp(frames, t, flat[:, j]) for j in range(8)])
    return str(label), arm, frames, resampled.reshape(len(frames), 2, 4)


def _caption(entries: Sequence[tuple[str, str, float, float]], scenario_name: str) -> str:
    """An HTML caption: which motion plays when (times in seconds)."""
    rows = "".join(
        f"<li>{start:.1f}&ndash;{end:.1f} s: {html.escape(label)} ({arm} arm)</li>"
        for label, arm, start, end in entries
    )
    return (
        '<div id="drake-imit-caption" style="position:fixed;left:8px;bottom:8px;'
        "background:rgba(255,255,255,0.85);font:13px sans-serif;padding:6px 10px;"
        'border-radius:4px;z-index:10;pointer-events:none">'
        f'<b>drake-imit replay: {html.escape(scenario_name)}</b><ul style="margin:4px 0 0 0;'
        f'padding-left:18px">{rows}</ul></div>'
    )


def write_replay(
    scenario: Scenario,
    motions: Sequence[Motion],
    out_path: str | Path,
    *,
    frame_rate_hz: float = FRAME_RATE_HZ,
    pause_s: float = PAUSE_S,
) -> Path:
    """Record the robot performing each motion in turn; save a self-contained HTML page.

    Parameters
    ----------
    scenario : Scenario
        Robot, rest posture, table and dots.
    motions : sequence of (label, arm, time_s, joint_angles)
        ``time_s`` shape (T,), seconds, strictly increasing; ``joint_angles``
        shape (T, 4) anatomical angles of ``arm`` in radians (the other arm
        rests), or (T, 2, 4) for both arms (e.g. a ``SimulationRecord``).
    out_path : str or Path
        The HTML file, written atomically.
    frame_rate_hz : float
        Recording frame rate, Hz (> 0).
    pause_s : float
        Hold between two motions, seconds (>= 0).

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
    rest = np.asarray(scenario.robot.rest_posture, dtype=float)
    checked = [_motion_frames(i, m, rest, frame_rate_hz) for i, m in enumerate(motions)]

    builder = DiagramBuilder()
    robot = add_robot_scene(builder, scenario)
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)  # not "Meshcat listening ...": nobody connects to it
    try:
        meshcat = Meshcat(MeshcatParams(host="localhost", show_stats_plot=False))
    finally:
        drake_log.setLevel(level)
    visualizer = MeshcatVisualizer.AddToBuilder(
        builder, robot.scene_graph, meshcat, MeshcatVisualizerParams()
    )
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    plant_context = robot.plant.GetMyMutableContextFromRoot(context)
    meshcat.SetCameraPose(np.array(CAMERA_IN_WORLD_M), np.array(CAMERA_TARGET_M))

    visualizer.StartRecording(set_transforms_while_recording=False)
    offset, entries = 0.0, []
    for label, arm, frames, angles in checked:
        q = robot.plant_positions(angles)
        hold = np.arange(0.0, pause_s, 1.0 / frame_rate_hz)[1:] if pause_s > 0 else []
        times = np.concatenate([frames, frames[-1] + hold])
        for k, t in enumerate(times):
            context.SetTime(offset + float(t))
            robot.plant.SetPositions(plant_context, q[min(k, len(q) - 1)])
            diagram.ForcedPublish(context)
        entries.append((label, arm, offset, offset + float(frames[-1])))
        offset += float(times[-1]) + 1.0 / frame_rate_hz
    visualizer.StopRecording()
    visualizer.PublishRecording()

    page = meshcat.StaticHtml()
    caption = _caption(entries, scenario.name)
    page = page.replace("</body>", caption + "</body>", 1) if "</body>" in page else page + caption
    return write_text(out_path, page)
