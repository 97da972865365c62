"""Golden bytes: what the codec wrote before it moved to msgspec, for every message type.

The hex strings were captured once from the dataclass codec at commit d5eab23 (the encoder
then was ``msgpack.Packer(use_bin_type=True)`` over the fields in declaration order). The
codec must keep writing exactly these bytes and reading them back to the same values, so
that old logs and plain-msgpack scripts keep working. Large frames are pinned by length,
SHA-256 and their first bytes. Do not regenerate these from the current encoder.
"""

import hashlib
import json

import msgpack
import pytest

from common import codec
from common import messages as m

GOLDEN = [
    (
        lambda: m.Pose(
            x=1.0, y=0.5, theta=-0.3, stamp=2.0, seq=7, markers_seen=3, reconstructed=[2]
        ),
        (
            # The captured bytes with ``markers_px: []`` (added after the capture) last; the
            # bytes as captured still decode: test_poses_from_before_markers_px_decode.
            "8aa178cb3ff0000000000000a179cb3fe0000000000000a57468657461cbbfd3333333333333a57374616d70"
            "cb4000000000000000a373657107ac6d61726b6572735f7365656e03ad7265636f6e73747275637465649102"
            "a77175616c697479cb0000000000000000a6736f75726365a0aa6d61726b6572735f707890"
        ),
    ),
    (
        lambda: m.Pose(
            x=0.123456,
            y=-0.654321,
            theta=3.14159,
            stamp=1765829412.25,
            seq=123456,
            quality=0.0021,
            source="camera",
        ),
        (
            "8aa178cb3fbf9acffa7eb6bfa179cbbfe4f0329802c0a5a57468657461cb400921f9f01b866ea57374616d70"
            "cb41da501ac9100000a3736571ce0001e240ac6d61726b6572735f7365656e04ad7265636f6e737472756374"
            "656490a77175616c697479cb3f613404ea4a8c15a6736f75726365a663616d657261aa6d61726b6572735f"
            "707890"
        ),
    ),
    (
        lambda: m.World(
            name="w",
            width=2.0,
            height=1.1,
            obstacles=[m.Rect(0.5, 0.5, 0.1, 0.2, 0.01)],
            grid=m.Grid(
                resolution=0.01,
                origin_x=0.0,
                origin_y=0.0,
                width=3,
                height=2,
                data=bytes([0, 1, 0, 255, 0, 0]),
            ),
            start=[0.1, 0.2, 0.0],
            goal=[1.5, 0.8],
            stamp=3.5,
            seq=1,
            source="world1",
        ),
        (
            "8ca46e616d65a177a57769647468cb4000000000000000a6686569676874cb3ff199999999999aa96f627374"
            "61636c65739185a26378cb3fe0000000000000a26379cb3fe0000000000000a668616c665f77cb3fb9999999"
            "99999aa668616c665f68cb3fc999999999999aa5616e676c65cb3f847ae147ae147ba46772696486aa726573"
            "6f6c7574696f6ecb3f847ae147ae147ba86f726967696e5f78cb0000000000000000a86f726967696e5f79cb"
            "0000000000000000a5776964746803a668656967687402a464617461c406000100ff0000a5737461727493cb"
            "3fb999999999999acb3fc999999999999acb0000000000000000a4676f616c92cb3ff8000000000000cb3fe9"
            "99999999999aab676f616c5f726164697573cb3fa999999999999aa57374616d70cb400c000000000000a373"
            "657101a6736f75726365a6776f726c6431a8706f6c79676f6e7390"
        ),
    ),
    (
        lambda: m.World(
            name="poly",
            width=1.0,
            height=1.0,
            polygons=[m.Polygon([[0.1, 0.1], [0.3, 0.1], [0.2, 0.4]])],
            goal_radius=0.08,
        ),
        (
            "8ca46e616d65a4706f6c79a57769647468cb3ff0000000000000a6686569676874cb3ff0000000000000a96f"
            "62737461636c657390a467726964c0a57374617274c0a4676f616cc0ab676f616c5f726164697573cb3fb47a"
            "e147ae147ba57374616d70cb0000000000000000a3736571ffa6736f75726365a0a8706f6c79676f6e739181"
            "a6706f696e74739392cb3fb999999999999acb3fb999999999999a92cb3fd3333333333333cb3fb999999999"
            "999a92cb3fc999999999999acb3fd999999999999a"
        ),
    ),
    (
        lambda: m.Goal(x=1.2, y=0.4, radius=0.05),
        (
            "85a178cb3ff3333333333333a179cb3fd999999999999aa6726164697573cb3fa999999999999aa57374616d"
            "70cb0000000000000000a3736571ff"
        ),
    ),
    (
        lambda: m.Goal(x=-1.0, y=2.0, radius=0.1, stamp=1765829412.5, seq=2),
        (
            "85a178cbbff0000000000000a179cb4000000000000000a6726164697573cb3fb999999999999aa57374616d"
            "70cb41da501ac9200000a373657102"
        ),
    ),
    (
        lambda: m.Plan(
            plan_id=1,
            steps=[m.PlanStep("B", 2), m.PlanStep("G", 1)],
            predicted=[[0.0, 0.0, 0.0], [0.0, 0.01, 0.1], [0.0, 0.02, 0.2], [0.01, 0.02, 0.25]],
            reason="error_threshold",
            cost=1.75,
            start=[0.0, 0.0, 0.0],
            goal=[1.0, 0.5],
            expansions=42,
            planning_time=0.012,
            stamp=10.0,
            seq=4,
        ),
        (
            "8ea7706c616e5f696401a573746570739282a467616974a142a66379636c65730282a467616974a147a66379"
            "636c657301a97072656469637465649493cb0000000000000000cb0000000000000000cb0000000000000000"
            "93cb0000000000000000cb3f847ae147ae147bcb3fb999999999999a93cb0000000000000000cb3f947ae147"
            "ae147bcb3fc999999999999a93cb3f847ae147ae147bcb3f947ae147ae147bcb3fd0000000000000a6726561"
            "736f6eaf6572726f725f7468726573686f6c64a4636f7374cb3ffc000000000000a5737461727493cb000000"
            "0000000000cb0000000000000000cb0000000000000000a4676f616c92cb3ff0000000000000cb3fe0000000"
            "000000ab676f616c5f726164697573cb3fa999999999999aa6737461747573a26f6bae6e6f5f706c616e5f72"
            "6561736f6ea0aa657870616e73696f6e732aad706c616e6e696e675f74696d65cb3f889374bc6a7efaa57374"
            "616d70cb4024000000000000a373657104"
        ),
    ),
    (
        lambda: m.Plan(
            plan_id=2,
            steps=[],
            predicted=[],
            status="no_plan",
            no_plan_reason="goal inside an obstacle",
        ),
        (
            "8ea7706c616e5f696402a5737465707390a970726564696374656490a6726561736f6ea7696e697469616ca4"
            "636f7374cb0000000000000000a5737461727493cb0000000000000000cb0000000000000000cb0000000000"
            "000000a4676f616c92cb0000000000000000cb0000000000000000ab676f616c5f726164697573cb3fa99999"
            "9999999aa6737461747573a76e6f5f706c616eae6e6f5f706c616e5f726561736f6eb7676f616c20696e7369"
            "646520616e206f62737461636c65aa657870616e73696f6e7300ad706c616e6e696e675f74696d65cb000000"
            "0000000000a57374616d70cb0000000000000000a3736571ff"
        ),
    ),
    (
        lambda: m.GaitCommand(gait="G", states=[3, 15, 1], cycles=4, command_id=9),
        (
            # The captured bytes with ``source: ""`` and ``sequence: false`` (added after the
            # capture) before stamp; the bytes as captured still decode:
            # test_gait_commands_from_before_source_decode.
            "8aa467616974a147a673746174657393030f01a66379636c657304aa636f6d6d616e645f696409ae73746174"
            "655f6475726174696f6ecb3fdccccccccccccda7706c616e5f6964ffa6736f75726365a0a873657175656e63"
            "65c2a57374616d70cb0000000000000000a3736571ff"
        ),
    ),
    (
        lambda: m.GaitCommand(
            gait="B",
            states=[16, 8, 4, 2, 1],
            cycles=100000,
            command_id=70000,
            state_duration=0.45,
            plan_id=3,
            stamp=1765829412.75,
            seq=300,
        ),
        (
            "8aa467616974a142a6737461746573951008040201a66379636c6573ce000186a0aa636f6d6d616e645f6964"
            "ce00011170ae73746174655f6475726174696f6ecb3fdccccccccccccda7706c616e5f696403a6736f757263"
            "65a0a873657175656e6365c2a57374616d70cb41da501ac9300000a3736571cd012c"
        ),
    ),
    (
        lambda: m.GaitStatus(gait="G", cycle=2, state=15, done=False, kind="state", cycles=4),
        (
            # The bytes as captured with ``stop_cause: ""`` (added after the capture) last;
            # those still decode: test_gait_status_from_before_stop_cause_decodes.
            "8da467616974a147a56379636c6502a573746174650fa4646f6e65c2a46b696e64a57374617465a66379636c"
            "657304aa636f6d6d616e645f6964ffa56572726f72a0ac626f6172645f6d696c6c6973ffa5696e646578ffa5"
            "7374616d70cb0000000000000000a3736571ffaa73746f705f6361757365a0"
        ),
    ),
    (
        lambda: m.GaitStatus(
            gait="G",
            cycle=4,
            state=0,
            done=True,
            kind="error",
            cycles=4,
            command_id=9,
            error="serial timeout",
            board_millis=4294967295,
            stamp=5.0,
            seq=9,
        ),
        (
            # The bytes as captured with ``stop_cause: ""`` (added after the capture) last;
            # those still decode: test_gait_status_from_before_stop_cause_decodes.
            "8da467616974a147a56379636c6504a5737461746500a4646f6e65c3a46b696e64a56572726f72a66379636c"
            "657304aa636f6d6d616e645f696409a56572726f72ae73657269616c2074696d656f7574ac626f6172645f6d"
            "696c6c6973ceffffffffa5696e646578ffa57374616d70cb4014000000000000a373657109aa73746f705f63"
            "61757365a0"
        ),
    ),
    (
        lambda: m.SupervisorStatus(mode="executing", distance_to_goal=0.3, position_error=0.01),
        (
            "8ba46d6f6465a9657865637574696e67b064697374616e63655f746f5f676f616ccb3fd3333333333333ae70"
            "6f736974696f6e5f6572726f72cb3f847ae147ae147bad68656164696e675f6572726f72c0a77265706c616e"
            "7300a7706c616e5f6964ffa467616974a0ab6379636c65735f646f6e6500a6726561736f6ea0a57374616d70"
            "cb0000000000000000a3736571ff"
        ),
    ),
    (
        lambda: m.SupervisorStatus(
            mode="reached",
            distance_to_goal=0.02,
            position_error=0.004,
            heading_error=-0.1,
            replans=3,
            plan_id=4,
            gait="B",
            cycles_done=17,
            reason="goal reached",
            stamp=8.0,
            seq=77,
        ),
        (
            "8ba46d6f6465a772656163686564b064697374616e63655f746f5f676f616ccb3f947ae147ae147bae706f73"
            "6974696f6e5f6572726f72cb3f70624dd2f1a9fcad68656164696e675f6572726f72cbbfb999999999999aa7"
            "7265706c616e7303a7706c616e5f696404a467616974a142ab6379636c65735f646f6e6511a6726561736f6e"
            "ac676f616c2072656163686564a57374616d70cb4020000000000000a37365714d"
        ),
    ),
    (
        lambda: m.Estop(reason="operator"),
        (
            "85a6726561736f6ea86f70657261746f72a6616374697665c3a6736f75726365a0a57374616d70cb00000000"
            "00000000a3736571ff"
        ),
    ),
    (
        lambda: m.Estop(reason="released", active=False, source="cli", stamp=1.0, seq=0),
        (
            "85a6726561736f6ea872656c6561736564a6616374697665c2a6736f75726365a3636c69a57374616d70cb3f"
            "f0000000000000a373657100"
        ),
    ),
    (
        lambda: m.Frame(
            width=4, height=2, encoding="bgr8", data=bytes(range(24)), stamp=1.0, seq=3
        ),
        (
            "87a5776964746804a668656967687402a8656e636f64696e67a462677238a57374616d70cb3ff00000000000"
            "00a373657103a663616d657261a0a464617461c418000102030405060708090a0b0c0d0e0f10111213141516"
            "17"
        ),
    ),
    (
        lambda: m.Frame(width=4, height=2, encoding="jpeg", data=b"\xff\xd8\xff\xe0rest"),
        (
            "87a5776964746804a668656967687402a8656e636f64696e67a46a706567a57374616d70cb00000000000000"
            "00a3736571ffa663616d657261a0a464617461c408ffd8ffe072657374"
        ),
    ),
    (
        lambda: m.Frame(
            width=20,
            height=20,
            encoding="mono8",
            data=bytes(range(200)) * 2,
            stamp=1.25,
            seq=1,
            camera="sim",
        ),
        (
            "87a5776964746814a668656967687414a8656e636f64696e67a56d6f6e6f38a57374616d70cb3ff400000000"
            "0000a373657101a663616d657261a373696da464617461c50190000102030405060708090a0b0c0d0e0f1011"
            "12131415161718191a1b1c1d1e1f202122232425262728292a2b2c2d2e2f303132333435363738393a3b3c3d"
            "3e3f404142434445464748494a4b4c4d4e4f505152535455565758595a5b5c5d5e5f60616263646566676869"
            "6a6b6c6d6e6f707172737475767778797a7b7c7d7e7f808182838485868788898a8b8c8d8e8f909192939495"
            "969798999a9b9c9d9e9fa0a1a2a3a4a5a6a7a8a9aaabacadaeafb0b1b2b3b4b5b6b7b8b9babbbcbdbebfc0c1"
            "c2c3c4c5c6c7000102030405060708090a0b0c0d0e0f101112131415161718191a1b1c1d1e1f202122232425"
            "262728292a2b2c2d2e2f303132333435363738393a3b3c3d3e3f404142434445464748494a4b4c4d4e4f5051"
            "52535455565758595a5b5c5d5e5f606162636465666768696a6b6c6d6e6f707172737475767778797a7b7c7d"
            "7e7f808182838485868788898a8b8c8d8e8f909192939495969798999a9b9c9d9e9fa0a1a2a3a4a5a6a7a8a9"
            "aaabacadaeafb0b1b2b3b4b5b6b7b8b9babbbcbdbebfc0c1c2c3c4c5c6c7"
        ),
    ),
    (
        lambda: m.Frame(
            width=640,
            height=480,
            encoding="bgr8",
            data=bytes(range(256)) * 3600,
            stamp=2.5,
            seq=7,
            camera="overhead",
        ),
        {
            "len": 921680,
            "sha256": "2cf7b97438f768089c91fdcc4bb7041898d025eb16098ee74b57747caa37f7b2",
            "head": "87a57769647468cd0280a6686569676874cd01e0a8656e636f64696e67a462677238a57374616d70cb4004000000000000a373657107a663616d657261a86f76657268656164a464617461c6000e1000000102030405060708090a0b0c0d0e0f",
        },
    ),
    (
        lambda: m.SimTruth(x=0.2, y=0.3, theta=0.1, state=16),
        (
            "88a178cb3fc999999999999aa179cb3fd3333333333333a57468657461cb3fb999999999999aa57374617465"
            "10aa636f6c6c6973696f6e7300a873696d5f74696d65cb0000000000000000a57374616d70cb000000000000"
            "0000a3736571ff"
        ),
    ),
    (
        lambda: m.SimTruth(
            x=0.2, y=0.3, theta=-3.1, state=1, collisions=2, sim_time=12.5, stamp=12.5, seq=100
        ),
        (
            "88a178cb3fc999999999999aa179cb3fd3333333333333a57468657461cbc008cccccccccccda57374617465"
            "01aa636f6c6c6973696f6e7302a873696d5f74696d65cb4029000000000000a57374616d70cb402900000000"
            "0000a373657164"
        ),
    ),
    (
        lambda: m.LimbState(state=5, board_millis=1234),
        (
            "85a5737461746505ac626f6172645f6d696c6c6973cd04d2a6736f75726365a0a57374616d70cb0000000000"
            "000000a3736571ff"
        ),
    ),
    (
        lambda: m.LimbState(state=16, board_millis=-1, source="emulator", stamp=2.0, seq=-1),
        (
            "85a5737461746510ac626f6172645f6d696c6c6973ffa6736f75726365a8656d756c61746f72a57374616d70"
            "cb4000000000000000a3736571ff"
        ),
    ),
    (
        lambda: m.Event(kind="tracking_lost", message="2 markers", level="warning", data={"n": 2}),
        (
            "87a46b696e64ad747261636b696e675f6c6f7374a76d657373616765a932206d61726b657273a6736f757263"
            "65a0a56c6576656ca77761726e696e67a46461746181a16e02a57374616d70cb0000000000000000a3736571"
            "ff"
        ),
    ),
    (
        lambda: m.Event(
            kind="replan",
            message="error over threshold",
            source="planner",
            level="info",
            data={
                "plan_id": 3,
                "error": 0.061,
                "ok": True,
                "gaits": ["B", "G"],
                "nested": {"a": None, "b": [1, 2.5]},
                "raw": b"\x00\x01",
            },
            stamp=7.0,
            seq=12,
        ),
        (
            "87a46b696e64a67265706c616ea76d657373616765b46572726f72206f766572207468726573686f6c64a673"
            "6f75726365a7706c616e6e6572a56c6576656ca4696e666fa46461746186a7706c616e5f696403a56572726f"
            "72cb3faf3b645a1cac08a26f6bc3a5676169747392a142a147a66e657374656482a161c0a1629201cb400400"
            "0000000000a3726177c4020001a57374616d70cb401c000000000000a37365710c"
        ),
    ),
]


