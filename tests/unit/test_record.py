"""Recording: MCAP written by the recorder, read back with the official mcap reader."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time

import msgpack
import pytest
from mcap.reader import make_reader
from support import ROOT, terresoro_cmd, wait_until

from agents.recorder.agent import BusRecorder as RecorderAgent
from agents.recorder.log_reader import check_log, read_messages
from agents.recorder.log_writer import LogWriter, check_writable, read_header, read_stamp_seq
from agents.recorder.recorder import Recorder, RecorderSettings, key_matches
from agents.recorder.schemas import json_schema, schema_for_key
from common.bus import Bus
from common.messages import TOPIC_TYPES, Event, Frame, Plan, PlanStep, Pose


def _official(path):
    """Every message of ``path`` through the official reader: (topic, schema, channel, msg)."""
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [(c.topic, s, c, m) for s, c, m in reader.iter_messages(log_time_order=True)]
    return summary, msgs


def test_schema_per_message_type_lists_every_field():
    for cls in TOPIC_TYPES.values():
        schema = json_schema(cls)
        assert schema["title"] == cls.__name__
        assert {"stamp", "seq"} <= set(schema["properties"])
    pose = json_schema(Pose)
    assert pose["properties"]["x"] == {"type": "number", "description": "m, world frame"}
    assert set(pose["required"]) == {"x", "y", "theta"}
    plan = json_schema(Plan)
    assert plan["properties"]["steps"]["items"]["properties"]["cycles"]["type"] == "integer"
    assert "$ref" not in json.dumps(plan)  # self-contained: nested records inlined
    assert schema_for_key("terresoro/r1/pose")[0] == "terresoro.Pose"
    assert schema_for_key("terresoro/r1/custom/thing") is None
    assert schema_for_key("other/key") is None


def test_header_of_any_payload_or_its_absence():
    frame = Frame(width=64, height=48, encoding="mono8", data=bytes(64 * 48), stamp=3.5, seq=9)
    assert read_header(frame.encode()) == (3.5, 9, "")
    pose = Pose(x=1.0, y=2.0, theta=0.1, stamp=1.5, seq=4, source="camera").encode()
    assert read_header(pose) == (1.5, 4, "camera")
    # Fields of the wrong kind or absent, and payloads that are no map: recorded, no header.
    assert read_header(msgpack.packb({"stamp": "x", "seq": True, "source": 3})) == (0.0, -1, "")
    assert read_header(msgpack.packb({"stamp": float("nan"), "seq": 5})) == (0.0, 5, "")
    assert read_header(msgpack.packb({"stamp": 2, "other": b"\x00"})) == (2.0, -1, "")
    for bad in (b"", b"\xc1", msgpack.packb([1]), msgpack.packb({1: 2}), pose[:-3]):
        assert read_header(bad) == (0.0, -1, "")


def test_key_matching_follows_zenoh_wildcards():
    assert key_matches("terresoro/**", "terresoro/r1/gait/status")
    assert key_matches("terresoro/*/pose", "terresoro/r2/pose")
    assert not key_matches("terresoro/*/pose", "terresoro/r2/pose/x")
    assert key_matches("terresoro/r1/**", "terresoro/r1")
    assert not key_matches("terresoro/r1/*", "terresoro/r2/pose")


def test_log_writer_round_trip_through_official_reader(tmp_path):
    path = tmp_path / "run.mcap"
    log = LogWriter(path)
    sent = []
    t = 1_700_000_000.0
    for i in range(300):
        msg = Pose(x=i * 0.01, y=-i * 0.02, theta=0.1, stamp=t + i * 0.01, seq=i)
        sent.append(("terresoro/r1/pose", msg.encode(), t + i * 0.01 + 0.001))
    plan = Plan(
        plan_id=3,
        steps=[PlanStep("R", 1)],
        predicted=[[0, 0, 0], [0.1, 0, 0.2]],
        stamp=t + 1,
        seq=7,
    )
    sent.append(("terresoro/r1/plan", plan.encode(), t + 1.5))
    sent.append(("elsewhere/raw", b"\x01not msgpack", t + 2.0))
    for key, payload, log_time in sent:
        log.write(key, payload, log_time)
    log.close()

    summary, msgs = _official(path)
    assert len(msgs) == len(sent)
    sent.sort(key=lambda s: s[2])  # the reader gives log-time order
    for (key, payload, log_time), (topic, _schema, channel, m) in zip(sent, msgs, strict=True):
        assert topic == key and m.data == payload
        assert channel.message_encoding == "msgpack"
        assert m.log_time == int(log_time * 1e9)
        stamp, seq = read_stamp_seq(payload)
        assert m.publish_time == (int(stamp * 1e9) if stamp else 0)
        assert m.sequence == max(seq, 0)
    schemas = {c.topic: summary.schemas.get(c.schema_id) for c in summary.channels.values()}
    assert schemas["terresoro/r1/pose"].name == "terresoro.Pose"
    assert schemas["terresoro/r1/pose"].encoding == "jsonschema"
    assert json.loads(schemas["terresoro/r1/plan"].data)["title"] == "Plan"
    assert schemas["elsewhere/raw"] is None  # raw keys: no schema
    assert summary.statistics.message_count == len(sent)
    assert summary.chunk_indexes and {c.compression for c in summary.chunk_indexes} == {"zstd"}


def test_split_by_size_and_duration(tmp_path):
    log = LogWriter(tmp_path / "big.mcap", split_size=20_000, chunk_size=4096)
    for i in range(2000):
        log.write("terresoro/r1/pose", Pose(x=i, y=0, theta=0, seq=i).encode(), 1e9 + i)
    files = log.close()
    assert len(files) > 2 and files[0].name == "big_000.mcap"
    total = [m for f in files for m in read_messages(f)]
    assert [msgpack.unpackb(m.payload)["seq"] for m in total] == list(range(2000))
    log = LogWriter(tmp_path / "long.mcap", split_duration=10.0)
    for i in range(35):
        log.write("terresoro/r1/pose", Pose(x=i, y=0, theta=0, seq=i).encode(), 1e9 + i)
    assert [sum(1 for _ in read_messages(f)) for f in log.close()] == [10, 10, 10, 5]


def test_seq_gaps_are_counted_not_hidden(tmp_path):
    log = LogWriter(tmp_path / "g.mcap")
    for seq in [0, 1, 2, 5, 6, 9, 0, 1]:  # 2 gaps (3 + 2 missing), then a publisher restart
        log.write("terresoro/r1/pose", Pose(x=0, y=0, theta=0, seq=seq).encode(), 1e9 + 1)
    assert log.seq.total == 4
    # Two publishers on one key (events from several agents) and a late arrival.
    for seq, source in [(0, "sim"), (0, "planner"), (2, "sim"), (1, "planner"), (1, "sim")]:
        ev = Event(kind="k", source=source, seq=seq)
        log.write("terresoro/r1/events", ev.encode(), 1e9 + 2)
    assert log.seq.gaps["terresoro/r1/events"] == 0
    log.write("terresoro/r1/events", Event(kind="k", source="sim", seq=4).encode(), 1e9 + 3)
    assert log.seq.gaps["terresoro/r1/events"] == 1 and log.seq.total == 5
    # Exactly which: per publisher, also what was missed before a restart.
    assert log.seq.missed() == {
        "terresoro/r1/pose": "3-4, 7-8 (before a restart)",
        "terresoro/r1/events (sim)": "3",
    }
    log.close()


@pytest.mark.system
def test_refuses_unwritable_output_with_the_reason(tmp_path):
    with pytest.raises(OSError, match="is a directory"):
        check_writable(tmp_path)
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(OSError, match="not a directory"):
        check_writable(blocker / "sub" / "run.mcap")
    if os.geteuid() != 0:  # root writes anywhere; the permission case needs a normal user
        ro = tmp_path / "ro"
        ro.mkdir()
        ro.chmod(0o500)
        with pytest.raises(OSError, match="permission denied"):
            check_writable(ro / "run.mcap")
    # The command says so before it subscribes (no router needed to fail).
    p = subprocess.run(
        terresoro_cmd("record", "-o", str(blocker / "run.mcap"), "--connect", "tcp/127.0.0.1:9"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 2
    assert "not a directory" in p.stderr and "router" not in p.stderr


def test_frames_only_when_asked_and_reencoded_at_a_reduced_rate(tmp_path):
    import numpy as np

    img = np.zeros((48, 64, 3), np.uint8)
    img[10:20, 10:30] = (0, 0, 255)
    frames = [
        Frame(width=64, height=48, encoding="bgr8", data=img.tobytes(), stamp=100 + i / 30, seq=i)
        for i in range(30)
    ]
    no = Recorder(RecorderSettings(output=str(tmp_path / "a.mcap")))
    no.start()
    for f in frames:
        no.handle("terresoro/r1/camera/frame", f.encode(), f.stamp)
    no.handle("terresoro/r1/pose", Pose(x=0, y=0, theta=0, seq=0).encode(), 101)
    (a,) = no.stop()
    assert [m.key for m in read_messages(a)] == ["terresoro/r1/pose"]

    yes = Recorder(
        RecorderSettings(output=str(tmp_path / "b.mcap"), frames=True, jpeg=True, frame_rate=5.0)
    )
    yes.start()
    for f in frames:
        yes.handle("terresoro/r1/camera/frame", f.encode(), f.stamp)
    (b,) = yes.stop()
    kept = [Frame.decode(m.payload) for m in read_messages(b)]
    assert 5 <= len(kept) <= 6 and yes.frames_skipped == 30 - len(kept)
    assert all(k.encoding == "jpeg" and k.data[:2] == b"\xff\xd8" for k in kept)
    import cv2

    back = cv2.imdecode(np.frombuffer(kept[0].data, np.uint8), cv2.IMREAD_COLOR)
    assert back.shape == img.shape and back[15, 20, 2] > 200


def _record_in_thread(bus_config, settings, **kw):
    """Run a RecorderAgent on its own bus; return (agent, bus)."""
    bus = Bus(bus_config, agent="recorder")
    agent = RecorderAgent(bus, settings, **kw)
    return agent, bus


@pytest.mark.system
def test_records_what_was_published_and_all_of_50k(bus_config, tmp_path):
    out = tmp_path / "bus.mcap"
    agent, rbus = _record_in_thread(bus_config, RecorderSettings(output=str(out)))
    pub_bus = Bus(bus_config)
    try:
        pose = pub_bus.publisher("pose")
        # Publishers find the recorder's subscription through the router: wait for it.
        wait_until(lambda: pose.matching, timeout=10, what="recorder subscription")
        sent = []
        sent.append(pub_bus.publish(Event(kind="test", message="hello", data={"a": [1, 2]})))
        raw = pub_bus.session.declare_publisher("terresoro/r1/custom/raw")
        raw.put(b"\x93\x01\x02\x03")  # a raw key: recorded as it is, without schema
        n = 50_000
        for i in range(n):
            sent.append(pose.put(Pose(x=i * 1e-3, y=0.5, theta=0.0)))
        wait_until(
            lambda: agent.recorder.status()["messages"] >= n + 2, timeout=60, what="50k recorded"
        )
        status = agent.close()
    finally:
        pub_bus.close()
        rbus.close()
    assert status["messages"] == n + 2 and status["seq_gaps"] == 0
    check_log(out)
    summary, msgs = _official(out)
    by_key = {}
    for topic, schema, _channel, m in msgs:
        by_key.setdefault(topic, []).append((schema, m))
    poses = by_key["terresoro/r1/pose"]
    assert len(poses) == n
    for msg, (_schema, m) in zip(sent[1:], poses, strict=True):
        assert m.data == msg.encode()  # byte-for-byte what was published
        assert Pose.decode(m.data) == msg
        assert m.sequence == msg.seq and m.publish_time == int(msg.stamp * 1e9)
        assert m.log_time >= m.publish_time - int(1e6)  # received after it was stamped
    assert poses[0][0].name == "terresoro.Pose"
    ((schema, ev),) = by_key["terresoro/r1/events"]
    assert Event.decode(ev.data) == sent[0]
    ((schema, rawm),) = by_key["terresoro/r1/custom/raw"]
    assert schema is None and rawm.data == b"\x93\x01\x02\x03"


@pytest.mark.system
def test_control_queryables_start_stop_status(bus_config, tmp_path):
    out = tmp_path / "ctl.mcap"
    agent, rbus = _record_in_thread(bus_config, RecorderSettings(output=str(out)), start=False)
    cli = Bus(bus_config)
    try:
        (st,) = wait_until(lambda: cli.query("terresoro/r1/recorder/status"), what="status")
        assert st["recording"] is False
        (bad,) = cli.query("terresoro/r1/recorder/start", {"output": "."})
        assert "is a directory" in bad["error"]
        # Names relative to the configured folder only (issue 23).
        (started,) = cli.query("terresoro/r1/recorder/start", {"output": out.name})
        assert started["ok"] and started["recording"] and started["file"] == str(out)
        pose = cli.publisher("pose")
        wait_until(lambda: pose.matching, what="recorder subscription")
        for i in range(20):
            pose.put(Pose(x=i, y=0, theta=0))
        wait_until(
            lambda: cli.query("terresoro/r1/recorder/status")[0]["messages"] == 20,
            what="20 recorded",
        )
        (stopped,) = cli.query("terresoro/r1/recorder/stop")
        assert stopped["closed"] == [str(out)] and not stopped["recording"]
        pose.put(Pose(x=99, y=0, theta=0))  # not recording: not written anywhere
        assert len(list(read_messages(out))) == 20
    finally:
        cli.close()
        agent.close()
        rbus.close()


def _publisher_process(endpoint: str, rate_hz: float):
    code = f"""
