"""The synthesis figure: the learned edges, and where every solved gait takes the robot.

Left: every usable edge's mean translation (dx, dy in cm, body frame of its start state),
coloured by its mean rotation, the edges of T1 and R ringed. Right: the predicted path of
every solved gait over ``cycles`` cycles from the origin (SE(2) products of its predicted
per-cycle motion); the library's R and T1..T4 bold and labelled, the other directions thin.
"""

from __future__ import annotations

import numpy as np

from agents.gaits.synthesis import Synthesis, cycle_edges
from common import se2
from common.figures import new_figure
from common.primitives import Primitives

__all__ = ["synthesis_figure"]

_LIB_COLORS = {"R": "#8c3296", "T1": "#1e5ac8", "T2": "#28aa3c", "T3": "#ff8c00", "T4": "#dc2828"}


def synthesis_figure(result: Synthesis, prims: Primitives, cycles: int = 10):
    """A matplotlib Figure of the module doc (save it with common.figures.save_figure)."""
    fig = new_figure(11, 5)
    ax_e, ax_g = fig.subplots(1, 2)
    used = prims.n >= 2
    m = prims.mean[used]
    sc = ax_e.scatter(m[:, 0] * 100, m[:, 1] * 100, c=np.degrees(m[:, 2]), s=12, cmap="coolwarm")
    fig.colorbar(sc, ax=ax_e, label="edge rotation (deg)")
    for label in ("T1", "R"):
        e = cycle_edges(result.by_label(label).states)
        ax_e.scatter(prims.mean[e, 0] * 100, prims.mean[e, 1] * 100, s=70, facecolors="none",
                     edgecolors=_LIB_COLORS[label], linewidths=1.5, label=f"edges of {label}")  # fmt: skip
    ax_e.axhline(0, color="0.8", lw=0.5)
    ax_e.axvline(0, color="0.8", lw=0.5)
    ax_e.set_xlabel("dx (cm)")
    ax_e.set_ylabel("dy (cm)")
    ax_e.set_title(f"{int(used.sum())} learned edges (mean, body frame)")
    ax_e.set_aspect("equal", adjustable="datalim")
    ax_e.legend(loc="best", fontsize=8)
    for g in result.gaits:
        pose = se2.identity()
        path = [pose]
        for _ in range(cycles):
            pose = se2.compose(pose, g.mean)
            path.append(pose)
        xy = np.array(path)[:, :2] * 100
        if g.label:
            c = _LIB_COLORS.get(g.label, "k")
            ax_g.plot(xy[:, 0], xy[:, 1], "-o", color=c, lw=2, ms=3,
                      label=f"{g.label} {' '.join(map(str, g.states))}")  # fmt: skip
        else:
            ax_g.plot(xy[:, 0], xy[:, 1], "-", color="0.6", lw=0.8)
            ax_g.annotate(g.name, xy[-1], fontsize=6, color="0.4")
    ax_g.plot([0], [0], "k+", ms=10)
    ax_g.set_xlabel("x (cm)")
    ax_g.set_ylabel("y (cm)")
    ax_g.set_title(f"predicted paths, {cycles} cycles (grey: the other problems)")
    ax_g.set_aspect("equal", adjustable="datalim")
    ax_g.legend(loc="best", fontsize=8)
    return fig
