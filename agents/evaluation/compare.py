"""The sweep's verdict: risk+surprise against paper+threshold, per world and over all
worlds, at the high gait noises."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["compare", "BASELINE", "CANDIDATE"]

BASELINE = ("paper", "threshold")
CANDIDATE = ("risk", "surprise")


def compare(rows: list[dict], noises=(2.0, 3.0)) -> list[str]:
    """The issue's target, per world and over all worlds, at each noise in ``noises``:
    risk+surprise against paper+threshold: fewer collisions, no lower success, at most 20%
    more gait cycles (means over the successful runs; over all worlds, the mean of the
    worlds' ratios, so that a planner is not charged for succeeding where runs are long)."""

    def key(r):
        return (r["world"], r.get("noise"), r.get("planner"), r.get("replan"), r.get("learn"))

    by = {key(r): r for r in rows if r["loop"] == "closed"}
    out = []
    for noise in noises:
        learns = sorted({k[4] for k in by if k[2:4] == CANDIDATE})
        for learn in learns:
            tot = {"b": [0, 0, 0], "c": [0, 0, 0]}  # runs, successes, runs with a collision
            ratios = []
            worlds = sorted({k[0] for k in by if k[1] == noise})
            for w in worlds:
                b = by.get((w, noise, *BASELINE, False))
                c = by.get((w, noise, *CANDIDATE, learn))
                if b is None or c is None:
                    continue
                for t, r in (("b", b), ("c", c)):
                    tot[t][0] += r["runs"]
                    tot[t][1] += round(r["success"] * r["runs"])
                    tot[t][2] += r["runs_with_collision"]
                if math.isfinite(b["cycles_mean"]) and math.isfinite(c["cycles_mean"]):
                    ratios.append(c["cycles_mean"] / b["cycles_mean"])
                out.append(_verdict(f"{w} noise {noise:g}", b, c, learn))
            if tot["b"][0]:
                agg = {
                    t: {"runs": v[0], "success": v[1] / v[0], "runs_with_collision": v[2]}
                    for t, v in tot.items()
                }
                agg["b"]["cycles_mean"] = 1.0 if ratios else math.nan
                agg["c"]["cycles_mean"] = float(np.mean(ratios)) if ratios else math.nan
                out.append(_verdict(f"ALL worlds noise {noise:g}", agg["b"], agg["c"], learn))
    return out


def _verdict(where: str, b: dict, c: dict, learn: bool) -> str:
    ratio = c["cycles_mean"] / b["cycles_mean"] if b["cycles_mean"] else math.nan
    # Rates, not counts: the two rows may have different numbers of runs.
    rc, rb = (r["runs_with_collision"] / r["runs"] for r in (c, b))
    fewer = rc < rb or rc == rb == 0
    if math.isfinite(ratio):
        cycles, short = f"cycles x{ratio:.2f}", ratio <= 1.2
    elif not math.isfinite(b["cycles_mean"]):  # nothing to compare with: not held against it
        cycles, short = "cycles n/a (paper: no success)", True
    else:
        cycles, short = "cycles n/a (no success)", False
    ok = fewer and c["success"] >= b["success"] and short
    name = "risk+surprise" + ("+learn" if learn else "")
    return (
        f"{where:<24} {name}: collided {c['runs_with_collision']}/{c['runs']} vs "
        f"{b['runs_with_collision']}/{b['runs']}, success {c['success']:.0%} vs "
        f"{b['success']:.0%}, {cycles}  -> {'met' if ok else 'NOT met'}"
    )
