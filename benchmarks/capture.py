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

Three cameras, alternating, ``--repeat`` times: the baseline (``--baseline REF``, default
``main``, exported with ``git archive``), this tree with ``--no-priority``, and this tree as
it comes (the thread that localizes and publishes under a real-time policy where the OS
allows it, ``common/realtime.py``, and Zenoh's ``tx`` threads that send its puts).
``--rest-realtime`` adds two diagnosis runs, with the router's threads real time, then the
router's and the receiver's (what the parts of the path outside the camera add). This tree's camera writes
``--timing-file``, which splits each pose's latency into: capture -> step start (waiting
for the thread), the pose step, the put, and put -> arrival (Zenoh's threads in both
processes, the router and this process's subscriber). Target: p99 < 5 ms at load 4.

    .venv/bin/python benchmarks/capture.py [--load 4 | --burn N] [--frames 600] [--repeat 2]
                                           [--rest-realtime]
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
from common.realtime import prefer_this_thread, prefer_threads  # noqa: E402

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
    """One camera run; returns ({stamp: latency s}, camera timing or None). ``rt_rx``: this
    process's receiving threads (Zenoh's rx, the subscription's worker) real time too."""
    bus = Bus(BusConfig(connect=[endpoint]))
    arrivals: dict[float, float] = {}
    preferred = []

    def on_pose(p):
        if rt_rx and not preferred:
            preferred.append(prefer_this_thread(True))
            prefer_threads(("rx-",))
        arrivals.setdefault(p.stamp, time.time())

    bus.subscribe("pose", on_pose, queue=1000)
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
        if rt_rx:
            process_policy(os.getpid(), False)
    detail = json.loads(timing.read_text()) if timing is not None and timing.exists() else None
    return arrivals, detail


def figures(arrivals: dict[float, float]) -> np.ndarray:
    stamps = sorted(arrivals)[WARM_UP:]
    return np.array([arrivals[s] - s for s in stamps]) * 1e3


def show(name: str, lat: np.ndarray, arrivals, detail, steal: float) -> None:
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
    for j, what in enumerate(parts):
        col = a[:, j]
        print(
            f"    {what:<20} p50 {np.percentile(col, 50):6.2f}  p99 {np.percentile(col, 99):6.2f}"
            f"  max {col.max():6.2f} ms; in the 1 % tail: mean {tail[:, j].mean():6.2f} ms"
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
        "--rest-realtime",
        action="store_true",
        help="two more runs: this tree with the router's threads real time, then the router's "
        "and this process's receiving threads (a diagnosis of the rest of the path; root)",
    )
    args = ap.parse_args()
    print(f"load at start: {loadavg()}")
    if args.burn is None:  # the machine is shared: top its load up to --load
        args.burn = burners_for(args.load)
        print(f"--load {args.load:g}: {args.burn} burners on top of the load above")
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        folder = make_folder(tmp, args.frames)
        base = export(args.baseline, tmp)
        endpoint, router = start_router()
        run_s = (args.frames + 2 * WARM_UP) / RATE_HZ + 10
        print(
            f"capture to pose: {args.frames} frames at {RATE_HZ:.0f} Hz a run, camera process "
            f"-> router -> this process, {args.burn} burners"
        )
        try:
            with Burner(args.burn, seconds=args.repeat * 3 * run_s + 60):
                if args.burn:
                    time.sleep(2.0)  # let the burners take the cores before measuring
                for k in range(args.repeat):
                    # (name, tree, flags, timing file, router real time, receiver real time)
                    runs = [
                        ("this tree --no-priority", ROOT, ["--no-priority"], tmp / f"n{k}.json"),
                        ("this tree", ROOT, [], tmp / f"t{k}.json"),
                    ]
                    runs = [(*r, False, False) for r in runs]
                    if base is not None:
                        runs.insert(0, (f"baseline {args.baseline}", base, [], None, False, False))
                    if args.rest_realtime:
                        runs.append(
                            ("this tree + router RT", ROOT, [], tmp / f"r{k}.json", True, False)
                        )
                        runs.append(("  + receiver RT", ROOT, [], tmp / f"a{k}.json", True, True))
                    for name, tree, flags, timing, rt_router, rt_rx in runs:
                        if rt_router and not process_policy(router.pid, True):
                            print(f"  {name}: real time not permitted here (needs root)")
                            continue
                        steal0 = steal_ms()
                        try:
                            arrivals, detail = run_camera(
                                tree, folder, endpoint, flags, timing, rt_rx=rt_rx
                            )
                        finally:
                            if rt_router:
                                process_policy(router.pid, False)
                        lat = figures(arrivals)
                        if len(lat) == 0:
                            print(f"  {name}: no poses received")
                            continue
                        show(name, lat, arrivals, detail, steal_ms() - steal0)
        finally:
            stop(router)
    print(f"load at end: {loadavg()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
