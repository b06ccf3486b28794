"""No function in drake_imit/ is longer than 60 lines, except those docs/internals.md lists.

A function's length is counted from its ``def`` line to its last line, its docstring
included (what a reader scrolls through). The list of exceptions is the table under
"Functions longer than 60 lines" in ``docs/internals.md``: one row per function, named
``module.qualname`` (relative to ``drake_imit``), with its length as measured here (with
and without its docstring) and its reason. A function listed as long only by its
docstring must fit in 60 lines without it. Run as a script, this file prints every
function over the limit with and without its docstring; with ``--update`` it writes the
measured lengths into the table's rows.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LIMIT = 60
DOCSTRING_REASON = "docstring"
"""The reason of a listed function whose code, without its docstring, fits the limit."""


def function_lengths() -> dict[str, tuple[int, int]]:
    """``module.qualname`` -> (lines from ``def`` to the end, the same without the docstring)."""
    lengths = {}
    for path in sorted((ROOT / "drake_imit").rglob("*.py")):
        module = ".".join(path.relative_to(ROOT / "drake_imit").with_suffix("").parts)
        stack: list[tuple[ast.AST, str]] = [(ast.parse(path.read_text(encoding="utf-8")), "")]
        while stack:
            node, prefix = stack.pop()
            for child in ast.iter_child_nodes(node):
                if not isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                    continue
                name = prefix + child.name
                stack.append((child, name + "."))
                if isinstance(child, ast.ClassDef):
                    continue
                total = child.end_lineno - child.lineno + 1
                first = child.body[0]
                is_doc = isinstance(first, ast.Expr) and isinstance(
                    getattr(first.value, "value", None), str
                )
                docstring = first.end_lineno - first.lineno + 1 if is_doc else 0
                lengths[f"{module}.{name}"] = (total, total - docstring)
    return lengths


INTERNALS = ROOT / "docs" / "internals.md"
ROW = re.compile(r"^\| `([\w.]+)` \| (\d+) \((\d+)\) \| (.+?) \|$", flags=re.MULTILINE)
"""A row of the table: ``| `name` | total (without docstring) | reason |``."""


def _table_section(text: str) -> tuple[int, int]:
    """Where the "Functions longer than 60 lines" section of internals.md starts and ends."""
    start = text.index("## Functions longer than 60 lines")
    end = text.find("\n## ", start + 1)
    return start, len(text) if end < 0 else end


def listed_rows() -> dict[str, tuple[int, int, str]]:
    """``module.qualname`` -> (listed lines, listed lines without docstring, reason)."""
    text = INTERNALS.read_text(encoding="utf-8")
    start, end = _table_section(text)
    return {
        name: (int(total), int(code), reason)
        for name, total, code, reason in ROW.findall(text[start:end])
    }


def listed_exceptions() -> dict[str, str]:
    """``module.qualname`` -> reason, from the table in docs/internals.md."""
    return {name: reason for name, (_, _, reason) in listed_rows().items()}


def updated_table(text: str, lengths: dict[str, tuple[int, int]]) -> str:
    """internals.md's text with each listed function's lengths replaced by ``lengths``'."""
    start, end = _table_section(text)

    def measured(row: re.Match) -> str:
        total, code = lengths.get(row[1], (int(row[2]), int(row[3])))
        return f"| `{row[1]}` | {total} ({code}) | {row[4]} |"

    return text[:start] + ROW.sub(measured, text[start:end]) + text[end:]


def test_no_function_is_longer_than_60_lines_unless_listed_with_a_reason():
    lengths = function_lengths()
    listed = listed_exceptions()
    too_long = sorted(name for name, (total, _) in lengths.items() if total > LIMIT)
    assert [name for name in too_long if name not in listed] == []
    assert sorted(name for name in listed if name not in too_long) == []  # no stale rows


def test_the_listed_lengths_are_the_measured_ones():
    """The table's counts are measured, not copied: ``python tests/test_function_length.py
    --update`` writes them."""
    lengths = function_lengths()
    listed = {name: (total, code) for name, (total, code, _) in listed_rows().items()}
    assert listed == {name: lengths[name] for name in listed if name in lengths}


def test_every_row_of_the_table_is_read():
    """A row this test's pattern misses would be a function no test holds to its reason."""
    text = INTERNALS.read_text(encoding="utf-8")
    start, end = _table_section(text)
    rows = [line for line in text[start:end].splitlines() if line.startswith("| `")]
    assert len(rows) == len(listed_rows())


def test_a_function_long_by_its_docstring_fits_without_it():
    lengths = function_lengths()
    for name, reason in listed_exceptions().items():
        if reason.startswith(DOCSTRING_REASON):
            assert lengths[name][1] <= LIMIT, (name, lengths[name])


def _report() -> None:
    """Print every function over the limit, with and without its docstring."""
    rows = sorted(
        (
            (total, code, name)
            for name, (total, code) in function_lengths().items()
            if total > LIMIT
        ),
        reverse=True,
    )
    over = sum(code > LIMIT for _, code, _ in rows)
    print(f"{len(rows)} functions over {LIMIT} lines (docstring counted); {over} over without it")
    for total, code, name in rows:
        print(f"{total:5d} {code:5d}  {name}")


if __name__ == "__main__":
    import sys

    if "--update" in sys.argv[1:]:
        INTERNALS.write_text(
            updated_table(INTERNALS.read_text(encoding="utf-8"), function_lengths()),
            encoding="utf-8",
        )
    _report()
