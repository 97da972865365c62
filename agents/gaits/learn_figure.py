"""The learning figure (``terresoro gaits learn --png FIG``): what the trials say per edge.

Left: every learned edge's mean translation (dx, dy in cm, body frame of its start state)
with one standard deviation over the trials as bars, coloured by its mean rotation. Middle:
each trial's rotation per edge against the other trials' mean for that edge; a trial that
agrees lies on the diagonal, one left out (grey crosses) does not. Right: the same for the
translation along x and along y (the body frame's sideways step, where a gait that drifts
shows). The legend gives each trial's agreement score.
"""

from __future__ import annotations

import warnings

import numpy as np

from common.figures import new_figure
from common.primitives import Primitives

__all__ = ["learn_figure"]


def learn_figure(prim: Primitives):
    """A matplotlib Figure of the module doc (save it with common.figures.save_figure)."""
    fig = new_figure(20, 5)
    ax_e, ax_t, ax_x, ax_y = fig.subplots(1, 4)
    ok = prim.n > 0
    m = prim.mean[ok]
    sd = np.sqrt(np.nan_to_num(np.diagonal(prim.cov[ok], axis1=1, axis2=2)))
    ax_e.errorbar(m[:, 0] * 100, m[:, 1] * 100, xerr=sd[:, 0] * 100, yerr=sd[:, 1] * 100,
                  fmt="none", ecolor="0.75", lw=0.6, zorder=1)  # fmt: skip
    sc = ax_e.scatter(m[:, 0] * 100, m[:, 1] * 100, c=np.degrees(m[:, 2]), s=12,
                      cmap="coolwarm", zorder=2)  # fmt: skip
    fig.colorbar(sc, ax=ax_e, label="edge rotation (deg)")
    ax_e.axhline(0, color="0.85", lw=0.5)
    ax_e.axvline(0, color="0.85", lw=0.5)
    ax_e.set_xlabel("dx (cm)")
    ax_e.set_ylabel("dy (cm)")
    ax_e.set_title(f"{int(ok.sum())} edges: mean and 1 sd over trials (body frame)")
    ax_e.set_aspect("equal", adjustable="datalim")
    samples = prim.all_samples if prim.all_samples is not None else prim.samples
    if samples is not None and len(samples) >= 2:
        panels = ((ax_t, 2, 180 / np.pi, "deg"), (ax_x, 0, 100.0, "cm"), (ax_y, 1, 100.0, "cm"))
        for ax, axis, scale, unit in panels:
            _trials_against_others(ax, samples, prim.trials, axis, scale)
            name = ("dx", "dy", "dtheta")[axis]
            ax.set_xlabel(f"{name}, mean of the other trials ({unit})")
            ax.set_ylabel(f"{name}, this trial ({unit})")
            ax.set_title(f"each trial against the others: {name}")
    return fig


def _trials_against_others(ax, samples, trials, axis: int, scale: float) -> None:
    s = np.asarray(samples, dtype=float)
    lim = np.nanmax(np.abs(s[:, :, axis])) * scale if np.isfinite(s).any() else 1.0
    ax.plot([-lim, lim], [-lim, lim], color="0.8", lw=0.8, zorder=0)
    for k in range(len(s)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)  # edges no other trial has
            others = np.nanmean(np.delete(s, k, axis=0), axis=0)
        info = trials[k] if k < len(trials) else {}
        used = info.get("used", True)
        label = f"{info.get('source', k)}"
        if "agreement" in info:
            label += f" ({info['agreement']:.2f})"
        if not used:
            label += ", left out"
        ax.scatter(others[:, axis] * scale, s[k, :, axis] * scale, s=8 if used else 14,
                   marker="o" if used else "x", color=None if used else "0.5",
                   alpha=0.6 if used else 0.9, label=label)  # fmt: skip
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="upper left", fontsize=7)
