"""The row of the evaluation's table for one world and setting: rates, medians and means of
its seeded runs with 95% confidence intervals (:mod:`agents.evaluation.intervals`), and the
runs that failed counted by kind."""

from __future__ import annotations

import math
import re

import numpy as np

from agents.evaluation import intervals
from agents.evaluation.closed_loop import RunResult

__all__ = ["summarize", "PAPER_REPLANS"]

PAPER_REPLANS = {"world1": 6, "world2": 6, "world3": 30}  # the paper's one run per world


def summarize(results: list[RunResult]) -> dict:
    """The row of the table for one world and mode."""
    n = len(results)
    ok = [r for r in results if r.success]
    times = np.array([r.time for r in ok])
    return {
        "world": results[0].world if results else "",
        "loop": "closed" if results and results[0].closed_loop else "open",
        "runs": n,
        "success": len(ok) / n if n else 0.0,
        "reached": sum(r.reached for r in results) / n if n else 0.0,
        "runs_with_collision": sum(r.collisions > 0 for r in results),
        "collisions": sum(r.collisions for r in results),
        "replans_mean": float(np.mean([r.replans for r in results])) if n else 0.0,
        "replans_median": float(np.median([r.replans for r in results])) if n else 0.0,
        "cycles_median": float(np.median([r.cycles for r in results])) if n else 0.0,
        "time_median": float(np.median(times)) if len(times) else math.nan,
        "time_p90": float(np.percentile(times, 90)) if len(times) else math.nan,
        "final_distance_median": float(np.median([r.final_distance for r in results]))
        if n
        else 0.0,
        "poses_lost": sum(r.poses_lost for r in results),
        "wall_per_run": float(np.mean([r.wall for r in results])) if n else 0.0,
        "paper_replans": PAPER_REPLANS.get(results[0].world) if results else None,
        "failures": _failure_counts(results),
        "success_ci": list(intervals.wilson(len(ok), n)[1:]),
        "collision_rate": intervals.wilson(sum(r.collisions > 0 for r in results), n)[0],
        "collision_rate_ci": list(intervals.wilson(sum(r.collisions > 0 for r in results), n)[1:]),
        "closest_mean": intervals.mean_interval([r.closest_approach for r in results])[0],
        "closest_ci": list(intervals.mean_interval([r.closest_approach for r in results])[1:]),
        "closest_min": min((r.closest_approach for r in results), default=math.inf),
        "replans_ci": list(intervals.mean_interval([r.replans for r in results])[1:]),
        "cycles_mean": intervals.mean_interval([r.cycles for r in ok])[0],
        "cycles_ci": list(intervals.mean_interval([r.cycles for r in ok])[1:]),
        "surprises_mean": float(np.mean([r.surprises for r in results])) if n else 0.0,
    }


def _failure_counts(results: list[RunResult]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in results:
        if r.success:
            continue
        if r.collisions and r.reached:
            key = "reached with a collision"
        elif r.reached:
            key = "declared reached, truly outside"
        else:
            # One bucket per kind of reason: numbers differ from run to run.
            key = re.sub(r"\d+(\.\d+)?", "N", (r.reason or r.mode or "unknown").split(":")[0])[:60]
        out[key] = out.get(key, 0) + 1
    return out
