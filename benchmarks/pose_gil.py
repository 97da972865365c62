"""The GIL on a receiver's pose subscription (issue 25): poses at 30 Hz into a real-time
subscription (``Bus.subscribe(..., realtime=True)``, what the planner's ``pose`` gets)
while another subscription of the same process, a normal thread, runs Python for 2 ms
per message at 100 Hz (a handler outside any lock: the worst a planner's other handlers
could do). Python's switch interval is what the pose thread may wait for that thread to
hand the GIL over; the runs alternate CPython's 5 ms (what an agent runs with today) and
0.5 ms (what ``terresoro replay`` sets), the same handler on a real-time thread (then the
GIL's holder is not preempted by the load while the pose thread waits for it), and no
busy handler. The publisher puts each pose right after a goal: the worst case.

Per pose: latency (arrival - the publisher's stamp, same clock) and the pose thread's
blocks besides its wait for the sample (voluntary switches: a wake-up that finds the GIL
held blocks once more). ``--burn N`` as in the other benchmarks.

    .venv/bin/python benchmarks/pose_gil.py [--seconds 8] [--repeat 2] [--burn 4]
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from burner import Burner, loadavg, runnable, steal_ms  # noqa: E402
from replay_timing import start_router  # noqa: E402

from common.bus import Bus, BusConfig  # noqa: E402
from common.realtime import voluntary_switches  # noqa: E402

_PUBLISHER = """
import time
from common.bus import Bus, BusConfig
from common.messages import Goal, Pose
bus = Bus(BusConfig(connect=[{ep!r}]))
poses, goals = bus.publisher("pose"), bus.publisher("goal")
t0 = time.monotonic(); end = t0 + {seconds}; k = 0
while time.monotonic() < end:
    k += 1
    goals.put(Goal(x=1.0, y=1.0))
    if k % 3 == 0:  # 100 Hz goals, 33 Hz poses
        poses.put(Pose(x=1.0, y=0.0, theta=0.0, stamp=time.time()))
    time.sleep(max(0.0, t0 + k * 0.01 - time.monotonic()))
bus.close()
"""


class PoseProbe:
    """The pose callback: latency and the thread's blocks besides its wait per pose."""

    def __init__(self):
        self.rows: list[tuple[float, int]] = []
        self._after = -1

    def __call__(self, pose) -> None:
        now, sw = time.time(), voluntary_switches()
        blocks = max(0, sw - self._after - 1) if self._after >= 0 else 0
        self.rows.append((now - pose.stamp, blocks))
        self._after = voluntary_switches()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=8.0, help="length of each run (s)")
    ap.add_argument("--repeat", type=int, default=2, help="runs of each, alternating")
    ap.add_argument("--burn", type=int, default=4, help="CPU-bound background processes")
    args = ap.parse_args()
    print(f"load at start: {loadavg()}")
    busy_on = [""]  # which goal subscription burns: "normal", "realtime" or none

    def busy(which: str):
        def handler(_goal) -> None:  # 2 ms of Python a message, no lock
            if busy_on[0] == which:
                end = time.perf_counter() + 2e-3
                while time.perf_counter() < end:
                    pass

        return handler

    endpoint, router = start_router()
    bus = Bus(BusConfig(connect=[endpoint]))
    probe = PoseProbe()
    bus.subscribe("pose", probe, realtime=True)
    bus.subscribe("goal", busy("normal"))
    # the same handler on a real-time thread: the GIL's holder is then never preempted by
    # the load while the pose thread waits for it (the priority inversion, tested)
    bus.subscribe("goal", busy("realtime"), realtime=True)
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    total = args.repeat * 5 * (args.seconds + 1) + 5
    code = _PUBLISHER.format(ep=endpoint, seconds=total)
    pub = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, env=env)
    old = sys.getswitchinterval()
    runs = [("busy handler, 5 ms", "normal", 0.005), ("busy handler, 0.5 ms", "normal", 0.0005)]
    runs += [
        ("busy handler rt, 0.5 ms", "realtime", 0.0005),
        ("busy handler rt, 5 ms", "realtime", 0.005),
    ]
    runs.append(("no busy handler, 5 ms", "", 0.005))
    try:
        with Burner(args.burn, seconds=total + 10):
            time.sleep(3.0)  # the burners take the cores; the subscriptions settle
            for _k in range(args.repeat):
                for name, on, interval in runs:
                    busy_on[0] = on
                    sys.setswitchinterval(interval)
                    probe.rows.clear()
                    steal0 = steal_ms()
                    time.sleep(args.seconds)
                    rows = np.array(probe.rows[3:]) if len(probe.rows) > 3 else np.zeros((0, 2))
                    show(name, rows, steal_ms() - steal0)
    finally:
        sys.setswitchinterval(old)
        pub.terminate()
        pub.wait(timeout=10)
        bus.close()
        router.terminate()
        router.wait(timeout=10)
    print(f"load at end: {loadavg()}")
    return 0


def show(name: str, rows: np.ndarray, steal: float) -> None:
    if len(rows) == 0:
        print(f"  {name}: no poses received")
        return
    lat, blocks = rows[:, 0] * 1e3, rows[:, 1]
    p50, p99 = np.percentile(lat, [50, 99])
    tail = lat >= p99
    print(
        f"  {name:<24} {len(lat)} poses  p50 {p50:.2f} ms  p99 {p99:.2f} ms  max "
        f"{lat.max():.2f} ms; pose thread blocked besides its wait in {int((blocks > 0).sum())} "
        f"({int((blocks[tail] > 0).sum())} of the {int(tail.sum())} in the 1 % tail)  "
        f"[load {loadavg()}, runnable {runnable()}, steal {steal:.0f} ms]"
    )


if __name__ == "__main__":
    sys.exit(main())
