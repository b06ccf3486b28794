"""Same inputs and seed, same results: under load and with any number of workers.

Every solve stops on its iteration caps and tolerances; the wall clock is only a
safety net (``[solver] max_time_s``), so a machine whose cores are saturated by
other processes, or a run on one worker instead of two, must give byte-identical
results: ``results.json`` without its measured times, and every trajectory CSV.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from cli_run import run_cli
from load import cpu_hog, without_timings

pytestmark = pytest.mark.slow


def _identical_outputs(first: Path, second: Path) -> None:
    a = json.loads((first / "results.json").read_text())
    b = json.loads((second / "results.json").read_text())
    assert json.dumps(without_timings(a), sort_keys=True) == json.dumps(
        without_timings(b), sort_keys=True
    )
    names = sorted(p.name for p in (first / "reproductions").glob("*.csv"))
    assert len(names) == 32
    assert names == sorted(p.name for p in (second / "reproductions").glob("*.csv"))
    for name in names:
        assert (first / "reproductions" / name).read_bytes() == (
            second / "reproductions" / name
        ).read_bytes(), name


def test_a_saturated_machine_and_one_worker_give_the_idle_two_worker_results(
    default_run: Path, tmp_path: Path
) -> None:
    out = tmp_path / "loaded"
    with cpu_hog() as hogs:
        assert run_cli("experiment", "--out", str(out), "--quiet", "--workers", "1") == 0
        assert all(hog.poll() is None for hog in hogs)  # the load lasted the whole run
    _identical_outputs(default_run, out)
    results = json.loads((out / "results.json").read_text())
    assert not any("safety net" in w for w in results["warnings"])


def test_a_worker_count_below_one_exits_2(tmp_path: Path, capsys) -> None:
    assert run_cli("experiment", "--out", str(tmp_path / "x"), "--workers", "0") == 2
    assert "--workers" in capsys.readouterr().err
