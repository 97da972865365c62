"""A world from a binary obstacle image (paper: "computed on a binary image representation
of an obstacle scenario"), e.g. the reference ``world1.png``: obstacle pixels are bright
(> 127), ``mm_per_px`` its scale, its bottom-left corner at ``origin`` (default the world's
origin)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common.world import MM_PER_PX, Grid, WorldMap

__all__ = ["world_from_image", "IMAGE_SUFFIXES"]

IMAGE_SUFFIXES = (".png", ".bmp", ".pgm", ".tif", ".tiff", ".jpg", ".jpeg")


def world_from_image(
    path: str | Path,
    mm_per_px: float = MM_PER_PX,
    name: str = "",
    origin: tuple[float, float] = (0.0, 0.0),
) -> WorldMap:
    """Load ``path`` as a :class:`WorldMap` with an occupancy grid (no start or goal).

    ``origin`` (m) is where the image's bottom-left corner lies in the world frame; the
    floor spans from (0, 0) to the image's top-right corner.

    Raises ValueError naming the file when it cannot be read or the scale is not positive.
    """
    import cv2

    p = Path(path)
    if not mm_per_px > 0:
        raise ValueError(f"obstacle image scale must be > 0 mm per pixel, got {mm_per_px}")
    img = cv2.imread(str(p), cv2.IMREAD_GRAYSCALE)
    if img is None:
        raise ValueError(f"cannot read obstacle image {p} (missing or not an image)")
    res = mm_per_px / 1000.0
    occupied = np.flipud(img > 127)  # rows bottom first, as the world frame has y up
    h, w = occupied.shape
    ox, oy = (float(v) for v in origin)
    if ox < 0 or oy < 0:
        raise ValueError(f"obstacle image origin must be >= 0 m, got {origin}")
    return WorldMap(
        name=name or p.stem,
        width=ox + w * res,
        height=oy + h * res,
        grid=Grid(np.ascontiguousarray(occupied), res, ox, oy),
        description=f"obstacle image {p.name}, {mm_per_px} mm per pixel",
        path=str(p),
    )
