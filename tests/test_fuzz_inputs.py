"""Fuzzed inputs (issue 9): the scenario loader, the demonstration loader, the CLI.

Every generated input must end in a valid result or a one-line ``InputError``
that names the file (exit status 2 and one ``drake-imit: error:`` line on the
command line) -- never another exception, never over a time bound, never a
results file written from bad data. Each input is counted in the reliability
ledger (``tests/reliability.py``), reported at the end of the run.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import shutil
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from reliability import attempt

from drake_imit.cli import main
from drake_imit.encoding.demonstration import Demonstration
from drake_imit.encoding.demonstrations import synthesise_demonstrations
from drake_imit.encoding.recordings import load_demonstrations
from drake_imit.encoding.recordings_write import write_demonstrations
from drake_imit.io.scenario import Scenario, default_scenario_path
from drake_imit.io.scenario_files import load_scenario, scenario_from_dict
from drake_imit.util.errors import InputError

BOUND_S = 20.0
"""Hard time bound of one fuzzed call (a hang is a failure); generous for a shared CI box."""

FUZZ = settings.get_profile("reliability")
DEFAULT_BYTES = default_scenario_path().read_bytes()
DEFAULT = tomllib.loads(DEFAULT_BYTES.decode("utf-8"))


def reduced(data: dict[str, Any], **demonstrations: Any) -> dict[str, Any]:
    """A copy of a scenario table with fewer, shorter demonstrations (fast to synthesise)."""
    out = copy.deepcopy(data)
    out["demonstrations"].update(
        arms=["right"], gestures=["contralateral"], dots=[True], per_condition=2, **demonstrations
    )
    return out


# -- writing TOML (the fuzz writes edited tables back to files) --------------------


def toml_value(value: Any) -> str:
    """One TOML value, inline; NaN and infinities as TOML writes them."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"not a TOML value: {value!r}")


def toml_text(data: dict[str, Any]) -> str:
    """A whole table as ``key = value`` lines (sub-tables inline)."""
    return "".join(
        f"{json.dumps(k, ensure_ascii=False)} = {toml_value(v)}\n" for k, v in data.items()
    )


def test_toml_writer_round_trips_the_default_scenario() -> None:
    assert tomllib.loads(toml_text(DEFAULT)) == DEFAULT
    odd = {"a": [math.inf, -math.inf, 1e308], "b\nc": {"d": [], "e": "x\ty"}}
    assert tomllib.loads(toml_text(odd)) == odd


# -- strategies: edits of a parsed table ---------------------------------------------


