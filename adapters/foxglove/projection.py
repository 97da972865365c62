"""World metres on the floor -> pixels of the overhead camera, for image annotations.

Reads the camera's calibration file (format ``terresoro-camera-calibration``, written by
``terresoro camera calibrate``; ``worlds/sim_camera.json`` is the simulator's) through
:mod:`common.calibration_file`, the reader the camera uses: its floor homography, its lens
model when it has one, and the marker layout of the robot. Only the world -> pixel
direction is needed here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.calibration_file import DEFAULT_CALIBRATION, CalibrationError, read_calibration_file

__all__ = ["FloorProjection", "ProjectionError", "SIM_CALIBRATION", "load_projection"]

SIM_CALIBRATION = DEFAULT_CALIBRATION

# The view's name for the file's error: the same class as the camera's, so a bad file gives
# the same exception and text through either loader.
ProjectionError = CalibrationError


@dataclass
class FloorProjection:
    """Floor points (m) to image pixels for images of ``width`` x ``height``."""

    width: int
    height: int
    H: list[list[float]]  # world m -> undistorted pixels
    K: list[list[float]] | None = None
    dist: list[float] = field(default_factory=list)
    marker_layout: list[tuple[float, float]] = field(default_factory=list)
    path: str = ""

    def to_pixels(
        self, pts: Sequence[Sequence[float]], size: tuple[int, int] | None = None
    ) -> list[tuple[float, float]]:
        """Pixels (u, v) of floor points (x, y), for an image of ``size`` (width, height)
        when it differs from the calibration's (scaled: the same camera, resized)."""
        sx = sy = 1.0
        if size is not None and (size[0], size[1]) != (self.width, self.height):
            sx, sy = size[0] / self.width, size[1] / self.height
        (a, b, c), (d, e, f), (g, h, i) = self.H
        out = []
        for x, y in pts:
            w = g * x + h * y + i
            if abs(w) < 1e-12:
                w = 1e-12
            out.append(((a * x + b * y + c) / w, (d * x + e * y + f) / w))
        if self.K is not None and any(self.dist):
            out = self._distort(out)
        if sx != 1.0 or sy != 1.0:
            out = [(u * sx, v * sy) for u, v in out]
        return out

    def _distort(self, px: list[tuple[float, float]]) -> list[tuple[float, float]]:
        import cv2

        K = np.asarray(self.K, dtype=float)
        p = np.column_stack([np.asarray(px, dtype=float), np.ones(len(px))])
        n = p @ np.linalg.inv(K).T
        out, _ = cv2.projectPoints(n, np.zeros(3), np.zeros(3), K, np.asarray(self.dist, float))
        return [(float(u), float(v)) for u, v in out.reshape(-1, 2)]

    def markers(self, x: float, y: float, theta: float) -> list[tuple[float, float]]:
        """World positions of the robot's markers at pose (x, y, theta)."""
        c, s = math.cos(theta), math.sin(theta)
        return [(x + c * mx - s * my, y + s * mx + c * my) for mx, my in self.marker_layout]


def load_projection(path: str | Path | None = None) -> FloorProjection:
    """The projection of calibration file ``path`` (default: the simulator's camera).

    Read by :func:`common.calibration_file.read_calibration_file`, so the view refuses what
    the camera's file checks refuse, with the same ProjectionError (= CalibrationError) text.
    """
    f = read_calibration_file(path)
    return FloorProjection(
        width=f.width,
        height=f.height,
        H=f.homography,
        K=f.camera_matrix,
        dist=f.dist_coeffs,
        marker_layout=f.marker_layout,
        path=f.path,
    )
