"""``terresoro gaits discover --sim --speed 20``: wall time, stage by stage, per robot.

    .venv/bin/python benchmarks/discover.py [--speed 20] [--robot-model MODEL] [--cycles 120]
        [--robot-kind terresoro4 --robot-kind terresoro3]

Runs the whole discovery (5 tours, learning, synthesis with its cross-validation and
symmetry check, 120 cycles of each of R, T1..TN, the figure) on the simulated stack in a
temporary folder, for each ``--robot-kind`` (default: the four-limb and the three-limb
robot, one after the other), and prints each stage's wall time beside its baseline measured
in the same run: the time the robot was busy, from the bridge's first ``accepted`` to its
last ``done`` in the stage's recordings (what a tool chain with no start-up or turnaround
would need at that speed), and the ratio. Also the robot time the states need by the book
(the robot's transition time per state, divided by the speed). ~2 min for both at 20x.

    .venv/bin/python benchmarks/discover.py --variants 7919,3,11 [--runs 20]

instead discovers a library on each unseen four-limb variant (``--robot-model
variant:SEED``) and evaluates it beside the published library (``terresoro eval``, closed
loop, worlds 1-3, ``--runs`` seeded runs each): success and the median time to the goal
(s of gait time), and the ratio discovered / published, per world and the median over all.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.recorder.log_reader import read_messages  # noqa: E402
from common.messages import GaitStatus  # noqa: E402
from common.robot import load_robot  # noqa: E402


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
    ap.add_argument("--robot-kind", action="append", help="robot(s) (terresoro4, terresoro3)")
    ap.add_argument("--variants", help="comma-separated variant seeds: discover and eval each")
    ap.add_argument("--runs", type=int, default=20, help="--variants: eval runs per world")
    ap.add_argument("--keep", help="--variants: keep each variant's library, discover output "
                    "and eval rows in this folder (VARIANT/)")  # fmt: skip
    args = ap.parse_args()
    if args.variants:
        compare_variants(args, [int(v) for v in args.variants.split(",")])
        return
    for kind in args.robot_kind or ["terresoro4", "terresoro3"]:
        run(args, kind)
        print()


def run(args, kind: str) -> None:
    """One robot's discovery and its table."""
    robot = load_robot(kind)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "discover"
        cmd = [sys.executable, "-m", "agents.cli", "gaits", "discover", "--sim", "--speed",
               f"{args.speed:g}", "--out", str(out), "--cycles", str(args.cycles),
               "--robot-kind", kind]  # fmt: skip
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
        print(f"terresoro gaits discover --sim --speed {args.speed:g} --robot-kind {kind} "
              f"({robot.limbs} limbs, {robot.n_primitives} edges; "
              f"{args.robot_model or 'default'} model, {args.cycles} cycles a gait); "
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
                book = n * robot.transition_time / args.speed
                print(f"{stage:<13} {sec:>8.1f} {b:>13.1f} {sec / b:>7.2f} {book:>14.1f}")
            else:
                print(f"{stage:<13} {sec:>8.1f} {'':>13} {'':>7} {'':>14}")
        print(f"{'total':<13} {wall:>8.1f}   (the command, start-up and shut-down included)")


def _eval(lib: str, model: str, runs: int, keep: Path | None = None) -> dict:
    cmd = [sys.executable, "-m", "agents.cli", "eval", "--gaits", lib, "--robot-model", model,
           "--world", "world1", "--world", "world2", "--world", "world3", "--runs", str(runs),
           "--closed-loop", "--json"]  # fmt: skip
    res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
    if res.returncode != 0:
        sys.exit(f"eval failed:\n{res.stdout[-2000:]}\n{res.stderr[-2000:]}")
    rows = [json.loads(x) for x in res.stdout.splitlines() if x.startswith("{")]
    if keep is not None:
        keep.write_text("".join(json.dumps(r) + "\n" for r in rows), encoding="utf-8")
    return {r["world"]: r for r in rows}


def _failures(failures) -> str:
    """The eval row's failures, counted by kind (the row lists them per run)."""
    from collections import Counter

    if isinstance(failures, dict):
        return ", ".join(f"{k} {v}" for k, v in failures.items())
    kinds = Counter(str(f.get("reason") or f.get("mode") or f) if isinstance(f, dict) else str(f)
                    for f in failures)  # fmt: skip
    return ", ".join(f"{k} x{n}" for k, n in kinds.most_common())


def compare_variants(args, seeds: list[int]) -> None:
    """Discover on each variant, then eval the discovered and the published library."""
    import statistics

    ratios = []
    print(f"{'variant':<14} {'world':<7} {'published s (ok)':>18} {'discovered s (ok)':>18} "
          f"{'ratio':>6}  discovered gaits")  # fmt: skip
    for seed in seeds:
        model = f"variant:{seed}"
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "d"
            cmd = [sys.executable, "-m", "agents.cli", "gaits", "discover", "--sim", "--speed",
                   f"{args.speed:g}", "--out", str(out), "--robot-model", model]  # fmt: skip
            res = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            if res.returncode != 0:
                sys.exit(f"discover failed:\n{res.stdout[-3000:]}\n{res.stderr[-3000:]}")
            solved = [ln.strip() for ln in res.stdout.splitlines() if "replaced:" in ln]
            keep = None
            if args.keep:
                keep = Path(args.keep) / model.replace(":", "-")
                keep.mkdir(parents=True, exist_ok=True)
                (keep / "discover.txt").write_text(res.stdout + res.stderr, encoding="utf-8")
                shutil.copy(out / "library.toml", keep / "library.toml")
            pub = _eval("published", model, args.runs, keep and keep / "published.jsonl")
            disc = _eval(str(out / "library.toml"), model, args.runs,
                         keep and keep / "discovered.jsonl")  # fmt: skip
        for w in ("world1", "world2", "world3"):
            a, b = pub[w], disc[w]
            ta, tb = (x.get("time_median") or float("nan") for x in (a, b))
            r = tb / ta
            ratios.append(r)
            print(f"{model:<14} {w:<7} {ta:>10.1f} "
                  f"({a['success']:>4.0%}) {tb:>10.1f} "
                  f"({b['success']:>4.0%}) {r:>6.2f}  {len(solved)} solved from the data",
                  flush=True)  # fmt: skip
            if a.get("failures"):
                print(f"{'':<14} published failed: {_failures(a['failures'])}", flush=True)
        for ln in solved:
            print(f"{'':<14} {ln}")
    known = [r for r in ratios if r == r]  # nan: the published library never reached it
    if known:
        print(f"median ratio over {len(known)} variant-worlds {statistics.median(known):.2f}, "
              f"worst {max(known):.2f} (target: <= 0.6, never > 1); "
              f"{len(ratios) - len(known)} where the published library never reached the goal")  # fmt: skip


if __name__ == "__main__":
    main()
