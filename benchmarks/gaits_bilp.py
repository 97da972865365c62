"""Each gait BILP solve on the reference primitives, beside one LP relaxation of the same size.

    python benchmarks/gaits_bilp.py [--repeat 5] [--keep-trial-3]

For the default weights (alpha 2, beta 0.5, gamma 1) and for gamma 0.1 (where the optima
are long cycles and subtour cuts are needed): every translation direction and both rotation
senses of ``agents.gaits.synthesis.synthesize``, on ``motion_primitives.npz`` with its
damaged trial 3 left out (``--keep-trial-3``: all five). Per solve: median wall time over
``--repeat`` runs (and the fastest), subtour cuts, MILP solves, cycle length. Floor: the LP
relaxation (no integrality, no cuts) of the first translation problem, solved by the same
HiGHS through ``scipy.optimize.milp``. Target: every solve <= 0.1 s at the default weights.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402
from scipy.optimize import Bounds, LinearConstraint, milp  # noqa: E402

from agents.gaits.synthesis import HEADS, TAILS, Weights, edge_matrices, synthesize  # noqa: E402
from common.primitives import load_reference_npz  # noqa: E402

TARGET = 0.1  # s per solve at the default weights
REFERENCE = Path(os.environ.get("TERRESORO_REFERENCE", ROOT.parent / "shared/data/reference"))


def lp_floor(prims, repeat: int) -> float:
    """Median time of the LP relaxation of the direction-0 problem (B z = 0, in-degree,
    1^T z >= 2, |Theta z| <= eps), no integrality."""
    em = edge_matrices(prims)
    m = len(TAILS)
    inc = np.zeros((16, m))
    inc[HEADS, np.arange(m)] += 1
    inc[TAILS, np.arange(m)] -= 1
    indeg = np.zeros((16, m))
    indeg[HEADS, np.arange(m)] = 1
    eps = math.radians(5)
    cost = -2 * em["P"][0] + 0.5 * em["S_p"] + 1.0
    cons = [
        LinearConstraint(inc, 0, 0),
        LinearConstraint(indeg, -np.inf, 1),
        LinearConstraint(np.ones((1, m)), 2, np.inf),
        LinearConstraint(em["Theta"][None], -eps, eps),
    ]
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        milp(cost, constraints=cons, bounds=Bounds(0, 1))
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--keep-trial-3", action="store_true")
    args = ap.parse_args()
    path = REFERENCE / "motion_primitives.npz"
    if not path.is_file():
        print(f"skipped: {path} not found (set TERRESORO_REFERENCE)")
        return 0
    prims = load_reference_npz(path, () if args.keep_trial_3 else (2,))
    floor = lp_floor(prims, args.repeat)
    print(
        f"load {os.getloadavg()[0]:.2f}; {path.name}, trial 3 {'kept' if args.keep_trial_3 else 'dropped'}"
    )
    print(f"floor: LP relaxation of one problem {floor * 1000:.1f} ms (median of {args.repeat})")
    worst_default = 0.0
    for gamma in (1.0, 0.1):
        runs = [
            synthesize(prims, Weights(gamma_t=gamma, gamma_theta=gamma)) for _ in range(args.repeat)
        ]
        print(f"\ngamma {gamma:g} (alpha 2, beta 0.5)")
        print(
            f"{'problem':<10} {'states':>6} {'cuts':>5} {'solves':>6} {'median ms':>10} {'best ms':>8} {'x floor':>8}"
        )
        for k, g in enumerate(runs[0].gaits):
            if g.source != "BILP":
                continue
            ts = [r.gaits[k].seconds for r in runs]
            med = statistics.median(ts)
            if gamma == 1.0:
                worst_default = max(worst_default, med)
            print(
                f"{g.name:<10} {len(g.states):>6} {g.cuts:>5} {g.solves:>6} {med * 1000:>10.1f} "
                f"{min(ts) * 1000:>8.1f} {med / floor:>8.1f}"
            )
    ok = worst_default <= TARGET
    print(
        f"\nslowest solve at the default weights: {worst_default * 1000:.1f} ms "
        f"(target <= {TARGET * 1000:.0f} ms: {'met' if ok else 'NOT met'})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
