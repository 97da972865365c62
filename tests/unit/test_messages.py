"""Message codec: round trips, clear errors, and a fuzz test over every decoder."""

import math
import random

import msgpack
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from common import codec
from common import messages as m
from common.messages import MessageError


def samples():
    """One valid message of every type."""
    grid = m.Grid(resolution=0.01, origin_x=0.0, origin_y=0.0, width=3, height=2, data=bytes(6))
    return [
        m.Frame(width=4, height=2, encoding="bgr8", data=bytes(24), stamp=1.0, seq=3),
        m.Frame(width=4, height=2, encoding="jpeg", data=b"\xff\xd8\xff\xe0rest"),
        m.Pose(x=1.0, y=0.5, theta=-0.3, stamp=2.0, seq=7, markers_seen=3, reconstructed=[2]),
        m.World(
            name="w",
            width=2.0,
            height=1.1,
            obstacles=[m.Rect(0.5, 0.5, 0.1, 0.2, 0.01)],
            grid=grid,
            start=[0.1, 0.2, 0.0],
            goal=[1.5, 0.8],
        ),
        m.Goal(x=1.2, y=0.4, radius=0.05),
        m.Plan(
            plan_id=1,
            steps=[m.PlanStep("B", 2), m.PlanStep("G", 1)],
            predicted=[[0.0, 0.0, 0.0], [0.0, 0.01, 0.1], [0.0, 0.02, 0.2], [0.01, 0.02, 0.25]],
            reason="error_threshold",
        ),
        m.GaitCommand(gait="G", states=[3, 15, 1], cycles=4, command_id=9),
        m.GaitStatus(gait="G", cycle=2, state=15, done=False, kind="state", cycles=4),
        m.SupervisorStatus(mode="executing", distance_to_goal=0.3, position_error=0.01),
        m.Estop(reason="operator"),
        m.SimTruth(x=0.2, y=0.3, theta=0.1, state=16),
        m.LimbState(state=5, board_millis=1234),
        m.Event(kind="tracking_lost", message="2 markers", level="warning", data={"n": 2}),
        m.Surface(probabilities={"black_mat": 0.8, "carpet": 0.2}, most_likely="black_mat"),
    ]


@pytest.mark.parametrize("msg", samples(), ids=lambda x: type(x).__name__)
def test_round_trip(msg):
    data = msg.encode()
    back = type(msg).decode(data)
    assert back == msg
    # Any script can read it with plain msgpack: a map with string keys.
    plain = msgpack.unpackb(data)
    assert isinstance(plain, dict) and all(isinstance(k, str) for k in plain)


def test_every_topic_has_a_type_and_sample():
    assert {type(s) for s in samples()} == set(m.TOPIC_TYPES.values())


def test_hand_written_message_gets_stamp_and_seq():
    msg = m.Goal.decode(msgpack.packb({"x": 1.0, "y": 2.0}))
    assert msg.seq == -1 and msg.stamp > 1e9 and msg.radius == 0.05


@pytest.mark.parametrize(
    "cls, payload, field, reason",
    [
        (m.Pose, {"x": 1.0, "y": 2.0}, "theta", "missing"),
        (m.Pose, {"x": "1", "y": 2.0, "theta": 0.0}, "x", "number"),
        (m.Pose, {"x": math.nan, "y": 2.0, "theta": 0.0}, "x", "finite"),
        (m.Pose, {"x": 1.0, "y": math.inf, "theta": 0.0}, "y", "finite"),
        (m.Goal, {"x": 1.0, "y": 1.0, "radius": -1.0}, "radius", "> 0"),
        (m.GaitCommand, {"gait": "G", "states": [3, 17], "cycles": 1}, "states[1]", "1..16"),
        (m.GaitCommand, {"gait": "G", "states": [3, 1], "cycles": True}, "cycles", "integer"),
        (m.Frame, {"width": 4, "height": 2, "encoding": "bgr8", "data": b"x"}, "data", "24"),
        (m.Frame, {"width": 4, "height": 2, "encoding": "rgb", "data": b"x"}, "encoding", "one of"),
        (m.SupervisorStatus, {"mode": "dancing"}, "mode", "one of"),
        (
            m.World,
            {"name": "w", "width": 1.0, "height": 1.0, "obstacles": [{"cx": 0}]},
            "obstacles[0].cy",
            "missing",
        ),
        (
            m.Plan,
            {"plan_id": 1, "steps": [{"gait": "B", "cycles": 2}], "predicted": [[0, 0, 0]]},
            "predicted",
            "expected 1 + total cycles",
        ),
    ],
)
def test_errors_name_field_and_reason(cls, payload, field, reason):
    with pytest.raises(MessageError) as e:
        cls.decode(msgpack.packb(payload), key="terresoro/r1/x")
    assert e.value.field == field
    assert reason in str(e.value)
    assert "terresoro/r1/x" in str(e.value)


