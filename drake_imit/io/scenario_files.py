"""Scenario files: a name in ``problems/`` or a path resolved to its file, ``extends`` merged
base first, and the whole validated once into a ``Scenario`` (``load_scenario``;
``docs/scenarios.md``).
"""

from __future__ import annotations

from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from typing import Any

from drake_imit.io.scenario import (
    MAX_EXTENDS_DEPTH,
    MAX_SCENARIO_BYTES,
    Scenario,
    default_scenario_path,
)
from drake_imit.util.errors import InputError
from drake_imit.util.schema import (
    load_table,
)
from drake_imit.util.toml_input import read_toml


def resolve_scenario_path(name: str | Path | None) -> Path:
    """A scenario path: ``None`` is the default, a bare name looks in ``problems/``."""
    if name is None:
        return default_scenario_path()
    path = Path(name)
    if not path.exists() and path.parent == Path("."):
        shipped = Path(str(resources.files("drake_imit.problems").joinpath(path.name)))
        for candidate in (shipped, shipped.with_suffix(".toml")):
            if candidate.exists():
                return candidate
    return path


def _merge(base: Mapping[str, Any], override: Mapping[str, Any]) -> dict[str, Any]:
    """Deep merge: tables merge key by key; any other value (arrays too) replaces."""
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _resolve_extends(
    data: dict[str, Any], source: Path, *, seen: tuple[Path, ...]
) -> dict[str, Any]:
    """Apply ``extends = "other.toml"``: this file's tables over the other's.

    The other file is looked up next to this one, then in the shipped
    ``problems/``. A variant then states only what it changes.
    """
    if "extends" not in data:
        return data
    parent = data.pop("extends")
    if not isinstance(parent, str) or not parent.strip():
        raise InputError.at(source, "extends", parent, "the name of a scenario file")
    candidate = source.parent / parent
    path = candidate if candidate.exists() else resolve_scenario_path(parent)
    try:
        real = path.resolve(strict=True)
    except FileNotFoundError:
        where = f"beside {source.name} or in problems/"
        raise InputError.at(
            source, "extends", parent, f"an existing scenario file ({where})"
        ) from None
    except (OSError, RuntimeError):  # a symbolic link loop
        raise InputError.at(
            source, "extends", parent, "a scenario file (not a loop of symbolic links)"
        ) from None
    if real in seen or len(seen) > MAX_EXTENDS_DEPTH:
        raise InputError.at(source, "extends", parent, "no cycle of extends (and at most 5)")
    base = read_toml(path, kind="extended scenario file", max_bytes=MAX_SCENARIO_BYTES)
    base = _resolve_extends(base, path, seen=(*seen, real))
    return _merge(base, data)


def load_scenario(path: str | Path | None = None) -> Scenario:
    """Load and validate a scenario file.

    Parameters
    ----------
    path : str or Path or None
        A TOML file; ``None`` loads ``problems/bekkering.toml``; a bare name such
        as ``"bekkering"`` is looked up in the shipped ``problems/``. A file may
        start with ``extends = "bekkering.toml"`` and give only what it changes.

    Raises
    ------
    InputError
        Missing, unreadable or undecodable file, a TOML syntax error, or any field
        with a wrong type, a value out of range or an unknown key.
    """
    source = resolve_scenario_path(path)
    data = read_toml(source, kind="scenario file", max_bytes=MAX_SCENARIO_BYTES)
    data = _resolve_extends(data, source, seen=(source.resolve(),))
    return scenario_from_dict(data, source=source)


def scenario_from_dict(data: Mapping[str, Any], *, source: Path | None = None) -> Scenario:
    """Validate an already parsed scenario table (see :func:`load_scenario`)."""
    table = dict(data)
    return load_table(Scenario, table, source=source, extra={"source": source, "raw": dict(data)})
