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
import threading
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from agents.planner import excess_time
from agents.planner.costmap import CostMap

if TYPE_CHECKING:
    from agents.planner.lattice import Primitives

__all__ = ["Expansion", "Chance", "SearchGrid", "expand"]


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
    # across surfaces: C_go + the time the candidate's path loses on slower surfaces than
    # the one it is predicted on (None: one surface, C_go alone ranks the candidates)
    score: np.ndarray | None = None
    # whether every valid candidate's score is finite (known so where no surface has speed
    # 0; False: not known, best-first looks)
    finite: bool = False


@dataclass
class Chance:
    """Risk mode's sample test: radii (m) of the rotation and translation samples' ellipse
    circles, the distance beyond the occupied boundary of every cell, and the least slack
    (distance beyond the boundary minus radius) a sample may have."""

    rot: np.ndarray
    trans: np.ndarray
    margin: np.ndarray
    slack_min: float
    _flat: np.ndarray | None = None

    def flat(self) -> np.ndarray:
        """The radii of every sample, rotation samples then translation samples (the
        order of :attr:`Primitives.points_x`)."""
        if self._flat is None:
            self._flat = np.concatenate([self.rot.ravel(), self.trans.ravel()])
        return self._flat


class SearchGrid:
    """What one search reads per sample, as flat tables padded by one cell on every side so
    that a point off the grid lands on the border (blocked, C_go infinite) without a mask:
    whether a cell is blocked (cost above the search's threshold), its C_go and, in risk
    mode, its margin. The tables are kept with the cost map (per threshold, per C_go field),
    so a re-plan with the same world and goal builds none of them."""

    def __init__(
        self,
        costmap: CostMap,
        cgo: np.ndarray,
        threshold: float,
        risk: bool,
        slowness: np.ndarray | None = None,
    ):
        h, w = costmap.shape
        self._costmap = costmap
        self.h, self.w, self.stride = h, w, w + 2
        self.res = costmap.resolution
        self.ox, self.oy = costmap.origin_x, costmap.origin_y
        self.blocked = _padded(
            costmap,
            ("blocked", threshold),
            lambda: np.pad(costmap.cost > threshold, 1, constant_values=True).ravel(),
        )
        self.cgo = _padded(
            costmap, ("cgo", id(cgo)), lambda: np.pad(cgo, 1, constant_values=np.inf).ravel(), cgo
        )
        self.slow = None  # per cell v_max / v_s of a floor of several surfaces
        self._slowness = slowness
        self._near: dict[int, np.ndarray] = {}  # id(table) -> near_slower at its reach
        self.slow_finite = False  # every factor finite: C_go + excess is where C_go is
        self._sums: dict[int, _ExcessSum] = {}  # id(table) -> what its excess reads
        if slowness is not None:
            self._slow = _padded(costmap, ("slow", id(slowness)), lambda: _Slow(slowness), slowness)
            self.slow = self._slow.padded
            self.slow_finite = self._slow.finite
        self.margin = None
        if risk:
            self.margin = _padded(
                costmap,
                ("margin",),
                lambda: np.pad(costmap.margin(), 1, constant_values=-np.inf).ravel(),
            )

    def near(self, prim: Primitives) -> np.ndarray:
        """Per padded cell, whether a cell slower than it lies within reach of ``prim``'s
        translation samples (:func:`near_slower` at ``floor(trans_reach / res + 1)``
        cells: a sample's cell is never further, chessboard, from its expansion's, and the
        clipping to the grid only brings cells closer). Kept with the cost map per radius."""
        hit = self._near.get(id(prim))
        if hit is None:
            slowness = self._slowness
            radius = math.floor(prim.trans_reach / self.res + 1.0)
            lv = self._slow.levels()  # the padded table's: its values are the field's
            levels = None if lv is None else lv[0]
            hit = _padded(
                self._costmap,
                ("near", id(slowness), radius),
                lambda: np.pad(near_slower(slowness, radius, levels), 1, mode="edge").ravel(),
                slowness,
            )
            self._near[id(prim)] = hit
        return hit

    def slow_levels(self) -> tuple[np.ndarray, np.ndarray] | None:
        """:func:`agents.planner.excess_time.levels_of` of the padded slowness (what the
        compiled excess sum reads), kept with the cost map."""
        return self._slow.levels()

    def excess_sum(self, prim: Primitives) -> _ExcessSum:
        """What this search reads for the excess time of ``prim``'s expansions."""
        hit = self._sums.get(id(prim))
        if hit is None:
            hit = self._sums[id(prim)] = _ExcessSum(self, prim)
        return hit

    def cells(self, px: np.ndarray, py: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """The flat padded index of each point's cell (the border off the grid), into
        ``out`` (``intp``) when given."""
        # Clipped and combined in floats (integers, exact below 2**53), converted once:
        # the same indices as in integers, with half the calls.
        col = np.floor((px - self.ox) / self.res)
        row = np.floor((py - self.oy) / self.res)
        np.maximum(col, -1.0, out=col)
        np.minimum(col, self.w, out=col)
        np.maximum(row, -1.0, out=row)
        np.minimum(row, self.h, out=row)
        row += 1.0
        row *= self.stride
        row += col
        row += 1.0
        if out is None:
            return row.astype(np.intp)
        out[...] = row  # the same conversion, into memory whose address is known
        return out


class _Slow:
    """A slowness field as the search reads it, kept with the cost map: padded like the
    other tables (``mode="edge"``), its levels for the compiled excess sum
    (:func:`.excess_time.levels_of`) and whether every factor is finite."""

    def __init__(self, slowness: np.ndarray):
        self.padded = np.pad(slowness, 1, mode="edge").ravel()
        self._levels = excess_time.levels_of(self.padded)
        if self._levels is not None:  # the levels are every value: finite when they are
            self.finite = bool(np.isfinite(self._levels[0]).all())
        else:
            self.finite = bool(np.isfinite(slowness).all())

    def levels(self):
        return self._levels


def _padded(costmap: CostMap, key: tuple, make, owner=None) -> np.ndarray:
    """A padded table of ``costmap``, made once (``owner``: the array it was made from,
    kept so that its ``id`` in the key stays its own)."""
    store = costmap.__dict__.setdefault("_padded", {})
    hit = store.get(key)
    if hit is None or hit[0] is not owner:
        if len(store) >= 16:
            store.clear()
        hit = store[key] = (owner, make())
    return hit[1]


def near_slower(slowness: np.ndarray, radius: int, levels=None) -> np.ndarray:
    """Per cell (H, W bool), whether a cell slower than it (``slowness`` above its own)
    lies within ``radius`` cells, chessboard distance. A step from a cell where none does,
    within its samples' reach, has no sample on a slower cell, so :func:`_excess` is 0
    there without reading a sample (issue 25). One maximum filter per surface speed;
    ``levels``: ``np.unique(slowness)`` when known."""
    out = np.zeros(slowness.shape, dtype=bool)
    levels = np.unique(slowness) if levels is None else levels
    for level in levels[:-1]:  # the slowest surface has none slower
        mine = slowness == level
        near = ndimage.maximum_filter(
            slowness > level, size=2 * radius + 1, mode="constant", cval=False
        )
        out[mine] = near[mine]
    return out


class _ExcessSum:
    """What one search reads for the excess time of one lattice table's expansions: the
    table's :meth:`SearchGrid.near`, and with the compiled sum (:mod:`.excess_time`) the
    kernel bound to the cell indices it reads (``cells``, which :func:`expand` fills) and
    the sums it writes (``out``). Those two are the thread's own (kept with the kernel),
    so that no two searches at once share them; a search uses them one expansion at a
    time."""

    def __init__(self, grid: SearchGrid, prim: Primitives):
        self.near = grid.near(prim)
        self.cells = self.out = self.sum = None
        bound = _bound(prim, grid, self.near)
        if bound is not None:
            self.cells, self.out, self.sum = bound


def _excess(g, prim: Primitives, grid: SearchGrid, cell: np.ndarray, xs: _ExcessSum):
    """Per candidate (A, d, N_T): the time, in metres at the fastest surface's speed, that
    its translation loses on cells slower than the one it starts from (and is predicted
    with): the sum over its samples of ``ds (s_cell - s_start)+``, ``ds`` the distance
    between consecutive samples as predicted. 0 when no sample is on a slower cell.
    ``cell``: every sample's cell (``xs.cells`` with the compiled sum)."""
    if xs.sum is not None:  # compiled, the near test too (expand calls it itself)
        return xs.out if xs.sum(g[0], g[1]) > 0 else 0.0
    col = min(max(math.floor((g[0] - grid.ox) / grid.res), -1), grid.w)
    row = min(max(math.floor((g[1] - grid.oy) / grid.res), -1), grid.h)
    at = (row + 1) * grid.stride + col + 1
    # No slower cell within the samples' reach (SearchGrid.near): the sum is 0
    if not xs.near[at]:
        return 0.0
    s0 = grid.slow[at]
    slow = grid.slow[cell[prim.n_rot_points :].reshape(prim.trans.shape[:3])]
    if slow.max() <= s0:
        return 0.0
    # In place on the gathered copy: the same operations element for element
    slow -= s0
    np.maximum(slow, 0.0, out=slow)
    slow *= prim.trans_ds
    np.cumsum(slow, axis=-1, out=slow)
    return slow[..., prim.end_index]


def _bound(prim: Primitives, grid: SearchGrid, near: np.ndarray):
    """(cells, out, sum): the compiled excess sum of ``prim``'s samples over the search's
    padded slowness, with its ``near`` table, bound to this thread's buffers (kept on the
    table per slowness array and near table, which the cost map keeps per world: a re-plan
    binds nothing); None where the sum cannot be compiled."""
    slow = grid.slow
    memo = prim.__dict__.setdefault("_excess_kernels", {})
    hit = memo.get(id(slow))
    if hit is None or hit[0] is not slow:
        kernel = None
        if excess_time.available():
            lv = grid.slow_levels()
            if lv is not None:
                kernel = excess_time.ExcessTime(*lv, prim.trans_ds, prim.options.samples)
        if len(memo) >= 4:  # a world's map and its variants; an old world's go
            memo.clear()
        hit = memo[id(slow)] = (slow, kernel, {})
    _, kernel, threads = hit
    if kernel is None:
        return None
    key = (threading.get_ident(), id(near))
    bound = threads.get(key)
    if bound is None or bound[0] is not near:
        cells = np.empty(prim.points_x.size, dtype=np.intp)
        out = np.empty(kernel.shape)
        # the translation samples' cells follow the rotation samples'
        geometry = (near, grid.ox, grid.oy, grid.res, grid.w, grid.h)
        bound = near, cells, out, kernel.bind(cells, prim.n_rot_points, out, geometry)
        if len(threads) >= 8:  # threads come and go: keep a few
            threads.clear()
        threads[key] = bound
    return bound[1:]


def expand(
    g: np.ndarray,
    prim: Primitives,
    grid: SearchGrid,
    record: bool,
    chance: Chance | None = None,
) -> Expansion:
    """Every candidate of the expansion pose ``g`` (``g^expand``): its end pose
    ``g(n_R, i, n_T) = g^expand * g^R_{n_R} * g^{T_i}_{n_T}`` (``prim``'s table, transformed),
    whether it is collision-free (its end and the sub-samples along both segments outside
    the cells costing more than the search's threshold, and in risk mode outside
    ``chance``), and its cost-to-go ``C_go`` (infinite where not collision-free), all read
    from ``grid``. ``record`` keeps the sample points in world coordinates for drawing."""
    c, s = math.cos(g[2]), math.sin(g[2])
    # Every sample of the rotation and translation segments at once (one transform, one
    # lookup): the same arithmetic per point as transforming each segment on its own.
    qx, qy = prim.points_x, prim.points_y
    px = g[0] + c * qx - s * qy
    py = g[1] + s * qx + c * qy
    xs = None if grid.slow is None else grid.excess_sum(prim)
    cell = grid.cells(px, py, None if xs is None else xs.cells)
    hit = grid.blocked[cell]
    if chance is not None:
        # The chance constraint on top of the paper's test: only where a sample has a
        # positive radius, so zero covariance leaves the paper's test exactly.
        e = chance.flat()
        hit |= (e > 0) & (grid.margin[cell] - e < chance.slack_min)
    m = prim.n_rot_points
    shape = prim.cand_shape  # (A, d, N_T)
    rot_hit = hit[:m].reshape(prim.rot.shape[:2]).any(axis=1)
    if prim.n_r[0] == 0:
        rot_hit[0] = False  # n_R = 0 has no rotation segment
    thit = hit[m:].reshape(prim.trans.shape[:3])
    thit = np.logical_or.accumulate(thit, axis=-1)[..., prim.end_index]  # (A, d, N_T)
    thit |= rot_hit[:, None, None]
    ends_at = prim.end_points  # the flat sample index of each candidate's end
    values = grid.cgo[cell[ends_at]].reshape(shape)
    valid = ~thit
    valid &= values < np.inf  # C_go is never NaN: finite is below inf
    ends = np.empty(shape + (3,))
    ends[..., 0] = px[ends_at].reshape(shape)
    ends[..., 1] = py[ends_at].reshape(shape)
    # se2.wrap(g[2] + dtheta), inlined (the same operations, without its checks)
    t = np.mod(g[2] + prim.end_theta + math.pi, 2.0 * math.pi)
    t -= math.pi
    ends[..., 2] = np.where(t <= -math.pi, t + 2.0 * math.pi, t)
    cgo = values
    cgo[~valid] = np.inf
    exp = Expansion(pose=g, ends=ends, valid=valid, cgo=cgo, prim=prim)
    if xs is not None:
        if xs.sum is not None:  # compiled, the near test too: the same sums (.excess_time)
            got = xs.sum(g[0], g[1])
            if got == -2:
                raise ValueError(f"expansion pose {g!r} is not a number")
            excess = xs.out if got > 0 else 0.0
        else:
            excess = _excess(g, prim, grid, cell, xs)
        # C_go + 0.0 is C_go (inf stays inf): the same values without a copy
        exp.score = exp.cgo if isinstance(excess, float) else exp.cgo + excess
        exp.finite = grid.slow_finite
    if record:
        tr = prim.trans
        exp.paths = np.stack([px[m:].reshape(tr.shape[:3]), py[m:].reshape(tr.shape[:3])], axis=-1)
        exp.rot_paths = np.stack(
            [px[:m].reshape(prim.rot.shape[:2]), py[:m].reshape(prim.rot.shape[:2])], axis=-1
        )
    return exp
