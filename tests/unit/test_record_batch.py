"""The recorder's batch path (issue 25): the same file as one message at a time, header
reads that agree with :func:`read_header`, stage timers, and a stop that writes what the
subscription's ring still holds."""

from __future__ import annotations

import threading

import msgpack
import pytest
from mcap.reader import make_reader
from support import wait_until

from agents.recorder.agent import RawIntake
from agents.recorder.log_writer import LogWriter, read_header, read_headers
from agents.recorder.recorder import Recorder, RecorderSettings
from agents.recorder.timings import PathTimings
from common.bus import Bus
from common.messages import Pose


def _samples(n: int) -> list[tuple[str, bytes, float]]:
    """Several keys (a raw one too), a seq gap, a restart, a malformed payload."""
    out = []
    t = 1_700_000_000.0
    for i in range(n):
        key = ("terresoro/r1/pose", "terresoro/r1/events", "terresoro/r1/custom/raw")[i % 3]
        seq = i if i != 50 else 60  # a gap on the pose key's numbering
        if i == 90:
            seq = 0  # a publisher restart
        payload = msgpack.packb({"stamp": t + i * 1e-3, "seq": seq, "data": b"y" * (i % 40)})
        if i == 70:
            payload = b"\xc1not msgpack"
        out.append((key, payload, t + i * 1e-3 + 1e-4))
    return out


def _read(path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        msgs = [
            (c.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for _s, c, m in reader.iter_messages(log_time_order=False)
        ]
    stats = summary.statistics
    counts = {summary.channels[c].topic: k for c, k in stats.channel_message_counts.items()}
    return msgs, (stats.message_count, stats.message_start_time, stats.message_end_time), counts


def test_read_headers_agrees_with_read_header_on_good_and_bad_payloads():
    good = [
        msgpack.packb(m)
        for m in (
            {"stamp": 1.5, "seq": 3, "source": "cam"},
            {"stamp": 2, "seq": True},  # an int stamp is a stamp; a bool seq is none
            {"stamp": True, "seq": 2.0, "source": 5},
            {"stamp": float("nan")},
            {"stamp": float("-inf"), "seq": -4},
            {},
        )
    ]
    assert read_headers(good) == [read_header(p) for p in good]
    bad = [*good, b"", b"\x05", b"\x81\xa1a"]  # empty, not a map, cut short
    assert read_headers(bad) == [read_header(p) for p in bad]


@pytest.mark.parametrize("chunk_size", [1024 * 1024, 700])  # one chunk; many chunks
def test_write_many_makes_the_file_of_write(tmp_path, chunk_size):
    samples = _samples(300)
    one = LogWriter(tmp_path / "one.mcap", chunk_size=chunk_size)
    for key, payload, t in samples:
        one.write(key, payload, t)
    many = LogWriter(tmp_path / "many.mcap", chunk_size=chunk_size)
    for j in range(0, len(samples), 64):
        run = samples[j : j + 64]
        many.write_many(run, read_headers([p for _k, p, _t in run]))
    assert (many.messages, many.bytes_in) == (one.messages, one.bytes_in)
    assert many.seq.gaps == one.seq.gaps and many.seq.gaps  # the gap is seen by both
    one.close()
    many.close()
    assert _read(tmp_path / "many.mcap") == _read(tmp_path / "one.mcap")
    if chunk_size < 1000:
        assert many.timings.chunks > 10


def test_handle_batch_keeps_order_around_frames_and_times_its_stages(tmp_path):
    settings = RecorderSettings(output=str(tmp_path / "b.mcap"), frames=True, frame_rate=1.0)
    rec = Recorder(settings)
    rec.start()
    t = 1_700_000_000.0
    frame = "terresoro/r1/camera/frame"
    batch = [
        ("terresoro/r1/pose", msgpack.packb({"stamp": t, "seq": 0}), t),
        (frame, msgpack.packb({"stamp": t, "seq": 0, "data": b"px"}), t + 0.01),
        ("terresoro/r1/pose", msgpack.packb({"stamp": t, "seq": 1}), t + 0.02),
        (frame, msgpack.packb({"stamp": t + 0.1, "seq": 1, "data": b"px"}), t + 0.03),  # skipped
        ("terresoro/r1/pose", msgpack.packb({"stamp": t, "seq": 2}), t + 0.04),
    ]
    assert rec.handle_batch(batch) == 4
    status = rec.status()
    assert status["frames_skipped"] == 1 and status["seq_gaps"] == 0
    assert status["timing"]["header_ns"] > 0 and status["timing"]["write_ns"] > 0
    rec.stop()
    msgs, (count, _t0, _t1), _ = _read(tmp_path / "b.mcap")
    assert count == 4
    assert [m[0].rsplit("/", 1)[-1] for m in msgs] == ["pose", "frame", "pose", "pose"]


@pytest.mark.system
def test_stop_writes_what_the_ring_still_holds(bus_config):
    """Zenoh deletes a ring's samples when its subscriber is undeclared: a stop must write
    them first. The sink is held while the publisher sends; a second subscriber of the same
    session tells when every sample has reached the ring."""
    rbus, pbus = Bus(bus_config), Bus(bus_config)
    release = threading.Event()
    got: list[bytes] = []

    def sink(batch):
        release.wait(10)
        got.extend(p for _k, p, _t in batch)

    intake = RawIntake(rbus.session, "terresoro/r1/pose", sink, queue=10_000, timings=PathTimings())
    witness = rbus.subscribe_raw("terresoro/r1/pose", queue=10_000)
    try:
        pub = pbus.publisher("pose")
        wait_until(lambda: pub.matching, what="the recorder's subscription")
        n = 3000
        for i in range(n):
            pub.put(Pose(x=i, y=0, theta=0))
        wait_until(lambda: witness.received >= n, what="every pose at the subscriber")
        release.set()
        intake.close()  # at once: most poses are still in the ring
    finally:
        pbus.close()
        rbus.close()
    assert len(got) == n
    assert [Pose.decode(p).seq for p in got] == list(range(n))
