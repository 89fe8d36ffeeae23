"""Fuzz the records of bench logs: a log with the bench's header and channels but one record of a wrong shape.

A record with a key missing, a value of the wrong type (a string where a number goes, ``1.0`` for an integer),
``NaN``, a value out of range or an array of the wrong length makes every command that reads that channel exit 2
with one line naming the file, the channel and the log time — never a traceback from deep inside timing,
report, render, export or replay. The logs are the reference log's first 20 ms rewritten by the bench's writer
(``tests.log_builder.copy_log``) with one record mutated where the channel's schema forbids it.
"""

from __future__ import annotations

import json
import math

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from bench.cli import main
from bench.log.log_reader import BenchLogReader
from bench.log.record_schema import RecordSchema, StrictValidator
from bench.log.telemetry_schemas import SCHEMAS
from tests.fuzz import bad_input_exit, reader_commands
from tests.log_builder import copy_log

FUZZ = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
READS = {  # the channels each command reads
    "timing": lambda topic: topic.endswith("/frames") or topic == "/timing/host",
    "render": lambda topic: topic == "/ground_truth",
    "report": lambda topic: topic.endswith("/frames") or topic in ("/ground_truth", "/host/reference", "/timing/host"),
    "replay": lambda topic: topic.endswith("/frames"),
    "export": lambda topic: topic.endswith("/frames"),
}
WRONG = {"string": "0.5", "integer": 7, "number": 0.5, "boolean": True, "null": None, "array": [], "object": {}}
NOT_NUMBERS = [math.nan, math.inf, -math.inf, True, "1"]
BEYOND_INT64 = 2**64  # no integer field holds it (a number field may: 1.8e19 is a float)


@pytest.fixture(scope="module")
def layout(tmp_path_factory) -> tuple[dict[str, int], dict[str, dict], dict[str, dict]]:
    """Records per topic of the copied log, each topic's schema (the reader's) and its first record."""
    path = tmp_path_factory.mktemp("layout") / "copy.mcap"
    counts = copy_log(path)
    reader = BenchLogReader(path)
    first = {}
    for m in reader.messages():
        first.setdefault(m.topic, m.data)
    return counts, {topic: reader.schema(topic) for topic in counts}, first


def _kind(topic: str) -> str:
    if topic.endswith("/frames"):
        return "frames"
    return "decoded" if topic.startswith("/can/") else topic


def _types(schema: dict) -> set[str]:
    kind = schema.get("type", [])
    return {kind} if isinstance(kind, str) else set(kind)


def _wrong_values(schema: dict) -> list:
    """Values that ``schema`` refuses at this place: another JSON type, NaN, a number out of bounds, no option."""
    types = _types(schema)
    integer = types == {"integer"}
    if "number" in types:
        types.add("integer")
    out = [value for name, value in WRONG.items() if types and name not in types]
    if types & {"integer", "number"}:
        # the bench writes JSON with orjson, which writes NaN and ±inf as null: no wrong value where null is allowed
        out += [v for v in NOT_NUMBERS if not ("null" in types and isinstance(v, float) and not math.isfinite(v))]
    if integer:
        out += [1.0, BEYOND_INT64]  # a float that happens to be integral is no integer
    if "enum" in schema:
        out += ["not-an-option", 12345]
    if "minimum" in schema:
        out.append(schema["minimum"] - abs(schema["minimum"]) - 1)
    if "maximum" in schema:
        out.append(schema["maximum"] + abs(schema["maximum"]) + 1)
    return out


def mutate(draw, schema: dict, value):
    """``value`` made invalid for ``schema`` at one place: replaced, a key deleted or added, an item dropped or
    added beyond the schema's lengths, or one of its keys or items mutated so."""
    options = []
    if wrong := _wrong_values(schema):
        options.append("replace")
    children = []
    if isinstance(value, dict):
        children = [(k, s) for k, s in schema.get("properties", {}).items() if k in value and isinstance(s, dict)]
        if required := sorted(set(schema.get("required", ())) & value.keys()):
            options.append("delete")
        if schema.get("additionalProperties") is False:
            options.append("add")
    if isinstance(value, list) and isinstance(schema.get("items"), dict):
        children = [(i, schema["items"]) for i in range(len(value))]
        if schema.get("minItems", 0) > 0:
            options.append("shorter")
        if "maxItems" in schema:
            options.append("longer")
    if children:
        options.append("descend")
    choice = draw(st.sampled_from(options))
    if choice == "replace":
        return draw(st.sampled_from(wrong))
    if choice == "delete":
        key = draw(st.sampled_from(required))
        return {k: v for k, v in value.items() if k != key}
    if choice == "add":
        return {**value, "unexpected": 1}
    if choice == "shorter":
        return value[: schema["minItems"] - 1]
    if choice == "longer":
        return value + [value[0] if value else 0] * (schema["maxItems"] + 1 - len(value))
    key, child = draw(st.sampled_from(children))
    mutated = mutate(draw, child, value[key])
    return {**value, key: mutated} if isinstance(value, dict) else [*value[:key], mutated, *value[key + 1 :]]


@FUZZ
@given(data=st.data(), command=st.sampled_from(sorted(READS)))
def test_a_wrongly_shaped_record_exits_2_for_every_reader(tmp_path, capsys, layout, data, command):
    counts, schemas, _ = layout
    topics = [t for t in counts if READS[command](t)]
    kind = data.draw(st.sampled_from(sorted({_kind(t) for t in topics})), label="kind")
    topic = data.draw(st.sampled_from(sorted(t for t in topics if _kind(t) == kind)), label="topic")
    index = data.draw(st.integers(0, counts[topic] - 1), label="index")
    mutated = {}

    def transform(t: str, i: int, record: dict) -> dict:
        if (t, i) != (topic, index):
            return record
        mutated["record"] = mutate(data.draw, schemas[topic], record)
        return mutated["record"]

    path = tmp_path / "copy.mcap"
    copy_log(path, transform=transform)
    assert not StrictValidator(schemas[topic]).is_valid(mutated["record"])  # the mutation is a wrong shape
    line = bad_input_exit(capsys, reader_commands(str(path), tmp_path)[command])
    assert str(path) in line and f"channel {topic}, log time " in line, line


def test_the_unmutated_copy_reads_through_every_command(tmp_path, capsys):
    """The fuzzed logs are bench logs that every command reads (render is left out: it renders a video)."""
    path = tmp_path / "copy.mcap"
    copy_log(path)
    for name, argv in reader_commands(str(path), tmp_path).items():
        if name != "render":
            assert main(argv) == 0, (name, capsys.readouterr().err)


JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**65), 2**65) | st.floats() | st.text(max_size=4),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=4),
    max_leaves=10,
)


@settings(max_examples=300, deadline=None)
@given(data=st.data())
def test_the_fast_check_agrees_with_jsonschema(layout, data):
    """:class:`RecordSchema`'s generated check accepts exactly what the strict jsonschema validator accepts:
    for mutated bench records and for any JSON value."""
    _, log_schemas, first = layout
    schemas = {**SCHEMAS, **log_schemas}
    topic = data.draw(st.sampled_from(sorted(schemas)), label="topic")
    schema = RecordSchema(schemas[topic])
    for _ in range(5):
        value = data.draw(JSON_VALUES, label="value")
        assert schema.accepts(value) == schema.validator.is_valid(value), json.dumps(value)
    if topic in first:
        assert schema.accepts(first[topic])
        mutated = mutate(data.draw, schemas[topic], first[topic])
        assert not schema.accepts(mutated) and not schema.validator.is_valid(mutated), json.dumps(mutated)
