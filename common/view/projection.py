"""World metres on the floor -> pixels of the overhead camera, for image annotations.

Reads the camera's calibration file (format ``terresoro-camera-calibration``, written by
``terresoro camera calibrate``; ``worlds/sim_camera.json`` is the simulator's): its floor
homography, its lens model when it has one, and the marker layout of the robot. Only the
world -> pixel direction is needed here.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["FloorProjection", "ProjectionError", "SIM_CALIBRATION", "load_projection"]

SIM_CALIBRATION = Path(__file__).resolve().parents[2] / "worlds" / "sim_camera.json"
FORMAT = "terresoro-camera-calibration"


class ProjectionError(ValueError):
    """A calibration file the view cannot use; the text names the file and the field."""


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


def _matrix(data: dict, key: str, rows: int, cols: int, where: str) -> list[list[float]]:
    m = data.get(key)
    ok = (
        isinstance(m, list)
        and len(m) == rows
        and all(isinstance(r, list) and len(r) == cols for r in m)
        and all(isinstance(v, (int, float)) and math.isfinite(v) for r in m for v in r)
    )
    if not ok:
        raise ProjectionError(f"{where}: {key!r} must be a {rows}x{cols} matrix of numbers")
    return [[float(v) for v in r] for r in m]


def load_projection(path: str | Path | None = None) -> FloorProjection:
    """The projection of calibration file ``path`` (default: the simulator's camera)."""
    p = Path(path) if path else SIM_CALIBRATION
    where = f"calibration file {p}"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise ProjectionError(f"cannot read {where}: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise ProjectionError(f"{where} is not valid JSON: {e}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ProjectionError(f"{where}: not a camera calibration ('format' must be {FORMAT!r})")
    for key in ("width", "height"):
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or v <= 0:
            raise ProjectionError(f"{where}: {key!r} must be a positive integer, got {v!r}")
    H = _matrix(data, "homography", 3, 3, where)
    K = _matrix(data, "camera_matrix", 3, 3, where) if data.get("camera_matrix") else None
    dist = data.get("dist_coeffs") or []
    if not isinstance(dist, list) or not all(isinstance(v, (int, float)) for v in dist):
        raise ProjectionError(f"{where}: 'dist_coeffs' must be a list of numbers")
    layout = data.get("marker_layout") or []
    if not isinstance(layout, list) or not all(
        isinstance(q, list) and len(q) == 2 and all(isinstance(v, (int, float)) for v in q)
        for q in layout
    ):
        raise ProjectionError(f"{where}: 'marker_layout' must be a list of [x, y] in metres")
    return FloorProjection(
        width=data["width"],
        height=data["height"],
        H=H,
        K=K,
        dist=[float(v) for v in dist],
        marker_layout=[(float(a), float(b)) for a, b in layout],
        path=str(p),
    )
