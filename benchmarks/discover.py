"""``terresoro gaits discover --sim --speed 20``: wall time, stage by stage.

    .venv/bin/python benchmarks/discover.py [--speed 20] [--robot-model MODEL] [--cycles 120]

Runs the whole discovery (5 tours, learning, synthesis, 120 cycles of each of R, T1..T4,
the figure) on the simulated stack in a temporary folder, and prints each stage's wall time
beside its baseline measured in the same run: the time the robot was busy, from the
bridge's first ``accepted`` to its last ``done`` in the stage's recordings (what a tool
chain with no start-up or turnaround would need at that speed), and the ratio. Also the
robot time the states need by the book (0.45 s each, divided by the speed). ~2 min at 20x.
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

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.recorder.log_reader import read_messages  # noqa: E402
from common.messages import GaitStatus  # noqa: E402


def busy(paths) -> tuple[float, int]:
    """(wall seconds from the first accepted to the last done status, states begun) over
    the recordings ``paths``."""
    total, states = 0.0, 0
    for p in paths:
        first = last = None
        for m in read_messages(p):
            if not m.key.endswith("/gait/status"):
                continue
            s = GaitStatus.decode(m.payload)
            if s.kind == "accepted" and first is None:
                first = s.stamp
            elif s.kind == "done":
                last = s.stamp
            states += s.kind == "state"
        if first is not None and last is not None:
            total += last - first
    return total, states


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--speed", type=float, default=20.0)
    ap.add_argument("--robot-model", default="")
    ap.add_argument("--cycles", type=int, default=120)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "discover"
        cmd = [sys.executable, "-m", "agents.cli", "gaits", "discover", "--sim", "--speed",
               f"{args.speed:g}", "--out", str(out), "--cycles", str(args.cycles)]  # fmt: skip
        if args.robot_model:
            cmd += ["--robot-model", args.robot_model]
        load = os.getloadavg()[0]
        t0 = time.perf_counter()
        res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if res.returncode != 0:
            sys.exit(f"discover failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
        done = json.loads((out / "discover.json").read_text())["done"]
        recs = {
            "tours": sorted(out.glob("tours*.mcap")),
            "characterize": sorted(out.glob("characterize-*.mcap")),
        }
        print(f"terresoro gaits discover --sim --speed {args.speed:g} "
              f"({args.robot_model or 'default'} robot, {args.cycles} cycles a gait); "
              f"load {load:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")  # fmt: skip
        head = (
            f"{'stage':<13} {'wall s':>8} {'robot busy s':>13} {'x busy':>7} {'by the book s':>14}"
        )
        print(head)
        print("-" * len(head))
        for stage in ("tours", "learn", "synthesize", "characterize", "figure"):
            sec = done[stage].get("seconds", float("nan"))
            if stage in recs:
                b, n = busy(recs[stage])
                book = n * 0.45 / args.speed
                print(f"{stage:<13} {sec:>8.1f} {b:>13.1f} {sec / b:>7.2f} {book:>14.1f}")
            else:
                print(f"{stage:<13} {sec:>8.1f} {'':>13} {'':>7} {'':>14}")
        print(f"{'total':<13} {wall:>8.1f}   (the command, start-up and shut-down included)")


if __name__ == "__main__":
    main()
