"""The synthesis figure: the learned edges, and where every solved gait takes the robot.

Left: every usable edge's mean translation (dx, dy in cm, body frame of its start state),
coloured by its mean rotation, the edges of T1 and R ringed. Right: the predicted path of
every solved gait over ``cycles`` cycles from the origin (SE(2) products of its predicted
per-cycle motion); the library's R and T1..TN bold and labelled, the other directions thin.
In ``discover_figure`` a rotation gait also draws its heading after each cycle (arrows), so
a turn in place is seen.
"""

from __future__ import annotations

import numpy as np

from agents.gaits.synthesis import Synthesis, cycle_edges
from common import se2
from common.figures import new_figure
from common.primitives import Primitives

__all__ = ["synthesis_figure", "discover_figure", "edges_panel"]

_LIB_COLORS = {"R": "#8c3296", "T1": "#1e5ac8", "T2": "#28aa3c", "T3": "#ff8c00", "T4": "#dc2828"}


def synthesis_figure(result: Synthesis, prims: Primitives, cycles: int = 10):
    """A matplotlib Figure of the module doc (save it with common.figures.save_figure)."""
    fig = new_figure(11, 5)
    ax_e, ax_g = fig.subplots(1, 2)
    edges_panel(fig, ax_e, result, prims)
    for g in result.gaits:
        xy = _path(g.mean, cycles)
        if g.label:
            c = _LIB_COLORS.get(g.label, "k")
            ax_g.plot(xy[:, 0], xy[:, 1], "-o", color=c, lw=2, ms=3,
                      label=f"{g.label} {' '.join(map(str, g.states))}")  # fmt: skip
        else:
            ax_g.plot(xy[:, 0], xy[:, 1], "-", color="0.6", lw=0.8)
            ax_g.annotate(g.name, xy[-1], fontsize=6, color="0.4")
    _paths_axes(ax_g, f"predicted paths, {cycles} cycles (grey: the other problems)")
    return fig


def edges_panel(fig, ax, result: Synthesis, prims: Primitives) -> None:
    """Every usable edge's mean translation coloured by its rotation, T1's and R's ringed."""
    used = prims.n >= 2
    m = prims.mean[used]
    sc = ax.scatter(m[:, 0] * 100, m[:, 1] * 100, c=np.degrees(m[:, 2]), s=12, cmap="coolwarm")
    fig.colorbar(sc, ax=ax, label="edge rotation (deg)")
    for label in ("T1", "R"):
        e = cycle_edges(result.by_label(label).states, prims.n_states)
        ax.scatter(prims.mean[e, 0] * 100, prims.mean[e, 1] * 100, s=70, facecolors="none",
                   edgecolors=_LIB_COLORS[label], linewidths=1.5, label=f"edges of {label}")  # fmt: skip
    ax.axhline(0, color="0.8", lw=0.5)
    ax.axvline(0, color="0.8", lw=0.5)
    ax.set_xlabel("dx (cm)")
    ax.set_ylabel("dy (cm)")
    ax.set_title(f"{int(used.sum())} learned edges (mean, body frame)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)


def _path(motion, cycles: int) -> np.ndarray:
    """(cycles + 1, 2) cm: the positions after each cycle of ``motion`` from the origin."""
    return _poses(motion, cycles)[:, :2] * 100


def _poses(motion, cycles: int) -> np.ndarray:
    """(cycles + 1, 3): the poses (m, m, rad) after each cycle of ``motion``."""
    pose = se2.identity()
    path = [pose]
    for _ in range(cycles):
        pose = se2.compose(pose, motion)
        path.append(pose)
    return np.array(path)


def _headings(ax, motion, cycles: int, color, length: float, dashed: bool) -> None:
    """The heading after each cycle as an arrow from the position: a rotation gait barely
    moves, so its path alone would draw as a dot."""
    p = _poses(motion, cycles)
    ax.quiver(p[:, 0] * 100, p[:, 1] * 100, np.cos(p[:, 2]) * length, np.sin(p[:, 2]) * length,
              color=color, angles="xy", scale_units="xy", scale=1, width=0.004,
              alpha=0.5 if dashed else 0.9, linestyle="--" if dashed else "-")  # fmt: skip


def _paths_axes(ax, title: str) -> None:
    ax.plot([0], [0], "k+", ms=10)
    ax.set_xlabel("x (cm)")
    ax.set_ylabel("y (cm)")
    ax.set_title(title)
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(loc="best", fontsize=8)


def discover_figure(result: Synthesis, prims: Primitives, library, true=None, cycles: int = 10):
    """``terresoro gaits discover``'s figure: the learned edges; the library's gaits over
    ``cycles`` cycles, predicted by synthesis (dashed) and as measured (solid, from
    ``library``, a GaitLibrary); with ``true`` (the sim's true primitives) the learned means
    against them in standard errors (the true spread over sqrt(n))."""
    fig = new_figure(16 if true is not None else 11, 5)
    axes = fig.subplots(1, 3 if true is not None else 2)
    edges_panel(fig, axes[0], result, prims)
    ax = axes[1]
    reach = max(float(np.abs(_path(library[lb].mean, cycles)).max()) for lb in result.labels)
    for k, label in enumerate(result.labels):
        g, c = result.by_label(label), _LIB_COLORS.get(label, f"C{k}")
        pred = _path(g.mean, cycles)
        ax.plot(pred[:, 0], pred[:, 1], "--", color=c, lw=1.2)
        m = library[label]
        meas = _path(m.mean, cycles)
        text = f"{label} {' '.join(map(str, g.states))} ({m.cycles_measured} cycles)"
        if g.kind == "rotation":
            # R turns in place: its heading after each cycle, predicted and measured.
            ln = 0.12 * max(reach, 1.0)
            _headings(ax, g.mean, cycles, c, ln, dashed=True)
            _headings(ax, m.mean, cycles, c, ln, dashed=False)
            text += f", {np.degrees(m.mean[2]):.1f} deg a cycle (arrows: heading)"
        ax.plot(meas[:, 0], meas[:, 1], "-o", color=c, lw=2, ms=3, label=text)
    _paths_axes(ax, f"the library over {cycles} cycles:\nmeasured (solid), predicted (dashed)")
    if true is not None:
        ok = (prims.n > 0) & (true.n > 0)
        sd = np.sqrt(np.diagonal(true.cov, axis1=1, axis2=2))[ok]
        z = (prims.mean[ok] - true.mean[ok]) / (sd / np.sqrt(prims.n[ok, None]))
        within = float(np.all(np.abs(z) < 3, axis=1).mean())
        ax = axes[2]
        bins = np.linspace(-5, 5, 41)
        for k, (name, col) in enumerate(
            zip(("dx", "dy", "dtheta"), ("C0", "C1", "C2"), strict=True)
        ):
            ax.hist(np.clip(z[:, k], -5, 5), bins=bins, histtype="step", color=col, lw=1.5,
                    label=name, density=True)  # fmt: skip
        x = np.linspace(-5, 5, 201)
        ax.plot(x, np.exp(-0.5 * x**2) / np.sqrt(2 * np.pi), "k--", lw=1, label="N(0, 1)")
        ax.axvline(-3, color="0.6", lw=0.8)
        ax.axvline(3, color="0.6", lw=0.8)
        ax.set_xlabel("learned - true mean, in standard errors")
        ax.set_ylabel("density")
        ax.set_title(f"learned against the sim's true means:\n{within:.1%} of {int(ok.sum())} "
                     "edges within 3 standard errors")  # fmt: skip
        ax.legend(loc="upper right", fontsize=8)
    return fig