def test_size_limit():
    big = msgpack.packb({"kind": "x", "message": "a" * (m.MAX_PAYLOAD + 10)})
    with pytest.raises(MessageError, match="over the"):
        m.Event.decode(big)


def test_not_a_map_and_not_msgpack():
    with pytest.raises(MessageError, match="map"):
        m.Pose.decode(msgpack.packb([1, 2, 3]))
    with pytest.raises(MessageError, match="msgpack"):
        m.Pose.decode(b"\xc1\xc1\xc1")
    with pytest.raises(MessageError, match="empty"):
        m.Pose.decode(b"")


def test_decode_for_key():
    p = m.Pose(x=1.0, y=2.0, theta=0.0).encode()
    assert isinstance(codec.decode_for_key("terresoro/r1/pose", p), m.Pose)
    assert codec.decode_for_key("lab/other", msgpack.packb({"a": 1})) == {"a": 1}
    with pytest.raises(MessageError, match="terresoro/r1/pose"):
        codec.decode_for_key("terresoro/r1/pose", b"junk")


def _mutations(rng: random.Random, data: bytes):
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.random()
        if op < 0.4 and b:
            b[rng.randrange(len(b))] = rng.randrange(256)
        elif op < 0.6 and b:
            del b[rng.randrange(len(b)) :]
        elif op < 0.8:
            b.insert(rng.randrange(len(b) + 1), rng.randrange(256))
        else:
            b += bytes(rng.randrange(256) for _ in range(rng.randint(1, 8)))
    return bytes(b)


def _decode_only_message_error(cls, payload):
    try:
        cls.decode(payload, key="terresoro/r1/fuzz")
    except MessageError:
        pass


def test_fuzz_mutated_payloads_raise_only_message_error():
    rng = random.Random(1234)
    valid = samples()
    n = 0
    for _ in range(400):
        msg = rng.choice(valid)
        data = msg.encode()
        for cls in m.TOPIC_TYPES.values():
            _decode_only_message_error(cls, _mutations(rng, data))
            n += 1
    assert n >= 4000


json_like = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**70), 2**70)
    | st.floats()
    | st.text(max_size=8)
    | st.binary(max_size=16),
    lambda children: (
        st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=5)
    ),
    max_leaves=20,
)


@settings(max_examples=400, deadline=None)
@given(st.sampled_from(sorted(m.TOPIC_TYPES)), st.dictionaries(st.text(max_size=10), json_like))
@pytest.mark.slow
def test_fuzz_random_maps(topic, data):
    cls = m.TOPIC_TYPES[topic]
    # Mix random fields with the real field names so validation paths are reached.
    real = {f: v for f, v in zip(cls.__struct_fields__, data.values(), strict=False)}
    for payload in (data, real):
        try:
            packed = msgpack.packb(payload, use_bin_type=True)
        except (OverflowError, ValueError):
            continue
        _decode_only_message_error(cls, packed)


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=200))
def test_fuzz_random_bytes(data):
    for cls in m.TOPIC_TYPES.values():
        _decode_only_message_error(cls, data)


