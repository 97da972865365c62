"""The surface arms' figure (issue 22, "Measured"): success and median gait cycles per world
and arm, one column per gait noise, with the 95% intervals as error bars (matplotlib)."""

from __future__ import annotations

import math
from pathlib import Path

from common.figures import new_figure, save_figure

__all__ = ["plot_surface_eval", "ARM_COLORS"]

ARM_COLORS = {"aware": "tab:blue", "one": "tab:gray", "truth": "tab:green"}
_PANELS = (
    ("success", "success_ci", "success rate", 1.0),
    ("cycles_success_median", "cycles_success_median_ci", "median gait cycles (successes)", 1.0),
)


def _f(v) -> float:
    return math.nan if v is None else float(v)


def plot_surface_eval(rows: list[dict], path: str | Path) -> Path:
    """Draw the surface arms' ``rows`` (:func:`~agents.evaluation.sweep.cell_row`) to
    ``path`` (PNG)."""
    rows = [r for r in rows if r.get("arm")]
    if not rows:
        raise ValueError("no surface-arm rows to plot (run terresoro eval --surfaces)")
    worlds = list(dict.fromkeys(r["world"] for r in rows))
    noises = sorted({_f(r["noise"]) for r in rows})
    arms = [a for a in ARM_COLORS if any(r["arm"] == a for r in rows)]
    by = {(r["world"], _f(r["noise"]), r["arm"]): r for r in rows}
    panels = [(p, noise) for p in _PANELS for noise in noises]
    fig = new_figure(max(6.0, 0.9 * len(worlds) + 2.0), 0.6 + 2.1 * len(panels), dpi=110)
    axes = fig.subplots(len(panels), 1, squeeze=False, sharex=True)
    width = 0.8 / len(arms)
    for row, ((key, ci, label, scale), noise) in enumerate(panels):
        ax = axes[row][0]
        for k, arm in enumerate(arms):
            xs, ys, lo, hi = [], [], [], []
            for i, w in enumerate(worlds):
                r = by.get((w, noise, arm))
                if r is None:
                    continue
                y = _f(r.get(key)) * scale
                a, b = (_f(v) * scale for v in (r.get(ci) or (None, None)))
                xs.append(i + (k - (len(arms) - 1) / 2) * width)
                ys.append(y if math.isfinite(y) else 0.0)
                lo.append(max(0.0, y - a) if math.isfinite(y) and math.isfinite(a) else 0.0)
                hi.append(max(0.0, b - y) if math.isfinite(y) and math.isfinite(b) else 0.0)
            ax.bar(
                xs, ys, width, yerr=[lo, hi], capsize=2, color=ARM_COLORS[arm],
                label=arm, error_kw={"elinewidth": 0.8},
            )  # fmt: skip
        if key == "success":
            ax.axhline(0.95, color="k", lw=0.8, ls="--", label="target 95%")
            ax.set_ylim(0, 1.05)
        ax.set_ylabel(f"{label}\ngait noise x{noise:g}", fontsize=8)
        ax.grid(axis="y", alpha=0.3)
    axes[-1][0].set_xticks(range(len(worlds)), worlds, rotation=30, ha="right", fontsize=8)
    axes[0][0].legend(fontsize=7, loc="lower left", ncol=len(arms) + 1)
    lo_runs, hi_runs = min(r["runs"] for r in rows), max(r["runs"] for r in rows)
    runs = f"{lo_runs}" if lo_runs == hi_runs else f"{lo_runs}-{hi_runs}"
    fig.suptitle(
        "aware: libraries per surface, identification on; one: the default surface's "
        f"library; truth: told the true surface\n{runs} runs a bar, 95% intervals",
        fontsize=9,
    )
    return save_figure(fig, path)
