"""How fast can a switch be? An information bound on the wrong-map worlds' switch delay
(docs/surfaces.md, "Evaluation"; issue 22, "Measured": "the switch within 5 cycles of
entering the real surface").

    python docs/surface-eval-bound.py [--noise 1,2]

After the robot enters the real surface ``T`` the filter is sure of the surface it was
on, ``C``. The confident surface switches once ``P(T) >= threshold``; a segment of ``T``
that began at the entry starts with prior weight ``h q(T)`` (the hazard times the change
prior, where the map's surface takes ``map_weight``), so the cycles since the entry must
bring a log-likelihood ratio of about

    L = log 1/h + log 1/q(T) + log threshold/(1 - threshold)

nats. A cycle of gait ``g`` brings on average ``KL(N_T || N_C)`` nats (the Kullback-Leibler
divergence of the two surfaces' cycle models, both at the robot's noise: the library's
covariance plus the floor, times the noise's variance ratio, ``noise^2``); Wald's
approximation of the sequential test, ``n = L / KL``, is the expected number of cycles.
It is a lower bound on what the filter can do: the models here are the libraries' exact
means (the filter's drifting models, and a model uncertainty at the segment's start,
only lose evidence). The robot's noise includes the pose's error (``--pose-noise``, the
evaluation's 1 mm and 10 mrad, from both poses of a cycle). Printed per gait for the map at
full weight (``q(T) = (1 - map_weight) / S``) and for a map that gets no weight (``q(T) =
1/S``), and the most evidence the filter's own model lets one gait bring a segment however
many cycles it runs: each segment's gait mean is uncertain by ``P0 = model_std^2 +
model_cycles Q`` at its start (both surfaces' segments), so its cycles tell the label by at
most ``0.5 d^T (2 P0)^-1 d`` nats, ``d`` the two libraries' means apart.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.planner.surface_filter import FilterOptions  # noqa: E402
from common.gaits import load_libraries  # noqa: E402

# world -> (gait file, surface before, real surface under the wrong map)
PAIRS = {
    "wrongmap3": ("terresoro3", "black_mat", "carpet"),
    "wrongmap4": ("terresoro4_surfaces", "default", "slippery"),
}


def kl(mu_a, cov_a, mu_b, cov_b) -> float:
    """KL(N(mu_a, cov_a) || N(mu_b, cov_b)) in nats (the heading's difference wrapped)."""
    d = np.asarray(mu_b, float) - np.asarray(mu_a, float)
    d[2] = math.remainder(d[2], 2 * math.pi)
    inv_b = np.linalg.inv(cov_b)
    _, ld_a = np.linalg.slogdet(cov_a)
    _, ld_b = np.linalg.slogdet(cov_b)
    return 0.5 * (np.trace(inv_b @ cov_a) - 3 + d @ inv_b @ d + ld_b - ld_a)


def needed(o: FilterOptions, q: float) -> float:
    """``L``: the log-likelihood ratio (nats) a switch to a surface of prior ``q`` needs."""
    return math.log(1 / o.hazard) + math.log(1 / q) + math.log(o.threshold / (1 - o.threshold))


def rows(world: str, noise: float, o: FilterOptions, pose: float):
    """Per gait of the real surface that the surface before also has: (gait, KL per cycle,
    cycles with the map at full weight, cycles with no map, the most evidence one gait can
    bring a segment under the filter's own model)."""
    gaits, before, real = PAIRS[world]
    libs = load_libraries(gaits)
    n_s = len(libs.surfaces)
    # the pose's error enters a cycle's motion from both of its poses
    posed = 2.0 * np.diag(np.square([pose, pose, 10.0 * pose]))
    p0 = np.diag(np.square(o.model_std)) + o.model_cycles * np.diag(np.square(o.drift_std))
    with_map = needed(o, (1 - o.map_weight) / n_s)
    no_map = needed(o, 1 / n_s)
    own = {tuple(g.states): g for g in libs[before]}
    for g in libs[real]:
        c = own.get(tuple(g.states))
        if c is None:
            continue
        k = kl(g.mean, noise**2 * g.cov + posed, c.mean, noise**2 * c.cov + posed)
        d = np.asarray(c.mean, float) - np.asarray(g.mean, float)
        ceiling = 0.5 * float(d @ np.linalg.solve(2.0 * p0, d))
        yield g.name, k, with_map / k, no_map / k, ceiling


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", default="1,2", help="gait noise scales (1,2)")
    ap.add_argument(
        "--pose-noise", type=float, default=0.001, help="pose std, m (the evaluation's 0.001)"
    )
    args = ap.parse_args(argv)
    o = FilterOptions()
    print(
        "| world | noise | gait | KL nats a cycle | cycles, map at full weight "
        "| cycles, no map | most nats a gait brings a segment |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for world in PAIRS:
        for noise in (float(n) for n in args.noise.split(",")):
            for name, k, n_map, n_free, ceil in rows(world, noise, o, args.pose_noise):
                print(
                    f"| {world} | {noise:g} | {name} | {k:.2f} | {n_map:.1f} | {n_free:.1f} "
                    f"| {ceil:.1f} |"
                )
    lm, lf = needed(o, (1 - o.map_weight) / 3), needed(o, 1 / 3)
    print(
        f"\nL = {lm:.1f} nats with the map at full weight, {lf:.1f} with no map (hazard "
        f"{o.hazard}, threshold {o.threshold}, map_weight {o.map_weight}, 3 surfaces; pose "
        f"noise {args.pose_noise} m, {10 * args.pose_noise} rad)"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