def paths_of(data: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys and indices) into nested tables and lists, root included."""
    out = [prefix]
    if isinstance(data, dict):
        for key, value in data.items():
            out += paths_of(value, (*prefix, key))
    elif isinstance(data, list):
        for index, value in enumerate(data):
            out += paths_of(value, (*prefix, index))
    return out


def at(data: Any, path: tuple) -> Any:
    for key in path:
        data = data[key]
    return data


SPECIAL_NUMBERS = [
    math.nan,
    math.inf,
    -math.inf,
    1e308,
    -1e308,
    5e-324,
    0.0,
    -0.0,
    -1,
    0,
    2**63 - 1,
]
leaf = st.one_of(
    st.sampled_from(SPECIAL_NUMBERS),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    st.booleans(),
    st.text(max_size=12),
    st.just("calibrate"),
    st.just("x" * 5000),
)
bad_value = st.recursive(
    leaf,
    lambda inner: st.one_of(
        st.lists(inner, max_size=5), st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


@st.composite
def edited(draw: st.DrawFn, base: dict[str, Any], max_edits: int = 3) -> dict[str, Any]:
    """``base`` with 1..max_edits random edits: delete a key, replace a value, add a key."""
    data = copy.deepcopy(base)
    for _ in range(draw(st.integers(1, max_edits))):
        paths = paths_of(data)
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["delete", "replace", "add", "scale"]))
        parent = at(data, path[:-1]) if path else None
        if kind == "delete" and path:
            del parent[path[-1]]
        elif kind == "replace" and path:
            parent[path[-1]] = draw(bad_value)
        elif kind == "scale" and path and isinstance(parent[path[-1]], int | float):
            parent[path[-1]] = parent[path[-1]] * draw(st.sampled_from([-1, 10, 1000, 1e9]))
        else:
            target = at(data, path)
            if isinstance(target, dict):
                target[draw(st.text(min_size=1, max_size=10))] = draw(bad_value)
            elif isinstance(target, list):
                target.append(draw(bad_value))
    return data


BYTE_KINDS = ["truncate", "random", "splice", "latin-1", "utf-16", "utf-32", "empty", "huge", "nul"]
byte_recipe = st.tuples(
    st.sampled_from(BYTE_KINDS), st.floats(0.0, 1.0), st.binary(min_size=1, max_size=40)
)
"""Byte-level damage, drawn small (kind, where as a fraction, bytes) and applied by
:func:`apply_bytes` -- the file itself never goes through a strategy."""


def apply_bytes(blob: bytes, recipe: tuple[str, float, bytes]) -> bytes:
    """Truncation, random bytes, other encodings, a 2 MB file, a NUL byte."""
    kind, where, extra = recipe
    at_byte = int(where * len(blob))
    if kind == "truncate":
        return blob[:at_byte]
    if kind == "random":
        return extra * (1 + int(where * 100))
    if kind == "splice":
        return blob[:at_byte] + extra + blob[at_byte:]
    if kind in ("latin-1", "utf-16", "utf-32"):
        text = blob.decode("utf-8", errors="replace").replace("\ufffd", "?")
        text = text.replace("# The paper", "# \u00c9preuve: the paper", 1) + "# \u00e9\n"
        return text.encode(kind)
    if kind == "empty":
        return b""
    if kind == "huge":
        return blob + b"# padding\n" * 200_000  # 2 MB
    return blob[:at_byte] + b"\x00" + blob[at_byte:]


# -- checks ----------------------------------------------------------------------------


def check_one_line_error(outcome: str, value: Any, must_name: str) -> None:
    """A rejected input has a one-line message naming ``must_name``; crashes/hangs fail."""
    if outcome in ("crash", "hang"):
        raise AssertionError(f"{outcome}: {type(value).__name__}: {value}") from value
    if outcome == "rejected":
        message = str(value)
        assert "\n" not in message and "\r" not in message, message
        assert must_name in message, message


# -- the scenario loader --------------------------------------------------------------


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("fuzz")


def load_bytes(blob: bytes, folder: Path, name: str = "edited.toml") -> tuple[str, Any, Path]:
    path = folder / name
    path.write_bytes(blob)
    outcome, value = attempt("scenario loader", lambda: load_scenario(path), seconds=BOUND_S)
    return outcome, value, path


@settings(FUZZ, max_examples=500)
@given(data=edited(DEFAULT))
def test_scenario_loader_survives_edited_tables(data: dict[str, Any], scratch: Path) -> None:
    outcome, value, path = load_bytes(toml_text(data).encode("utf-8"), scratch)
    check_one_line_error(outcome, value, str(path))
    if outcome == "valid":
        assert isinstance(value, Scenario) and value.source == path


@settings(FUZZ, max_examples=200)
@given(recipe=byte_recipe)
def test_scenario_loader_survives_damaged_bytes(
    recipe: tuple[str, float, bytes], scratch: Path
) -> None:
    outcome, value, path = load_bytes(apply_bytes(DEFAULT_BYTES, recipe), scratch)
    check_one_line_error(outcome, value, str(path))
    if outcome == "valid":
        assert isinstance(value, Scenario)


@pytest.mark.parametrize(
    ("blob", "words"),
    [
        (b"", "seed is missing"),
        (DEFAULT_BYTES + b"#" * 2_000_000, "bytes; expected < 1 MB"),
        (DEFAULT_BYTES.decode().replace("# The", "# \u00c9 The").encode("latin-1"), "not UTF-8"),
        (DEFAULT_BYTES.decode().encode("utf-16"), "not UTF-8"),
        (b"x = " + b"[" * 50_000 + b"]" * 50_000, "nested too deep"),
        (DEFAULT_BYTES + b'\n"a\\nb" = 1\n', '"a\\nb"'),
    ],
    ids=["empty", "2MB", "latin-1", "utf-16", "deep-nesting", "newline-key"],
)
def test_scenario_loader_names_each_kind_of_damage(blob: bytes, words: str, tmp_path: Path) -> None:
    outcome, value, path = load_bytes(blob, tmp_path)
    assert outcome == "rejected", (outcome, value)
    check_one_line_error(outcome, value, str(path))
    assert words in str(value)


def test_scenario_loader_accepts_a_byte_order_mark(tmp_path: Path) -> None:
    outcome, value, _ = load_bytes(b"\xef\xbb\xbf" + DEFAULT_BYTES, tmp_path)
    assert outcome == "valid"
    assert value == load_scenario(default_scenario_path()) or value.seed == DEFAULT["seed"]


# -- the demonstration loader ----------------------------------------------------------


@pytest.fixture(scope="module")
def demo_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A small valid set: 2 demonstrations with dots and 2 without, 0.6 s each."""
    data = reduced(DEFAULT, duration_s=0.6, hold_s=0.1)
    data["demonstrations"]["dots"] = [True, False]
    scenario = scenario_from_dict(data, source=default_scenario_path())
    folder = tmp_path_factory.mktemp("demos") / "set"
    write_demonstrations(synthesise_demonstrations(scenario), folder, scenario=scenario)
    return folder


