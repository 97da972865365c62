"""Cost map C(x, y): high at obstacles, decaying radially, occupied above a threshold.

Paper, Sec. "Trajectory Planning": the obstacle scenario is transcribed to a grid world cost
map ``C(x, y)``; obstacle locations have high cost that falls off radially with distance, a
tunable parameter governs how quickly it decays (and so effectively dilates the obstacles),
and cells are *occupied* where the cost exceeds a threshold. The occupied set is the
configuration space of a point robot.

Here ``C = exp(-d / L)`` with ``d`` the Euclidean distance (m) from a cell centre to the
nearest obstacle cell (the floor's edge counts as an obstacle) and ``L`` the decay length, so
``C = 1`` on obstacles and a cell is occupied where ``C > threshold``, i.e. closer than
``L * ln(1 / threshold)`` to an obstacle. With the defaults (L = 50 mm, threshold = e^-1)
that clearance is 50 mm, the authors' obstacle dilation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from common.world import WorldMap

__all__ = ["CostMap", "build_costmap", "rasterize", "MAX_CELLS"]

# A bad world (or resolution) must not exhaust memory: 16M cells is 20 m x 20 m at 5 mm.
MAX_CELLS = 16_000_000


@dataclass
class CostMap:
    """A cost map on a grid of ``resolution`` m cells, row 0 at y = ``origin_y`` (bottom).

    ``cost`` is C(x, y) in [0, 1]; ``obstacle`` marks the world's obstacle cells themselves
    (off the floor included when looked up); ``occupied`` the configuration-space obstacles
    (``cost > threshold``).
    """

    cost: np.ndarray  # (H, W) float
    obstacle: np.ndarray  # (H, W) bool: inside an obstacle (no dilation)
    occupied: np.ndarray  # (H, W) bool: cost > threshold
    resolution: float
    threshold: float
    decay_length: float
    origin_x: float = 0.0
    origin_y: float = 0.0

    @property
    def shape(self) -> tuple[int, int]:
        return self.cost.shape

    @property
    def clearance(self) -> float:
        """Distance (m) from an obstacle below which a cell is occupied."""
        return self.decay_length * math.log(1.0 / self.threshold)

    def cell_of(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """(row, col) integer indices of points (may be outside the grid)."""
        col = np.floor((np.asarray(x, dtype=float) - self.origin_x) / self.resolution)
        row = np.floor((np.asarray(y, dtype=float) - self.origin_y) / self.resolution)
        return row.astype(np.int64), col.astype(np.int64)

    def inside(self, row, col) -> np.ndarray:
        h, w = self.cost.shape
        return (row >= 0) & (row < h) & (col >= 0) & (col < w)

    def cost_at(self, x, y) -> np.ndarray:
        """C at points; 1 (an obstacle) off the grid."""
        row, col = self.cell_of(x, y)
        ok = self.inside(row, col)
        out = np.ones(np.shape(row))
        out[ok] = self.cost[row[ok], col[ok]]
        return out

    def occupied_at(self, x, y, threshold: float | None = None) -> np.ndarray:
        """Whether points fall in occupied cells (``cost > threshold``); off the grid is."""
        thr = self.threshold if threshold is None else threshold
        return self.cost_at(x, y) > thr

    def obstacle_at(self, x, y) -> np.ndarray:
        """Whether points fall in an obstacle cell itself (no dilation) or off the grid."""
        row, col = self.cell_of(x, y)
        ok = self.inside(row, col)
        out = np.ones(np.shape(row), dtype=bool)
        out[ok] = self.obstacle[row[ok], col[ok]]
        return out

    def margin(self) -> np.ndarray:
        """(H, W) distance (m) of each cell beyond the occupied boundary, ``d - clearance``
        with ``d = -L ln C`` (negative in occupied cells); computed once."""
        m = getattr(self, "_margin", None)
        if m is None:
            with np.errstate(divide="ignore"):
                m = -self.decay_length * np.log(self.cost) - self.clearance
            self._margin = m
        return m

    def margin_at(self, x, y) -> np.ndarray:
        """:meth:`margin` at points; minus the clearance (an obstacle) off the grid."""
        row, col = self.cell_of(x, y)
        ok = self.inside(row, col)
        out = np.full(np.shape(row), -self.clearance)
        out[ok] = self.margin()[row[ok], col[ok]]
        return out

    def centre_of(self, row, col) -> tuple[np.ndarray, np.ndarray]:
        """World coordinates of cell centres."""
        x = self.origin_x + (np.asarray(col) + 0.5) * self.resolution
        y = self.origin_y + (np.asarray(row) + 0.5) * self.resolution
        return x, y


def rasterize(world: WorldMap, resolution: float) -> np.ndarray:
    """Obstacle cells of the floor, (H, W) bool, bottom row first: a cell is an obstacle
    when its centre lies in a rectangle or an occupied grid cell. The same cells as
    :meth:`common.world.WorldMap.rasterize`, testing each rectangle only over its bounding
    box (several times faster for the shipped worlds)."""
    nx = max(1, int(math.ceil(world.width / resolution)))
    ny = max(1, int(math.ceil(world.height / resolution)))
    occ = np.zeros((ny, nx), dtype=bool)
    for ob in world.obstacles:
        c = ob.corners()
        # Cells whose centres (j + 0.5) * res can fall inside the corners' bounding box.
        j0 = max(0, int(math.floor(c[:, 0].min() / resolution - 0.5)))
        j1 = min(nx, int(math.ceil(c[:, 0].max() / resolution + 0.5)) + 1)
        i0 = max(0, int(math.floor(c[:, 1].min() / resolution - 0.5)))
        i1 = min(ny, int(math.ceil(c[:, 1].max() / resolution + 0.5)) + 1)
        if j1 <= j0 or i1 <= i0:
            continue
        xs = (np.arange(j0, j1) + 0.5) * resolution
        ys = (np.arange(i0, i1) + 0.5) * resolution
        occ[i0:i1, j0:j1] |= ob.contains(xs[None, :], ys[:, None])
    if world.grid is not None:
        xs, ys = np.meshgrid((np.arange(nx) + 0.5) * resolution, (np.arange(ny) + 0.5) * resolution)
        occ |= world.grid.contains(xs, ys)
    return occ


def build_costmap(
    world: WorldMap,
    resolution: float = 0.005,
    decay_length: float = 0.05,
    threshold: float = math.exp(-1.0),
) -> CostMap:
    """Rasterize ``world`` at ``resolution`` m per cell and compute C(x, y) = exp(-d / L).

    Raises ValueError naming the parameter when one is out of range.
    """
    if not (resolution > 0 and math.isfinite(resolution)):
        raise ValueError(f"cost map resolution must be > 0 m, got {resolution}")
    if not (decay_length > 0 and math.isfinite(decay_length)):
        raise ValueError(f"cost map decay_length must be > 0 m, got {decay_length}")
    if not 0.0 < threshold < 1.0:
        raise ValueError(f"cost map occupied_threshold must be in (0, 1), got {threshold}")
    cells = math.ceil(world.width / resolution) * math.ceil(world.height / resolution)
    if cells > MAX_CELLS:
        raise ValueError(
            f"world {world.name!r} of {world.width:g} x {world.height:g} m at {resolution:g} m "
            f"per cell needs {cells} cells, over the limit of {MAX_CELLS}"
        )
    obstacle = rasterize(world, resolution)
    # The floor's edge is an obstacle: pad by one obstacle cell on every side so the distance
    # transform sees it, then crop.
    padded = np.pad(~obstacle, 1, mode="constant", constant_values=False)
    d = ndimage.distance_transform_edt(padded)[1:-1, 1:-1] * resolution
    # Distances are measured between cell centres; a free cell touching an obstacle cell is at
    # one cell, i.e. its centre lies half a cell from the obstacle's edge.
    d = np.maximum(d - 0.5 * resolution, 0.0)
    d[obstacle] = 0.0
    cost = np.exp(-d / decay_length)
    return CostMap(
        cost=cost,
        obstacle=obstacle,
        occupied=cost > threshold,
        resolution=resolution,
        threshold=threshold,
        decay_length=decay_length,
        origin_x=0.0,
        origin_y=0.0,
    )
