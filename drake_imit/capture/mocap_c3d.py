"""C3D marker files (Vicon, Qualisys, OptiTrack) read with ``ezc3d``.

:func:`read_c3d` checks the file's header against its size first (``ezc3d``
can hang on a truncated file), then reads the 3-D points, maps their labels
to the marker set of :mod:`drake_imit.capture.mocap_markers` through the name map,
converts ``POINT:UNITS`` to metres and the lab frame to W, and marks invalid
samples (a negative residual or NaN) as missing. The result is a
:class:`MarkerRecording`; :mod:`drake_imit.capture.mocap_import` turns it into
demonstrations (the anatomical angles by IK on the scaled demonstrator model).

``ezc3d`` is an optional dependency (``pip install drake-imit[mocap]``).
"""

from __future__ import annotations

import math
import struct
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from drake_imit.capture.mocap_markers import LabFrame
from drake_imit.util.errors import InputError
from drake_imit.util.input_limits import MAX_POSITION_M, MAX_RATE_HZ, MIN_RATE_HZ

__all__ = ["MarkerRecording", "check_c3d_header", "read_c3d", "require"]

_UNITS_M = {"mm": 1e-3, "cm": 1e-2, "dm": 1e-1, "m": 1.0}
_BLOCK = 512


def require(module: str) -> Any:
    """Import an optional mocap dependency, or fail with one line saying how to install it."""
    import importlib
    import warnings

    try:
        with warnings.catch_warnings():
            # bvhio (1.5.4) and SpatialTransform do `import glm`, which PyGLM 2.8 warns about
            warnings.filterwarnings("ignore", "Importing PyGLM", PendingDeprecationWarning)
            return importlib.import_module(module)
    except ImportError:
        raise InputError(
            f"{module} is not installed: motion-capture import needs "
            "`pip install drake-imit[mocap]` (ezc3d, bvhio)"
        ) from None


@dataclass(frozen=True, eq=False)
class MarkerRecording:
    """The markers of one capture file, in W.

    Attributes
    ----------
    source : Path
        The file.
    rate_hz : float
        Frame rate.
    time_s : array, shape (n,)
        ``i / rate_hz``, seconds.
    markers : mapping canonical name -> array, shape (n, 3)
        Positions in W, metres; NaN rows where the marker was not seen.
    file_names : tuple of str
        Every marker (or joint) name the file holds, for error messages.
    ignored : tuple of str
        The file's marker labels that no marker of the set uses (for the report).
    events : tuple of (label, time s)
        The file's C3D events, times from its first frame (``[cut] events``).
    """

    source: Path
    rate_hz: float
    time_s: NDArray[np.float64]
    markers: Mapping[str, NDArray[np.float64]]
    file_names: tuple[str, ...] = ()
    ignored: tuple[str, ...] = ()
    events: tuple[tuple[str, float], ...] = ()

    @classmethod
    def sampled(
        cls,
        source: Path,
        rate_hz: float,
        n_frames: int,
        markers: Mapping[str, NDArray[np.float64]],
        file_names: tuple[str, ...],
        ignored: tuple[str, ...] = (),
        events: tuple[tuple[str, float], ...] = (),
    ) -> MarkerRecording:
        """A recording of ``n_frames`` frames at ``rate_hz``, the first at time 0."""
        time_s = np.arange(n_frames) / rate_hz
        return cls(
            source=source,
            rate_hz=rate_hz,
            time_s=time_s,
            markers=markers,
            file_names=file_names,
            ignored=ignored,
            events=events,
        )


