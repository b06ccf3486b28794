"""No function in drake_imit/ is longer than 60 lines, except those docs/internals.md lists.

A function's length is counted from its ``def`` line to its last line, its docstring
included (what a reader scrolls through). The list of exceptions is the table under
"Functions longer than 60 lines" in ``docs/internals.md``: one row per function, named
``module.qualname`` (relative to ``drake_imit``), with its reason. A function listed as
long only by its docstring must fit in 60 lines without it. Run as a script, this file
prints every function over the limit with and without its docstring.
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


def listed_exceptions() -> dict[str, str]:
    """``module.qualname`` -> reason, from the table in docs/internals.md."""
    text = (ROOT / "docs" / "internals.md").read_text(encoding="utf-8")
    section = text.split("## Functions longer than 60 lines", 1)[1].split("\n## ", 1)[0]
    rows = re.findall(r"^\| `([\w.]+)` \|[^|]*\| (.+?) \|$", section, flags=re.MULTILINE)
    return dict(rows)


def test_no_function_is_longer_than_60_lines_unless_listed_with_a_reason():
    lengths = function_lengths()
    listed = listed_exceptions()
    too_long = sorted(name for name, (total, _) in lengths.items() if total > LIMIT)
    assert [name for name in too_long if name not in listed] == []
    assert sorted(name for name in listed if name not in too_long) == []  # no stale rows


def test_a_function_long_by_its_docstring_fits_without_it():
    lengths = function_lengths()
    for name, reason in listed_exceptions().items():
        if reason.startswith(DOCSTRING_REASON):
            assert lengths[name][1] <= LIMIT, (name, lengths[name])


if __name__ == "__main__":
    rows = sorted(
        ((total, code, name) for name, (total, code) in function_lengths().items()
         if total > LIMIT),
        reverse=True,
    )  # fmt: skip
    print(f"{len(rows)} functions over {LIMIT} lines (docstring counted);"
          f" {sum(code > LIMIT for _, code, _ in rows)} over without it")  # fmt: skip
    for total, code, name in rows:
        print(f"{total:5d} {code:5d}  {name}")
