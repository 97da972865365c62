"""Reading a drawn figure back: the colour of the pixels where a world point is drawn."""

from __future__ import annotations

import numpy as np

from common.figures import COLORS, data_to_pixel

__all__ = ["WHITE", "rgb", "colour_at", "near"]

WHITE = (255, 255, 255)


def rgb(name: str) -> tuple[int, int, int]:
    """A COLORS entry as 0-255 RGB."""
    h = COLORS[name].lstrip("#")
    return tuple(int(h[i : i + 2], 16) for i in (0, 2, 4))


def colour_at(img, ax, x, y, r: int = 0) -> np.ndarray:
    """The pixels within ``r`` of where world point (x, y) of ``ax`` is drawn, (n, 3)."""
    c, w = data_to_pixel(ax, x, y)[0]
    c, w = int(c), int(w)
    return img[max(w - r, 0) : w + r + 1, max(c - r, 0) : c + r + 1].reshape(-1, 3).astype(int)


def near(img, ax, x, y, colour, r: int = 0, tol: int = 40) -> bool:
    """Whether a pixel within ``r`` of world point (x, y) has ``colour`` (sum of abs diffs)."""
    return bool((np.abs(colour_at(img, ax, x, y, r) - np.array(colour)).sum(axis=1) < tol).any())
