"""World detection from one frame: pink obstacles -> occupancy grid, green cross -> goal.

Paper, Sec. "Localization": the same image mask that finds the markers finds the obstacles
(pink) and the target (green cross), so the planner can be fed from the camera alone. The
obstacle mask is warped straight into world coordinates: grid cell (row i, col j) centre
``(origin + (j + 0.5) res, origin + (i + 0.5) res)`` is projected through the calibration's
homography and sampled (``cv2.warpPerspective`` with the inverse map), rows bottom first as
:class:`common.messages.Grid` wants. The goal is the centroid of the largest green blob.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from agents.camera.calibration import Calibration
from common.world import Grid, WorldMap

__all__ = ["detect_world"]


def detect_world(image: np.ndarray, cal: Calibration, cfg, *, name: str = "camera") -> WorldMap:
    """A :class:`common.world.WorldMap` of the floor seen in ``image`` (BGR)."""
    res = float(getattr(cfg, "world_resolution", 0.005))
    if res <= 0:
        raise ValueError(f"camera.world_resolution must be > 0 m, got {res}")
    undist = image
    if cal.K is not None and cal.dist is not None and np.any(cal.dist):
        undist = cv2.undistort(image, cal.K, cal.dist)
    hsv = cv2.cvtColor(undist, cv2.COLOR_BGR2HSV)
    obst = cv2.inRange(
        hsv, np.array(cfg.obstacle_hsv_low, np.uint8), np.array(cfg.obstacle_hsv_high, np.uint8)
    )
    obst = cv2.morphologyEx(obst, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    width, height = cal.floor_size()
    nx, ny = max(1, math.ceil(width / res)), max(1, math.ceil(height / res))
    G = np.array([[res, 0, 0.5 * res], [0, res, 0.5 * res], [0, 0, 1.0]])
    warped = cv2.warpPerspective(
        obst, cal.H @ G, (nx, ny), flags=cv2.INTER_NEAREST | cv2.WARP_INVERSE_MAP
    )
    grid = Grid(warped > 127, res, 0.0, 0.0)
    goal = None
    green = cv2.inRange(
        hsv, np.array(cfg.goal_hsv_low, np.uint8), np.array(cfg.goal_hsv_high, np.uint8)
    )
    n, _, stats, cents = cv2.connectedComponentsWithStats(green)
    if n > 1:
        k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        if stats[k, cv2.CC_STAT_AREA] >= 10:
            gx, gy = _to_world(cal, cents[k])
            goal = (float(gx), float(gy))
    return WorldMap(name=name, width=width, height=height, grid=grid, goal=goal)


def _to_world(cal: Calibration, px) -> np.ndarray:
    # The image was undistorted above, so only the homography applies.
    q = cal.H_inv @ np.array([px[0], px[1], 1.0])
    return q[:2] / q[2]
