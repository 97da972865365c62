"""A world from a binary obstacle image (paper: "computed on a binary image representation
of an obstacle scenario"), e.g. the reference ``world1.png``: obstacle pixels are bright
(> 127), the image's bottom-left corner is the origin, ``mm_per_px`` its scale."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from common.world import MM_PER_PX, Grid, WorldMap

__all__ = ["world_from_image", "IMAGE_SUFFIXES"]

IMAGE_SUFFIXES = (".png", ".bmp", ".pgm", ".tif", ".tiff", ".jpg", ".jpeg")


def world_from_image(path: str | Path, mm_per_px: float = MM_PER_PX, name: str = "") -> WorldMap:
    """Load ``path`` as a :class:`WorldMap` with an occupancy grid (no start or goal).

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
    return WorldMap(
        name=name or p.stem,
        width=w * res,
        height=h * res,
        grid=Grid(np.ascontiguousarray(occupied), res, 0.0, 0.0),
        description=f"obstacle image {p.name}, {mm_per_px} mm per pixel",
        path=str(p),
    )
