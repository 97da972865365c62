"""Capture to pose under load: p50/p99/max for frames the camera captures itself, what the
tail is made of, beside a baseline camera run alternately in the same run.

A ``terresoro camera`` process reads a folder of raw 640x480 BMP frames at 30 Hz
(``--realtime``: each stamped when it is due, as a device's read returns), localizes each
and publishes ``pose`` through a real router to this process; latency = arrival here -
the frame's capture stamp (same clock). ``--burn N`` adds N CPU-bound processes for the
whole run (``benchmarks/burner.py``); without it, ``--load L`` (default 4: the issue's
"load 4") starts as many as bring the 1-minute load to about L (the machine is shared).
``/proc/loadavg``, the run queue and the hypervisor's ``steal`` time over the run are
printed beside each figure.

Three paths, alternating, ``--repeat`` times, each camera -> router -> receiver made of one
tree's parts: the baseline (``--baseline REF``, default ``main``, exported with ``git
archive``: its router, its camera, a plain subscriber), this tree with priorities off
(``terresoro router --no-priority``, ``camera --no-priority``, a plain subscriber), and this
tree as it comes: the camera's pose thread and Zenoh's tx threads, the router's rx/tx
threads and the receiver's subscription (``Bus.subscribe(..., realtime=True)``, what
``AgentShell.realtime_topics`` gives the planner's pose subscription) under a real-time
policy where the OS allows it (``common/realtime.py``). The receiver's threads go back to
the plain scheduler after each run (Zenoh's rx threads are the process's, shared by the
runs). This tree's camera writes
``--timing-file``, which splits each pose's latency into: capture -> step start (waiting
for the thread), the pose step, the put, and put -> arrival (Zenoh's threads in both
processes, the router and this process's subscriber). Target: p99 < 5 ms at load 4.

    .venv/bin/python benchmarks/capture.py [--load 4 | --burn N] [--frames 600] [--repeat 2]
    .venv/bin/python benchmarks/capture.py --flood
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from burner import Burner, burners_for, loadavg, runnable, steal_ms  # noqa: E402
from localize import bounce, frames_for, stop  # noqa: E402
from replay_timing import export, start_router  # noqa: E402

from agents.sim.render import CameraModel  # noqa: E402
from common.bus import Bus, BusConfig  # noqa: E402

RATE_HZ = 30.0
WARM_UP = 30  # poses left out at the start (the subscriber and the caches settle)


def make_folder(tmp: Path, n: int) -> Path:
    unique, folder = tmp / "unique", tmp / "frames"
    unique.mkdir()
    folder.mkdir()
    for k, f in enumerate(frames_for(CameraModel.default(), 60, seed=1)):
        cv2.imwrite(str(unique / f"{k:02d}.bmp"), f)
    for k in range(n + 2 * WARM_UP):  # forth and back: the robot never jumps
        (folder / f"{k:05d}.bmp").symlink_to(unique / f"{bounce(k, 60):02d}.bmp")
    return folder


def process_policy(pid: int, realtime: bool) -> int:
    """Give every thread of process ``pid`` SCHED_FIFO 10 (or SCHED_OTHER back); how many."""
    n = 0
    policy = os.SCHED_FIFO if realtime else os.SCHED_OTHER
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            os.sched_setscheduler(int(tid), policy, os.sched_param(10 if realtime else 0))
            n += 1
        except OSError:
            pass
    return n


def run_camera(
    tree: Path, folder: Path, endpoint: str, flags: list[str], timing: Path | None, rt_rx=False
):
    """One camera run; returns ({stamp: latency s}, camera timing or None, what the
    receiver's thread got). ``rt_rx``: the receiving subscription real time (its worker and
    Zenoh's rx threads), as the planner's pose subscription is."""
    bus = Bus(BusConfig(connect=[endpoint]))
    arrivals: dict[float, float] = {}

    def on_pose(p):
        arrivals.setdefault(p.stamp, time.time())

    sub = bus.subscribe("pose", on_pose, queue=1000, realtime=rt_rx)
    cmd = [sys.executable, "-m", "agents.cli", "camera", "--connect", endpoint]
    cmd += ["--source", str(folder), "--realtime", "--set", f"camera.fps={RATE_HZ}", *flags]
    if timing is not None:
        cmd += ["--timing-file", str(timing)]
    env = {"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"}
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    agent = subprocess.Popen(cmd, cwd=tree, env=env, **quiet)
    try:
        n_files = len(list(folder.iterdir()))
        agent.wait(timeout=n_files / RATE_HZ + 60)
        time.sleep(0.3)  # the last poses in flight (a benchmark, not a test)
    finally:
        bus.close()
        stop(agent)
        process_policy(os.getpid(), False)  # the next run's receiver starts plain
    detail = json.loads(timing.read_text()) if timing is not None and timing.exists() else None
    return arrivals, detail, sub.thread_policy


def figures(arrivals: dict[float, float]) -> np.ndarray:
    stamps = sorted(arrivals)[WARM_UP:]
    return np.array([arrivals[s] - s for s in stamps]) * 1e3


def show(name: str, lat: np.ndarray, arrivals, detail, steal: float, rx: str = "") -> None:
    p50, p99 = np.percentile(lat, [50, 99])
    print(
        f"  {name:<26} {len(lat)} poses  p50 {p50:.2f} ms  p99 {p99:.2f} ms  max "
        f"{lat.max():.2f} ms (target p99 < 5 ms: {'met' if p99 < 5 else 'NOT met'})  "
        f"[load {loadavg()}, runnable {runnable()}, steal {steal:.0f} ms]"
    )
    if not detail:
        return
    rows = [r for r in detail["poses"] if r[0] in arrivals]
    a = np.array([(t0 - s, t1 - t0, t2 - t1, arrivals[s] - t2) for s, t0, t1, t2 in rows])
    a = a[WARM_UP:] * 1e3
    total = a.sum(axis=1)
    tail = a[total >= np.percentile(total, 99)]
    parts = ("wait for the thread", "pose step", "put", "put -> arrival")
    print(f"    pose thread: {detail['pose_thread'] or 'not asked'}")
    print(f"    receiver: {rx or 'plain subscription'}")
    for j, what in enumerate(parts):
        col = a[:, j]
        print(
            f"    {what:<20} p50 {np.percentile(col, 50):6.2f}  p99 {np.percentile(col, 99):6.2f}"
            f"  max {col.max():6.2f} ms; in the 1 % tail: mean {tail[:, j].mean():6.2f} ms"
        )
    if "blocks" in detail:
        print(f"    {gil_line(detail, rows, a)}")


def gil_line(detail: dict, rows: list, a: np.ndarray) -> str:
    """The GIL test on the capture path: poses whose pose thread blocked during its step
    and put (it drops the GIL in OpenCV and Zenoh and takes it back: a block is another
    thread holding it, or a lock), and the camera process's threads that ran (CPU ms)."""
    by_stamp = dict(zip((r[0] for r in detail["poses"]), detail["blocks"], strict=False))
    blocks = np.array([by_stamp.get(r[0], 0) for r in rows][WARM_UP:])
    step_put = a[:, 1] + a[:, 2]
    slow = step_put >= np.percentile(step_put, 99)
    ran = ", ".join(
        f"{n}{'*' if t['python'] else ''} {t['cpu_ms']:.1f}"
        for n, t in sorted(detail.get("threads", {}).items(), key=lambda kv: -kv[1]["cpu_ms"])
        if t["cpu_ms"] >= 0.5
    )
    return (
        f"GIL: pose thread blocked in step + put in {int((blocks > 0).sum())} of {len(blocks)} "
        f"poses ({int((blocks[slow] > 0).sum())} of the {int(slow.sum())} slowest 1 %)\n"
        f"    camera threads that ran (CPU ms, * Python's): {ran or '?'}"
    )


_FLOOD_PUBLISHER = """
import time
from common.bus import Bus, BusConfig
from common.messages import Pose
bus = Bus(BusConfig(connect=[{ep!r}]))
pub, end = bus.publisher("pose"), time.monotonic() + {seconds}
while time.monotonic() < end:
    pub.put(Pose(x=1.0, y=0.0, theta=0.0))
bus.close()
"""
_SPINNER = (
    "import time\nend = time.monotonic() + {seconds}\nwhile time.monotonic() < end:\n    pass\n"
)


def _cpu_ticks(path: str) -> int:
    """utime + stime of a ``/proc/.../stat`` file (clock ticks)."""
    with open(path) as f:
        stat = f.read()
    fields = stat[stat.index(")") + 2 :].split()
    return int(fields[11]) + int(fields[12])


def flood(seconds: float = 4.0) -> None:
    """A flood of poses (as fast as a publisher puts) into a real-time subscription whose
    handler is busy 1 ms a pose, with a normal CPU-bound process pinned to the same CPU:
    how much of that CPU each gets (the kernel's rt throttle and fair server at work)."""
    endpoint, router = start_router()
    bus = Bus(BusConfig(connect=[endpoint]))
    handled = [0]

    def busy(_pose) -> None:  # a supervisor that takes 1 ms a pose
        end = time.perf_counter() + 1e-3
        while time.perf_counter() < end:
            pass
        handled[0] += 1

    sub = bus.subscribe("pose", busy, realtime=True)
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    spin = subprocess.Popen([sys.executable, "-c", _SPINNER.format(seconds=seconds + 3)])
    code = _FLOOD_PUBLISHER.format(ep=endpoint, seconds=seconds + 2)
    pub = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env)
    try:
        deadline = time.monotonic() + 10
        while not sub.thread_policy and time.monotonic() < deadline:
            time.sleep(0.05)  # the first poses: the worker has taken its policy
        cpu = sorted(os.sched_getaffinity(0))[0]
        os.sched_setaffinity(spin.pid, {cpu})
        os.sched_setaffinity(sub._worker.native_id, {cpu})
        worker = f"/proc/self/task/{sub._worker.native_id}/stat"
        w0, s0, t0 = _cpu_ticks(worker), _cpu_ticks(f"/proc/{spin.pid}/stat"), time.monotonic()
        time.sleep(seconds)
        w1, s1, t1 = _cpu_ticks(worker), _cpu_ticks(f"/proc/{spin.pid}/stat"), time.monotonic()
    finally:
        stop(pub, spin)
        bus.close()
        stop(router)
        process_policy(os.getpid(), False)
    share = 100 / os.sysconf("SC_CLK_TCK") / (t1 - t0)
    print(
        f"flood: over {t1 - t0:.1f} s on CPU {cpu}, the real-time subscription "
        f"({sub.thread_policy or 'no policy'}) took {(w1 - w0) * share:.0f} % of it, a normal "
        f"CPU-bound process pinned there {(s1 - s0) * share:.0f} %; {handled[0]} poses handled "
        f"of {sub.received} received (the ring keeps the newest) [load {loadavg()}]"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--burn", type=int, default=None, help="CPU-bound background processes")
    ap.add_argument(
        "--load",
        type=float,
        default=4.0,
        help="without --burn: burners to bring the 1-minute load to about this (4)",
    )
    ap.add_argument("--frames", type=int, default=600, help="frames a run (at 30 Hz)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each camera, alternating")
    ap.add_argument("--baseline", default="main", help="git ref of the baseline camera")
    ap.add_argument(
        "--flood",
        action="store_true",
        help="instead: a flood of poses into a real-time subscription beside a normal process "
        "pinned to its CPU (what the real-time threads leave the machine)",
    )
    args = ap.parse_args()
    if args.flood:
        flood()
        return 0
    print(f"load at start: {loadavg()}")
    if args.burn is None:  # the machine is shared: top its load up to --load
        args.burn = burners_for(args.load)
        print(f"--load {args.load:g}: {args.burn} burners on top of the load above")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        folder = make_folder(tmp, args.frames)
        base = export(args.baseline, tmp)
        # (name, tree, router flags, camera flags, timing file, receiver real time)
        paths = [
            ("this tree, priorities off", ROOT, ["--no-priority"], ["--no-priority"], "n", False),
            ("this tree", ROOT, [], [], "t", True),
        ]
        if base is not None:
            paths.insert(0, (f"baseline {args.baseline}", base, [], [], None, False))
        routers = {p[0]: start_router(p[1], p[2]) for p in paths}
        run_s = (args.frames + 2 * WARM_UP) / RATE_HZ + 10
        print(
            f"capture to pose: {args.frames} frames at {RATE_HZ:.0f} Hz a run, camera process "
            f"-> router process -> this process, {args.burn} burners"
        )
        try:
            with Burner(args.burn, seconds=args.repeat * len(paths) * run_s + 60):
                if args.burn:
                    time.sleep(2.0)  # let the burners take the cores before measuring
                for k in range(args.repeat):
                    for name, tree, _, flags, tag, rt_rx in paths:
                        timing = tmp / f"{tag}{k}.json" if tag else None
                        steal0 = steal_ms()
                        arrivals, detail, rx = run_camera(
                            tree, folder, routers[name][0], flags, timing, rt_rx=rt_rx
                        )
                        lat = figures(arrivals)
                        if len(lat) == 0:
                            print(f"  {name}: no poses received")
                            continue
                        show(name, lat, arrivals, detail, steal_ms() - steal0, rx)
        finally:
            stop(*(proc for _, proc in routers.values()))
    print(f"load at end: {loadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
