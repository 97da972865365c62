"""Marker segmentation: HSV thresholds, blob rejection by area and shape, sub-pixel centroids.

Paper, Sec. "Localization": an image mask highlights the markers (blue on the orange
robot). Here: ``cvtColor`` to HSV, ``inRange`` with the configured range, external
contours; blobs are kept when their area is within [min_area, max_area] and they are
compact (fill ratio of their bounding box and aspect ratio), and the centroid of each is the
saturation-weighted mean of its in-range pixels, which is sub-pixel because blur makes the
edge pixels partly saturated.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["Blob", "find_blobs", "color_mask"]


@dataclass
class Blob:
    """One candidate marker: centroid (u, v) in full-image pixels and area (px^2)."""

    u: float
    v: float
    area: float


def color_mask(bgr: np.ndarray, low, high) -> tuple[np.ndarray, np.ndarray]:
    """(hsv, mask) of ``bgr``; the mask is 255 where low <= HSV <= high."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    return hsv, cv2.inRange(hsv, np.asarray(low, np.uint8), np.asarray(high, np.uint8))


def find_blobs(
    bgr: np.ndarray,
    low,
    high,
    *,
    min_area: float = 6.0,
    max_area: float = 5000.0,
    offset: tuple[int, int] = (0, 0),
    max_blobs: int = 32,
) -> list[Blob]:
    """Marker blobs in ``bgr`` (an image or a window of one at ``offset`` = (x0, y0))."""
    hsv, mask = color_mask(bgr, low, high)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    blobs: list[Blob] = []
    h, w = mask.shape
    x_off, y_off = offset
    for c in contours:
        x, y, bw, bh = cv2.boundingRect(c)
        if bw * bh < min_area * 0.5:
            continue
        x0, y0 = max(x - 1, 0), max(y - 1, 0)
        x1, y1 = min(x + bw + 1, w), min(y + bh + 1, h)
        m = mask[y0:y1, x0:x1]
        # Weight in-range pixels by saturation: edge pixels mixed with the body count less.
        wgt = cv2.bitwise_and(hsv[y0:y1, x0:x1, 1], m).astype(np.float32)
        s = float(wgt.sum())
        if s <= 0:
            continue
        area = float(cv2.countNonZero(m))
        if not min_area <= area <= max_area:
            continue
        fill = area / float(bw * bh)
        aspect = max(bw, bh) / max(1.0, min(bw, bh))
        if fill < 0.35 or aspect > 3.0:
            continue  # a streak or a ring: not a round marker
        ys, xs = np.mgrid[y0:y1, x0:x1]
        u = float((wgt * xs).sum() / s)
        v = float((wgt * ys).sum() / s)
        blobs.append(Blob(u + x_off, v + y_off, area))
    blobs.sort(key=lambda b: -b.area)
    return blobs[:max_blobs]
