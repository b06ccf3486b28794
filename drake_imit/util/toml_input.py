"""Reading the package's TOML input files: one reader, one set of one-line errors.

Scenario files, scenario bases named by ``extends``, demonstration manifests,
feedback files and sweep files are all read by :func:`read_toml`: at most
``max_bytes`` are read, and only from a regular file (a FIFO or a device such as
``/dev/zero`` cannot hang a run), a
UTF-8 byte-order mark is accepted, and every failure (missing, unreadable, too
big, not UTF-8, a syntax error, nesting too deep for the parser) is an
:class:`~drake_imit.util.errors.InputError` whose one line names the file.
"""

from __future__ import annotations

import tomllib
from collections.abc import Collection, Mapping
from pathlib import Path
from typing import Any

from drake_imit.util.errors import InputError
from drake_imit.util.input_limits import MAX_TOML_BYTES, read_regular
from drake_imit.util.schema import display_key


def read_toml(path: str | Path, *, kind: str, max_bytes: int = MAX_TOML_BYTES) -> dict[str, Any]:
    """The parsed table of a TOML file.

    Parameters
    ----------
    path : str or Path
    kind : str
        What the file is, for the messages (e.g. ``"scenario file"``).
    max_bytes : int
        Larger files are rejected.

    Raises
    ------
    InputError
        One line: ``<file>: <kind> not found``, ``cannot read <kind>``, ``<kind> is
        over N bytes``, ``not UTF-8 text``, ``TOML syntax error: ...``.
    """
    source = Path(path)
    blob = read_regular(source, kind=kind, limit=max_bytes)  # no FIFO, no device, capped
    try:
        text = blob.decode("utf-8-sig")  # a byte-order mark, as some editors write, is fine
    except UnicodeDecodeError as exc:
        raise InputError(f"{source}: not UTF-8 text (byte {exc.start})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{source}: TOML syntax error: {exc}".splitlines()[0]) from None
    except RecursionError:  # tomllib recurses into nested arrays and inline tables
        raise InputError(f"{source}: TOML syntax error: arrays or tables nested too deep") from None


def refuse_unknown_keys(
    table: Mapping[str, Any], known: Collection[str], source: Path | None, prefix: str = ""
) -> None:
    """Refuse a key of ``table`` (the first, sorted) that is not in ``known``.

    Raises
    ------
    InputError
        ``<file>: <prefix><key> = <value>: expected no such key (typo?)``; a key that
        is not a plain name is quoted (:func:`~drake_imit.util.schema.display_key`).
    """
    for key in sorted(set(table) - set(known)):
        raise InputError.at(
            source, f"{prefix}{display_key(key)}", table[key], "no such key (typo?)"
        )


def read_entries(
    path: Path, *, kind: str, entries: str, known: Collection[str]
) -> tuple[dict[str, Any], list[Any]]:
    """A TOML file whose top level holds only ``known`` keys, among them a non-empty array
    of tables ``entries`` (``[[label]]``, ``[[trial]]``): the parsed table and that array.

    Raises
    ------
    InputError
        As :func:`read_toml`, for an unknown top-level key (:func:`refuse_unknown_keys`),
        or ``<file>: <entries> = <value>: expected one or more [[<entries>]] tables``.
    """
    data = read_toml(path, kind=kind)
    refuse_unknown_keys(data, known, path)
    array = data.get(entries)
    if not isinstance(array, list) or not array:
        raise InputError.at(path, entries, array, f"one or more [[{entries}]] tables")
    return data, array