CELLS = ["", "nan", "NaN", "inf", "-inf", "1e400", "1e999999999", "-1e-400", "abc", "0x10", "1,2",
         "1e308", "  ", "1_0", "\u0661", "--1", "sNaN", "Infinity"]  # fmt: skip
TOML_VALUES = ['nan', 'inf', '-1', '0', '1e308', '"x"', '[]', '{}', 'true', '"../x.csv"',
               '"000_joints.csv"', '"manifest.toml"', '2', '"left"', '[[[]]]',
               '"\\u0000"']  # fmt: skip


LINE_KINDS = ["delete", "duplicate", "swap", "cell", "drop", "add", "time"]
line_recipe = st.lists(
    st.tuples(
        st.sampled_from(LINE_KINDS),
        st.floats(0.0, 1.0, exclude_max=True),
        st.floats(0.0, 1.0, exclude_max=True),
        st.one_of(
            st.sampled_from(CELLS),
            st.text(max_size=8).map(lambda s: s.replace("\n", "").replace("\r", "")),
        ),
        st.sampled_from(TOML_VALUES),
        st.floats(-0.5, 0.5),
    ),
    min_size=1,
    max_size=3,
)
"""Line and cell edits: (kind, which line, which cell, a cell, a TOML value, a time shift)."""


def apply_lines(text: str, is_csv: bool, recipe: list[tuple]) -> str:
    """Apply line edits to a CSV (rows and cells) or a manifest (lines and values)."""
    lines = text.splitlines()
    for kind, where, which, cell, toml, shift in recipe:
        if not lines:
            break
        k = int(where * len(lines))
        if kind == "delete":
            del lines[k]
        elif kind == "duplicate":
            lines.insert(k, lines[k])
        elif kind == "swap" and k + 1 < len(lines):
            lines[k], lines[k + 1] = lines[k + 1], lines[k]
        elif is_csv and kind in ("cell", "drop", "add", "time"):
            cells = lines[k].split(",")
            j = int(which * len(cells))
            if kind == "cell":
                cells[j] = cell
            elif kind == "drop":
                del cells[j]
            elif kind == "add":
                cells.insert(j, cell)
            else:
                with contextlib.suppress(ValueError):
                    cells[0] = repr(float(cells[0]) + shift)
            lines[k] = ",".join(cells)
        elif not is_csv:
            if "=" in lines[k] and kind in ("cell", "time", "drop"):
                lines[k] = f"{lines[k].split('=')[0]}= {toml}"
            else:
                lines.insert(k, f"{json.dumps(cell or 'k')} = {toml}")
    return "\n".join(lines) + "\n"


damage_recipe = st.tuples(st.sampled_from(["lines", "lines", "bytes"]), line_recipe, byte_recipe)


def damage(folder: Path, name: str, recipe: tuple) -> None:
    how, lines, blob = recipe
    path = folder / name
    if how == "lines":
        text = path.read_bytes().decode("utf-8", errors="replace")
        path.write_text(apply_lines(text, name.endswith(".csv"), lines), encoding="utf-8")
    else:
        path.write_bytes(apply_bytes(path.read_bytes(), blob))


def demo_names(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@settings(FUZZ, max_examples=450)
@given(data=st.data())
def test_demonstration_loader_survives_damaged_sets(data: st.DataObject, demo_set: Path) -> None:
    names = demo_names(demo_set)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp) / "set"
        shutil.copytree(demo_set, folder)
        for _ in range(data.draw(st.integers(1, 2))):
            damage(folder, data.draw(st.sampled_from(names)), data.draw(damage_recipe))
        outcome, value = attempt(
            "demonstration loader", lambda: load_demonstrations(folder), seconds=BOUND_S
        )
        check_one_line_error(outcome, value, str(folder))
        if outcome == "valid":
            assert isinstance(value, tuple) and all(isinstance(d, Demonstration) for d in value)


@pytest.mark.parametrize("cell", ["1e400", "1e999999999", "-1e400"])
@pytest.mark.parametrize("name", ["000_joints.csv", "000_vision.csv"])
def test_numbers_too_large_for_a_float_are_rejected(
    demo_set: Path, tmp_path: Path, cell: str, name: str
) -> None:
    folder = tmp_path / "set"
    shutil.copytree(demo_set, folder)
    lines = (folder / name).read_text().splitlines()
    cells = lines[3].split(",")
    cells[2] = cell
    lines[3] = ",".join(cells)
    (folder / name).write_text("\n".join(lines) + "\n")
    with pytest.raises(InputError, match=r"000_.*row 4, .*expected a finite"):
        load_demonstrations(folder)


