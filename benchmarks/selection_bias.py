"""The selection's optimism, before and after its correction, on simulated robots whose
true edge means are known.

    .venv/bin/python benchmarks/selection_bias.py [--robot default --robot variant:3] [--seeds 8]

For each robot (the default sim model or a variant) and seed: five tours drawn in-process
from the model (one draw of N(mu_e, Sigma_e) per edge and tour, no bus), the synthesis with
discover's symmetry check, then R's and T1's prediction three ways against the chosen
cycle's true motion (the SE(2) product of the model's means): in-sample, less the folds'
optimism (leave one tour out, ``agents/gaits/holdout.py``), and less the bootstrap's
(``agents/gaits/selection_bootstrap.py``). R in deg of turn, T1 in mm of progress along its
true direction. Prints each data set, then per robot and gait the bias and rms error of the
three, and the same over the data sets where every fold picked the library's cycle (where
cross-validation is blind). ~30 s a data set on 2 cores.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from agents.gaits.holdout import holdout  # noqa: E402
from agents.gaits.selection_bootstrap import bootstrap_optimism  # noqa: E402
from agents.gaits.symmetry import check_rotated  # noqa: E402
from agents.gaits.synthesis import cycle_edges, predict_cycle, synthesize  # noqa: E402
from agents.sim.model import load_model  # noqa: E402
from agents.sim.variants import load_variant, model_primitives  # noqa: E402
from common.primitives import Primitives  # noqa: E402


def draws(true: Primitives, tours: int, seed: int) -> Primitives:
    """``tours`` tours of the model's edges (as tests/unit/test_gaits_holdout.py draws them)."""
    rng = np.random.default_rng(seed)
    chol = np.linalg.cholesky(true.cov + 1e-12 * np.eye(3))
    z = rng.standard_normal((tours, true.n_edges, 3))
    return Primitives.from_samples(true.mean[None] + np.einsum("mij,tmj->tmi", chol, z))


def one(true: Primitives, seed: int) -> list[tuple]:
    """(label, states, in-sample, cross-validated, bootstrapped errors, folds that changed)."""
    prims = draws(true, 5, seed)
    res = synthesize(prims, log=lambda s: None)
    check_rotated(prims, res)
    adjust = lambda tr, r: check_rotated(tr, r)  # noqa: E731
    cv = holdout(prims, res, adjust=adjust)
    bs = bootstrap_optimism(prims, res, adjust=adjust, seed=seed)
    rows = []
    for label in ("R", "T1"):
        g = res.by_label(label)
        tm, _ = predict_cycle(true.mean, true.cov, cycle_edges(g.states, true.n_states))
        if label == "R":
            q = lambda v, t=tm: math.degrees(v[2]) * np.sign(t[2])  # noqa: E731
        else:
            u = tm[:2] / np.hypot(*tm[:2])
            q = lambda v, u=u: 1000 * float(v[:2] @ u)  # noqa: E731
        errs = [q(g.mean - o) - q(tm) for o in (0 * g.mean, cv[label].optimism, bs[label].optimism)]
        rows.append((label, list(g.states), *errs, cv[label].changed))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", action="append", help="default or variant:SEED (repeatable)")
    ap.add_argument("--seeds", type=int, default=8)
    args = ap.parse_args()
    for name in args.robot or ["default", "variant:3"]:
        model = load_model("default") if name == "default" else load_variant(name)
        true = model_primitives(model)
        rows = []
        for seed in range(args.seeds):
            for r in one(true, seed):
                rows.append(r)
                print(f"{name} seed {seed} {r[0]:<2} {' '.join(map(str, r[1])):<12} in {r[2]:+6.2f} "
                      f"cv {r[3]:+6.2f} bs {r[4]:+6.2f} (folds that chose others: {r[5]})",
                      flush=True)  # fmt: skip
        for label, unit in (("R", "deg"), ("T1", "mm")):
            a = np.array([r[2:5] for r in rows if r[0] == label])
            agree = np.array([r[2:5] for r in rows if r[0] == label and r[5] == 0])
            print(f"{name} {label} ({unit} a cycle, {len(a)} data sets): bias in-sample "
                  f"{a[:, 0].mean():+.2f}, cross-validated {a[:, 1].mean():+.2f}, bootstrapped "
                  f"{a[:, 2].mean():+.2f}; rms {np.sqrt((a**2).mean(0)).round(2).tolist()}")  # fmt: skip
            if len(agree):
                print(f"{'':<10} where every fold agreed ({len(agree)}): bias "
                      f"{agree.mean(0).round(2).tolist()}")  # fmt: skip


if __name__ == "__main__":
    main()
