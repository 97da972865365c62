"""One expansion of the gait lattice: every rotate-then-translate candidate from a pose.

Paper, Sec. "Trajectory Synthesis": from the expansion pose ``g^expand`` the candidates end at

    g(n_R, i, n_T) = g^expand * g^R_{n_R} * g^{T_i}_{n_T},

their end points and the sub-sampled points along both segments are tested against the
occupied cells (a candidate with a sample in collision is discarded), and the cost-to-go
``C_go`` is read at each collision-free end. The sample points relative to ``g^expand`` come
from :class:`agents.planner.lattice.Primitives` and are only transformed here.

Risk mode adds the chance constraint (:class:`Chance`): a sample with a positive ellipse
radius is blocked also where its distance beyond the occupied boundary, less that radius,
is below the least slack allowed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from agents.planner.costmap import CostMap
from common import se2

if TYPE_CHECKING:
    from agents.planner.lattice import Primitives

__all__ = ["Expansion", "Chance", "expand"]


@dataclass
class Expansion:
    """The candidates of one expansion: end poses (A, d, N_T, 3), which are valid, C_go."""

    pose: np.ndarray
    ends: np.ndarray
    valid: np.ndarray
    cgo: np.ndarray
    paths: np.ndarray | None = None  # (A, d, N_T*k, 2) world points (record only)
    rot_paths: np.ndarray | None = None
    prim: Primitives | None = None  # the lattice table (its surface's) that made it


@dataclass
class Chance:
    """Risk mode's sample test: radii (m) of the rotation and translation samples' ellipse
    circles, the distance beyond the occupied boundary of every cell, and the least slack
    (distance beyond the boundary minus radius) a sample may have."""

    rot: np.ndarray
    trans: np.ndarray
    margin: np.ndarray
    slack_min: float


def expand(
    g: np.ndarray,
    prim: Primitives,
    costmap: CostMap,
    cgo: np.ndarray,
    threshold: float,
    record: bool,
    chance: Chance | None = None,
) -> Expansion:
    """Every candidate of the expansion pose ``g`` (``g^expand``): its end pose
    ``g(n_R, i, n_T) = g^expand * g^R_{n_R} * g^{T_i}_{n_T}`` (``prim``'s table, transformed),
    whether it is collision-free (its end and the sub-samples along both segments outside
    the cells costing more than ``threshold``, and in risk mode outside ``chance``), and its
    cost-to-go ``C_go`` (``cgo``; infinite where not collision-free). ``record`` keeps the
    sample points in world coordinates for drawing."""
    c, s = math.cos(g[2]), math.sin(g[2])
    cost = costmap.cost
    h, w = cost.shape
    res = costmap.resolution
    ox, oy = costmap.origin_x, costmap.origin_y

    def blocked(px, py, extent=None):
        col = np.floor((px - ox) / res).astype(np.int64)
        row = np.floor((py - oy) / res).astype(np.int64)
        inside = (row >= 0) & (row < h) & (col >= 0) & (col < w)
        out = np.ones(px.shape, dtype=bool)
        out[inside] = cost[row[inside], col[inside]] > threshold
        if extent is not None:
            # The chance constraint on top of the paper's test: only where a sample has a
            # positive radius, so zero covariance leaves the paper's test exactly.
            ri, ci = row[inside], col[inside]
            e = extent[inside]
            out[inside] |= (e > 0) & (chance.margin[ri, ci] - e < chance.slack_min)
        return out, row, col, inside

    rx = g[0] + c * prim.rot[..., 0] - s * prim.rot[..., 1]
    ry = g[1] + s * prim.rot[..., 0] + c * prim.rot[..., 1]
    rot_hit, _, _, _ = blocked(rx, ry, None if chance is None else chance.rot)
    rot_hit = rot_hit.any(axis=1)
    if prim.n_r[0] == 0:
        rot_hit[0] = False  # n_R = 0 has no rotation segment
    tr = prim.trans
    tx = g[0] + c * tr[..., 0] - s * tr[..., 1]
    ty = g[1] + s * tr[..., 0] + c * tr[..., 1]
    hit, row, col, inside = blocked(tx, ty, None if chance is None else chance.trans)
    hit = np.logical_or.accumulate(hit, axis=-1)[..., prim.end_index]  # (A, d, N_T)
    hit |= rot_hit[:, None, None]
    ei = prim.end_index
    erow, ecol, ein = row[..., ei], col[..., ei], inside[..., ei]
    values = np.full(erow.shape, np.inf)
    values[ein] = cgo[erow[ein], ecol[ein]]
    valid = ~hit & np.isfinite(values)
    ends = np.stack(
        [tx[..., ei], ty[..., ei], se2.wrap(g[2] + tr[..., ei, 2])],
        axis=-1,
    )
    exp = Expansion(pose=g, ends=ends, valid=valid, cgo=np.where(valid, values, np.inf), prim=prim)
    if record:
        exp.paths = np.stack([tx, ty], axis=-1)
        exp.rot_paths = np.stack([rx, ry], axis=-1)
    return exp
