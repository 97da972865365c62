"""How fast can a switch be? An information bound on the wrong-map worlds' switch delay
(docs/surfaces.md, "Evaluation"; issue 22, "Measured": "the switch within 5 cycles of
entering the real surface").

    python docs/surface-eval-bound.py [--noise 1,2] [--worlds W,W]
                                      [--pair GAITS:BEFORE:REAL ...] [--pose-noise 0.001]

``--pair`` checks a pair of one's own: ``GAITS`` a gait file with a library per surface (a
shipped name or a path), ``BEFORE`` the surface the robot comes from, ``REAL`` the one it
walks onto (e.g. ``--pair terresoro4_surfaces:default:rough``); without it, the worlds of
:data:`PAIRS` (``--worlds`` picks some).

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
most ``0.5 d^T (P0_T + P0_C)^-1 d`` nats, ``d`` the two libraries' means apart. Each
surface's ``model_std``, ``drift_std`` and ``model_cycles`` are its library file's
``[identification]`` table where it has one (the filter uses it), else the filter's
defaults (measured on the real three-limb runs).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dataclasses import replace  # noqa: E402

from agents.planner.surface_filter import FilterOptions  # noqa: E402
from common.gaits import GaitError, load_libraries  # noqa: E402

# world -> (gait file, surface before, real surface under the wrong map)
PAIRS = {
    "wrongmap3": ("terresoro3", "black_mat", "carpet"),
    "wrongmap4": ("terresoro4_surfaces", "default", "rough"),
    "wrongmap4_subtle": ("terresoro4_surfaces", "default", "slippery"),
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


def start_uncertainty(o: FilterOptions, lib) -> np.ndarray:
    """``P0``: a segment's gait mean's uncertainty at its start, under ``lib``'s stated
    drift prior (its ``[identification]``) or the filter's defaults."""
    so = replace(o, **lib.identification) if lib.identification else o
    return np.diag(np.square(so.model_std)) + so.model_cycles * np.diag(np.square(so.drift_std))


def load_pair(pair) -> tuple:
    """``(libraries, before, real)`` of a ``(gait file, before, real)`` pair; SystemExit
    naming the file or surface that is not there."""
    gaits, before, real = pair
    try:
        libs = load_libraries(gaits)
    except GaitError as e:
        raise SystemExit(f"surface-eval-bound: {e}") from None
    for s in (before, real):
        if s not in libs.surfaces:
            raise SystemExit(
                f"surface-eval-bound: gait file {gaits!r} has no library for surface {s!r}: "
                f"it has {', '.join(libs.surfaces)}"
            )
    if before == real:
        raise SystemExit(f"surface-eval-bound: the pair's two surfaces are both {real!r}")
    return libs, before, real


def rows(pair, noise: float, o: FilterOptions, pose: float):
    """Per gait of the real surface that the surface before also has: (gait, KL per cycle,
    cycles with the map at full weight, cycles with no map, the most evidence one gait can
    bring a segment under the filter's own model). ``pair``: a world of :data:`PAIRS` or
    ``(gait file, before, real)``."""
    libs, before, real = load_pair(PAIRS[pair] if isinstance(pair, str) else pair)
    n_s = len(libs.surfaces)
    # the pose's error enters a cycle's motion from both of its poses
    posed = 2.0 * np.diag(np.square([pose, pose, 10.0 * pose]))
    p0 = start_uncertainty(o, libs[real]) + start_uncertainty(o, libs[before])
    with_map = needed(o, (1 - o.map_weight) / n_s)
    no_map = needed(o, 1 / n_s)
    own = {tuple(g.states): g for g in libs[before]}
    for g in libs[real]:
        c = own.get(tuple(g.states))
        if c is None:
            continue
        k = kl(g.mean, noise**2 * g.cov + posed, c.mean, noise**2 * c.cov + posed)
        d = np.asarray(c.mean, float) - np.asarray(g.mean, float)
        d[2] = math.remainder(d[2], 2 * math.pi)
        ceiling = 0.5 * float(d @ np.linalg.solve(p0, d)) if np.any(p0) else math.inf
        yield g.name, k, with_map / k, no_map / k, ceiling


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--noise", default="1,2", help="gait noise scales (1,2)")
    ap.add_argument("--worlds", default=",".join(PAIRS), help="worlds of PAIRS (every one)")
    ap.add_argument(
        "--pair",
        action="append",
        default=[],
        metavar="GAITS:BEFORE:REAL",
        help="a pair of one's own: gait file, surface before, real surface (repeatable)",
    )
    ap.add_argument(
        "--pose-noise", type=float, default=0.001, help="pose std, m (the evaluation's 0.001)"
    )
    args = ap.parse_args(argv)
    o = FilterOptions()
    todo = _pairs(args)
    try:
        noises = [float(n) for n in args.noise.split(",") if n.strip()]
    except ValueError:
        raise SystemExit(f"--noise: numbers separated by commas, got {args.noise!r}") from None
    print(
        "| world | noise | gait | KL nats a cycle | cycles, map at full weight "
        "| cycles, no map | most nats a gait brings a segment |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- |")
    counts = set()
    for label, pair in todo:
        counts.add(len(load_pair(pair)[0].surfaces))
        for noise in noises:
            for name, k, n_map, n_free, ceil in rows(pair, noise, o, args.pose_noise):
                print(
                    f"| {label} | {noise:g} | {name} | {k:.2f} | {n_map:.1f} | {n_free:.1f} "
                    f"| {ceil:.1f} |"
                )
    for n_s in sorted(counts):
        lm, lf = needed(o, (1 - o.map_weight) / n_s), needed(o, 1 / n_s)
        print(
            f"\nL = {lm:.1f} nats with the map at full weight, {lf:.1f} with no map (hazard "
            f"{o.hazard}, threshold {o.threshold}, map_weight {o.map_weight}, {n_s} surfaces; "
            f"pose noise {args.pose_noise} m, {10 * args.pose_noise} rad)"
        )
    return 0


def _pairs(args) -> list[tuple[str, tuple]]:
    """(label, (gait file, before, real)) of every pair asked for."""
    if args.pair:
        out = []
        for text in args.pair:
            parts = text.split(":")
            if len(parts) != 3 or not all(p.strip() for p in parts):
                raise SystemExit(f"--pair: GAITS:BEFORE:REAL, got {text!r}")
            out.append((f"{parts[1]} -> {parts[2]}", tuple(p.strip() for p in parts)))
        return out
    worlds = [w.strip() for w in args.worlds.split(",") if w.strip()]
    bad = [w for w in worlds if w not in PAIRS]
    if bad or not worlds:
        raise SystemExit(f"--worlds: {bad or args.worlds!r} not among {', '.join(PAIRS)}")
    return [(w, PAIRS[w]) for w in worlds]


if __name__ == "__main__":
    raise SystemExit(main())
