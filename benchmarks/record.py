"""Recorder figures: sustained zero-loss recording rate, and replay at --rate 0.

Prints, for 100-byte messages (msgpack maps with stamp and seq):
- floor: the bare ``mcap`` Writer (zstd chunks) writing the same payloads in this process;
- record core: the recorder's core (``Recorder.handle``) fed in-process, no bus;
- record: the highest publish rate (from a ladder) that the recorder agent, subscribed
  through a real router, records with zero loss (every seq present, none dropped) and
  keeps up with (done within 1 s of the publisher), with its ratio to the floor
  (targets >= 0.8 of the floor and >= 50k msg/s). The publisher and the router share the
  machine's 2 cores with the recorder here, while the floor has a core to itself;
- replay: ``Replayer`` at rate 0 publishing a 200k-message log on the bus, in msg/s
  (target >= 100k), beside reading the same log without publishing;
- replay timing at rate 1: lateness p50/p99/max of a 30 s-like log (200 Hz, 3 s) played
  on the bus (target: every message within 2 ms of its schedule).
About a minute.

    .venv/bin/python benchmarks/record.py
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

import msgpack  # noqa: E402
from mcap.writer import CompressionType, Writer  # noqa: E402

from agents.recorder.agent import BusRecorder as RecorderAgent  # noqa: E402
from agents.recorder.agent import BusReplayer as ReplayAgent  # noqa: E402
from agents.recorder.log_writer import LogWriter  # noqa: E402
from agents.recorder.recorder import RecorderSettings  # noqa: E402
from agents.recorder.replay import Replayer, ReplaySettings  # noqa: E402
from common.bus import Bus, BusConfig  # noqa: E402

KEY = "terresoro/r1/bench"


def payloads(n: int) -> list[bytes]:
    """n distinct 100-byte msgpack maps (stamp, seq, filler)."""
    t = time.time()
    out = []
    for i in range(n):
        base = msgpack.packb({"stamp": t, "seq": i, "data": b""})
        out.append(msgpack.packb({"stamp": t, "seq": i, "data": b"x" * (100 - len(base))}))
    assert all(len(p) == 100 for p in out[:10]), len(out[0])
    return out


def floor(msgs: list[bytes], path: Path) -> float:
    """Bare mcap Writer: msg/s writing ``msgs`` with the recorder's chunk settings."""
    t0 = time.perf_counter()
    with open(path, "wb") as f:
        w = Writer(f, compression=CompressionType.ZSTD)
        w.start()
        cid = w.register_channel(KEY, "msgpack", 0)
        now = time.time_ns()
        for i, p in enumerate(msgs):
            w.add_message(cid, log_time=now + i, data=p, publish_time=now, sequence=i)
        w.finish()
    return len(msgs) / (time.perf_counter() - t0)


def core_rate(msgs: list[bytes], path: Path) -> float:
    """The recorder's core fed in-process (what it costs beyond the writer, without Zenoh)."""
    from agents.recorder.recorder import Recorder

    rec = Recorder(RecorderSettings(output=str(path), topics=[KEY]))
    rec.start()
    now = time.time()
    t0 = time.perf_counter()
    handle = rec.handle
    for p in msgs:
        handle(KEY, p, now)
    rec.stop()
    return len(msgs) / (time.perf_counter() - t0)


PUBLISHER = r"""
import sys, time, msgpack, zenoh
sys.path.insert(0, {root!r})
from common.zenoh_session import BusConfig, open_session
rate, n = float(sys.argv[1]), int(sys.argv[2])
s = open_session(BusConfig(connect=[{endpoint!r}]))
pub = s.declare_publisher({key!r}, congestion_control=zenoh.CongestionControl.BLOCK,
                          reliability=zenoh.Reliability.RELIABLE)
t = time.time()
msgs = []
for i in range(n):
    base = msgpack.packb({{"stamp": t, "seq": i, "data": b""}})
    msgs.append(msgpack.packb({{"stamp": t, "seq": i, "data": b"x" * (100 - len(base))}}))
while not pub.matching_status.matching:
    time.sleep(0.01)
print("ready", flush=True)
sys.stdin.readline()
t0 = time.perf_counter()
put = pub.put
batch = 100
for j in range(0, n, batch):
    for p in msgs[j:j + batch]:
        put(p)
    ahead = t0 + (j + batch) / rate - time.perf_counter()
    if ahead > 0:
        time.sleep(ahead)
el = time.perf_counter() - t0
print(f"done {{n / el:.0f}}", flush=True)
time.sleep(0.5)
s.close()
"""


