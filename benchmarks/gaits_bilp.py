"""Each gait BILP solve on 16 and on 8 states, beside one LP relaxation of the same size.

    python benchmarks/gaits_bilp.py [--repeat 5] [--keep-trial-3] [--three-limb FILE]

16 states (the paper's robot): ``motion_primitives.npz`` with its damaged trial 3 left out
(``--keep-trial-3``: all five). 8 states (the three-limb robot): ``--three-limb FILE``, else
the first ``agents/sim/models/terresoro3_<surface>.json`` learned from the real tours, else
a synthetic table (``agents.gaits.synthetic.random_table(3)``: edges of a few mm and
degrees, as the real robot's). For the default weights (alpha 2, beta 0.5, gamma 1) and
for gamma 0.1 (long cycles, subtour cuts): every translation direction and both rotation
senses of ``agents.gaits.synthesis.synthesize``. Per solve: median wall time over
``--repeat`` runs (and the fastest), subtour cuts, MILP solves, cycle length, and the ratio
to the floor: the LP relaxation (no integrality, no cuts) of the direction-0 problem of the
same size, solved by the same HiGHS through ``scipy.optimize.milp`` in the same run. Then
the ratio of the 16-state to the 8-state medians. Target: every solve <= 0.1 s at the
default weights.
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

from agents.gaits.synthesis import Weights, edge_lists, edge_matrices, synthesize  # noqa: E402
from agents.gaits.synthetic import random_table  # noqa: E402
from common.primitives import load_primitives, load_reference_npz  # noqa: E402

TARGET = 0.1  # s per solve at the default weights
REFERENCE = Path(os.environ.get("TERRESORO_REFERENCE", ROOT.parent / "shared/data/reference"))


def lp_floor(prims, repeat: int) -> float:
    """Median time of the LP relaxation of the direction-0 problem (B z = 0, in-degree,
    1^T z >= 2, |Theta z| <= eps), no integrality, on the table's states."""
    em = edge_matrices(prims)
    n = prims.n_states
    tails, heads = edge_lists(n)
    m = len(tails)
    inc = np.zeros((n, m))
    inc[heads, np.arange(m)] += 1
    inc[tails, np.arange(m)] -= 1
    indeg = np.zeros((n, m))
    indeg[heads, np.arange(m)] = 1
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


def three_limb_table(path: str | None):
    """(table, what it is): the file given, a learned three-limb table, or a synthetic one."""
    if path:
        return load_primitives(path), path
    learned = sorted((ROOT / "agents/sim/models").glob("terresoro3_*.json"))
    if learned:
        return load_primitives(learned[0]), str(learned[0].relative_to(ROOT))
    return random_table(3, 0), "synthetic random_table(3, seed 0)"


def run(prims, what: str, repeat: int) -> dict[float, list[float]]:
    """Print every solve of both weight sets; the medians per gamma."""
    floor = lp_floor(prims, repeat)
    print(f"\n== {prims.n_states} states, {prims.n_edges} edges: {what}")
    print(f"floor: LP relaxation of one problem {floor * 1000:.1f} ms (median of {repeat})")
    medians: dict[float, list[float]] = {}
    for gamma in (1.0, 0.1):
        w = Weights(gamma_t=gamma, gamma_theta=gamma)
        runs = [synthesize(prims, w) for _ in range(repeat)]
        print(f"gamma {gamma:g} (alpha 2, beta 0.5)")
        print(
            f"{'problem':<10} {'states':>6} {'cuts':>5} {'solves':>6} {'median ms':>10} {'best ms':>8} {'x floor':>8}"
        )
        for k, g in enumerate(runs[0].gaits):
            if g.source != "BILP":
                continue
            ts = [r.gaits[k].seconds for r in runs]
            med = statistics.median(ts)
            medians.setdefault(gamma, []).append(med)
            print(
                f"{g.name:<10} {len(g.states):>6} {g.cuts:>5} {g.solves:>6} {med * 1000:>10.1f} "
                f"{min(ts) * 1000:>8.1f} {med / floor:>8.1f}"
            )
    return medians


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--keep-trial-3", action="store_true")
    ap.add_argument("--three-limb", metavar="FILE", help="an 8-state primitives file")
    args = ap.parse_args()
    print(f"load {os.getloadavg()[0]:.2f}")
    results = {}
    path = REFERENCE / "motion_primitives.npz"
    if path.is_file():
        prims = load_reference_npz(path, () if args.keep_trial_3 else (2,))
        what = f"{path.name}, trial 3 {'kept' if args.keep_trial_3 else 'dropped'}"
        results[16] = run(prims, what, args.repeat)
    else:
        print(f"16 states skipped: {path} not found (set TERRESORO_REFERENCE)")
    results[8] = run(*three_limb_table(args.three_limb), args.repeat)
    print()
    for n, med in results.items():
        worst = max(med[1.0])
        print(
            f"{n} states: slowest solve at the default weights {worst * 1000:.1f} ms "
            f"(target <= {TARGET * 1000:.0f} ms: {'met' if worst <= TARGET else 'NOT met'}); "
            f"median over problems {statistics.median(med[1.0]) * 1000:.1f} ms, "
            f"gamma 0.1 {statistics.median(med[0.1]) * 1000:.1f} ms"
        )
    if 16 in results:
        for gamma in (1.0, 0.1):
            ratio = statistics.median(results[16][gamma]) / statistics.median(results[8][gamma])
            print(f"gamma {gamma:g}: 16 states take {ratio:.1f}x the time of 8 (median problem)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
