"""Replay: recorded samples published on their keys with the recorded timing."""

from __future__ import annotations

import subprocess
import threading
import time

import msgpack
import pytest
from support import ROOT, terresoro_cmd, wait_until

from agents.recorder.log_reader import LogError
from agents.recorder.log_writer import LogWriter
from agents.recorder.replay import Replayer, ReplaySettings, parse_remap
from common.bus import Bus
from common.messages import Event, Pose

T0 = 1_760_000_000.0


def _make_log(path, n=100, period=0.01, keys=("terresoro/r1/pose",)):
    """``n`` messages per key, ``period`` s apart (log time), seq = index."""
    log = LogWriter(path)
    sent = []
    for i in range(n):
        for j, key in enumerate(keys):
            payload = Pose(x=i, y=j, theta=0, stamp=T0 + i * period, seq=i).encode()
            log.write(key, payload, T0 + i * period + j * 1e-4)
            sent.append((key, payload))
    log.close()
    return sent


class Sink:
    """Collects what the replayer publishes, with the wall time of each publish."""

    def __init__(self):
        self.items: list[tuple[str, bytes, float]] = []

    def __call__(self, key, payload):
        self.items.append((key, payload, time.monotonic()))

    def seqs(self):
        return [msgpack.unpackb(p)["seq"] for _, p, _ in self.items]


def test_rate_0_publishes_every_message_in_order(tmp_path):
    keys = ("terresoro/r1/pose", "terresoro/r1/sim/truth", "other/raw")
    sent = _make_log(tmp_path / "a.mcap", n=300, keys=keys)
    sink = Sink()
    report = Replayer(tmp_path / "a.mcap", sink, ReplaySettings(rate=0)).run()
    assert [(k, p) for k, p, _ in sink.items] == sent  # byte for byte, in log-time order
    assert report.published == 900 and report.loops == 1 and report.lateness.count == 0


def test_filters_offset_duration_remap_and_loop(tmp_path):
    keys = ("terresoro/r1/pose", "terresoro/r1/events", "terresoro/r9/pose")
    _make_log(tmp_path / "a.mcap", n=100, period=0.1, keys=keys)
    path = tmp_path / "a.mcap"

    sink = Sink()
    Replayer(
        path,
        sink,
        ReplaySettings(rate=0, include=["terresoro/*/pose"], exclude=["terresoro/r9/**"]),
    ).run()
    assert {k for k, _, _ in sink.items} == {"terresoro/r1/pose"} and len(sink.items) == 100

    sink = Sink()
    s = ReplaySettings(rate=0, start_offset=2.0, duration=3.0, include=["terresoro/r1/pose"])
    Replayer(path, sink, s).run()
    assert sink.seqs() == list(range(20, 51))  # log times 2.0 .. 5.0 s inclusive

    sink = Sink()
    Replayer(path, sink, ReplaySettings(rate=0, remap=parse_remap("r1=r2"))).run()
    assert {k for k, _, _ in sink.items} == {
        "terresoro/r2/pose",
        "terresoro/r2/events",
        "terresoro/r9/pose",
    }

    sink = Sink()
    holder = {}

    def stop_after_3_passes(key, payload):
        sink(key, payload)
        if len(sink.items) == 250:
            holder["r"].stop()

    holder["r"] = r = Replayer(
        path, stop_after_3_passes, ReplaySettings(rate=0, loop=True, include=["terresoro/r1/pose"])
    )
    report = r.run()
    assert report.loops == 2 and sink.seqs() == (list(range(100)) * 3)[:250]

    with pytest.raises(ValueError, match="past the end"):
        Replayer(path, sink, ReplaySettings(start_offset=60))
    with pytest.raises(ValueError, match="no recorded key passes"):
        Replayer(path, sink, ReplaySettings(include=["terresoro/r1/plan"]))
    with pytest.raises(ValueError, match="OLD=NEW"):
        parse_remap("r1")
    with pytest.raises(ValueError, match="not valid"):
        parse_remap("r1=a/b")
    empty = tmp_path / "empty.mcap"
    LogWriter(empty).close()
    with pytest.raises(LogError, match="no messages"):
        Replayer(empty, sink)


