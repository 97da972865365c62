"""Replay timing at rate 1: lateness p50/p99/max of ``terresoro replay`` at 200 Hz, what
the late messages were made of, beside a baseline replayer run alternately in the same run.

A log of 200 Hz messages (100-byte msgpack maps) is played by ``terresoro replay`` in its
own process (as used) through a real router to a subscriber in this process. This tree
writes ``--timing-file``: each late message (> 0.5 ms) is put in one class, a garbage
collection (``gc.callbacks``), a blocking put (the publish call's own duration), a late
wake-up from the sleep (the scheduler), or a preempted spin, and the worst one is split
into its parts; this tree runs as it comes (a real-time policy for the schedule's thread
where the OS allows it, ``common/realtime.py``, and Zenoh's tx threads that send its puts)
and with ``--no-realtime``, and once more without a timing file, as the baseline runs. Each miss (> 2 ms) is set beside the hypervisor's steal of each
CPU around it (``/proc/stat`` sampled every 5 ms: ``burner.StealSampler``). The baseline is the replayer of ``--baseline REF`` (default ``main``),
exported with ``git archive`` and run the same way; runs alternate baseline / this tree.

``--burn N`` adds N CPU-bound processes (``benchmarks/burner.py``) for the whole run;
without it, ``--load L`` (default 4, the issue's "load 4") starts as many as bring the
1-minute load to about L (the machine is shared). ``/proc/loadavg`` and the run queue are
printed beside each figure, and the time the hypervisor took from the machine during the
run (``steal``: no priority helps while a core is not running at all). Target: max <= 2 ms at the load of the test.

    .venv/bin/python benchmarks/replay_timing.py [--seconds 10] [--repeat 2] [--load 4 | --burn N]
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

import msgpack  # noqa: E402
from burner import Burner, StealSampler, burners_for, loadavg, runnable, steal_ms  # noqa: E402

from agents.recorder.log_writer import LogWriter  # noqa: E402
from common.bus import Bus, BusConfig  # noqa: E402

KEY = "terresoro/r1/bench"
HZ = 200.0


def make_log(path: Path, seconds: float) -> int:
    n = int(seconds * HZ)
    log = LogWriter(path)
    t = time.time()
    for i in range(n):
        log.write(
            KEY, msgpack.packb({"stamp": t + i / HZ, "seq": i, "data": b"x" * 60}), t + i / HZ
        )
    log.close()
    return n


def export(ref: str, dest: Path) -> Path | None:
    """The tree of ``ref`` in ``dest`` (git archive), or None when git cannot give it."""
    p = subprocess.run(
        ["git", "-C", str(ROOT), "archive", "--format=tar", ref],
        capture_output=True,
    )
    if p.returncode != 0:
        print(f"baseline {ref!r}: git archive failed: {p.stderr.decode().strip()}")
        return None
    tar = dest / "base.tar"
    tar.write_bytes(p.stdout)
    with tarfile.open(tar) as t:
        t.extractall(dest / "tree", filter="data")
    return dest / "tree"


def start_router(tree: Path = ROOT, flags=()) -> tuple[str, subprocess.Popen]:
    """``tree``'s ``terresoro router`` on a free loopback port: (endpoint, process)."""
    from localize import wait_port

    from common.processes import free_port

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    env = {"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"}
    quiet = {"cwd": tree, "env": env, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    cmd = [sys.executable, "-m", "agents.cli", "router", "--listen", ep, *flags]
    proc = subprocess.Popen(cmd, **quiet)
    wait_port(port)
    return ep, proc


def replay(tree: Path, log: Path, endpoint: str, timing: Path | None, flags=()) -> dict:
    cmd = [sys.executable, "-m", "agents.cli", "replay", str(log), "--connect", endpoint]
    if timing is not None:
        cmd += ["--timing-file", str(timing), *flags]
    env = {"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"}
    p = subprocess.run(cmd, cwd=tree, capture_output=True, text=True, timeout=120, env=env)
    line = p.stdout.strip().splitlines()[-1] if p.stdout.strip() else p.stderr.strip()
    m = re.search(r"p50 ([0-9.]+) ms, p99 ([0-9.]+) ms, max ([0-9.]+) ms", line)
    if not m:
        raise SystemExit(f"replay in {tree} printed no lateness: {line}")
    out = {"p50": float(m[1]), "p99": float(m[2]), "max": float(m[3])}
    if timing is not None:
        out["detail"] = json.loads(timing.read_text())
    return out


def _where(late: float, sched: list[float]) -> str:
    """Where a miss's time went, from the thread's schedstat since the put before it."""
    if len(sched) < 2:
        return "?"
    on_cpu, waited = sched
    if waited >= 0.5 * late:
        return "waited for a CPU"
    if on_cpu >= 0.5 * late:
        return "lost while on a CPU"
    # The task clocks leave stolen time out (paravirt steal accounting): a thread the
    # hypervisor stopped looks the same as one asleep past its due time.
    return "asleep or stolen"


def steal_beside(d: dict, sampler: StealSampler | None) -> str:
    """The misses (> 2 ms): where the thread's time went (its schedstat), and the
    hypervisor's steal of each CPU around them."""
    misses = [m for m in d.get("late_ones", []) if m[1] > 2e-3]
    if not misses:
        return "misses > 2 ms: 0"
    where: dict[str, int] = {}
    for m in misses:
        w = _where(m[1], m[3:])
        where[w] = where.get(w, 0) + 1
    worst = max(misses, key=lambda m: m[1])
    out = f"misses > 2 ms: {len(misses)} ({', '.join(f'{k} {v}' for k, v in where.items())})"
    if len(worst) >= 5:
        out += (
            f"; the worst's thread since the put before: on a CPU {worst[3] * 1e3:.2f} ms, "
            f"waiting for one {worst[4] * 1e3:.2f} ms"
        )
    if sampler is not None:
        near = [sampler.around(m[0], 0.02, m[1] + 0.02) for m in misses]
        stolen = sum(1 for n in near if n and max(n) > 0)
        w = sampler.around(worst[0], 0.02, worst[1] + 0.02)
        out += (
            f"; {stolen} within 20 ms of steal, around the worst steal per CPU "
            f"{'/'.join(f'{x:.0f}' for x in w)} ms"
        )
    return out


def show(
    name: str, r: dict, load: str, run_q: int, steal: float, sampler: StealSampler | None = None
) -> None:
    verdict = "ok" if r["max"] <= 2.0 else "MISSED"
    print(
        f"  {name:<26} p50 {r['p50']:.3f} ms  p99 {r['p99']:.3f} ms  max {r['max']:.3f} ms "
        f"(target max <= 2 ms: {verdict})  [load {load}, runnable {run_q}, "
        f"steal {steal:.0f} ms]"
    )
    d = r.get("detail")
    if d:
        w = d["worst"]
        causes = ", ".join(f"{k} {v}" for k, v in d["causes"].items())
        print(
            f"    late > {d['threshold'] * 1e3:.1f} ms: {d['late']} of {d['count']} ({causes}); "
            f"worst {w['late'] * 1e3:.3f} ms = wake {w['wake'] * 1e3:.3f} + spin "
            f"{w['spin'] * 1e3:.3f} + put {w['put'] * 1e3:.3f} ms ({w['cause']})"
        )
        print(
            f"    put p99 {d['put_p99'] * 1e3:.3f} / max {d['put_max'] * 1e3:.3f} ms; sleep "
            f"returned at most {d['wake_overshoot_max'] * 1e3:.3f} ms past due; "
            f"{d['gc_count']} GC pauses, longest {d['gc_max'] * 1e3:.3f} ms; "
            f"setup: {_setup_shown(d)}"
        )
        print(f"    {steal_beside(d, sampler)}")
        if "blocked" in d:
            print(f"    {gil_line(d)}")


def _setup_shown(d: dict) -> dict:
    """The run's setup without its thread census (printed on its own line)."""
    return {k: v for k, v in d.get("setup", {}).items() if k != "threads"}


def gil_line(d: dict) -> str:
    """The GIL test: messages whose thread blocked besides its sleep (a futex: the GIL, the
    only other lock before the put), the late ones among them, and which threads of the
    replay process ran at all while it replayed (CPU ms; Python's own marked)."""
    misses = [
        b
        for m, b in zip(d.get("late_ones", []), d.get("late_blocks", []), strict=False)
        if m[1] > 2e-3
    ]
    setup = d.get("setup", {})
    threads = setup.get("threads", {})
    busy = sorted(threads.items(), key=lambda kv: -kv[1]["cpu_ms"])
    ran = ", ".join(
        f"{name}{'*' if t['python'] else ''}{'' if t['threads'] == 1 else ' x' + str(t['threads'])} "
        f"{t['cpu_ms']:.1f}"
        for name, t in busy
        if t["cpu_ms"] >= 0.05
    )
    return (
        f"GIL (switch interval {setup.get('switch_interval_ms', float('nan')):g} ms): "
        f"blocked besides the sleep before the put {d['blocked']} of {d['count']} "
        f"({d['blocked_late']} of them late > 0.5 ms, the latest {d['blocked_max_late'] * 1e3:.2f} "
        f"ms); misses > 2 ms that had blocked: {sum(1 for b in misses if b and b[0] > 0)} of "
        f"{len(misses)}; blocked inside the put {d['put_blocked']} ({d['put_blocked_late']} "
        f"late)\n    threads that ran (CPU ms, * Python's): {ran or '?'}"
    )


def cyclictest(seconds: float, hist: Path) -> str:
    """rt-tests' ``cyclictest`` (C, no Python, no GIL, memory locked) for ``seconds``: one
    SCHED_FIFO 10 thread per CPU, pinned, waking every 5 ms (the replay's 200 Hz), the idle
    states left as they are (``--laptop``, as for the replay). Returns its max wake-up
    latency and the wake-ups later than 2 ms, per CPU; the same kind of late wake-up as the
    replay's says the machine (the hypervisor) makes it, not Python."""
    import shutil

    if shutil.which("cyclictest") is None:
        return "cyclictest: not installed (apt-get install rt-tests)"
    cmd = ["cyclictest", "-t", "-a", "-p10", "-i5000", f"-D{int(seconds)}", "-q", "-m"]
    cmd += ["--laptop", "-h", "20000", f"--histfile={hist}"]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=seconds + 30)
    if p.returncode != 0 or not hist.exists():
        return f"cyclictest failed: {p.stderr.strip()[:200]}"
    total, maxes, over2 = [], [], None
    for line in hist.read_text().splitlines():
        if line.startswith("# Total:"):
            total = [int(x) for x in line.split(":")[1].split()]
        elif line.startswith("# Max Latencies:"):
            maxes = [int(x) / 1e3 for x in line.split(":")[1].split()]
        elif line and not line.startswith("#"):
            bucket, *counts = (int(x) for x in line.split())
            if bucket > 2000:
                over2 = [a + b for a, b in zip(over2 or [0] * len(counts), counts, strict=True)]
        elif line.startswith("# Histogram Overflows:"):
            flows = [int(x) for x in line.split(":")[1].split()]
            over2 = [a + b for a, b in zip(over2 or [0] * len(flows), flows, strict=True)]
    over2 = over2 or [0] * len(maxes)
    return (
        f"max {' / '.join(f'{m:.3f}' for m in maxes)} ms (CPU 0 / 1); wake-ups > 2 ms "
        f"{' / '.join(str(o) for o in over2)} of {' / '.join(str(t) for t in total)}"
    )


