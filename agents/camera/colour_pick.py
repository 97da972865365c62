"""Picking HSV bounds from a frame (``terresoro camera pick``).

OpenCV's HSV for 8-bit images: hue 0-179 (degrees / 2), saturation and value 0-255. The
bounds suggested from sample pixels keep their hue span with a margin, and set the
saturation and value floors well under the darkest samples (a marker's edge and the
shaded side of the hub are darker and paler than its centre), with the ceilings at 255.
"""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ["sample_points", "sample_region", "suggest_bounds"]

HUE_MARGIN = 8  # OpenCV hue units (16 degrees)


def _hsv(image: np.ndarray) -> np.ndarray:
    return cv2.cvtColor(image, cv2.COLOR_BGR2HSV)


def sample_points(image: np.ndarray, points, radius: int = 1) -> list[dict]:
    """BGR and HSV at each (u, v) pixel of ``image``, and the HSV pixels of the square of
    side ``2 radius + 1`` around it (``pixels``, an (n, 3) array). Raises ValueError for a
    point outside the image."""
    h, w = image.shape[:2]
    hsv = _hsv(image)
    out = []
    for u, v in points:
        if not (-0.5 <= u < w - 0.5 and -0.5 <= v < h - 0.5):
            raise ValueError(f"pixel ({u:g}, {v:g}) is outside the {w}x{h} image")
        u, v = int(round(u)), int(round(v))
        y0, y1 = max(v - radius, 0), min(v + radius + 1, h)
        x0, x1 = max(u - radius, 0), min(u + radius + 1, w)
        out.append(
            {
                "u": u,
                "v": v,
                "bgr": image[v, u].tolist(),
                "hsv": hsv[v, u].tolist(),
                "pixels": hsv[y0:y1, x0:x1].reshape(-1, 3),
            }
        )
    return out


def sample_region(image: np.ndarray, box, min_saturation: int = 60) -> np.ndarray:
    """HSV pixels of the dominant saturated colour inside ``box`` = (x0, y0, x1, y1): the
    pixels with at least ``min_saturation`` whose hue lies within ``HUE_MARGIN`` of the
    most common such hue (a box around a marker also holds some of the hub around it: the
    bigger part wins, so draw the box tight)."""
    h, w = image.shape[:2]
    x0, y0, x1, y1 = (int(round(c)) for c in box)
    x0, x1 = sorted((max(0, min(w, x0)), max(0, min(w, x1))))
    y0, y1 = sorted((max(0, min(h, y0)), max(0, min(h, y1))))
    if x1 - x0 < 1 or y1 - y0 < 1:
        raise ValueError(f"region {tuple(box)} holds no pixel of the {w}x{h} image")
    px = _hsv(image[y0:y1, x0:x1]).reshape(-1, 3)
    sat = px[px[:, 1] >= min_saturation]
    if len(sat) == 0:
        raise ValueError(
            f"region {tuple(box)} has no pixel with saturation >= {min_saturation}: "
            "is the colour there at all?"
        )
    hist = np.bincount(sat[:, 0], minlength=180)
    # The mode of the hue histogram smoothed over the margin (hue wraps at 180).
    smooth = sum(np.roll(hist, k) for k in range(-HUE_MARGIN, HUE_MARGIN + 1))
    mode = int(np.argmax(smooth))
    d = np.abs((sat[:, 0].astype(int) - mode + 90) % 180 - 90)
    return sat[d <= HUE_MARGIN]


def suggest_bounds(pixels: np.ndarray) -> tuple[list[int], list[int]]:
    """``(low, high)`` HSV bounds covering the sample ``pixels`` ((n, 3) HSV)."""
    px = np.asarray(pixels, dtype=int).reshape(-1, 3)
    if len(px) == 0:
        raise ValueError("no pixels to suggest bounds from")
    h_lo, h_hi = int(np.percentile(px[:, 0], 2)), int(np.percentile(px[:, 0], 98))
    if h_hi - h_lo > 90:
        raise ValueError(
            f"the samples' hues span {h_lo}-{h_hi} (of 0-179): either the colour is red, "
            "whose hue wraps around 0 (not supported by one range), or the samples mix colours"
        )
    s_lo = int(np.percentile(px[:, 1], 5))
    v_lo = int(np.percentile(px[:, 2], 5))
    low = [max(0, h_lo - HUE_MARGIN), max(0, int(0.6 * s_lo)), max(0, int(0.5 * v_lo))]
    high = [min(179, h_hi + HUE_MARGIN), 255, 255]
    return low, high
