"""The evaluation's figure: success, runs with a collision and gait cycles against the gait
noise, one column per world, one line per planner and re-planning policy, with the 95%
confidence intervals as error bars (matplotlib, written as PNG)."""

from __future__ import annotations

import math
from pathlib import Path

__all__ = ["plot_sweep"]

_METRICS = (
    ("success", "success_ci", "success rate", 1.0),
    ("collision_rate", "collision_rate_ci", "runs with a collision", 1.0),
    ("closest_mean", "closest_ci", "closest approach (mm)", 1000.0),
    ("cycles_mean", "cycles_ci", "gait cycles to the goal", 1.0),
)


def plot_sweep(rows: list[dict], path: str | Path) -> Path:
    """Draw the closed-loop ``rows`` of a sweep to ``path`` (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r["loop"] == "closed"]
    if not rows:
        raise ValueError("no closed-loop rows to plot")
    worlds = list(dict.fromkeys(r["world"] for r in rows))
    variants = list(dict.fromkeys(r["variant"] for r in rows))
    fig, axes = plt.subplots(
        len(_METRICS), len(worlds), figsize=(3.2 * len(worlds) + 1, 2.4 * len(_METRICS)),
        squeeze=False, sharex=True,
    )  # fmt: skip
    for col, w in enumerate(worlds):
        for row, (key, ci, label, scale) in enumerate(_METRICS):
            ax = axes[row][col]
            for k, v in enumerate(variants):
                pts = sorted(
                    (r["noise"], r[key], r[ci])
                    for r in rows
                    if r["world"] == w and r["variant"] == v
                )
                if not pts:
                    continue
                # Variants side by side at each noise, so their bars do not hide each other.
                x = [p[0] + 0.04 * (k - (len(variants) - 1) / 2) for p in pts]
                y = [p[1] * scale if math.isfinite(p[1]) else math.nan for p in pts]
                lo = [
                    max(0.0, yy - p[2][0] * scale) if math.isfinite(yy) else 0
                    for yy, p in zip(y, pts, strict=True)
                ]
                hi = [
                    max(0.0, p[2][1] * scale - yy) if math.isfinite(yy) else 0
                    for yy, p in zip(y, pts, strict=True)
                ]
                ax.errorbar(x, y, yerr=[lo, hi], marker="o", ms=3, capsize=2, label=v)
            if row == 0:
                ax.set_title(w)
            if col == 0:
                ax.set_ylabel(label)
            if row == len(_METRICS) - 1:
                ax.set_xlabel("gait noise (x the model's std)")
            ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    lo, hi = min(r["runs"] for r in rows), max(r["runs"] for r in rows)
    runs = f"{lo}" if lo == hi else f"{lo}-{hi}"
    fig.suptitle(f"terresoro eval: {runs} runs per point, 95% confidence intervals")
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
