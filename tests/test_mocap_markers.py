"""Marker gaps, resampling, lab frames and the optional imports (issue 22)."""

from __future__ import annotations

import builtins
import math

import numpy as np
import pytest

from drake_imit.capture.mocap_c3d import require
from drake_imit.capture.mocap_markers import (
    PRESETS,
    LabFrame,
    fill_gaps,
    resample_points,
    resolve_names,
    sample_times,
)
from drake_imit.util.errors import InputError

RATE = 200.0


def circle(t: np.ndarray) -> np.ndarray:
    return np.column_stack([np.cos(2 * t), np.sin(2 * t), 0.1 * t])


def test_gaps_shorter_than_0_1_s_are_filled_by_a_spline_and_longer_ones_stay() -> None:
    t = sample_times(3.0, RATE)
    true = circle(t)
    p = true.copy()
    short = (t >= 0.5) & (t < 0.59)  # 18 frames = 0.09 s
    long = (t >= 1.5) & (t < 1.8)  # 0.3 s
    exact = (t >= 2.2) & (t < 2.3)  # 20 frames = 0.1 s: not shorter, not filled
    p[short | long | exact] = np.nan
    p[3, 1] = np.nan  # one coordinate missing: the whole sample is missing
    filled = fill_gaps(t, p)
    assert np.max(np.abs(filled[short] - true[short])) < 1e-4
    assert np.isnan(filled[long]).all() and np.isnan(filled[exact]).all()
    assert np.all(np.isfinite(filled[3])) and np.allclose(filled[3], true[3], atol=1e-6)


def test_gaps_at_the_ends_are_never_filled() -> None:
    t = sample_times(1.0, RATE)
    p = circle(t)
    p[:3] = np.nan
    p[-2:] = np.nan
    filled = fill_gaps(t, p)
    assert np.isnan(filled[:3]).all() and np.isnan(filled[-2:]).all()


def test_resampling_keeps_a_long_gap_as_missed_detections() -> None:
    t = sample_times(2.0, RATE)
    p = circle(t)[:, None]
    p[(t > 0.7) & (t < 1.0)] = np.nan
    at = sample_times(2.0, 15.0)
    out = resample_points(t, p, at)[:, 0]
    inside = (at > 0.71) & (at < 0.99)
    assert np.isnan(out[inside]).all() and inside.sum() == 4
    assert np.allclose(out[~np.isnan(out[:, 0])], circle(at)[~np.isnan(out[:, 0])], atol=1e-3)


@pytest.mark.parametrize("up", ["x", "y", "z"])
def test_lab_frame_round_trip_and_vertical_axis(up) -> None:
    lab = LabFrame(up=up, yaw=math.radians(40.0), origin_m=(0.3, -0.2, 0.1), unit_m=1e-3)
    rng = np.random.default_rng(1)
    p = rng.normal(size=(10, 3))
    assert np.allclose(lab.to_world(lab.to_lab(p)), p)
    R = lab.rotation()
    assert np.isclose(np.linalg.det(R), 1.0)
    vertical = np.zeros(3)
    vertical["xyz".index(up)] = 1.0
    assert np.allclose(R @ vertical, [0.0, 0.0, 1.0])  # the lab's up is W's z


def test_plug_in_gait_preset_and_overrides() -> None:
    names = resolve_names("plug-in-gait", {"L_FINGERTIP": "LIDX"}, "labels.toml")
    assert names["R_ACROMION"] == "RSHO" and names["L_ELBOW_MED"] is None
    assert names["L_FINGERTIP"] == "LIDX"
    assert set(PRESETS["drake-imit"]) == set(PRESETS["plug-in-gait"])
    with pytest.raises(InputError, match=r"labels.toml: markers.L_KNEE = 'LKNE'"):
        resolve_names("plug-in-gait", {"L_KNEE": "LKNE"}, "labels.toml")
    with pytest.raises(InputError, match=r"markers.preset = 'vicon'"):
        resolve_names("vicon", {}, "labels.toml")


def test_a_missing_optional_dependency_is_one_line_naming_the_extra(monkeypatch) -> None:
    real_import = builtins.__import__

    def no_ezc3d(name, *args, **kwargs):
        if name == "ezc3d":
            raise ImportError("No module named 'ezc3d'")
        return real_import(name, *args, **kwargs)

    monkeypatch.delitem(__import__("sys").modules, "ezc3d", raising=False)
    monkeypatch.setattr(builtins, "__import__", no_ezc3d)
    monkeypatch.setattr("importlib.import_module", lambda name: no_ezc3d(name))
    with pytest.raises(InputError, match=r"^ezc3d is not installed: .*drake-imit\[mocap\]"):
        require("ezc3d")
