"""Every notebook in ``notebooks/`` runs top to bottom (quick mode) and shows its results."""

from __future__ import annotations

import os
import re
import sys
import time
from pathlib import Path

import pytest

NOTEBOOKS = Path(__file__).resolve().parents[1] / "notebooks"

pytestmark = [
    pytest.mark.slow,
    # jupyter's own deprecations (kernel start-up, zmq, datetime), not ours
    pytest.mark.filterwarnings("ignore::DeprecationWarning:jupyter_client.*"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning:jupyter_core.*"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning:nbclient.*"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning:zmq.*"),
    pytest.mark.filterwarnings("ignore::DeprecationWarning:traitlets.*"),
    pytest.mark.filterwarnings("ignore::RuntimeWarning:zmq.*"),
]


@pytest.fixture
def kernel_env(tmp_path, monkeypatch) -> Path:
    """A python3 kernelspec that runs *this* interpreter, and the quick-mode environment."""
    from ipykernel.kernelspec import install

    prefix = tmp_path / "jupyter"
    install(kernel_name="python3", prefix=str(prefix))  # argv[0] = sys.executable
    monkeypatch.setenv("JUPYTER_PATH", str(prefix / "share" / "jupyter"))
    monkeypatch.setenv("DRAKE_IMIT_NOTEBOOK_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "mpl"))
    monkeypatch.setenv("DRAKE_IMIT_COMPARE_DIR", str(tmp_path / "compare_solvers"))
    work = tmp_path / "work"
    work.mkdir()
    return work


def _outputs(nb) -> list[dict]:
    return [out for cell in nb.cells if cell.cell_type == "code" for out in cell.outputs]


@pytest.mark.parametrize("name", ["bekkering", "solver_comparison", "goal_preference"])
def test_notebook_runs_and_shows_a_figure_and_a_table(name, kernel_env):
    import nbformat
    from jupyter_client.kernelspec import KernelSpecManager
    from nbclient import NotebookClient

    # run where a user would, not from the repository: every path comes from the package
    assert not kernel_env.resolve().is_relative_to(NOTEBOOKS.parent.resolve())
    spec = KernelSpecManager().get_kernel_spec("python3")
    assert spec.argv[0] == sys.executable
    nb = nbformat.read(NOTEBOOKS / f"{name}.ipynb", as_version=4)
    assert not _outputs(nb), "notebooks are committed with their outputs stripped"
    client = NotebookClient(
        nb, kernel_name="python3", timeout=600, resources={"metadata": {"path": str(kernel_env)}}
    )
    begin = time.perf_counter()
    client.execute()
    print(f"{name}: executed in {time.perf_counter() - begin:.1f} s")
    outputs = _outputs(nb)
    errors = [out for out in outputs if out.output_type == "error"]
    assert not errors, "\n".join(f"{e.ename}: {e.evalue}" for e in errors)
    rich = [out.get("data", {}) for out in outputs if out.output_type == "display_data"]
    assert any("image/png" in data for data in rich), "no figure was shown"
    assert any("text/markdown" in data and "|---" in data["text/markdown"] for data in rich), (
        "no table was shown"
    )
    printed = "".join(out.get("text", "") for out in outputs if out.output_type == "stream")
    if name == "goal_preference":  # learned choices by arm name, not candidate index
        choices = re.findall(r"labelled the (\w+) arm, the learned alpha chooses the (\w+) arm",
                             printed)  # fmt: skip
        assert choices and all(a in ("left", "right") and b in ("left", "right")
                               for a, b in choices), printed[-2000:]  # fmt: skip
    if name == "solver_comparison":
        assert "runs failed:" in printed
        assert f"compare-solvers output: {os.environ['DRAKE_IMIT_COMPARE_DIR']}" in printed
        shown = "".join(data.get("text/markdown", "") for data in rich)
        assert "Each time is the median of 1 run (" in shown  # what repeats=1 measured
    if name == "goal_preference":  # the learned alpha explained from this run's numbers
        assert "goals in which every chosen arm costs less:" in printed
    if name == "bekkering":
        assert "warning:" not in printed  # the shipped scenario: notes, no problems
