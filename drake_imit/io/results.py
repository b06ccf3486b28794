"""``results.json`` as types: what a run found, per condition, setting and candidate.

The experiment builds :class:`Results` from its outcomes; the warnings, the gesture
notes, the report, the preference labels and the sweep read it; ``results.json`` is
:meth:`Results.to_dict` written out, and :meth:`Results.from_dict` reads one back (a
file checked by ``util.results_input.check_results`` first). The field names are the
file's keys, in its order (``docs/results.schema.json``); the per-candidate records of
the solve, the checks and the motion stay dicts of numbers, as the file has them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields, replace
from typing import Any


@dataclass(frozen=True)
class Record:
    """A warning or a gesture note: its kind, where it applies, a one-line message and
    the numbers behind it."""

    kind: str
    condition: str | None
    setting: str | None
    message: str
    numbers: dict[str, Any]


@dataclass(frozen=True)
class CandidateResult:
    """One candidate arm of one condition under one setting (SI units: m, rad, s).

    ``goal_costs`` is G (eq. 4's goals, ``util.goal_layout.GOAL_NAMES``), ``J_terms``
    each goal's per-variable costs J, ``J_tot = alpha @ G``.
    """

    arm: str
    gesture: str
    goal_costs: tuple[float, ...]
    J_terms: dict[str, Any]
    J_tot: float
    baseline: dict[str, Any]
    program: dict[str, Any]
    final_hand_m: tuple[float, ...]
    target_m: tuple[float, ...]
    target: dict[str, Any]
    gesture_check: dict[str, Any]
    motion: dict[str, Any]
    trajectory_file: str
    joint_trajectory_file: str


@dataclass(frozen=True)
class SettingResult:
    """The candidates of one condition under one goal preference, and the choice."""

    alpha: tuple[float, ...]
    candidates: tuple[CandidateResult, ...]
    chosen: dict[str, str]
    simulation: dict[str, Any] | None

    @property
    def chosen_candidate(self) -> CandidateResult:
        """The candidate of the chosen arm."""
        return next(c for c in self.candidates if c.arm == self.chosen["arm"])


@dataclass(frozen=True)
class ConditionResult:
    """One demonstrated condition: its weights w and, per setting, the candidates."""

    id: str
    demonstrated_arm: str
    gesture: str
    dots: bool
    weights: dict[str, Any]
    preferences: dict[str, SettingResult]


@dataclass(frozen=True)
class Results:
    """A whole run: the scenario, the calibrated ramps, the solver settings, the timings,
    every condition, and the warnings and gesture notes."""

    format: str
    format_version: int
    scenario: str
    scenario_file: str | None
    seed: int
    drake_version: str
    timings_s: dict[str, float]
    ramps: dict[str, Any]
    solver: dict[str, Any]
    conditions: tuple[ConditionResult, ...]
    warnings: tuple[Record, ...] = ()
    gesture_notes: tuple[Record, ...] = ()

    def condition(self, condition_id: str) -> ConditionResult:
        """The condition of id ``condition_id`` (KeyError if none)."""
        for condition in self.conditions:
            if condition.id == condition_id:
                return condition
        raise KeyError(condition_id)

    def with_records(
        self, warnings: tuple[Record, ...], gesture_notes: tuple[Record, ...]
    ) -> Results:
        return replace(self, warnings=tuple(warnings), gesture_notes=tuple(gesture_notes))

    def to_dict(self) -> dict[str, Any]:
        """The ``results.json`` object (lists for tuples, the file's key order)."""
        return _plain(self)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Results:
        """The results of a ``results.json`` object (of this format version: read older
        files through ``util.results_input.check_results``)."""
        return cls(
            **{
                **_scalars(cls, data, ("conditions", "warnings", "gesture_notes")),
                "conditions": tuple(_condition(c) for c in data["conditions"]),
                "warnings": tuple(Record(**r) for r in data.get("warnings", ())),
                "gesture_notes": tuple(Record(**r) for r in data.get("gesture_notes", ())),
            }
        )


def _scalars(cls: type, data: Mapping[str, Any], skip: tuple[str, ...]) -> dict[str, Any]:
    """The fields of ``cls`` other than ``skip`` from ``data``; lists become tuples."""
    out = {}
    for f in fields(cls):
        if f.name in skip or f.name not in data:
            continue
        value = data[f.name]
        out[f.name] = tuple(value) if isinstance(value, list) else value
    return out


def _condition(data: Mapping[str, Any]) -> ConditionResult:
    preferences = {
        name: SettingResult(
            **{
                **_scalars(SettingResult, s, ("candidates",)),
                "candidates": tuple(
                    CandidateResult(**_scalars(CandidateResult, c, ())) for c in s["candidates"]
                ),
            }
        )
        for name, s in data["preferences"].items()
    }
    return ConditionResult(
        **{**_scalars(ConditionResult, data, ("preferences",)), "preferences": preferences}
    )


def _plain(value: Any) -> Any:
    """Dataclasses as dicts in field order, tuples as lists, recursively."""
    if hasattr(value, "__dataclass_fields__"):
        return {f.name: _plain(getattr(value, f.name)) for f in fields(value)}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value
