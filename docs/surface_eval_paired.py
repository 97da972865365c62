"""Paired comparison of surface-eval runs, seed by seed (docs/surfaces.md, "Evaluation").

    python docs/surface_eval_paired.py BEFORE.jsonl AFTER.jsonl [--arms truth,aware]
    python docs/surface_eval_paired.py RUNS.jsonl --arms aware:truth

Reads the ``--runs-out`` files of ``docs/make_surface_eval.py`` (one JSON line per run).
Two files: per cell (world, noise, arm) the median cycles of each and, over the seeds both
ran successfully, the median paired difference (after - before), in how many seeds
``after`` was faster and a two-sided sign test. One file with ``--arms A:B``: the same for
arm A against arm B in each (world, noise). A cell's medians in the table move by tens of
cycles between two sets of 50 seeds where the runs are spread wide (``patch3_whiteboard``:
79-253 cycles in ten seeds); the paired test says whether a change moved the same runs.
"""

from __future__ import annotations

import argparse
import json
import statistics
from math import comb
from pathlib import Path


def sign_test(wins: int, n: int) -> float:
    """Two-sided sign test p of ``wins`` of ``n`` non-tied pairs."""
    if n == 0:
        return 1.0
    k = min(wins, n - wins)
    return min(1.0, 2 * sum(comb(n, i) for i in range(k + 1)) / 2**n)


def read_runs(path: Path) -> dict:
    """{(world, noise, arm): {seed: cycles or None (failed)}}."""
    out: dict = {}
    for line in path.read_text().splitlines():
        r = json.loads(line)
        key = (r["world"], float(r["noise"]), r["arm"])
        out.setdefault(key, {})[int(r["seed"])] = r["cycles"] if r["success"] else None
    return out


def paired(a: dict, b: dict) -> str:
    """The line comparing runs ``b`` against ``a`` ({seed: cycles}) seed by seed."""
    seeds = [s for s in a if s in b and a[s] is not None and b[s] is not None]
    diff = [b[s] - a[s] for s in seeds]
    wins = sum(d < 0 for d in diff)
    n = sum(d != 0 for d in diff)
    med = statistics.median(diff) if diff else float("nan")
    ma = statistics.median(v for v in a.values() if v is not None)
    mb = statistics.median(v for v in b.values() if v is not None)
    return (
        f"{ma:6.1f} -> {mb:6.1f}  paired median {med:+6.1f}, faster in {wins:2d} of {n:2d}"
        f" (sign test p = {sign_test(wins, n):.3f})"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="one or two --runs-out JSONL files")
    ap.add_argument("--arms", default="", help="arms to compare (two files) or A:B (one file)")
    args = ap.parse_args(argv)
    if len(args.runs) == 2:
        before, after = (read_runs(p) for p in args.runs)
        arms = [a for a in args.arms.split(",") if a] or None
        for key in sorted(after):
            if key in before and (arms is None or key[2] in arms):
                print(f"{key[0]:18s} {key[1]:g} {key[2]:6s} {paired(before[key], after[key])}")
        return 0
    if len(args.runs) != 1 or ":" not in args.arms:
        raise SystemExit("give two files, or one file and --arms A:B")
    runs = read_runs(args.runs[0])
    x, y = args.arms.split(":")
    for w, n in sorted({(k[0], k[1]) for k in runs}):
        if (w, n, x) in runs and (w, n, y) in runs:
            print(f"{w:18s} {n:g} {y} -> {x}: {paired(runs[(w, n, y)], runs[(w, n, x)])}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