IDS = [f"{type(make()).__name__}-{i}" for i, (make, _) in enumerate(GOLDEN)]


@pytest.mark.parametrize("make, golden", GOLDEN, ids=IDS)
def test_encoder_writes_the_golden_bytes(make, golden):
    data = make().encode()
    if isinstance(golden, str):
        assert data.hex() == golden
    else:
        assert len(data) == golden["len"]
        assert data[:96].hex() == golden["head"]
        assert hashlib.sha256(data).hexdigest() == golden["sha256"]


@pytest.mark.parametrize("make, golden", GOLDEN, ids=IDS)
def test_decoder_reads_the_golden_bytes(make, golden):
    msg = make()
    data = bytes.fromhex(golden) if isinstance(golden, str) else msg.encode()
    back = type(msg).decode(data)
    assert back == msg
    assert back.encode() == data
    # A plain msgpack script reads the same map (the key order is pinned by the bytes).
    assert msgpack.unpackb(data) == msg.to_dict()


# GaitCommand bytes as captured at d5eab23, before its ``source`` field (default "").
GAIT_COMMANDS_BEFORE_SOURCE = [
    (
        "88a467616974a147a673746174657393030f01a66379636c657304aa636f6d6d616e645f696409ae73746174655f6475726174696f6ecb3fdccccccccccccda7706c616e5f6964ffa57374616d70cb0000000000000000a3736571ff",
        9,
    ),
    (
        "88a467616974a142a6737461746573951008040201a66379636c6573ce000186a0aa636f6d6d616e645f6964ce00011170ae73746174655f6475726174696f6ecb3fdccccccccccccda7706c616e5f696403a57374616d70cb41da501ac9300000a3736571cd012c",
        70000,
    ),
]


