"""``results.json`` against its published JSON Schema (``docs/results.schema.json``)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import pytest

SCHEMA = json.loads(
    (Path(__file__).resolve().parents[1] / "docs" / "results.schema.json").read_text()
)


@pytest.fixture(scope="module")
def validator() -> jsonschema.Draft202012Validator:
    jsonschema.Draft202012Validator.check_schema(SCHEMA)
    return jsonschema.Draft202012Validator(SCHEMA)


def test_the_default_runs_results_validate_against_the_published_schema(validator, results):
    errors = [f"{e.json_path}: {e.message[:120]}" for e in validator.iter_errors(results)]
    assert errors == []


@pytest.mark.parametrize(
    ("path", "value"),
    [
        (("format_version",), 2),  # another version's file
        (("conditions", 0, "dots"), "yes"),  # a flag as text
        (("conditions", 0, "preferences", "goal_directed", "chosen", "arm"), "both"),
        (("conditions", 0, "preferences", "goal_directed", "candidates", 0, "goal_costs"), [0.1]),
        (("conditions", 0, "weights", "joint", 0), 1.5),  # a weight outside [0, 1]
        (("conditions", 0, "preferences", "goal_directed", "candidates", 0, "extra"), 1),
    ],
)
def test_the_schema_rejects_what_the_contract_does_not_allow(validator, results, path, value):
    broken = copy.deepcopy(results)
    node = broken
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    assert not validator.is_valid(broken)


def test_the_schema_says_which_timings_are_cpu(results):
    """A script reading ``timings_s`` by the schema tells CPU from wall: the description
    names every CPU stage of the run (``outcomes.CPU_STAGES``, ``cpu_total``), and each
    is a key the run writes."""
    from drake_imit.outcomes import CPU_STAGES

    description = SCHEMA["properties"]["timings_s"]["description"]
    words = set(description.replace(",", " ").replace(";", " ").replace("(", " ").split())
    for key in {*CPU_STAGES, "cpu_total"}:
        assert key in words, key
        assert key in results["timings_s"], key
