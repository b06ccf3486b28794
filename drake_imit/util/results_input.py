"""A ``results.json`` read back as input (``preference-map --results``), and safe file names.

The file is read like every input (:func:`drake_imit.util.input_limits.read_regular`:
a regular file, capped in size), its nesting is bounded before parsing (a
100 000-deep array would exhaust the parser's recursion), and the parts the
preference map reads are checked, so a foreign or damaged file ends in one
line naming the file, the field and the value.

Names taken from such a file (a condition id) become output file names only
through :func:`safe_slug`, and :func:`inside` checks that the path stays in the
output folder.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path
from typing import Any

from drake_imit.util.errors import InputError
from drake_imit.util.goal_layout import N_GOALS
from drake_imit.util.input_limits import (
    MAX_JSON_DEPTH,
    MAX_MAP_CANDIDATES,
    MAX_RESULTS_BYTES,
    read_regular,
)

RESULTS_FORMAT = "drake-imit-results"
"""``results.json``'s ``format``: what the file is."""
RESULTS_FORMAT_VERSION = 3
"""``results.json``'s ``format_version`` (``docs/results.schema.json``). Files of versions 1
and 2 carry the version as ``format`` (1: none), and warnings as strings in version 1."""
_UNSAFE = re.compile(r"[^A-Za-z0-9_-]+")


def outcome_record(
    kind: str,
    message: str,
    *,
    condition: str | None = None,
    setting: str | None = None,
    **numbers: float | int | bool | None,
) -> dict[str, Any]:
    """One record of ``results.json``'s ``warnings`` or ``gesture_notes``.

    Parameters
    ----------
    kind : str
        What happened, a stable name (``"solver_failed"``, ``"gesture_not_made"``, ...).
    message : str
        One readable line, naming the condition and setting when there are ones.
    condition, setting : str, optional
        The condition id and the preference setting it is about (None: the whole run).
    **numbers
        The measured values behind the message, in SI units as their names say.

    Returns
    -------
    dict
        ``{"kind", "condition", "setting", "message", "numbers"}``.
    """
    return {
        "kind": kind,
        "condition": condition,
        "setting": setting,
        "message": message,
        "numbers": dict(numbers),
    }


def _depth(text: str) -> int:
    """Deepest nesting of arrays and objects in JSON text (brackets inside strings skipped)."""
    depth = deepest = 0
    in_string = escaped = False
    for char in text:
        if in_string:
            if escaped:
                escaped = False
            elif char == "\\":
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif char in "]}":
            depth -= 1
    return deepest


def _number_list(value: Any, n: int) -> bool:
    return (
        isinstance(value, list)
        and len(value) == n
        and all(
            isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)
            for v in value
        )
    )


ALPHA_TOLERANCE = 1e-9
"""How far a stored alpha may stray from the simplex (the preference map's own test)."""


def _check_records(records: Any, source: Path, key: str, *, strings: bool) -> None:
    """``results.json``'s ``warnings`` / ``gesture_notes``: a list of :func:`outcome_record`
    records (format 1: of strings)."""
    if not isinstance(records, list):
        raise InputError.at(source, key, type(records).__name__, "a list of records")
    for i, record in enumerate(records):
        if strings and isinstance(record, str):
            continue
        fields = {"kind", "condition", "setting", "message", "numbers"}
        if not isinstance(record, dict) or not fields <= set(record):
            shown = sorted(record) if isinstance(record, dict) else record
            raise InputError.at(
                source, f"{key}[{i}]", shown, "a record with " + ", ".join(sorted(fields))
            )


def _format_version(results: dict[str, Any], source: Path) -> int:
    """The file's format version: ``format_version`` with ``format`` naming the file, or a
    version 1-2 file's integer ``format`` (none: 1); an InputError for any other."""
    if "format_version" in results:
        field, version, latest = "format_version", results["format_version"], RESULTS_FORMAT_VERSION
        if results.get("format") != RESULTS_FORMAT:
            raise InputError.at(source, "format", results.get("format"), repr(RESULTS_FORMAT))
    else:
        field, version, latest = "format", results.get("format", 1), 2
    if isinstance(version, bool) or not isinstance(version, int) or not 1 <= version <= latest:
        expected = f"a results.json format from 1 to {RESULTS_FORMAT_VERSION} (this version's)"
        raise InputError.at(source, field, version, expected)
    return version