@pytest.mark.parametrize("data, command_id", GAIT_COMMANDS_BEFORE_SOURCE)
def test_gait_commands_from_before_source_decode(data, command_id):
    msg = m.GaitCommand.decode(bytes.fromhex(data))
    assert msg.command_id == command_id and msg.source == ""
    assert msg.encode() == bytes.fromhex(
        next(g for make, g in GOLDEN if getattr(make(), "command_id", None) == command_id)
    )


# GaitStatus bytes as captured at d5eab23, before its ``index`` field (default -1).
GAIT_STATUS_BEFORE_INDEX = (
    "8ba467616974a147a56379636c6502a573746174650fa4646f6e65c2a46b696e64a57374617465a66379636c"
    "657304aa636f6d6d616e645f6964ffa56572726f72a0ac626f6172645f6d696c6c6973ffa57374616d70cb00"
    "00000000000000a3736571ff"
)


def test_gait_status_from_before_index_decodes():
    msg = m.GaitStatus.decode(bytes.fromhex(GAIT_STATUS_BEFORE_INDEX))
    assert (msg.state, msg.cycle, msg.index) == (15, 2, -1)
    assert msg == m.GaitStatus(gait="G", cycle=2, state=15, done=False, kind="state", cycles=4)


# A GaitStatus as written before its ``stop_cause`` field (default "").
GAIT_STATUS_BEFORE_STOP_CAUSE = (
    "8ca467616974a147a56379636c6504a5737461746500a4646f6e65c3a46b696e64a56572726f72a66379636c"
    "657304aa636f6d6d616e645f696409a56572726f72ae73657269616c2074696d656f7574ac626f6172645f6d"
    "696c6c6973ceffffffffa5696e646578ffa57374616d70cb4014000000000000a373657109"
)


