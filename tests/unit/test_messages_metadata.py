"""What the message classes say about their topics: one class per topic, delivery settings,
units of every field, and fixed choices that msgspec checks and the schema lists."""

import enum
import json
import subprocess
import sys

import msgpack
import msgspec
import pytest

from common import codec, message_schema
from common import messages as m
from common.messages import MessageError


def _message_classes() -> list[type]:
    return [
        c
        for c in vars(m).values()
        if isinstance(c, type) and issubclass(c, m.Message) and c is not m.Message
    ]


def test_every_topic_has_exactly_one_class():
    topics = [c.TOPIC for c in _message_classes()]
    assert len(topics) == len(set(topics)), topics
    assert set(topics) == set(m.TOPIC_TYPES)
    for topic, cls in m.TOPIC_TYPES.items():
        assert cls.TOPIC == cls.SPEC.name == topic
        assert cls.SPEC.about and "\n" not in cls.SPEC.about  # a one-line description
        assert codec.type_for_topic(topic) is cls
        assert codec.type_for_key(f"terresoro/r7/{topic}") is cls
    assert codec.type_for_topic("alive/camera") is None
    assert codec.type_for_key("lab/pose") is None


def test_a_second_class_for_a_topic_is_refused():
    class Twin(m.Message):
        SPEC = m.TopicSpec("pose", "a second pose")
        stamp: float = 0.0
        seq: int = -1

    # The registry walks the classes of common.messages only: build it as if Twin were one.
    Twin.__module__ = m.__name__
    try:
        with pytest.raises(TypeError, match="topic 'pose' of Twin is Pose's"):
            m._topic_types()
    finally:
        Twin.__module__ = __name__


def test_delivery_settings():
    droppable = {t for t, c in m.TOPIC_TYPES.items() if c.SPEC.droppable}
    newest = {t for t, c in m.TOPIC_TYPES.items() if c.SPEC.keep_newest}
    assert droppable == {"camera/frame"}
    assert newest == {"camera/frame", "pose", "sim/truth"}


def test_every_field_of_every_record_has_a_unit_and_no_unit_names_no_field():
    for name, cls in message_schema._record_types().items():
        fields = {f.name for f in msgspec.structs.fields(cls)}
        assert set(cls.UNITS) == fields, name
        assert all(cls.UNITS.values()), name
        for f in fields:
            assert message_schema.field_description(name, f) == cls.UNITS[f]


def _choice_fields() -> list[tuple[type, str, type]]:
    out = []
    for cls in m.TOPIC_TYPES.values():
        for f in msgspec.structs.fields(cls):
            if isinstance(f.type, type) and issubclass(f.type, enum.Enum):
                out.append((cls, f.name, f.type))
    return out


VALID = {
    m.Frame: {"width": 1, "height": 1, "encoding": "mono8", "data": b"x"},
    m.Plan: {"plan_id": 1, "steps": [], "predicted": []},
    m.GaitStatus: {"gait": "G", "cycle": 0, "state": 1, "done": False},
    m.SupervisorStatus: {"mode": "idle"},
    m.Event: {"kind": "x"},
}


def test_the_choice_fields_are_the_ones_expected():
    assert {(c.__name__, f) for c, f, _ in _choice_fields()} == {
        ("Frame", "encoding"),
        ("Plan", "reason"),
        ("Plan", "status"),
        ("GaitStatus", "kind"),
        ("GaitStatus", "stop_cause"),
        ("SupervisorStatus", "mode"),
        ("Event", "level"),
    }