def gil_runs(tmp: Path, k: int) -> list:
    """The GIL A/B/C: the switch interval as shipped, CPython's default, and shorter."""
    return [
        ("this tree (0.5 ms)", ROOT, tmp / f"g{k}.json", []),
        ("switch interval 5 ms", ROOT, tmp / f"f{k}.json", ["--switch-interval", "5"]),
        ("switch interval 0.1 ms", ROOT, tmp / f"s{k}.json", ["--switch-interval", "0.1"]),
    ]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=10.0, help="length of the log (s)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each, alternating")
    ap.add_argument("--burn", type=int, default=None, help="CPU-bound background processes")
    ap.add_argument(
        "--load",
        type=float,
        default=4.0,
        help="without --burn: burners to bring the 1-minute load to about this (4)",
    )
    ap.add_argument("--baseline", default="main", help="git ref of the baseline replayer")
    ap.add_argument(
        "--platform",
        action="store_true",
        help="this tree's replay alternately with cyclictest (rt-tests: the same 200 Hz "
        "SCHED_FIFO wake-ups in C, no Python), under the same load",
    )
    ap.add_argument(
        "--gil",
        action="store_true",
        help="the GIL test instead: this tree at its switch interval (0.5 ms) against "
        "CPython's default 5 ms and 0.1 ms, alternating, each with a timing file",
    )
    args = ap.parse_args()
    print(f"load at start: {loadavg()}")
    if args.burn is None:  # the machine is shared: top its load up to --load
        args.burn = burners_for(args.load)
        print(f"--load {args.load:g}: {args.burn} burners on top of the load above")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        log = tmp / "timing.mcap"
        n = make_log(log, args.seconds)
        base = export(args.baseline, tmp)
        endpoint, router = start_router()
        sub_bus = Bus(BusConfig(connect=[endpoint]))
        sub = sub_bus.subscribe_raw(KEY, queue=100_000)
        print(
            f"replay at rate 1: {n} messages at {HZ:.0f} Hz ({args.seconds:g} s), "
            f"`terresoro replay` to a subscriber through a router, {args.burn} burners"
        )
        try:
            with (
                Burner(args.burn, seconds=args.repeat * 4 * (args.seconds + 10) + 30),
                StealSampler() as sampler,
            ):
                if args.burn:
                    time.sleep(2.0)  # let the burners take the cores before measuring
                for k in range(args.repeat):
                    runs = (
                        gil_runs(tmp, k)
                        if args.gil
                        else [
                            (
                                "this tree --no-realtime",
                                ROOT,
                                tmp / f"n{k}.json",
                                ["--no-realtime"],
                            ),
                            ("this tree", ROOT, tmp / f"t{k}.json", []),
                            # as the baseline runs: no timing file (its records cost each message)
                            ("this tree, no timing file", ROOT, None, []),
                        ]
                    )
                    if base is not None and not args.gil:
                        runs.insert(0, (f"baseline {args.baseline}", base, None, []))
                    if args.platform:
                        runs = [r for r in runs if r[0] == "this tree"]
                        steal0 = steal_ms()
                        ct = cyclictest(args.seconds, tmp / f"ct{k}.txt")
                        print(
                            f"  {'cyclictest (C)':<26} {ct}  [load {loadavg()}, runnable "
                            f"{runnable()}, steal {steal_ms() - steal0:.0f} ms]"
                        )
                    for name, tree, timing, flags in runs:
                        steal0 = steal_ms()
                        r = replay(tree, log, endpoint, timing, flags)
                        show(name, r, loadavg(), runnable(), steal_ms() - steal0, sampler)
        finally:
            sub_bus.close()
            router.terminate()
            router.wait(timeout=10)
        runs_each = 3 if args.gil else 1 if args.platform else (4 if base else 3)
        print(f"subscriber got {sub.received} of {n * args.repeat * runs_each}")
    print(f"load at end: {loadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
