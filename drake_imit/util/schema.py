"""One typed loader for input tables, after Drake's ``yaml_load_typed``.

A schema is a frozen dataclass whose fields say, through ``typing.Annotated``,
what the file holds, in the file's units, and what range a value may take::

    @dataclass(frozen=True)
    class Sensors:
        joint_rate_hz: Annotated[float, Real(1.0, 10_000.0, default=100.0)]
        joint_noise: Annotated[float, Real(0.0, 45.0, unit="deg", default=1.5)]

:func:`load_table` reads a parsed TOML table into such a class: it checks every
field's type, range and length, converts units (a field with ``unit="deg"`` is
the file key ``<name>_deg``, in degrees, and holds radians), fills defaults,
refuses keys no field names, and runs each field's cross-field ``check``. The
fields are read in the dataclass's order, then the unknown keys are refused.
Every error is an :class:`~drake_imit.util.errors.InputError` whose one line names
the file, the field and the value (``bekkering.toml: solver.knots = 0: expected
a whole number from 5 to 200``).

The specs:

=================  ==========================================================
``Real``           a finite number in a range; optionally a word meaning None
``Whole``          a whole number in a range
``Text``           a (non-empty) string, optionally one of some choices
``Vector``         a list of ``n`` finite numbers in a range
``Choices``        a non-empty list of distinct values out of some options
``Section``        a sub-table, loaded into the annotated dataclass
``Sections``       an array of ``count`` tables (``[[dots]]``), each a dataclass
``NamedVectors``   a table of named vectors (``[preferences]``)
``Computed``       not in the file: computed from the fields loaded before it
=================  ==========================================================

A field without a spec is not read from the file; the caller passes it to
:func:`load_table` in ``extra`` (e.g. the file's path).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import re
import sys
import types
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from drake_imit.util.errors import InputError

REQUIRED: Any = type("Required", (), {"__repr__": lambda self: "REQUIRED"})()
"""The default of a field that the file must give (``<field> is missing`` otherwise)."""

UNITS: dict[str, Callable[[float], float]] = {"deg": math.radians}
"""File units converted on loading: ``<name>_deg`` in the file is radians in the class."""

_PLAIN_FIELD = re.compile(r"[A-Za-z0-9_.\[\]-]+")


def display_key(key: str) -> str:
    """A key (or field path such as ``dots[1].name``) as an error message shows it.

    Plain names stay as they are; any other key is quoted, which escapes
    newlines and control characters, so a message stays one line.
    """
    return key if _PLAIN_FIELD.fullmatch(key) else json.dumps(key)


class Invalid(Exception):
    """Raised by a field's ``check``: the value breaks a rule that spans fields.

    Parameters
    ----------
    value : object
        The value to show in the message.
    expected : str
        What was expected, after "expected".
    at : str
        Where, relative to the checked field: ``""`` (the field itself), a
        sub-field ``"per_condition"`` or an item ``"[1].name"``.
    """

    def __init__(self, value: Any, expected: str, at: str = "") -> None:
        super().__init__(expected)
        self.value = value
        self.expected = expected
        self.at = at


@dataclass(frozen=True)
class Scope:
    """What a default, a bound or a check may read besides the value itself.

    Attributes
    ----------
    source : Path or None
        The file being loaded.
    root : dict
        The top-level fields loaded so far (field name -> loaded value).
    here : dict
        The fields of the current table loaded so far.
    """

    source: Path | None
    root: dict[str, Any]
    here: dict[str, Any]


@dataclass(frozen=True)
class Derived:
    """A default or a bound computed from the :class:`Scope` (in the file's units)."""

    compute: Callable[[Scope], Any]


def _resolve(value: Any, scope: Scope) -> Any:
    return value.compute(scope) if isinstance(value, Derived) else value


@dataclass(frozen=True)
class _Place:
    """Where a value sits in the file, for the messages: the file and the field path."""

    source: Path | None
    path: str

    def key(self, key: str) -> _Place:
        key = display_key(key)
        return _Place(self.source, f"{self.path}.{key}" if self.path else key)

    def item(self, index: int) -> _Place:
        return _Place(self.source, f"{self.path}[{index}]")

    def relative(self, at: str) -> _Place:
        if not at:
            return self
        joiner = "" if at.startswith("[") or not self.path else "."
        return _Place(self.source, f"{self.path}{joiner}{at}")

    def error(self, value: Any, expected: str) -> InputError:
        return InputError.at(self.source, self.path or "<top>", value, expected)

    def missing(self) -> InputError:
        return InputError(f"{self.source}: {self.path} is missing")


# -- the specs -------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class Spec:
    """What every field spec has.

    Attributes
    ----------
    default : object
        The value when the file has no such key, in the file's units (checked
        like a value from the file); :data:`REQUIRED`, or a :class:`Derived`.
    check : callable or None
        ``check(value, scope)``, run once the value is loaded; raises
        :class:`Invalid` for a rule that spans fields.
    unit : str or None
        A unit of :data:`UNITS`: the file key is ``<name>_<unit>`` and the value
        is converted; other units are only documentation.
    """

    default: Any = REQUIRED
    check: Callable[[Any, Scope], None] | None = None
    unit: str | None = None

    def key(self, name: str) -> str:
        """The file key of the field ``name``."""
        return f"{name}_{self.unit}" if self.unit in UNITS else name

    def convert(self, value: float) -> float:
        return UNITS[self.unit](value) if self.unit in UNITS else value

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> Any:
        raise NotImplementedError


def _is_number(value: Any) -> bool:
    return not isinstance(value, bool) and isinstance(value, int | float)


@dataclass(frozen=True)
class Real(Spec):
    """A finite number in ``[low, high]`` (``(low, high]`` if ``low_open``).

    ``low`` may be :class:`Derived` (e.g. another field of the table); a value
    equal to ``word`` (e.g. ``"calibrate"``) loads as ``None``.
    """

    low: float | Derived = -math.inf
    high: float = math.inf
    low_open: bool = False
    word: str | None = None

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> float | None:
        if self.word is not None and value == self.word:
            return None
        low = _resolve(self.low, scope)
        if not _is_number(value):
            raise place.error(value, "a number")
        value = float(value)
        if not math.isfinite(value):
            raise place.error(value, "a finite number")
        if value < low or (self.low_open and value == low) or value > self.high:
            bracket = "(" if self.low_open else "["
            raise place.error(value, f"a number in {bracket}{low:g}, {self.high:g}]")
        return self.convert(value)


@dataclass(frozen=True)
class Whole(Spec):
    """A whole number from ``low`` to ``high`` (a boolean is not one)."""

    low: int = 0
    high: int = 2**63 - 1

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise place.error(value, "a whole number")
        if not self.low <= value <= self.high:
            raise place.error(value, f"a whole number from {self.low} to {self.high}")
        return int(value)


@dataclass(frozen=True)
class Text(Spec):
    """A non-empty string (any string if ``may_be_empty``), one of ``choices`` if given."""

    choices: tuple[str, ...] = ()
    may_be_empty: bool = False

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> str:
        if self.may_be_empty:
            if not isinstance(value, str):
                raise place.error(value, "a string")
            return value
        if not isinstance(value, str) or not value.strip():
            raise place.error(value, "a non-empty string")
        if self.choices and value not in self.choices:
            raise place.error(value, "one of " + ", ".join(self.choices))
        return value


@dataclass(frozen=True)
class Vector(Spec):
    """A list of ``n`` finite numbers, each in ``[low, high]``; loads as a tuple of float."""

    n: int = 3
    low: float = -math.inf
    high: float = math.inf

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> tuple[float, ...]:
        n = self.n
        if not isinstance(value, list | tuple) or len(value) != n:
            raise place.error(value, f"a list of {n} numbers")
        for item in value:
            if not _is_number(item):
                raise place.error(value, f"a list of {n} numbers")
            if not math.isfinite(float(item)):
                raise place.error(value, f"a list of {n} finite numbers")
            if not self.low <= float(item) <= self.high:
                raise place.error(value, f"a list of {n} numbers in [{self.low:g}, {self.high:g}]")
        return tuple(self.convert(float(item)) for item in value)


@dataclass(frozen=True)
class Texts(Spec):
    """A list of distinct non-empty strings (possibly empty); loads as a tuple of str."""

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> tuple[str, ...]:
        if not isinstance(value, list | tuple) or not all(
            isinstance(item, str) and item.strip() for item in value
        ):
            raise place.error(value, "a list of non-empty strings")
        if len(set(value)) != len(value):
            raise place.error(value, "a list without repeats")
        return tuple(value)


@dataclass(frozen=True)
class TextPairs(Spec):
    """A list of pairs of non-empty strings (``[["a", "b"], ...]``); loads as a tuple of
    2-tuples."""

    def load(
        self, value: Any, place: _Place, scope: Scope, hint: Any
    ) -> tuple[tuple[str, str], ...]:
        pairs = value if isinstance(value, list | tuple) else None
        if pairs is None or not all(
            isinstance(p, list | tuple)
            and len(p) == 2
            and all(isinstance(t, str) and t.strip() for t in p)
            for p in pairs
        ):
            raise place.error(value, "a list of pairs of non-empty strings")
        return tuple((str(a), str(b)) for a, b in pairs)


@dataclass(frozen=True)
class Choices(Spec):
    """A non-empty list of distinct values out of ``options`` (of the options' type)."""

    options: tuple[Any, ...] = ()

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> tuple[Any, ...]:
        if not isinstance(value, list | tuple) or not value:
            raise place.error(value, "a non-empty list")
        for item in value:
            if type(item) is not type(self.options[0]) or item not in self.options:
                raise place.error(value, "a list of " + ", ".join(map(repr, self.options)))
        if len(set(value)) != len(value):
            raise place.error(value, "a list without repeats")
        return tuple(value)


@dataclass(frozen=True)
class Section(Spec):
    """A sub-table, loaded into the annotated dataclass.

    ``defaults`` replaces the defaults of some of its fields (by field name, in
    the file's units), so one class serves two tables (the robot, the
    demonstrator). Give ``default={}`` for a table that may be left out.
    """

    defaults: Mapping[str, Any] = field(default_factory=dict)

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> Any:
        if value is None:  # only a default can be None (TOML has no null): the table is optional
            return None
        schema = typing.get_args(hint)[0]
        if typing.get_origin(schema) in (typing.Union, types.UnionType):
            schema = next(t for t in typing.get_args(schema) if t is not type(None))
        return _load(schema, value, place, scope.root, self.defaults)


@dataclass(frozen=True)
class Sections(Spec):
    """An array of exactly ``count`` tables (any number but none if ``count`` is 0), each
    loaded into the element dataclass.

    ``expected`` is the message for another count; ``each(item, scope)`` is
    run on every item once it is loaded, before the next.
    """

    count: int = 1
    expected: str = ""
    each: Callable[[Any, Scope], None] | None = None

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> tuple[Any, ...]:
        if not isinstance(value, list) or not value or len(value) != (self.count or len(value)):
            raise place.error(len(value) if isinstance(value, list) else value, self.expected)
        element = typing.get_args(typing.get_args(hint)[0])[0]
        items = []
        for index, raw in enumerate(value):
            item_place = place.item(index)
            item = _load(element, raw, item_place, scope.root, {})
            _run_check(self.each, item, item_place, scope)
            items.append(item)
        return tuple(items)


@dataclass(frozen=True)
class NamedVectors(Spec):
    """A table of named vectors (``name = [..]``); loads as ``((name, vector), ...)``.

    An empty table (or none) means ``defaults``, a mapping name -> vector in
    file units; a name of ``defaults`` the file leaves out keeps its default
    only when the table is empty. ``each((name, vector), scope)`` checks each.
    """

    vector: Vector = field(default_factory=Vector)
    defaults: Mapping[str, Any] = field(default_factory=dict)
    each: Callable[[Any, Scope], None] | None = None

    def load(self, value: Any, place: _Place, scope: Scope, hint: Any) -> tuple[Any, ...]:
        if not isinstance(value, dict):
            raise place.error(value, "a table")
        named = []
        for name in list(value) or list(self.defaults):
            item_place = place.key(name)
            raw = value.get(name, self.defaults.get(name))
            item = (name, self.vector.load(raw, item_place, scope, hint))
            _run_check(self.each, item, item_place, scope)
            named.append(item)
        return tuple(named)


@dataclass(frozen=True)
class Computed(Spec):
    """Not in the file: ``compute(scope)`` from the fields loaded before this one."""

    compute: Callable[[Scope], Any] = lambda scope: None

    def key(self, name: str) -> str:
        raise TypeError("a computed field has no file key")


# -- the loader ------------------------------------------------------------------------


@functools.cache
def _specs(schema: type) -> tuple[tuple[str, Spec | None, Any], ...]:
    """Each field of ``schema`` as (name, spec or None, its ``Annotated`` hint)."""
    module = vars(sys.modules[schema.__module__])  # names in the annotations: the module's
    hints = typing.get_type_hints(schema, globalns=module, include_extras=True)
    out = []
    for each in dataclasses.fields(schema):
        hint = hints[each.name]
        specs = [m for m in getattr(hint, "__metadata__", ()) if isinstance(m, Spec)]
        out.append((each.name, specs[0] if specs else None, hint))
    return tuple(out)


def _run_check(
    check: Callable[[Any, Scope], None] | None, value: Any, place: _Place, scope: Scope
) -> None:
    if check is None:
        return
    try:
        check(value, scope)
    except Invalid as problem:
        raise place.relative(problem.at).error(problem.value, problem.expected) from None


def _load(
    schema: type,
    data: Any,
    place: _Place,
    root: dict[str, Any] | None,
    defaults: Mapping[str, Any],
    extra: Mapping[str, Any] | None = None,
) -> Any:
    if not isinstance(data, dict):
        raise place.error(data, "a table")
    here: dict[str, Any] = {}
    scope = Scope(place.source, here if root is None else root, here)
    known = set()
    for name, spec, hint in _specs(schema):
        if spec is None:
            continue
        if isinstance(spec, Computed):
            here[name] = spec.compute(scope)
            continue
        key = spec.key(name)
        known.add(key)
        field_place = place.key(key)
        if key in data:
            raw = data[key]
        else:
            raw = _resolve(defaults.get(name, spec.default), scope)
            if raw is REQUIRED:
                raise field_place.missing()
        here[name] = spec.load(raw, field_place, scope, hint)
        _run_check(spec.check, here[name], field_place, scope)
    unknown = sorted(set(data) - known)
    if unknown:
        key = unknown[0]
        raise place.key(key).error(data[key], "no such key (typo?) in this table")
    return schema(**here, **(extra or {}))


def load_table(
    schema: type, data: Any, *, source: Path | None, extra: Mapping[str, Any] | None = None
) -> Any:
    """Load a parsed table into the dataclass ``schema``, checking every field.

    Parameters
    ----------
    schema : type
        A dataclass whose fields are annotated with specs (see the module).
    data : dict
        The parsed table (e.g. from :func:`~drake_imit.util.toml_input.read_toml`).
    source : Path or None
        The file, for the messages.
    extra : dict, optional
        Values of the fields that have no spec (not read from the file).

    Returns
    -------
    object
        An instance of ``schema``.

    Raises
    ------
    InputError
        One line naming the file, the field and the value: a wrong type, a
        value out of range, a list of the wrong length, a missing required key,
        an unknown key, or a broken cross-field rule.
    """
    return _load(schema, data, _Place(source, ""), None, {}, extra)


FILE_UNITS: dict[str, Callable[[float], float]] = {
    "deg": lambda rad: float(f"{math.degrees(rad):.12g}")
}
"""The inverse of :data:`UNITS`: a class value back in the file's unit (to 12 significant
digits, so that a value the file gave in degrees comes back exactly: 1.5, not
1.5000000000000002)."""


def as_table(value: Any) -> dict[str, Any]:
    """A loaded schema dataclass back as the file table it loads from (file keys and
    units: ``<name>_deg`` in degrees), e.g. to check a typed value like a file's."""

    def plain(spec: Spec, item: Any) -> Any:
        if dataclasses.is_dataclass(item):
            return as_table(item)
        if isinstance(item, tuple | list):
            if isinstance(spec, NamedVectors):
                return {name: plain(spec.vector, vector) for name, vector in item}
            return [plain(spec, each) for each in item]
        if item is None and getattr(spec, "word", None) is not None:
            return spec.word
        if spec.unit in FILE_UNITS and _is_number(item):
            return FILE_UNITS[spec.unit](item)
        return item

    table = {}
    for name, spec, _ in _specs(type(value)):
        if spec is None or isinstance(spec, Computed):
            continue
        table[spec.key(name)] = plain(spec, getattr(value, name))
    return table
