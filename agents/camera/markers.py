"""Marker segmentation: HSV thresholds, blob rejection by area and shape, sub-pixel centroids.

Paper, Sec. "Localization": an image mask highlights the markers (blue on the orange
robot). Here: ``cvtColor`` to HSV, ``inRange`` with the configured range, external
contours; blobs are kept when their area is within [min_area, max_area] and they are
compact (fill ratio of their bounding box and aspect ratio). The centroid of each is the
weighted mean over the blob's box grown by two pixels, weight ``(S - S_low/2) * V`` on
pixels whose hue is in range: blur makes the edge pixels partly saturated, so the weights
fall off smoothly and the centroid is sub-pixel (about 0.05 px RMS on the sim's frames,
against 0.15 px for the binary mask's moments). A blob with dark pixels (V below
``dark_v``) right next to it is flagged ``touches_dark``: on the orange hub that is the
tether lying across the marker, whose centroid is then biased.
"""

from __future__ import annotations

import math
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
    touches_dark: bool = False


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
    dark_v: float = 50.0,
) -> list[Blob]:
    """Marker blobs in ``bgr`` (an image or a window of one at ``offset`` = (x0, y0))."""
    hsv, mask = color_mask(bgr, low, high)
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    h, w = mask.shape
    pad = 2
    boxes = []  # (x0, y0, x1, y1, area): padded box of each blob that passes the tests
    for c in contours:
        x, y, bw, bh = cv2.boundingRect(c)
        if bw * bh < min_area * 0.5:
            continue
        area = float(cv2.countNonZero(mask[y : y + bh, x : x + bw]))
        if not min_area <= area <= max_area:
            continue
        if area < 0.35 * bw * bh or max(bw, bh) > 3.0 * max(1, min(bw, bh)):
            continue  # a streak or a ring: not a round marker
        boxes.append(
            (max(x - pad, 0), max(y - pad, 0), min(x + bw + pad, w), min(y + bh + pad, h), area)
        )
    if not boxes:
        return []
    # The centroid weights, computed once over the union of the boxes (a few C calls,
    # instead of a dozen numpy calls per blob: the per-frame step is dominated by call
    # overhead, which grows several-fold when the core idles between frames).
    ux0 = min(b[0] for b in boxes)
    uy0 = min(b[1] for b in boxes)
    ux1 = max(b[2] for b in boxes)
    uy1 = max(b[3] for b in boxes)
    hue, sat, val = cv2.split(hsv[uy0:uy1, ux0:ux1])
    in_hue = cv2.inRange(hue, int(low[0]), int(high[0]))
    wgt = np.maximum(sat.astype(np.float32) - np.float32(0.5 * float(low[1])), np.float32(0))
    wgt = cv2.multiply(wgt, val, dtype=cv2.CV_32F)
    wgt[in_hue == 0] = 0
    # V < dark_v on integer V is V < ceil(dark_v)
    dark_img = cv2.compare(val, float(math.ceil(dark_v)), cv2.CMP_LT)
    blobs: list[Blob] = []
    x_off, y_off = offset
    for x0, y0, x1, y1, area in boxes:
        sl = (slice(y0 - uy0, y1 - uy0), slice(x0 - ux0, x1 - ux0))
        m = cv2.moments(wgt[sl])
        total = m["m00"]
        if total <= 0:
            continue
        dark = cv2.countNonZero(dark_img[sl])
        blobs.append(
            Blob(x0 + m["m10"] / total + x_off, y0 + m["m01"] / total + y_off, area, dark >= 2)
        )
    blobs.sort(key=lambda b: -b.area)
    return blobs[:max_blobs]