def check_c3d_header(path: Path) -> tuple[int, float]:
    """The frame count and header frame rate of a C3D file, checked against its size.

    Raises
    ------
    InputError
        The file is too short for its header, its parameter section or the
        data its header announces (``truncated``), or is not a C3D file.
    """
    try:
        size = path.stat().st_size
        with path.open("rb") as handle:
            header = handle.read(_BLOCK)
            parameter_block = header[0] if header else 0
            handle.seek(max(parameter_block - 1, 0) * _BLOCK)
            parameters = handle.read(4)
    except FileNotFoundError:
        raise InputError(f"{path}: C3D file not found") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read C3D file ({exc.strerror or exc})") from None
    if len(header) < _BLOCK:
        raise InputError(f"{path}: truncated C3D file: {size} bytes, shorter than its header")
    if header[1] != 0x50 or parameter_block < 2:
        raise InputError(f"{path}: not a C3D file (byte 2 = {header[1]:#x}, expected 0x50)")
    if len(parameters) < 4:
        raise InputError(f"{path}: truncated C3D file: {size} bytes, no parameter section")
    processor = parameters[3]
    if processor not in (84, 85, 86):
        raise InputError.at(path, "processor type", processor, "84 (Intel), 85 (DEC) or 86 (MIPS)")
    endian = ">" if processor == 86 else "<"  # 84 Intel, 85 DEC (little-endian ints), 86 MIPS
    words = struct.unpack(f"{endian}12H", header[2:26])
    n_points, n_analog, first, last = words[0], words[1], words[2], words[3]
    scale_bytes = header[12:16]
    if processor == 85:
        floating = bool(scale_bytes[1] & 0x80)  # DEC: the sign bit sits in the second byte
        rate = float("nan")
    else:
        floating = struct.unpack(f"{endian}f", scale_bytes)[0] < 0
        rate = float(struct.unpack(f"{endian}f", header[20:24])[0])
    data_block = words[7]
    n_frames = last - first + 1 if last >= first else 0
    parameter_end = (parameter_block - 1) * _BLOCK + parameters[2] * _BLOCK
    if parameter_end > size:
        raise InputError(
            f"{path}: truncated C3D file: {size} bytes, its parameter section ends at "
            f"{parameter_end}"
        )
    word = 4 if floating else 2
    frame_bytes = word * (4 * n_points + n_analog)
    data_end = (data_block - 1) * _BLOCK + n_frames * frame_bytes
    if data_end > size:
        frames_in = max(0, (size - (data_block - 1) * _BLOCK) // max(frame_bytes, 1))
        raise InputError(
            f"{path}: truncated C3D file: {size} bytes, {n_frames} frames announced, "
            f"{frames_in} present"
        )
    return n_frames, rate


def _parameter(c3d: Any, group: str, name: str, path: Path) -> Any:
    try:
        return c3d["parameters"][group][name]["value"]
    except KeyError:
        raise InputError(f"{path}: C3D parameter {group}:{name} is missing") from None


def read_c3d(
    path: str | Path,
    names: Mapping[str, str | None],
    lab: LabFrame,
) -> MarkerRecording:
    """Read the markers of one C3D file.

    Parameters
    ----------
    path : str or Path
    names : mapping canonical marker -> label in the file (None: not in this convention)
        Canonical markers whose label is absent from the file are left out
        (:mod:`drake_imit.capture.mocap_import` decides which ones are required).
    lab : LabFrame
        The lab frame; its ``unit_m`` is replaced by ``POINT:UNITS``.

    Raises
    ------
    InputError
        Truncated or unreadable file, a frame rate in the header that the
        ``POINT:RATE`` parameter contradicts, unknown units, fewer than 2 frames.
    """
    source = Path(path)
    _, header_rate = check_c3d_header(source)
    ezc3d = require("ezc3d")
    try:
        c3d = ezc3d.c3d(str(source))
    except Exception as exc:  # ezc3d raises plain RuntimeError/IOError with C++ text
        first = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{source}: malformed C3D file ({first})") from None
    rate_values = np.atleast_1d(_parameter(c3d, "POINT", "RATE", source))
    rate = float(rate_values[0]) if rate_values.size else math.nan
    if not MIN_RATE_HZ <= rate <= MAX_RATE_HZ:  # NaN too
        raise InputError.at(
            source, "POINT:RATE", rate, f"a frame rate of {MIN_RATE_HZ:g} to {MAX_RATE_HZ:g} Hz"
        )
    if math.isfinite(header_rate) and abs(header_rate - rate) > 1e-3 * rate:
        raise InputError(
            f"{source}: inconsistent frame rates: header {header_rate:g} Hz, POINT:RATE {rate:g} Hz"
        )
    units = list(_parameter(c3d, "POINT", "UNITS", source)) or ["mm"]
    unit = str(units[0]).strip().lower()
    if unit not in _UNITS_M:
        raise InputError.at(source, "POINT:UNITS", unit, "one of " + ", ".join(_UNITS_M))
    labels = [str(label).strip() for label in _parameter(c3d, "POINT", "LABELS", source)]
    points = np.asarray(c3d["data"]["points"], dtype=float)[:3]  # (3, n_points, n)
    if len(labels) != points.shape[1]:
        raise InputError(
            f"{source}: POINT:LABELS names {len(labels)} points, the file holds "
            f"{points.shape[1]} (POINT:USED)"
        )
    if points.shape[2] < MIN_FRAMES:
        raise InputError.at(source, "frames", points.shape[2], f"at least {MIN_FRAMES} frames")
    residuals = np.asarray(c3d["data"]["meta_points"]["residuals"], dtype=float)[0]
    frame = LabFrame(up=lab.up, yaw=lab.yaw, origin_m=lab.origin_m, unit_m=_UNITS_M[unit])
    index = _label_index(labels, names, source)
    markers = {}
    for canonical, label in names.items():
        if label is None or label not in index:
            continue
        i = index[label]
        xyz = points[:, i, :].T.copy()
        xyz[residuals[i] < 0] = np.nan
        markers[canonical] = frame.to_world(xyz)
        _check_spikes(source, label, markers[canonical])
    used = {label for label in names.values() if label is not None}
    ignored = tuple(label for label in labels if label not in used)
    events = _events(c3d, rate, source)
    return MarkerRecording.sampled(
        source, rate, points.shape[2], markers, tuple(labels), ignored, events
    )


def _events(c3d: Any, rate: float, source: Path) -> tuple[tuple[str, float], ...]:
    """The file's events as (label, seconds from its first frame); none without an EVENT
    group. ``EVENT:TIMES`` holds (minutes, seconds) from the capture's frame 1, and the
    file's first frame is header frame ``first_frame`` (0-based in ezc3d)."""
    group = c3d["parameters"].get("EVENT", {})
    if "LABELS" not in group or "TIMES" not in group:
        return ()
    labels = [str(label).strip() for label in group["LABELS"]["value"]]
    times = np.asarray(group["TIMES"]["value"], dtype=float).reshape(2, -1)
    if times.shape[1] < len(labels) or not np.all(np.isfinite(times)):
        raise InputError.at(source, "EVENT:TIMES", times.shape, f"(2, {len(labels)}) finite")
    first = float(c3d["header"]["points"]["first_frame"]) / rate
    seconds = 60.0 * times[0] + times[1] - first
    return tuple((label, float(at)) for label, at in zip(labels, seconds, strict=False))


MIN_FRAMES = 10
"""Frames of the shortest capture file imported (a trial needs a rest, a motion, a hold)."""


def _label_index(
    labels: list[str], names: Mapping[str, str | None], source: Path
) -> dict[str, int]:
    """Label -> point index; refused if a label the markers use names two points, or two
    markers of the set are mapped to one label (one hand path would be the other's)."""
    used: dict[str, str] = {}
    for canonical, label in names.items():
        if label is None or label not in labels:
            continue
        if label in used:
            raise InputError(
                f"{source}: markers {used[label]} and {canonical} are both mapped to the "
                f"label {label!r}; each marker needs its own"
            )
        used[label] = canonical
        if labels.count(label) > 1:
            where = [i for i, name in enumerate(labels) if name == label]
            raise InputError(
                f"{source}: POINT:LABELS: {label!r} labels {len(where)} points ({where}); "
                "a marker's label must be unique"
            )
    return {label: i for i, label in enumerate(labels)}


def _check_spikes(source: Path, label: str, xyz: NDArray[np.float64]) -> None:
    """Refuse a marker that leaves the world (+-MAX_POSITION_M): a spike, or wrong units."""
    far = np.abs(np.nan_to_num(xyz)) > MAX_POSITION_M
    if far.any():
        frame = int(np.argmax(far.any(axis=1)))
        raise InputError(
            f"{source}: marker {label!r} at frame {frame} is at {xyz[frame].round(3).tolist()} m"
            f" in W: expected within +-{MAX_POSITION_M:g} m (a spike, or POINT:UNITS wrong?)"
        )
