"""The surface filter's update per completed cycle, beside the fixed-model update.

    python benchmarks/identify.py [--cycles 2000] [--max-run 100]

Models: the shipped three-limb libraries (``gaits/terresoro3.toml``: 3 surfaces, every
gait on every surface, 10 gaits each, :meth:`SurfaceModels.from_libraries`). Cycles: each
of the robot's gaits in turn, its motion drawn around the carpet's model (a fixed seed).
Timed per ``update``: the drift filter (the run-length recursion over ``max_run + 1`` run
lengths x 3 surfaces with a Kalman model each), beside the same filter with fixed models
(``FilterOptions(drift=False)``: the same code path, no model moves) and beside the plain
HMM update of one 3-vector (the floor: what a filter that keeps no run lengths costs).
Medians and the 99th percentile; the ratio to the fixed-model update. Target: the drift
update well under 1 ms (median).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from agents.planner.surface_filter import FilterOptions, SurfaceFilter, SurfaceModels  # noqa: E402
from common.gaits import load_libraries  # noqa: E402

TARGET = 0.001  # s


def _hmm_update(p: np.ndarray, ll: np.ndarray, h: float) -> np.ndarray:
    q = (1 - h) * p + h / len(p)
    post = q * np.exp(ll - ll.max())
    return post / post.sum()


def timed(fn, items) -> list[float]:
    out = []
    for it in items:
        t0 = time.perf_counter()
        fn(it)
        out.append(time.perf_counter() - t0)
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cycles", type=int, default=2000, help="updates timed per filter")
    ap.add_argument("--max-run", type=int, default=100, help="run lengths kept (100)")
    args = ap.parse_args(argv)
    libs = load_libraries("terresoro3")
    models = SurfaceModels.from_libraries(libs)
    rng = np.random.default_rng(0)
    gaits = models.gaits
    cycles = []
    for k in range(args.cycles):
        st = gaits[k % len(gaits)]
        mean, cov = models.model("carpet", st)
        cycles.append((st, rng.multivariate_normal(mean, cov)))
    res = {}
    for name, opts in (
        ("drift", FilterOptions(max_run=args.max_run)),
        ("fixed", FilterOptions(max_run=args.max_run, drift=False)),
    ):
        f = SurfaceFilter(models, opts, start="black_mat")
        for st, x in cycles[:50]:  # warm up
            f.update(st, x)
        res[name] = timed(lambda c, f=f: f.update(*c), cycles)
    p = np.full(3, 1 / 3)
    lls = [rng.normal(size=3) for _ in cycles]
    res["hmm floor"] = timed(lambda ll: _hmm_update(p, ll, 0.02), lls)
    n_s, n_g = len(models.surfaces), len(gaits)
    print(
        f"surface filter update: {n_s} surfaces x {n_g} gaits, {args.max_run + 1} run lengths, "
        f"{args.cycles} cycles"
    )
    base = statistics.median(res["fixed"])
    for name, t in res.items():
        med, p99 = statistics.median(t), float(np.percentile(t, 99))
        print(
            f"  {name:<10} median {med * 1e6:8.1f} us   p99 {p99 * 1e6:8.1f} us   "
            f"x{med / base:5.2f} of the fixed-model update"
        )
    med = statistics.median(res["drift"])
    ok = med < TARGET
    print(f"target: drift update median < {TARGET * 1e3:.0f} ms: {'met' if ok else 'MISSED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