@pytest.mark.system
def test_messages_doc_is_up_to_date():
    import subprocess
    import sys

    from support import ROOT

    out = subprocess.run(
        [sys.executable, str(ROOT / "docs" / "make_messages_doc.py"), "--check"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stdout + out.stderr


@pytest.mark.parametrize("width", [2, 100, 640])  # bin8, bin16 and bin32 pixel blocks
def test_frame_encoding_is_plain_msgpack_at_every_size(width):
    frame = m.Frame(
        width=width,
        height=480,
        encoding="mono8",
        data=bytes(range(256)) * (width * 480 // 256) + bytes(width * 480 % 256),
        stamp=1.5,
        seq=2,
    )
    data = frame.encode()
    assert msgpack.unpackb(data) == frame.to_dict()
    assert m.Frame.decode(data) == frame


def test_frame_decode_shares_the_payload_and_refuses_what_the_general_decoder_refuses():
    pixels = bytes(range(256)) * (640 * 480 * 3 // 256)
    frame = m.Frame(width=640, height=480, encoding="bgr8", data=pixels, stamp=2.5, seq=7)
    payload = frame.encode()
    got = m.Frame.decode(payload)
    # No copy of the megabyte: a read-only view of the payload, equal to the pixels.
    assert isinstance(got.data, memoryview) and got.data.obj is payload and got.data.readonly
    assert got == frame and bytes(got.data) == pixels
    assert m.Frame.decode(got.encode()) == frame  # a decoded frame re-encodes as it came
    # Another key order (a plain msgpack script) takes the general decoder: bytes.
    other = msgpack.packb(
        {"data": pixels, "width": 640, "height": 480, "encoding": "bgr8", "stamp": 1.0}
    )
    assert m.Frame.decode(other).data == pixels
    # A string value "data" in front must not be taken for the pixel key.
    tricky = msgpack.packb(
        {"camera": "data", "width": 640, "height": 480, "encoding": "bgr8", "data": pixels}
    )
    assert m.Frame.decode(tricky).camera == "data"
    for bad, why in [
        (payload[:-1], "msgpack"),
        (payload + b"x", "msgpack"),
        (payload.replace(b"\xa5width", b"\xa5wxdth"), "width"),
        (payload.replace(b"\xa4bgr8", b"\xa4rgb8"), "encoding"),
    ]:
        with pytest.raises(m.MessageError, match=why):
            m.Frame.decode(bad, key="terresoro/r/camera/frame")


@pytest.mark.parametrize("msg", samples(), ids=lambda s: type(s).__name__)
def test_every_field_dropped_nulled_or_mistyped_is_named(msg, monkeypatch):
    """Every field dropped, nulled or given a value of the wrong kind: the decoder gives a
    message, or a MessageError that names that very field (or a part of it)."""
    monkeypatch.setattr(codec.time, "time", lambda: 123.0)
    cls = type(msg)
    base = msgpack.unpackb(msg.encode())
    bad_values = [None, "x", 1, 2.5, float("nan"), True, [], {}, b"\x00", 2**70, [1.0, "a"]]
    rejected = 0
    for name, good in base.items():
        variants = [(True, {k: v for k, v in base.items() if k != name})]
        for v in bad_values:
            same_kind = type(v) is type(good) or (type(v) is int and type(good) is float)
            variants.append((not same_kind, dict(base, **{name: v})))
        for kind_changed, data in variants:
            try:
                got = cls.from_dict(data, key="terresoro/r1/t")
            except MessageError as e:
                rejected += 1
                assert e.key == "terresoro/r1/t" and e.field is not None
                top = e.field.split("[")[0].split(".")[0]
                assert top in base  # always a field of the message
                if kind_changed and "msgpack" not in e.reason:  # 2**70 cannot be packed
                    assert top == name
            else:
                assert isinstance(got, cls)
                if name == "stamp" and data.get(name) is None:
                    assert got.stamp == 123.0
                if name == "seq" and data.get(name) is None:
                    assert got.seq == -1
    assert rejected > len(base)  # most wrong kinds are refused


def test_stamp_left_out_is_filled_but_an_explicit_zero_is_kept(monkeypatch):
    monkeypatch.setattr(codec.time, "time", lambda: 123.0)
    assert m.Goal.decode(msgpack.packb({"x": 1.0, "y": 2.0, "stamp": None})).stamp == 123.0
    assert m.Goal.decode(msgpack.packb({"x": 1.0, "y": 2.0, "stamp": 0.0})).stamp == 0.0
    # The word "stamp" in a value is not the key.
    ev = m.Event.decode(msgpack.packb({"kind": "stamp", "message": "stamp"}))
    assert ev.stamp == 123.0 and ev.kind == "stamp"


def test_json_schema_of_every_type_says_its_fields_defaults_and_units():
    import json

    import msgspec

    from common import message_schema

    doc = message_schema.schema_document()
    assert set(doc["topics"]) == set(m.TOPIC_TYPES)
    for topic, cls in m.TOPIC_TYPES.items():
        schema = doc["$defs"][doc["topics"][topic]["$ref"].rsplit("/", 1)[1]]
        fields = msgspec.structs.fields(cls)
        assert list(schema["properties"]) == [f.name for f in fields]  # the wire's key order
        assert set(schema.get("required", ())) == {f.name for f in fields if f.required}
        for f in fields:
            prop = schema["properties"][f.name]
            assert prop.get("description"), f"{cls.__name__}.{f.name} has no unit or meaning"
            if not f.required:
                want = f.default if f.default_factory is msgspec.NODEFAULT else f.default_factory()
                assert prop["default"] == want
        # The self-contained form refers to nothing outside itself.
        assert "$ref" not in json.dumps(message_schema.message_schema(cls))
    assert doc["$defs"]["Pose"]["properties"]["x"] == {
        "type": "number",
        "description": "m, world frame",
    }


def test_numpy_values_encode_as_the_plain_numbers_and_bytes_they_hold():
    import numpy as np

    plain = m.Pose(x=0.5, y=-1.25, theta=0.125, stamp=2.0, seq=3, reconstructed=[1, 2])
    numpy = m.Pose(
        x=np.float64(0.5),
        y=np.float32(-1.25),
        theta=np.float64(0.125),
        stamp=2.0,
        seq=np.int64(3),
        reconstructed=np.array([1, 2]),
    )
    assert numpy.encode() == plain.encode() and numpy.to_dict() == plain.to_dict()
    pixels = np.arange(6, dtype=np.uint8)
    frame = m.Frame(width=3, height=2, encoding="mono8", data=pixels, stamp=1.0)
    assert bytes(m.Frame.decode(frame.encode()).data) == pixels.tobytes()


def test_a_hand_written_message_names_its_unknown_fields_and_the_missing_ones():
    from common.messages import Goal

    with pytest.raises(MessageError) as e:
        Goal.from_dict({"x": 1, "yy": 0.6}, key="terresoro/r1/goal", strict=True)
    text = str(e.value)
    assert "'yy'" in text and "unknown" in text and "did you mean 'y'" in text
    assert "'y'" in text and "is missing" in text
    with pytest.raises(MessageError, match="'yy'"):
        Goal.from_dict({"x": 1, "y": 0.5, "yy": 0.6}, strict=True)
    # Receivers stay tolerant: a field they do not know is ignored, as before.
    assert Goal.from_dict({"x": 1, "y": 0.5, "yy": 0.6}).y == 0.5


def test_pub_refuses_an_unknown_field_naming_it(capsys):
    from agents.cli import main

    assert main(["pub", "goal", '{"x":1,"yy":0.6}', "--connect", "tcp/127.0.0.1:1"]) == 2
    err = capsys.readouterr().err
    assert "'yy'" in err and "'y'" in err and "is missing" in err
