"""Imports only go down the pipeline: no module imports from a layer above it, no cycle.

The imports are read from the source with ``ast`` -- every ``import`` and
``from ... import`` statement, also those under ``if TYPE_CHECKING:`` and inside
functions -- so a lazy import cannot hide an upward dependency.

:data:`LAYERS` lists the stages bottom to top, each with its modules (names
relative to ``drake_imit``); every stage below the experiment is the subpackage of
its name. A module may import from its own layer and the layers below it; a new
module must be placed in a layer before this test passes.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

import drake_imit

LAYERS: dict[str, tuple[str, ...]] = {
    # files, errors, limits, atomic output, workers, progress; the typed loader
    "util": (
        "util.errors",
        "util.interrupts",
        "util.progress",
        "util.parallel",
        "util.pchip",
        "util.input_limits",
        "util.atomic_io",
        "util.toml_input",
        "util.output_folder",
        "util.results_input",
        "util.schema",
        "util.goal_layout",
    ),
    "io": ("io.scenario", "io.scenario_files", "io.results"),
    "robot": (
        "robot.inertia_repair",
        "robot.model_source",
        "robot.description",
        "robot.robot_model",
        "robot.collision_shapes",
        "robot.scene",
        "robot.hand_contact",
        "robot.shoulder_map",
        "robot.clearance",
        "robot.best_reach",
    ),
    "encoding": (
        "encoding.condition",
        "encoding.demonstration",
        "encoding.demonstrations",
        "encoding.random_motion",
        "encoding.recordings",
        "encoding.recordings_write",
        "encoding.keypoints",
        "encoding.left_right_hmm",
        "encoding.generalisation",
        "encoding.hmm",
        "encoding.weights",
    ),
    # motion-capture input: IK on the demonstrator model, HMM recognition of trials
    "capture": (
        "capture.mocap_markers",
        "capture.mocap_c3d",
        "capture.mocap_bvh",
        "capture.mocap_ik",
        "capture.mocap_trunk",
        "capture.hand_contact",
        "capture.mocap_trials",
        "capture.mocap_import",
        "capture.import_report",
        "capture.mocap_sessions",
    ),
    "reproduction": (
        "reproduction.condition_model",
        "reproduction.candidates",
        "reproduction.reference",
        "reproduction.terms",
        "reproduction.cost",
        "reproduction.baseline",
        "reproduction.evaluators",
        "reproduction.program",
        "reproduction.feasibility",
        "reproduction.drake_nlp",
        "reproduction.objective",
        "reproduction.dense_qp",
        "reproduction.step_qp",
        "reproduction.gauss_newton",
        "reproduction.solvers",
        "reproduction.gesture_check",
        "reproduction.trajectory",
    ),
    "checks": ("checks.simulation_plant", "checks.simulation", "checks.setup_checks"),
    "experiment": ("outcomes", "experiment"),
    # downstream of a run: its outputs, and what runs many (sweep, bench)
    "analysis": (
        "analysis.report",
        "analysis.figure_style",
        "analysis.condition_figures",
        "analysis.hand_path_figures",
        "analysis.table_figures",
        "analysis.solver_figures",
        "analysis.figures",
        "analysis.replay",
        "analysis.preference_geometry",
        "analysis.preference_learning",
        "analysis.preference_plots",
        "analysis.sweep_grid",
        "analysis.sweep_summary",
        "analysis.sweep_runner",
        "analysis.robustness",
        "analysis.bench",
        "analysis.bench_stages",
        "analysis.bench_report",
        "analysis.compare",
    ),
    "cli": ("cli_arguments", "cli"),
    # the Python API a notebook uses: a run and its tables, trajectories and figures
    "api": ("api",),
}
"""The stages, bottom to top, and their modules."""

PACKAGE = Path(drake_imit.__file__).parent


def module_files(package: Path) -> dict[str, Path]:
    """Every module of the package by dotted name relative to it (``__init__`` as its package)."""
    files = {}
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(package).with_suffix("").parts
        if parts[-1] == "__init__":
            parts = parts[:-1]
        files[".".join(parts)] = path
    return files


def imported_modules(path: Path, name: str, known: set[str], root: str) -> set[str]:
    """The package's modules that the file imports anywhere (top level, functions, TYPE_CHECKING).

    ``from root.a import b`` counts as ``a.b`` when that is a module, else ``a``;
    relative imports are resolved against the module's own package.
    """
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        targets: list[str] = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                stem = ".".join([root, *base, *([node.module] if node.module else [])])
            else:
                stem = node.module or ""
            targets = [f"{stem}.{alias.name}" for alias in node.names] + [stem]
        for target in targets:
            if target != root and not target.startswith(root + "."):
                continue
            relative = target[len(root) + 1 :]
            while relative and relative not in known:
                relative = relative.rpartition(".")[0]
            if relative and relative != name:
                found.add(relative)
    # a "from a import b" names both a.b and a: keep the deepest only
    return {m for m in found if not any(o.startswith(m + ".") for o in found)}


def import_graph(package: Path, root: str) -> dict[str, set[str]]:
    """Module -> the package's modules it imports."""
    files = module_files(package)
    known = set(files) - {""}
    return {name: imported_modules(path, name, known, root) for name, path in files.items() if name}


def find_cycle(graph: dict[str, set[str]]) -> list[str]:
    """One import cycle as a path ``[a, b, ..., a]``, or ``[]`` if there is none."""
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str]:
        state[node] = 1
        path.append(node)
        for child in sorted(graph.get(node, ())):
            if state.get(child) == 1:
                return [*path[path.index(child) :], child]
            if child not in state and (cycle := visit(child)):
                return cycle
        path.pop()
        state[node] = 2
        return []

    for node in sorted(graph):
        if node not in state and (cycle := visit(node)):
            return cycle
    return []


