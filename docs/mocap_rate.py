"""Measure the import rate of docs/mocap.md: the default set's 40 reaches as C3D files.

Run: PYTHONPATH=. .venv/bin/python docs/mocap_rate.py [RATE_HZ] [--pig]
Writes 40 single-trial C3D files (the synthetic demonstrator's reaches, a protracting
girdle and a leaning trunk, thorax markers, 2 mm noise, 5 % dropouts), imports them
three times with ``drake-imit import c3d`` in this process, and prints each wall and
CPU time, the rates, and the machine's load average (1 min) before and after: a
benchmark, not a test. The import is one thread, so its CPU time is about the wall time
it takes on a quiet machine.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from mocap_files import (  # noqa: E402 (the tests' file writers)
    LAB_TOML,
    label_of,
    labels_toml,
    marker_motion,
    moving_body_demonstrations,
    noise_free_scenario,
    spoil,
    write_c3d,
)

from drake_imit.capture.mocap_markers import PRESETS  # noqa: E402
from drake_imit.cli import main  # noqa: E402


def write_session(folder: Path, rate_hz: float, pig: bool) -> list[str]:
    scenario = noise_free_scenario()
    rng = np.random.default_rng(0)
    names = {k: v for k, v in PRESETS["plug-in-gait"].items() if v} if pig else None
    files, entries = [], []
    for i, (demo, body) in enumerate(moving_body_demonstrations(scenario)):
        t, markers = marker_motion(scenario, demo, rate_hz, body=body, trunk=True,
                                   with_knuckle=pig)  # fmt: skip
        if pig:
            for name in ("L_FINGERTIP", "R_FINGERTIP", "L_ELBOW_MED", "R_ELBOW_MED"):
                del markers[name]
        markers = spoil(t, markers, rng)
        files.append(str(write_c3d(folder / f"t{i:02d}.c3d", markers, rate_hz, names=names)))
        entries.append(label_of(f"t{i:02d}", demo))
    extra = LAB_TOML + ("[markers]\npreset = 'plug-in-gait'\n" if pig else "")
    (folder / "labels.toml").write_text(labels_toml(entries, extra))
    return files


def main_rate() -> None:
    rate_hz = float(sys.argv[1]) if len(sys.argv) > 1 and sys.argv[1][0].isdigit() else 100.0
    pig = "--pig" in sys.argv
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        files = write_session(folder, rate_hz, pig)
        for run in range(3):
            load = os.getloadavg()[0]
            started, cpu = time.perf_counter(), time.process_time()
            out = folder / f"out{run}"
            args = ["import", "c3d", *files, "--labels", str(folder / "labels.toml")]
            assert main([*args, "--out", str(out)]) == 0
            elapsed, cpu = time.perf_counter() - started, time.process_time() - cpu
            print(f"{len(files)} trials at {rate_hz:g} Hz{' (Plug-in Gait)' if pig else ''}: "
                  f"{elapsed:.1f} s, {len(files) / elapsed:.1f} trials/s (CPU {cpu:.1f} s, "
                  f"{len(files) / cpu:.1f} trials/CPU-s); load {load:.1f} -> "
                  f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")  # fmt: skip


if __name__ == "__main__":
    main_rate()
