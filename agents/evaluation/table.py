"""The evaluation's rows as text: the plain table printed by ``terresoro eval`` and the
Markdown table for the docs, each figure with its 95% confidence interval."""

from __future__ import annotations

import math

__all__ = ["format_table", "format_markdown"]


def _ci(lo_hi, fmt: str, scale: float = 1.0) -> str:
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "-"
    return f"{lo * scale:{fmt}}-{hi * scale:{fmt}}"


def _num(v: float, fmt: str, scale: float = 1.0) -> str:
    return "-" if not math.isfinite(v) else f"{v * scale:{fmt}}"


def format_table(rows: list[dict]) -> str:
    """A plain-text table of :func:`summarize` rows, with 95% confidence intervals."""
    head = (
        f"{'world':<8} {'variant':<22} {'noise':>5} {'loop':<6} {'runs':>4} "
        f"{'success':>7} {'(95% CI)':>9} {'collided':>8} {'(95% CI)':>9} "
        f"{'closest mm':>10} {'(95% CI)':>11} {'re-plans':>8} {'(95% CI)':>11} "
        f"{'cycles':>6} {'(95% CI)':>9} {'s/run':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['world']:<8} {r.get('variant', ''):<22} {r.get('noise', math.nan):>5g} "
            f"{r['loop']:<6} {r['runs']:>4} "
            f"{r['success']:>7.0%} {_ci(r['success_ci'], '.0f', 100):>9} "
            f"{r['collision_rate']:>8.0%} {_ci(r['collision_rate_ci'], '.0f', 100):>9} "
            f"{_num(r['closest_mean'], '.1f', 1000):>10} {_ci(r['closest_ci'], '.1f', 1000):>11} "
            f"{r['replans_mean']:>8.1f} {_ci(r['replans_ci'], '.1f'):>11} "
            f"{_num(r['cycles_mean'], '.0f'):>6} {_ci(r['cycles_ci'], '.0f'):>9} "
            f"{r['wall_per_run']:>6.2f}"
        )
        if r["failures"]:
            why = "; ".join(f"{k}: {v}" for k, v in sorted(r["failures"].items()))
            lines.append(f"{'':<8} failures: {why}")
    lines.append(
        "success = supervisor reached the goal with the true hub inside the radius and no "
        "collision; collided = runs with a collision; closest = closest approach, the body "
        "disc's edge to the nearest obstacle edge, as in the demo (mean of each run's minimum); re-plans: mean per run (paper: 6, 6, 30 on worlds "
        "1-3, one run each); cycles: mean gait cycles to the goal over successful runs; "
        "intervals: Wilson (rates), Student t (means)"
    )
    return "\n".join(lines)


def format_markdown(rows: list[dict]) -> str:
    """The closed-loop rows as a Markdown table (for docs), intervals in brackets."""
    out = [
        "| world | noise | variant | runs | success | collided | closest mm | re-plans | cycles |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if r["loop"] != "closed":
            continue
        out.append(
            f"| {r['world']} | {r.get('noise', math.nan):g} | {r.get('variant', '')} | "
            f"{r['runs']} | {r['success']:.0%} [{_ci(r['success_ci'], '.0f', 100)}] | "
            f"{r['collision_rate']:.0%} [{_ci(r['collision_rate_ci'], '.0f', 100)}] | "
            f"{_num(r['closest_mean'], '.1f', 1000)} [{_ci(r['closest_ci'], '.1f', 1000)}] | "
            f"{r['replans_mean']:.1f} [{_ci(r['replans_ci'], '.1f')}] | "
            f"{_num(r['cycles_mean'], '.0f')} [{_ci(r['cycles_ci'], '.0f')}] |"
        )
    return "\n".join(out)
