"""Cost-to-go C_go(x, y; x_goal) by an expanding wavefront over the free cells.

Paper, Sec. "Trajectory Planning": for a goal position ``x_goal`` the cost-to-go across the
grid world is computed with an expanding wavefront. Here the wavefront runs on the
8-connected graph of free cells (edge length one cell or sqrt(2) cells, in metres), outward
from the goal's cell, as Dijkstra's algorithm: walked in place in C where a compiler is at
hand (:mod:`agents.planner.grid_dijkstra`), else on the graph stored for SciPy's
``csgraph``, with the same result to the bit; cells the front never reaches (walled off, or
occupied) have C_go = inf.

:class:`Wavefront` keeps the free-cell graph of one cost map and the C_go of the last goal
cells it was asked for, so re-planning with the same map and goal costs one table lookup.

On a floor of several surfaces (issue 22) a slow surface costs more per metre: with a
per-cell ``slowness`` (``v_max / v_s``, :meth:`agents.planner.surface_map.SurfaceMap.slowness`)
an edge between cells a and b weighs ``length * (s_a + s_b) / 2``, so C_go is the time to the
goal at the fastest surface's speed, in metres. Without it (one surface) the graph is the
paper's, bit for bit.
"""

from __future__ import annotations

import math
from collections import OrderedDict

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import dijkstra

from agents.planner import grid_dijkstra
from agents.planner.costmap import CostMap

__all__ = ["Wavefront", "free_graph"]

_SQRT2 = math.sqrt(2.0)


def _shifted(d: int, n: int) -> tuple[slice, slice]:
    """Slices (a, b) with b = a shifted by ``d`` along an axis of length ``n``."""
    return (slice(0, n - d), slice(d, n)) if d >= 0 else (slice(-d, n), slice(0, n + d))


def free_graph(
    free: np.ndarray, resolution: float, slowness: np.ndarray | None = None
) -> sp.csr_matrix:
    """The 8-connected graph of ``free`` cells (node = row * W + col), edge weights in m,
    times the mean ``slowness`` (H, W) of the edge's two cells when given.

    Only four of the eight directions are stored; the search treats the graph as undirected.
    """
    h, w = free.shape
    idx = np.arange(h * w, dtype=np.int32).reshape(h, w)
    rows, cols, weights = [], [], []
    for di, dj, length in ((0, 1, 1.0), (1, 0, 1.0), (1, 1, _SQRT2), (1, -1, _SQRT2)):
        ra, rb = _shifted(di, h)
        ca, cb = _shifted(dj, w)
        ok = (free[ra, ca] & free[rb, cb]).ravel()
        rows.append(idx[ra, ca].ravel()[ok])
        cols.append(idx[rb, cb].ravel()[ok])
        if slowness is None:
            weights.append(np.full(int(ok.sum()), length * resolution))
        else:
            mean = 0.5 * (slowness[ra, ca] + slowness[rb, cb]).ravel()[ok]
            weights.append(length * resolution * mean)
    r = np.concatenate(rows)
    c = np.concatenate(cols)
    wt = np.concatenate(weights)
    return sp.csr_matrix((wt, (r, c)), shape=(h * w, h * w))


class Wavefront:
    """Cost-to-go fields of one cost map, cached per goal cell (most recent ``keep``);
    ``slowness``: per-cell factor of a floor of several surfaces (module docstring);
    ``compiled``: use the compiled Dijkstra where it is available (False: SciPy's)."""

    def __init__(
        self,
        costmap: CostMap,
        keep: int = 4,
        slowness: np.ndarray | None = None,
        compiled: bool = True,
    ):
        self.costmap = costmap
        self.slowness = slowness
        self._free = ~costmap.occupied
        self._graph: sp.csr_matrix | None = None
        self._cache: OrderedDict[tuple[int, int], np.ndarray] = OrderedDict()
        self._keep = max(1, keep)
        self.computed = 0  # how many fields were computed (the rest came from the cache)
        self.compiled = compiled

    def goal_cell(self, goal_xy) -> tuple[int, int]:
        row, col = self.costmap.cell_of(goal_xy[0], goal_xy[1])
        return int(row), int(col)

    def goal_free(self, goal_xy) -> bool:
        """Whether the goal's cell is on the grid and free."""
        r, c = self.goal_cell(goal_xy)
        h, w = self._free.shape
        return 0 <= r < h and 0 <= c < w and bool(self._free[r, c])

    def _dijkstra(self, r: int, c: int) -> np.ndarray:
        """C_go from free cell (r, c): compiled when it can be, else SciPy's (the same
        doubles, :mod:`agents.planner.grid_dijkstra`)."""
        res = self.costmap.resolution
        if self.compiled and grid_dijkstra.available():
            return grid_dijkstra.grid_dijkstra(
                self._free, (r, c), 1.0 * res, _SQRT2 * res, self.slowness
            )
        h, w = self._free.shape
        if self._graph is None:
            self._graph = free_graph(self._free, res, self.slowness)
        field = dijkstra(self._graph, directed=False, indices=r * w + c).reshape(h, w)
        field[~self._free] = np.inf
        return field

    def cost_to_go(self, goal_xy) -> np.ndarray:
        """C_go (m) of every cell to the goal's cell: (H, W), inf where unreachable.

        All inf when the goal's cell is occupied or off the grid.
        """
        key = self.goal_cell(goal_xy)
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        h, w = self._free.shape
        r, c = key
        if not (0 <= r < h and 0 <= c < w) or not self._free[r, c]:
            field = np.full((h, w), np.inf)
        else:
            field = self._dijkstra(r, c)
        field.flags.writeable = False
        self.computed += 1
        self._cache[key] = field
        while len(self._cache) > self._keep:
            self._cache.popitem(last=False)
        return field
