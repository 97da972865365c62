"""Recorder figures: the sustained zero-loss recording rate found by bisection, beside the
bare MCAP writer's floor measured alternately in the same run, and where the time goes.

Prints, for 100-byte messages (msgpack maps with stamp and seq), with ``/proc/loadavg``:
- floor: the bare ``mcap`` Writer (zstd chunks) writing the same payloads in this process,
  measured before every probe of the bisection (alternating), its median used;
- record core: the recorder's core fed in-process, no bus: ``Recorder.handle`` one by one
  and ``Recorder.handle_batch`` (the bus path's batches);
- record: the highest publish rate that the recorder, subscribed through a real router,
  records with zero loss (every seq present) and keeps up with (done within ``--slack``, 0.2 s,
  of the publisher), found by bisection between a rate that passed and one that failed until they
  are within ``--resolution`` (5 %), with its ratio to the floor (targets >= 0.8 of the floor
  and >= 50k msg/s). The publisher and the router share the machine's 2 cores with the
  recorder, while the floor has a core to itself;
- where the time goes at the sustained rate: the recorder's own timers (taking samples off
  Zenoh's ring, reading headers, framing into the chunk, zstd + file write of chunks,
  flushes), per message, and the CPU each thread of the recording process used (Zenoh's
  receive threads push each sample into the ring in Rust: the "Zenoh callback"), beside the
  router's and the publisher's CPU;
- replay: ``Replayer`` at rate 0 publishing a 200k-message log on the bus, in msg/s
  (target >= 100k), beside reading the same log without publishing.
Replay timing at rate 1 has its own benchmark, ``benchmarks/replay_timing.py``.
About a minute and a half.

    .venv/bin/python benchmarks/record.py [--seconds 2] [--slack 0.2] [--resolution 0.05]
                                          [--old] [--no-replay]

``--old`` bisects the recorder's path before issue 25 too (per-sample subscription and
``Recorder.handle``), each probe again after a floor, for a before/after in one run.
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


def core_rate(msgs: list[bytes], path: Path, batched: bool = False) -> float:
    """The recorder's core fed in-process (what it costs beyond the writer, without Zenoh):
    ``handle`` per message, or ``handle_batch`` in the bus path's batches."""
    from agents.recorder.agent import BATCH
    from agents.recorder.recorder import Recorder

    rec = Recorder(RecorderSettings(output=str(path), topics=[KEY]))
    rec.start()
    now = time.time()
    t0 = time.perf_counter()
    if batched:
        items = [(KEY, p, now) for p in msgs]
        for j in range(0, len(items), BATCH):
            rec.handle_batch(items[j : j + BATCH])
    else:
        handle = rec.handle
        for p in msgs:
            handle(KEY, p, now)
    rec.stop()
    return len(msgs) / (time.perf_counter() - t0)


def loadavg() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def _ticks(path: str) -> tuple[str, float]:
    """(name, CPU seconds) of a /proc stat file (a process or a thread)."""
    with open(path) as f:
        text = f.read()
    name = text[text.index("(") + 1 : text.rindex(")")]
    rest = text[text.rindex(")") + 2 :].split()
    return name, (int(rest[11]) + int(rest[12])) / os.sysconf("SC_CLK_TCK")


def thread_cpu() -> dict[str, float]:
    """CPU seconds of this process's threads, summed by thread name (tid-less)."""
    out: dict[str, float] = {}
    for tid in os.listdir("/proc/self/task"):
        try:
            name, cpu = _ticks(f"/proc/self/task/{tid}/stat")
        except (OSError, ValueError):
            continue
        name = name.rstrip("0123456789-") or name  # rx-0, rx-1 -> rx
        out[name] = out.get(name, 0.0) + cpu
    return out


def process_cpu(pid: int) -> float:
    try:
        return _ticks(f"/proc/{pid}/stat")[1]
    except OSError:
        return 0.0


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