def test_gait_status_from_before_stop_cause_decodes():
    msg = m.GaitStatus.decode(bytes.fromhex(GAIT_STATUS_BEFORE_STOP_CAUSE))
    assert (msg.kind, msg.error, msg.stop_cause) == ("error", "serial timeout", "")


def test_gait_status_stop_cause_round_trips_and_is_checked():
    msg = m.GaitStatus(gait="B", cycle=1, state=5, done=True, kind="stopped")
    msg.stop_cause = "supervisor_lost"
    assert m.GaitStatus.decode(msg.encode()).stop_cause == "supervisor_lost"
    bad = msgpack.packb({**msgpack.unpackb(msg.encode()), "stop_cause": "gremlins"})
    with pytest.raises(m.MessageError, match="stop_cause"):
        m.GaitStatus.decode(bad)


# Pose bytes as captured at d5eab23, before its ``markers_px`` field (default []).
POSES_BEFORE_MARKERS_PX = (
    "89a178cb3ff0000000000000a179cb3fe0000000000000a57468657461cbbfd3333333333333a57374616d70"
    "cb4000000000000000a373657107ac6d61726b6572735f7365656e03ad7265636f6e73747275637465649102"
    "a77175616c697479cb0000000000000000a6736f75726365a0"
)


def test_poses_from_before_markers_px_decode():
    msg = m.Pose.decode(bytes.fromhex(POSES_BEFORE_MARKERS_PX))
    assert msg == m.Pose(
        x=1.0, y=0.5, theta=-0.3, stamp=2.0, seq=7, markers_seen=3, reconstructed=[2]
    )
    assert msg.markers_px == []