# -- the command line ---------------------------------------------------------------

CLI_BASE = reduced(DEFAULT, duration_s=0.6, hold_s=0.1)


def run_cli(argv: list[str]) -> tuple[int, str, str]:
    """``drake-imit argv`` in-process; returns (status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            status = main(argv)
        except SystemExit as exit_:  # argparse
            status = int(exit_.code or 0)
    return status, out.getvalue(), err.getvalue()


def cli_outcome(value: tuple[int, str, str]) -> str:
    """Exit 0 is a valid run, 2 a rejected input, anything else a crash."""
    return {0: "valid", 2: "rejected"}.get(value[0], "crash")


def check_cli_error(status: int, stderr: str) -> None:
    assert status == 2, (status, stderr)
    lines = stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("drake-imit: error:"), stderr
    assert "Traceback" not in stderr


@settings(FUZZ, max_examples=150)
@given(
    edits=st.one_of(st.none(), edited(CLI_BASE, max_edits=1)),
    command=st.sampled_from(["experiment", "demonstrate", "kinematics"]),
    bad=st.sampled_from(["scenario", "preference", "out-file", "out-proc", "demos", "solver"]),
)
def test_cli_answers_bad_input_with_one_line_and_status_2(
    edits: dict[str, Any] | None, command: str, bad: str, scratch: Path
) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        scenario = root / "scenario.toml"
        scenario.write_text(toml_text(CLI_BASE if edits is None else edits))
        blocker = root / "a-file"
        blocker.write_text("not a folder\n")
        out = {"out-file": blocker / "out", "out-proc": Path("/proc/drake-imit-out")}.get(
            bad, root / "out"
        )
        argv = [command, str(scenario)]
        if command != "kinematics":
            argv += ["--out", str(out)]
        if command == "experiment":
            try:
                load_scenario(scenario)
                scenario_ok = True
            except InputError:
                scenario_ok = False
            if bad == "preference" or (bad == "scenario" and scenario_ok):
                argv += ["--preference", "no such\npreference"]
            elif bad == "demos":
                argv += ["--demos", str(root / "missing")]
            elif bad == "solver":
                argv += ["--solver", "no_such_solver"]
        outcome, value = attempt(
            "command line", lambda: run_cli(argv), seconds=BOUND_S, classify=cli_outcome
        )
        if outcome not in ("valid", "rejected"):
            raise AssertionError(f"{outcome}: {value!r}")
        status, stdout, stderr = value
        if status == 0:  # a valid run: only possible with a valid scenario and --out
            assert command != "experiment"
            valid = load_scenario(scenario)
            if command == "demonstrate":
                count = len(valid.conditions) * valid.demonstrations.per_condition
                assert len(load_demonstrations(out)) == count
            else:
                assert stdout.strip()
        else:
            check_cli_error(status, stderr)
            assert not list(root.rglob("results.json"))


ENTRY = Path(sys.executable).with_name("drake-imit")


@pytest.mark.parametrize(
    "extra",
    [
        ["--preference", "nope"],
        ["--out", "{root}/a-file/out"],
        ["--demos", "{root}/missing"],
        ["--solver", "nope"],
        ["--broken-flag"],
    ],
    ids=["preference", "out-under-a-file", "missing-demos", "solver", "unknown-flag"],
)
def test_the_installed_entry_point_answers_bad_input_with_one_line(
    extra: list[str], tmp_path: Path
) -> None:
    (tmp_path / "a-file").write_text("x\n")
    scenario = tmp_path / "s.toml"
    scenario.write_text(toml_text(CLI_BASE))
    argv = [str(ENTRY), "experiment", str(scenario), *(a.format(root=tmp_path) for a in extra)]
    if "--out" not in extra:
        argv += ["--out", str(tmp_path / "out")]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120, check=False)
    outcome = "rejected" if done.returncode == 2 else "crash"
    from reliability import LEDGER

    LEDGER.tried("command line (subprocess)", outcome)
    check_cli_error(done.returncode, done.stderr)
    assert not list(tmp_path.rglob("results.json"))


def test_a_bad_scenario_file_through_the_entry_point(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_bytes(DEFAULT_BYTES[:700])
    done = subprocess.run(
        [str(ENTRY), "kinematics", str(scenario)],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    check_cli_error(done.returncode, done.stderr)
    assert str(scenario) in done.stderr