def check_results(results: Any, source: Path) -> dict[str, Any]:
    """``results`` if it has what the preference map reads; else an InputError."""
    if not isinstance(results, dict):
        raise InputError.at(source, "<top>", type(results).__name__, "a results.json object")
    version = _format_version(results, source)
    for key in ("warnings", "gesture_notes"):
        _check_records(results.get(key, []), source, key, strings=version == 1)
    conditions = results.get("conditions")
    if not isinstance(conditions, list) or not conditions:
        raise InputError.at(source, "conditions", conditions, "a non-empty list of conditions")
    for i, condition in enumerate(conditions):
        where = f"conditions[{i}]"
        if not isinstance(condition, dict):
            raise InputError.at(source, where, condition, "a condition object")
        if not isinstance(condition.get("id"), str) or not condition["id"]:
            raise InputError.at(source, f"{where}.id", condition.get("id"), "a condition id")
        _refuse_a_shared_slug(source, where, condition["id"], conditions[:i])
        preferences = condition.get("preferences")
        if not isinstance(preferences, dict) or not preferences:
            raise InputError.at(source, f"{where}.preferences", preferences, "settings by name")
        for name, pref in preferences.items():
            at = f"{where}.preferences.{name}"
            if not isinstance(pref, dict):
                raise InputError.at(source, at, pref, "a setting object")
            alpha = pref.get("alpha")
            if not _number_list(alpha, N_GOALS):
                raise InputError.at(source, f"{at}.alpha", alpha, "4 numbers")
            if min(alpha) < -ALPHA_TOLERANCE or abs(sum(alpha) - 1.0) > ALPHA_TOLERANCE:
                raise InputError.at(source, f"{at}.alpha", alpha, "alpha >= 0 with sum(alpha) = 1")
            candidates = pref.get("candidates")
            n = len(candidates) if isinstance(candidates, list) else 0
            if not 2 <= n <= MAX_MAP_CANDIDATES:
                shown = f"{n} candidates" if n else candidates
                wanted = f"2 to {MAX_MAP_CANDIDATES} candidates"
                raise InputError.at(source, f"{at}.candidates", shown, wanted)
            arms = []
            for j, candidate in enumerate(candidates):
                cw = f"{at}.candidates[{j}]"
                if not isinstance(candidate, dict):
                    raise InputError.at(source, cw, candidate, "a candidate object")
                costs = candidate.get("goal_costs")
                if not _number_list(costs, N_GOALS) or not all(0.0 <= v <= 1.0 for v in costs):
                    raise InputError.at(
                        source, f"{cw}.goal_costs", costs, "4 numbers in [0, 1] (eq. 4's G_g)"
                    )
                for key in ("arm", "gesture"):
                    if not isinstance(candidate.get(key), str):
                        raise InputError.at(source, f"{cw}.{key}", candidate.get(key), "a name")
                arms.append(candidate["arm"])
            chosen = pref.get("chosen")
            if not isinstance(chosen, dict) or chosen.get("arm") not in arms:
                raise InputError.at(source, f"{at}.chosen", chosen, f"one of the arms {arms}")
    return results


def load_results(path: str | Path) -> dict[str, Any]:
    """A checked ``results.json`` from ``path``.

    Raises
    ------
    InputError
        Not a regular file, over the size cap, not UTF-8 JSON, nested deeper than
        :data:`~drake_imit.util.input_limits.MAX_JSON_DEPTH`, or missing what is read.
    """
    source = Path(path)
    blob = read_regular(source, kind="results file", limit=MAX_RESULTS_BYTES)
    try:
        text = blob.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{source}: not UTF-8 text (byte {exc.start})") from None
    depth = _depth(text)
    if depth > MAX_JSON_DEPTH:
        raise InputError.at(source, "nesting", depth, f"at most {MAX_JSON_DEPTH} levels")
    try:
        results = json.loads(text)
    except ValueError as exc:
        raise InputError(f"{source}: not JSON ({exc})") from None
    return check_results(results, source)


def _refuse_a_shared_slug(source: Path, where: str, name: str, before: list) -> None:
    """Refuse a condition id whose file name (:func:`safe_slug`, in any letter case) is an
    earlier condition's: its outputs would overwrite that one's."""
    slug = safe_slug(name).lower()
    for j, other in enumerate(before):
        if safe_slug(str(other.get("id"))).lower() == slug:
            raise InputError.at(
                source,
                f"{where}.id",
                name,
                f"an id whose file name {safe_slug(name)!r} is not also conditions[{j}]'s "
                f"({other.get('id')!r}); ids must differ in letters, digits, - and _",
            )


def safe_slug(name: str) -> str:
    """``name`` as a file-name part: letters, digits, ``-`` and ``_`` only, never empty.

    ``"right-contralateral-dots"`` stays as it is; ``"../../x"`` becomes ``"x"``.
    """
    slug = _UNSAFE.sub("_", name).strip("_")[:80]
    return slug or "unnamed"


def inside(folder: Path, name: str) -> Path:
    """``folder / name``, checked to resolve inside ``folder``.

    Raises
    ------
    InputError
        If the path would leave the folder.
    """
    path = folder / name
    if not path.resolve().is_relative_to(folder.resolve()):
        raise InputError.at(folder, "output file", name, "a name inside the output folder")
    return path