def test_pose_markers_px_round_trip_and_checks():
    px = [[101.25, 40.5], [110.0, 42.0], [], [99.5, 50.125]]
    msg = m.Pose(x=0.1, y=0.2, theta=0.0, markers_seen=3, reconstructed=[2], markers_px=px)
    assert m.Pose.decode(msg.encode()).markers_px == px
    assert msgpack.unpackb(msg.encode())["markers_px"] == px  # the last key, plain lists
    for bad, why in (
        ([[1.0, 2.0, 3.0]], "each marker must be [u, v]"),
        ([[1.0, 2.0], [], [3.0, 4.0]], "reconstructed marker was not detected"),
        ([[1.0, float("nan")]], "markers_px"),
    ):
        wire = dict(msg.to_dict(), markers_px=bad)
        with pytest.raises(m.MessageError, match="markers_px") as e:
            m.Pose.decode(msgpack.packb(wire))
        assert why in str(e.value)


def test_golden_bytes_cover_every_topic():
    # Types added since the capture have their bytes pinned where they were added:
    # Surface in test_surface_messages.py.
    newer = {m.Surface}
    assert {type(make()) for make, _ in GOLDEN} | newer == set(m.TOPIC_TYPES.values())


# The recorded closed-loop run: every message decoded, as plain JSON, hashed line by line.
# Captured with the dataclass codec at d5eab23 (see _log_lines for the exact recipe).
LOG_SHA256 = "9e74bf8e4c9a3d3198a2f4e8e7263ea457c0bcd60bd8b779a49ea2a2f8060220"
ADDED_SINCE_CAPTURE = {
    "GaitCommand": {"source": "", "sequence": False},
    "GaitStatus": {"index": -1, "stop_cause": ""},
    "Pose": {"markers_px": []},
}
LOG_COUNTS = {
    "terresoro/r1/events": 20,
    "terresoro/r1/world": 1,
    "terresoro/r1/pose": 501,
    "terresoro/r1/supervisor/status": 178,
    "terresoro/r1/plan": 11,
    "terresoro/r1/gait/command": 144,
    "terresoro/r1/gait/status": 1944,
}


def _plain(v):
    if isinstance(v, (bytes, bytearray, memoryview)):
        return {"bin": bytes(v).hex()}
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, list):
        return [_plain(x) for x in v]
    return v


def test_recorded_log_decodes_to_the_same_values_as_before():
    from support import ROOT

    from agents.recorder.log_reader import read_messages

    digest = hashlib.sha256()
    counts: dict[str, int] = {}
    for lm in read_messages(ROOT / "tests" / "data" / "supervisor_run.mcap"):
        msg = codec.decode_for_key(lm.key, lm.payload)
        fields = msg.to_dict()
        # Fields added since the capture are left out: the old log gives them their default.
        for name, default in ADDED_SINCE_CAPTURE.get(type(msg).__name__, {}).items():
            assert fields.pop(name) == default
        line = json.dumps([lm.key, type(msg).__name__, _plain(fields)])
        digest.update(line.encode() + b"\n")
        counts[lm.key] = counts.get(lm.key, 0) + 1
    assert counts == LOG_COUNTS
    assert digest.hexdigest() == LOG_SHA256