def test_rate_1_follows_the_recorded_schedule(tmp_path):
    _make_log(tmp_path / "a.mcap", n=40, period=0.01)
    sink = Sink()
    r = Replayer(tmp_path / "a.mcap", sink, ReplaySettings(rate=1.0))
    before = time.monotonic()
    report = r.run()
    assert sink.seqs() == list(range(40))
    t = [w for _, _, w in sink.items]
    # Never early: message i goes out at least i * 10 ms after the replay began.
    assert all(t[i] - before >= i * 0.01 for i in range(40))
    assert report.lateness.count == 40 and report.lateness.max >= report.lateness.p50 >= 0
    sink2 = Sink()
    r = Replayer(tmp_path / "a.mcap", sink2, ReplaySettings(rate=4.0))
    before = time.monotonic()
    r.run()
    t2 = [w for _, _, w in sink2.items]
    assert all(t2[i] - before >= i * 0.0025 for i in range(40))


def test_start_paused_seek_then_resume_and_pause_midway(tmp_path):
    _make_log(tmp_path / "a.mcap", n=100, period=0.01)
    sink = Sink()
    r = Replayer(tmp_path / "a.mcap", sink, ReplaySettings(rate=0, paused=True))
    th = threading.Thread(target=r.run)
    th.start()
    wait_until(lambda: r.status()["paused"], what="paused")
    r.seek(0.5)  # while paused: stays paused, continues from 0.5 s
    with pytest.raises(ValueError, match="outside the log"):
        r.seek(5.0)
    assert sink.items == []
    r.resume()
    th.join(timeout=10)
    assert sink.seqs() == list(range(50, 100))

    sink = Sink()
    holder = {}

    def pause_at_10(key, payload):
        sink(key, payload)
        if len(sink.items) == 10:
            holder["r"].pause()

    holder["r"] = r = Replayer(tmp_path / "a.mcap", pause_at_10, ReplaySettings(rate=1.0))
    th = threading.Thread(target=r.run)
    th.start()
    wait_until(lambda: r.paused and len(sink.items) == 10, what="paused at 10")
    assert r.status()["position"] == pytest.approx(0.09, abs=1e-6)
    r.resume()
    th.join(timeout=10)
    assert sink.seqs() == list(range(100))  # every message once, in order


@pytest.mark.system
def test_replay_command_on_the_bus_with_control(router, tmp_path):
    log = LogWriter(tmp_path / "run.mcap")
    for i in range(200):
        ev = Event(kind="tick", data={"i": i}, stamp=T0 + i * 0.005, seq=i)
        log.write("terresoro/r1/events", ev.encode(), T0 + i * 0.005)
    log.close()
    from common.bus import BusConfig

    bus = Bus(BusConfig(connect=[router.endpoint], robot="r2"))
    got = []
    bus.subscribe("events", lambda m: got.append(m.data["i"]))
    proc = subprocess.Popen(
        terresoro_cmd(
            "replay",
            str(tmp_path / "run.mcap"),
            "--paused",
            "--remap-robot",
            "r1=r2",
            "--robot",
            "r2",
            "--connect",
            router.endpoint,
        ),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        (st,) = wait_until(
            lambda: bus.query("terresoro/r2/replay/status"), timeout=20, what="replay status"
        )
        assert st["paused"] and st["published"] == 0 and st["length"] == pytest.approx(0.995)
        (bad,) = bus.query("terresoro/r2/replay/seek", {"offset": "soon"})
        assert not bad["ok"] and "offset" in bad["error"]
        (sk,) = bus.query("terresoro/r2/replay/seek", {"offset": 0.5})
        assert sk["ok"]
        (rs,) = bus.query("terresoro/r2/replay/resume")
        assert rs["ok"]
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, err
    assert "published 100 messages" in out and "lateness p50" in out
    wait_until(lambda: len(got) == 100, what="100 replayed events")
    assert got == list(range(100, 200))
    bus.close()