import sys, time
from common.bus import Bus, BusConfig
from common.messages import Pose
bus = Bus(BusConfig(connect=[{endpoint!r}]))
pub = bus.publisher("pose")
while not pub.matching:
    time.sleep(0.01)
t0 = time.monotonic(); i = 0
while True:
    m = pub.put(Pose(x=float(i), y=0.0, theta=0.0))
    print(m.seq, repr(m.stamp), flush=True)
    i += 1
    time.sleep(max(0.0, t0 + i / {rate_hz} - time.monotonic()))
"""
    import sys

    return subprocess.Popen(
        [sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE, text=True
    )


@pytest.mark.system
def test_kill_9_then_recover_keeps_everything_older_than_a_second(router, tmp_path):
    out = tmp_path / "killed.mcap"
    rec = subprocess.Popen(
        terresoro_cmd("record", "-o", str(out), "--connect", router.endpoint),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    pub = None
    try:
        assert "recording to" in rec.stdout.readline()
        pub = _publisher_process(router.endpoint, 500.0)
        lines = []
        first = pub.stdout.readline()
        lines.append(first)
        t_first = time.time()
        # ~2.5 s of publishing, read as we go so the pipe never blocks the publisher.
        while time.time() - t_first < 2.5:
            lines.append(pub.stdout.readline())
        t_kill = time.time()
        rec.send_signal(signal.SIGKILL)
        rec.wait(timeout=10)
    finally:
        if pub is not None:
            pub.kill()
            pub.wait(timeout=10)
        if rec.poll() is None:
            rec.kill()
    sent = [(int(s), float(t)) for s, t in (ln.split() for ln in lines if ln.strip())]
    with pytest.raises(ValueError, match="incomplete.*log recover"):
        check_log(out)
    p = subprocess.run(
        terresoro_cmd("log", "recover", str(out)),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert p.returncode == 0, p.stderr
    fixed = tmp_path / "killed.recovered.mcap"
    kept = {msgpack.unpackb(m.payload)["seq"] for m in read_messages(fixed)}
    assert f"recovered {len(kept)} messages" in p.stdout
    old = [s for s, stamp in sent if stamp < t_kill - 1.0]
    assert len(old) > 500
    assert set(old) <= kept, f"lost {len(set(old) - kept)} messages older than 1 s"


@pytest.mark.system
def test_sigterm_closes_the_log_with_index_and_counters(router, tmp_path):
    out = tmp_path / "term.mcap"
    rec = subprocess.Popen(
        terresoro_cmd("record", "-o", str(out), "--connect", router.endpoint),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        text=True,
    )
    bus = Bus(__import__("common.bus", fromlist=["BusConfig"]).BusConfig(connect=[router.endpoint]))
    try:
        assert "recording to" in rec.stdout.readline()
        pose = bus.publisher("pose")
        wait_until(lambda: pose.matching, what="recorder subscription")
        for i in range(100):
            pose.put(Pose(x=i, y=0, theta=0))
        wait_until(
            lambda: bus.query("terresoro/r1/recorder/status")[0]["messages"] == 100,
            what="100 recorded",
        )
        rec.send_signal(signal.SIGTERM)
        rest = rec.communicate(timeout=30)[0]
    finally:
        bus.close()
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0
    assert "100 messages" in rest and "0 seq gaps" in rest
    check_log(out)  # complete: footer and summary written
    with open(out, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["terresoro.recorder"]["seq_gaps"] == "0"
    assert len(list(read_messages(out))) == 100


def test_periodic_flush_makes_data_readable_while_recording(tmp_path):
    rec = Recorder(RecorderSettings(output=str(tmp_path / "f.mcap"), flush_interval=0.05))
    path = rec.start()
    rec.handle("terresoro/r1/pose", Pose(x=1, y=2, theta=0, seq=0).encode(), time.time())
    size0 = path.stat().st_size

    def flushed():
        rec.tick()
        return path.stat().st_size > size0

    wait_until(flushed, timeout=5, what="a flush with no further traffic")
    from agents.recorder.recover import recover

    report = recover(path, tmp_path / "copy.mcap")  # the open file, as a kill would leave it
    assert report.messages == 1
    rec.stop()


def test_fast_chunk_builder_writes_the_same_bytes_as_mcaps_own():
    import io

    from mcap.writer import CompressionType, Writer

    from agents.recorder.log_writer import _speed_up

    def make(fast: bool) -> bytes:
        buf = io.BytesIO()
        w = Writer(buf, chunk_size=4096, compression=CompressionType.ZSTD)
        if fast:
            assert _speed_up(w)
        w.start()
        sid = w.register_schema("terresoro.Pose", "jsonschema", b"{}")
        a = w.register_channel("terresoro/r1/pose", "msgpack", sid)
        b = w.register_channel("other/raw", "msgpack", 0)
        for i in range(3000):
            data = Pose(x=i, y=0, theta=0, seq=i).encode()
            # Log times out of order inside chunks, two channels, a flush mid-way.
            w.add_message(a if i % 3 else b, 1000 + (i * 7919) % 5000, data, i, i)
            if i == 1500:
                w.flush()
        w.add_metadata("m", {"k": "v"})
        w.finish()
        return buf.getvalue()

    assert make(True) == make(False)


def test_frames_skipped_on_purpose_are_not_lost(tmp_path):
    """``record --frame-rate`` skips frames by design: they are no sequence gaps; a frame
    the camera numbered and the recorder never got still is one."""
    frames = [
        Frame(width=2, height=2, encoding="bgr8", data=bytes(12), stamp=100 + i / 30, seq=i)
        for i in range(30)
        if i != 17  # lost on the way
    ]
    rec = Recorder(RecorderSettings(output=str(tmp_path / "c.mcap"), frames=True, frame_rate=3.0))
    rec.start()
    for f in frames:
        rec.handle("terresoro/r1/camera/frame", f.encode(), f.stamp)
    rec.stop()
    st = rec.status()
    assert st["frames_skipped"] > 20
    assert st["seq_gaps"] == 1 and st["seq_gaps_by_key"] == {"terresoro/r1/camera/frame": 1}


def test_log_info_calls_a_foxglove_export_what_it_is(tmp_path):
    from support import ROOT

    from agents.recorder.export import export_foxglove
    from agents.recorder.inspect_log import format_info, log_info

    out = tmp_path / "run.foxglove.mcap"
    export_foxglove(ROOT / "tests" / "data" / "supervisor_run.mcap", out)
    text = format_info(log_info(out))
    assert "cleanly stopped" not in text
    assert "Foxglove export" in text and "log export --foxglove" in text
    assert "foxglove-sdk" in text  # the writer named