def record_at(endpoint: str, rate: float, seconds: float, tmp: Path) -> tuple[bool, dict]:
    n = int(rate * seconds)
    out = tmp / f"rec_{int(rate)}.mcap"
    bus = Bus(BusConfig(connect=[endpoint]), agent="recorder")
    agent = RecorderAgent(bus, RecorderSettings(output=str(out), topics=[KEY]))
    code = PUBLISHER.format(root=str(ROOT), endpoint=endpoint, key=KEY)
    pub = subprocess.Popen(
        [sys.executable, "-c", code, str(rate), str(n)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert pub.stdout.readline().strip() == "ready"
        pub.stdin.write("go\n")
        pub.stdin.flush()
        t0 = time.perf_counter()
        line = pub.stdout.readline().split()
        achieved = float(line[1]) if len(line) == 2 else 0.0
        t_pub = time.perf_counter() - t0
        deadline = time.perf_counter() + 1.0
        while agent.recorder.status()["messages"] < n and time.perf_counter() < deadline:
            time.sleep(0.01)
        kept_up = agent.recorder.status()["messages"] >= n
        while agent.recorder.status()["messages"] < n and time.perf_counter() < deadline + 10:
            time.sleep(0.05)
        t_all = time.perf_counter() - t0
        status = agent.close()
    finally:
        pub.wait(timeout=30)
        bus.close()
    ok = kept_up and status["messages"] == n and status["seq_gaps"] == 0
    info = {
        "rate": rate,
        "published_rate": achieved,
        "recorded": status["messages"],
        "n": n,
        "gaps": status["seq_gaps"],
        "rate_recorded": status["messages"] / t_all if t_all else 0.0,
        "t_pub": t_pub,
    }
    os.remove(out)
    return ok, info


def replay_figures(endpoint: str, tmp: Path) -> None:
    path = tmp / "replay.mcap"
    msgs = payloads(200_000)
    log = LogWriter(path)
    t = time.time()
    for i, p in enumerate(msgs):
        log.write(KEY, p, t + i * 1e-5)
    log.close()
    r = Replayer(path, lambda k, p: None, ReplaySettings(rate=0))
    rep = r.run()
    print(f"replay read only (rate 0, no publish): {rep.published / rep.elapsed:10.0f} msg/s")
    bus = Bus(BusConfig(connect=[endpoint]))
    sub_bus = Bus(BusConfig(connect=[endpoint]))
    sub = sub_bus.subscribe_raw(KEY, queue=300_000)
    try:
        agent = ReplayAgent(bus, str(path), ReplaySettings(rate=0))
        pub = sub_bus.session.declare_publisher(KEY)
        pub.undeclare()
        time.sleep(0.3)  # let the subscription reach the router (benchmark, not a test)
        rep = agent.replayer.run()
        rate = rep.published / rep.elapsed
        deadline = time.time() + 10
        while sub.received < rep.published and time.time() < deadline:
            time.sleep(0.05)
        print(
            f"replay on the bus (rate 0):            {rate:10.0f} msg/s  "
            f"(target >= 100000: {'ok' if rate >= 100_000 else 'MISSED'}; "
            f"subscriber got {sub.received}/{rep.published})"
        )
        agent.close()

        # Timing at rate 1: 200 Hz for 3 s, played by the command in its own process (as
        # used; in this process the subscriber's worker would compete for the GIL).
        path1 = tmp / "timing.mcap"
        log = LogWriter(path1)
        for i in range(600):
            log.write(KEY, msgs[i], t + i * 0.005)
        log.close()
        p = subprocess.run(
            [sys.executable, "-m", "agents.cli", "replay", str(path1), "--connect", endpoint],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        line = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else p.stderr
        import re

        m = re.search(r"max ([0-9.]+) ms", line)
        verdict = "ok" if m and float(m.group(1)) <= 2.0 else "MISSED"
        print(
            f"replay timing at rate 1 (200 Hz, 3 s, `terresoro replay`): {line.split('; ')[-1]}"
            f" (target max <= 2 ms: {verdict})"
        )
    finally:
        bus.close()
        sub_bus.close()


def main() -> int:
    from support import RouterProcess

    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        msgs = payloads(200_000)
        floors = [floor(msgs, tmp / "floor.mcap") for _ in range(2)]
        f = max(floors)
        print(f"floor: bare mcap Writer, 100-byte msgs:  {f:10.0f} msg/s")
        core = core_rate(msgs, tmp / "core.mcap")
        print(
            f"record core without the bus (Recorder.handle): {core:10.0f} msg/s, "
            f"ratio to floor {core / f:.2f}"
        )
        router = RouterProcess()
        router.start()
        try:
            best = None
            for rate in (50_000, 100_000, 140_000, 170_000, 200_000, 230_000, 260_000, 290_000):
                ok, info = record_at(router.endpoint, rate, 2.0, tmp)
                print(
                    f"  record at {rate:>7} msg/s offered (publisher achieved "
                    f"{info['published_rate']:.0f}): recorded {info['recorded']}/{info['n']}, "
                    f"seq gaps {info['gaps']}: {'zero loss' if ok else 'LOSS or lag'}"
                )
                if ok:
                    best = info
                if not ok or info["published_rate"] < 0.95 * rate:
                    break
            # The machine is shared: measure the floor again after the ladder and use both.
            f_after = max(floor(msgs, tmp / "floor.mcap") for _ in range(2))
            f = (f + f_after) / 2
            print(f"floor again after the ladder:            {f_after:10.0f} msg/s (mean {f:.0f})")
            sustained = best["published_rate"] if best else 0.0
            ratio = sustained / f
            print(
                f"record: sustained zero-loss rate       {sustained:10.0f} msg/s  "
                f"ratio to floor {ratio:.2f} (targets >= 0.8 and >= 50000: "
                f"{'ok' if ratio >= 0.8 and sustained >= 50_000 else 'MISSED'})"
            )
            replay_figures(router.endpoint, tmp)
        finally:
            router.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