def upward_imports(graph: dict[str, set[str]], layers: dict[str, tuple[str, ...]]) -> list[str]:
    """Each import of a module from a layer above its own, as a sentence."""
    rank = {m: (i, layer) for i, (layer, mods) in enumerate(layers.items()) for m in mods}
    problems = []
    for module, imports in sorted(graph.items()):
        if module not in rank:  # a subpackage's __init__ (a docstring)
            continue
        for target in sorted(imports):
            if rank[target][0] > rank[module][0]:
                problems.append(
                    f"{module} ({rank[module][1]}) imports {target} ({rank[target][1]}),"
                    " a layer above it"
                )
    return problems


# -- the package --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def graph() -> dict[str, set[str]]:
    return import_graph(PACKAGE, "drake_imit")


def test_every_module_has_exactly_one_layer(graph: dict[str, set[str]]) -> None:
    placed = [m for mods in LAYERS.values() for m in mods]
    assert len(placed) == len(set(placed)), "a module is in two layers"
    package_inits = {m for m in graph if (PACKAGE / m.replace(".", "/") / "__init__.py").exists()}
    modules = set(graph) - package_inits
    assert sorted(modules - set(placed)) == [], "modules in no layer"
    assert sorted(set(placed) - modules) == [], "layers name modules that do not exist"


def test_every_module_lives_in_the_subpackage_of_its_layer() -> None:
    for layer, modules in LAYERS.items():
        for module in modules:
            expected = (
                module
                if layer in ("experiment", "cli", "api")
                else f"{layer}.{module.split('.')[-1]}"
            )
            assert module == expected, (layer, module)


def test_no_import_cycle(graph: dict[str, set[str]]) -> None:
    cycle = find_cycle(graph)
    assert not cycle, "import cycle: " + " -> ".join(cycle)


def test_no_module_imports_from_a_layer_above_it(graph: dict[str, set[str]]) -> None:
    problems = upward_imports(graph, LAYERS)
    assert not problems, "\n".join(problems)


def test_the_experiment_calls_every_stage_below_it(graph: dict[str, set[str]]) -> None:
    """The experiment is the one place that knows the order: it reaches each stage."""
    reached = {layer for layer, mods in LAYERS.items() if set(mods) & graph["experiment"]} | {
        "experiment"
    }
    below = list(LAYERS)[: list(LAYERS).index("experiment") + 1]
    assert reached >= set(below) - {"capture"}


# -- the checker itself, on a small package written for the test ------------------------


def write_package(root: Path, files: dict[str, str]) -> Path:
    package = root / "pkg"
    for name, text in files.items():
        path = package / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    (package / "__init__.py").touch()
    return package


def test_an_upward_import_in_a_function_or_under_type_checking_is_found(tmp_path: Path) -> None:
    package = write_package(
        tmp_path,
        {
            "low.py": "def f():\n    from pkg.high import g\n",
            "mid.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n"
            "    from pkg import high\n",
            "high.py": "from pkg.low import f\nfrom . import mid\n",
        },
    )
    graph = import_graph(package, "pkg")
    assert graph["low"] == {"high"} and graph["mid"] == {"high"}
    assert graph["high"] == {"low", "mid"}
    layers = {"bottom": ("low", "mid"), "top": ("high",)}
    assert upward_imports(graph, layers) == [
        "low (bottom) imports high (top), a layer above it",
        "mid (bottom) imports high (top), a layer above it",
    ]
    assert find_cycle(graph) in (["high", "low", "high"], ["high", "mid", "high"])


def test_imports_in_subpackages_resolve_to_their_modules(tmp_path: Path) -> None:
    package = write_package(
        tmp_path,
        {
            "io/__init__.py": "from pkg.io.scenario import Scenario\n",
            "io/scenario.py": "from .schema import load\n",
            "io/schema.py": "",
            "robot/model.py": "from ..io import scenario\nimport pkg.io.schema\n",
        },
    )
    graph = import_graph(package, "pkg")
    assert graph["io.scenario"] == {"io.schema"}
    assert graph["robot.model"] == {"io.scenario", "io.schema"}
    assert graph["io"] == {"io.scenario"}
    assert find_cycle(graph) == []


# -- docs/internals.md's module table names the package's modules ----------------------


def documented_modules(text: str) -> list[str]:
    """The modules named in the first column of internals.md's "Modules" table."""
    section = text.split("## Modules, in pipeline order", 1)[1].split("\n## ", 1)[0]
    cells = [line.split("|")[1] for line in section.splitlines() if line.startswith("| `")]
    return [name for cell in cells for name in re.findall(r"`([\w.]+)`", cell)]


def test_internals_lists_every_module_once_and_no_other():
    """The table a reader finds a module in is the package as it is, not as it was."""
    text = (PACKAGE.parent / "docs" / "internals.md").read_text(encoding="utf-8")
    listed = documented_modules(text)
    placed = [m for mods in LAYERS.values() for m in mods]
    assert sorted(m for m in set(listed) if listed.count(m) > 1) == [], "listed twice"
    assert sorted(set(placed) - set(listed)) == [], "modules missing from docs/internals.md"
    assert sorted(set(listed) - set(placed)) == [], "docs/internals.md lists no such module"


MAX_MODULE_LINES = 700
"""The longest a module may be (issue 32: modules small and named after their stage)."""


def test_no_module_is_over_the_line_limit():
    long = {
        name: n
        for name, path in module_files(PACKAGE).items()
        if (n := len(path.read_text().splitlines())) > MAX_MODULE_LINES
    }
    assert long == {}, f"over {MAX_MODULE_LINES} lines: {long}"