class OldPath:
    """The recorder's bus path before issue 25, for comparison: ``common.bus``'s raw
    subscription (one sample at a time off the ring, a ``Received`` record each) feeding
    ``Recorder.handle`` one message at a time."""

    def __init__(self, bus: Bus, settings: RecorderSettings):
        from agents.recorder.recorder import Recorder

        self.recorder = Recorder(settings)
        self.recorder.start()
        handle = self.recorder.handle
        self.sub = bus.subscribe_raw(
            KEY, lambda it: handle(it.key, it.payload, it.received), queue=200_000
        )

    def close(self) -> dict:
        self.sub.close()
        self.recorder.stop()
        return self.recorder.status()


def record_at(
    endpoint: str,
    rate: float,
    seconds: float,
    tmp: Path,
    router_pid: int,
    slack: float,
    old: bool = False,
) -> tuple[bool, dict]:
    """Publish ``rate`` msg/s for ``seconds`` to a recorder in this process; (ok, figures).

    Ok: every message recorded, no seq gap, and the last one written within ``slack`` s of
    the publisher's end (a recorder that falls behind only catches up in a short probe)."""
    n = int(rate * seconds)
    out = tmp / f"rec_{int(rate)}.mcap"
    bus = Bus(BusConfig(connect=[endpoint]), agent="recorder")
    settings = RecorderSettings(output=str(out), topics=[KEY])
    agent = OldPath(bus, settings) if old else RecorderAgent(bus, settings)
    code = PUBLISHER.format(root=str(ROOT), endpoint=endpoint, key=KEY)
    pub = subprocess.Popen(
        [sys.executable, "-c", code, str(rate), str(n)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert pub.stdout.readline().strip() == "ready"
        agent.recorder.timings.reset()
        cpu0, router0, pub0 = thread_cpu(), process_cpu(router_pid), process_cpu(pub.pid)
        pub.stdin.write("go\n")
        pub.stdin.flush()
        t0 = time.perf_counter()
        line = pub.stdout.readline().split()
        achieved = float(line[1]) if len(line) == 2 else 0.0
        t_pub = time.perf_counter() - t0
        pub_cpu = process_cpu(pub.pid) - pub0
        t_end = time.perf_counter()
        log = agent.recorder._log  # its message count, read without building a status
        while log.messages < n and time.perf_counter() < t_end + slack + 10:
            time.sleep(0.005)
        behind = time.perf_counter() - t_end
        kept_up = log.messages >= n and behind <= slack
        t_all = time.perf_counter() - t0
        cpu1, router1 = thread_cpu(), process_cpu(router_pid)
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
        "t_all": t_all,
        "behind": behind,
        "timing": status["timing"],
        "threads": {k: cpu1.get(k, 0.0) - cpu0.get(k, 0.0) for k in cpu1},
        "router_cpu": router1 - router0,
        "publisher_cpu": pub_cpu,
    }
    os.remove(out)
    return ok, info


def where_time_goes(info: dict) -> None:
    """Print the recorder's stage timers and the CPU of each thread for one probe."""
    t, n = info["timing"], max(1, info["recorded"])
    print(
        f"  where the time goes at {info['rate']:.0f} msg/s ({n} messages, "
        f"{t['batches']} batches, mean {t['mean_batch']:.0f}, deepest ring {t['max_batch']}):"
    )
    for stage, what in (
        ("drain", "taking samples off Zenoh's ring (key, bytes, time)"),
        ("header", "reading stamp/seq/source (msgspec)"),
        ("write", "seq bookkeeping + framing into the chunk"),
        ("chunk", f"zstd + file write of {t['chunks']} chunks"),
        ("flush", f"{t['flushes']} periodic flushes"),
    ):
        print(f"    {stage:<7} {t[f'{stage}_us_per_msg']:6.3f} us/msg  {what}")
    busy = sum(t[f"{s}_ns"] for s in ("drain", "header", "write", "chunk", "flush")) / 1e9
    print(
        f"    recorder's Python work {busy:.2f} s of {info['t_all']:.2f} s wall "
        f"({busy / info['t_all']:.0%} of one core)"
    )
    threads = sorted(info["threads"].items(), key=lambda kv: -kv[1])
    cpu = ", ".join(f"{name} {sec:.2f}" for name, sec in threads if sec >= 0.01)
    print(f"    CPU s by thread of the recording process: {cpu}")
    print(
        f"    CPU s of the router process {info['router_cpu']:.2f}, of the publisher "
        f"{info['publisher_cpu']:.2f} (2 cores: {2 * info['t_all']:.2f} CPU s in the window)"
    )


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

    finally:
        bus.close()
        sub_bus.close()


def bisect(endpoint, router_pid, msgs, tmp, args, old=False):
    """Find the highest zero-loss rate; floor measured before every probe (alternating)."""
    floors, probes = [], []
    good, bad, rate = None, None, 100_000.0
    while True:
        floors.append(floor(msgs, tmp / "floor.mcap"))
        ok, info = record_at(endpoint, rate, args.seconds, tmp, router_pid, args.slack, old)
        ok = ok and info["published_rate"] >= 0.97 * rate
        probes.append((ok, info))
        print(
            f"  probe {rate:>9.0f} msg/s (publisher achieved {info['published_rate']:.0f}; "
            f"floor just before {floors[-1]:.0f}): recorded {info['recorded']}/{info['n']}, "
            f"seq gaps {info['gaps']}, done {info['behind']:.2f} s after the publisher: "
            f"{'zero loss' if ok else 'LOSS or lag'}  "
            f"[load {loadavg()}]",
            flush=True,
        )
        if ok:
            good = info
        else:
            bad = rate
        if bad is None:
            rate *= 1.5
        elif good is None:
            rate /= 2
            if rate < 5_000:
                break
        else:
            if bad / good["rate"] <= 1 + args.resolution:
                break
            rate = (good["rate"] + bad) / 2
    return good, floors


def main() -> int:
    import argparse
    import statistics

    from support import RouterProcess

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="length of each probe")
    ap.add_argument("--resolution", type=float, default=0.05, help="bisection stops here")
    ap.add_argument("--slack", type=float, default=0.2, help="s after the publisher to be done in")
    ap.add_argument(
        "--old", action="store_true", help="also bisect the recorder's path before issue 25"
    )
    ap.add_argument("--no-replay", action="store_true", help="skip the replay figures")
    args = ap.parse_args()
    print(f"load at start: {loadavg()}")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        msgs = payloads(200_000)
        f0 = floor(msgs, tmp / "floor.mcap")
        core = core_rate(msgs, tmp / "core.mcap")
        core_b = core_rate(msgs, tmp / "core.mcap", batched=True)
        f1 = floor(msgs, tmp / "floor.mcap")
        print(
            f"floor: bare mcap Writer, 100-byte msgs:  {f0:10.0f} / {f1:.0f} msg/s (before/after)"
        )
        for name, r in (("Recorder.handle", core), ("Recorder.handle_batch", core_b)):
            print(
                f"record core without the bus ({name}): {r:10.0f} msg/s, ratio to floor "
                f"{r / ((f0 + f1) / 2):.2f}"
            )
        router = RouterProcess()
        router.start()
        try:
            paths = [("recorder's bus path", False)] + (
                [("old path (before issue 25)", True)] if args.old else []
            )
            for name, old in paths:
                print(f"{name}:")
                good, floors = bisect(router.endpoint, router.proc.pid, msgs, tmp, args, old)
                f = statistics.median(floors)
                sustained = good["published_rate"] if good else 0.0
                ratio = sustained / f
                print(
                    f"floor over the bisection (bare mcap Writer, before each probe): median "
                    f"{f:.0f} msg/s, range {min(floors):.0f}-{max(floors):.0f}"
                )
                print(
                    f"record ({name}): sustained zero-loss rate {sustained:10.0f} msg/s  "
                    f"ratio to floor {ratio:.2f} (targets >= 0.8 and >= 50000: "
                    f"{'ok' if ratio >= 0.8 and sustained >= 50_000 else 'MISSED'})  "
                    f"[load {loadavg()}]"
                )
                if good and not old:
                    where_time_goes(good)
            if not args.no_replay:
                replay_figures(router.endpoint, tmp)
        finally:
            router.stop()
    print(f"load at end: {loadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