@pytest.mark.parametrize(
    "cls, field, choice", _choice_fields(), ids=lambda x: getattr(x, "__name__", x)
)
def test_an_unknown_choice_is_refused_naming_key_field_and_choices(cls, field, choice):
    bad = msgpack.packb({**VALID[cls], field: "gremlins"})
    with pytest.raises(MessageError) as e:
        cls.decode(bad, key="terresoro/r1/x")
    assert e.value.field == field
    text = str(e.value)
    assert "terresoro/r1/x" in text and repr(field) in text
    assert f"must be one of {tuple(c.value for c in choice)}" in text
    # A message built in Python with a bad choice is refused before it is sent, in the same words.
    msg = cls.decode(msgpack.packb(VALID[cls]))
    setattr(msg, field, "gremlins")
    with pytest.raises(MessageError) as e2:
        msg.encode()
    assert e2.value.reason == e.value.reason and e2.value.field == field
    # Not a string at all: the type error, as for any string field.
    with pytest.raises(MessageError, match="must be a string, got int"):
        cls.decode(msgpack.packb({**VALID[cls], field: 3}))


@pytest.mark.parametrize(
    "cls, field, choice", _choice_fields(), ids=lambda x: getattr(x, "__name__", x)
)
def test_a_choice_decodes_to_its_member_which_is_the_string(cls, field, choice):
    for member in choice:
        payload = {**VALID[cls], field: member.value}
        if cls is m.Frame:  # the pixels' size depends on the encoding
            payload["data"] = {"bgr8": b"xyz", "mono8": b"x", "jpeg": b"\xff\xd8"}[member.value]
        msg = cls.decode(msgpack.packb(payload))
        value = getattr(msg, field)
        assert value is member and value == member.value and f"{value}" == member.value
        assert msgpack.unpackb(msg.encode())[field] == member.value
        assert msg.to_dict()[field] == member.value and type(msg.to_dict()[field]) is str
        # A plain string (a message built in Python) encodes to the same bytes as the member.
        setattr(msg, field, member.value)
        assert msg.encode() == cls.decode(msg.encode()).encode()


def test_choices_in_the_schema_are_single_type_string_enums_in_declared_order():
    doc = message_schema.schema_document()
    for cls, field, choice in _choice_fields():
        prop = doc["$defs"][cls.__name__]["properties"][field]
        assert prop["type"] == "string"
        assert prop["enum"] == [c.value for c in choice]
        inlined = message_schema.message_schema(cls)["properties"][field]
        assert inlined["type"] == "string" and inlined["enum"] == prop["enum"]
    assert not any(n in doc["$defs"] for n in {c.__name__ for _, _, c in _choice_fields()})

    # Foxglove viewers read a property's ``type`` as one string only (DESIGN.md).
    def types(node):
        if isinstance(node, dict):
            if "type" in node:
                yield node["type"]
            for v in node.values():
                yield from types(v)
        elif isinstance(node, list):
            for v in node:
                yield from types(v)

    for cls in m.TOPIC_TYPES.values():
        assert all(isinstance(t, str) for t in types(message_schema.message_schema(cls)))
    assert json.loads(json.dumps(doc)) == doc


@pytest.mark.parametrize("first", ["common.codec", "common.messages", "common.bus"])
def test_types_and_codec_import_in_either_order(first):
    code = (
        f"import {first}\n"
        "from common import codec, messages as m\n"
        "p = m.Pose(x=1.0, y=2.0, theta=0.5)\n"
        "assert m.Pose.decode(p.encode()) == codec.decode(m.Pose, codec.encode(p)) == p\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_priority_follows_droppable_unless_a_topic_says_otherwise():
    """Each class's delivery settings include Zenoh's priority queue: frames (droppable) in
    DATA_LOW behind control, every control topic in DATA; a bad priority is refused."""
    from common.codec import TOPIC_TYPES
    from common.messages import TopicSpec

    low = {t for t, cls in TOPIC_TYPES.items() if cls.SPEC.low_priority}
    assert low == {"camera/frame"}
    assert TopicSpec("x", "y", priority="data_low").low_priority
    assert not TopicSpec("x", "y", droppable=True, priority="data").low_priority
    with pytest.raises(ValueError, match="priority 'urgent'"):
        TopicSpec("x", "y", priority="urgent")
