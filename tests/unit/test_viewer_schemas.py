"""Every JSON Schema the view advertises, live and in an exported file, is one the
open-source Foxglove viewers read (Lichtblick refused ``"type": ["number", "null"]`` and so
showed no supervisor status, though ajv accepts it): their reader's rule, applied to every
channel (``tests/support/viewer_schema.py``)."""

from __future__ import annotations

import json

import foxglove
from mcap.reader import make_reader
from support import ROOT
from support.viewer_schema import viewer_refusals

from adapters.foxglove import status
from adapters.foxglove.model import ViewChannels
from agents.recorder.export import export_foxglove
from common import messages as m

_JSON_TYPES = {"number": (int, float), "integer": int, "string": str, "boolean": bool}


def test_the_reader_rule_refuses_what_lichtblick_refused():
    bad = {"type": "object", "properties": {"d": {"type": ["number", "null"]}}}
    assert viewer_refusals(bad, "s") == ["s.d: unsupported type ['number', 'null']"]
    assert viewer_refusals({"type": "object", "properties": {"d": {"anyOf": []}}}, "s")


def test_every_live_channel_schema_is_read_by_the_viewers():
    channels = ViewChannels("r1", foxglove.Context()).by_suffix
    json_channels = 0
    for suffix, ch in channels.items():
        schema = ch.schema()
        if schema.encoding != "jsonschema":
            assert schema.encoding == "protobuf" and schema.name.startswith("foxglove."), suffix
            continue
        json_channels += 1
        assert viewer_refusals(json.loads(schema.data), f"/r1/{suffix}") == []
    assert json_channels == 4  # supervisor/status, gait/status, plan, surface


def _check_values(schema: dict, value: dict, where: str) -> None:
    """``value`` is what ``schema`` says (no null where a number is declared)."""
    for name in schema.get("required", []):
        assert name in value, f"{where}.{name} is required"
    for name, v in value.items():
        prop = schema["properties"][name]
        if prop["type"] == "object":
            _check_values(prop, v, f"{where}.{name}")
        elif prop["type"] in _JSON_TYPES:
            assert isinstance(v, _JSON_TYPES[prop["type"]]), f"{where}.{name} = {v!r}"


def test_unknown_errors_are_left_out_not_null():
    s = m.SupervisorStatus(mode="idle", stamp=1.0)
    assert s.distance_to_goal is None and s.heading_error is None
    unknown = status.supervisor_json(s)
    _check_values(status.SUPERVISOR_SCHEMA, unknown, "supervisor")
    assert "heading_error_deg" not in unknown and "distance_to_goal" not in unknown
    s.heading_error, s.distance_to_goal, s.position_error = 0.5, 0.25, 0.01
    known = status.supervisor_json(s)
    _check_values(status.SUPERVISOR_SCHEMA, known, "supervisor")
    assert known["heading_error_deg"] == 0.5 * 180 / 3.141592653589793
    assert known["distance_to_goal"] == 0.25


def test_every_channel_schema_of_an_export_is_read_by_the_viewers(tmp_path):
    out = tmp_path / "run.foxglove.mcap"
    export_foxglove(ROOT / "tests" / "data" / "supervisor_run.mcap", out)
    with open(out, "rb") as f:
        summary = make_reader(f).get_summary()
    topics = {}
    for ch in summary.channels.values():
        schema = summary.schemas[ch.schema_id]
        if schema.encoding == "jsonschema":
            topics[ch.topic] = viewer_refusals(json.loads(schema.data), ch.topic)
    assert "/r1/supervisor/status" in topics
    assert all(v == [] for v in topics.values()), topics
