"""Plots drawn with OpenCV (the project has no plotting library): world-frame canvases for
scenes, plans and paths, and simple time-series panels. Used by ``terresoro plan --png``,
``terresoro plot`` and the demo's ``run.png``.

Colours are BGR tuples. World coordinates are metres with y up; the canvas flips them.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from pathlib import Path

import cv2
import numpy as np

__all__ = ["Canvas", "TimePanel", "hstack", "vstack", "save_png", "COLORS", "colormap"]

COLORS = {
    "black": (0, 0, 0),
    "grey": (150, 150, 150),
    "light": (225, 225, 225),
    "white": (255, 255, 255),
    "red": (40, 40, 220),
    "maroon": (30, 20, 128),
    "pink": (180, 105, 255),
    "green": (60, 170, 40),
    "blue": (200, 90, 30),
    "cyan": (210, 190, 0),
    "orange": (0, 140, 255),
    "yellow": (0, 210, 240),
    "purple": (150, 50, 140),
}

_FONT = cv2.FONT_HERSHEY_SIMPLEX


def colormap(values: np.ndarray, lo: float | None = None, hi: float | None = None) -> np.ndarray:
    """Map a 2-D array to BGR with the viridis colormap (dark blue low, yellow high)."""
    v = np.asarray(values, dtype=float)
    finite = np.isfinite(v)
    lo = float(np.min(v[finite])) if lo is None and finite.any() else (lo or 0.0)
    hi = float(np.max(v[finite])) if hi is None and finite.any() else (hi or 1.0)
    span = hi - lo if hi > lo else 1.0
    u8 = np.zeros(v.shape, dtype=np.uint8)
    u8[finite] = np.clip((v[finite] - lo) / span * 255.0, 0, 255).astype(np.uint8)
    img = cv2.applyColorMap(u8, cv2.COLORMAP_VIRIDIS)
    img[~finite] = (60, 60, 60)
    return img


class Canvas:
    """A picture of the world rectangle ``[x0, x1] x [y0, y1]`` (metres), y up."""

    def __init__(
        self,
        x0: float,
        y0: float,
        x1: float,
        y1: float,
        width: int = 1000,
        margin: int = 50,
        title: str = "",
    ):
        if x1 <= x0 or y1 <= y0:
            raise ValueError(f"empty canvas extent [{x0}, {x1}] x [{y0}, {y1}]")
        self.x0, self.y0, self.x1, self.y1 = x0, y0, x1, y1
        self.margin = margin
        self.scale = (width - 2 * margin) / (x1 - x0)  # px per metre
        self.width = width
        self.height = int(round((y1 - y0) * self.scale)) + 2 * margin
        self.image = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
        self.title = title
        self._legend: list[tuple[str, tuple[int, int, int]]] = []

    def to_px(self, x, y) -> np.ndarray:
        """Pixel coordinates (N, 2) int32 of world points."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        y = np.atleast_1d(np.asarray(y, dtype=float))
        u = self.margin + (x - self.x0) * self.scale
        v = self.height - self.margin - (y - self.y0) * self.scale
        return np.stack([u, v], axis=-1).round().astype(np.int32)

    # -- layers -------------------------------------------------------------------------------
    def heatmap(self, values: np.ndarray, resolution: float, origin=(0.0, 0.0), **kw) -> None:
        """Paint a grid (bottom row first) of ``resolution`` m cells as a colormap."""
        img = colormap(np.flipud(values), **kw)
        h, w = values.shape
        p0 = self.to_px(origin[0], origin[1] + h * resolution)[0]
        p1 = self.to_px(origin[0] + w * resolution, origin[1])[0]
        dw, dh = max(1, p1[0] - p0[0]), max(1, p1[1] - p0[1])
        scaled = cv2.resize(img, (dw, dh), interpolation=cv2.INTER_NEAREST)
        x0, y0 = max(p0[0], 0), max(p0[1], 0)
        x1, y1 = min(p0[0] + dw, self.width), min(p0[1] + dh, self.height)
        if x1 > x0 and y1 > y0:
            self.image[y0:y1, x0:x1] = scaled[y0 - p0[1] : y1 - p0[1], x0 - p0[0] : x1 - p0[0]]

    def _grown_outline(self, corners, margin: float, color, thickness: int = 2) -> None:
        # A polygon grown by a disc: dilate its mask in pixels and draw the contour.
        pts = self.to_px(np.asarray(corners)[:, 0], np.asarray(corners)[:, 1])
        mask = np.zeros(self.image.shape[:2], np.uint8)
        cv2.fillPoly(mask, [pts], 255)
        r = max(1, int(round(margin * self.scale)))
        mask = cv2.dilate(
            mask, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        )
        contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        cv2.polylines(self.image, contours, True, color, thickness, lineType=cv2.LINE_AA)

    def polygon(self, corners, color, filled: bool = True, thickness: int = 2) -> None:
        pts = self.to_px(np.asarray(corners)[:, 0], np.asarray(corners)[:, 1])
        if filled:
            cv2.fillPoly(self.image, [pts], color, lineType=cv2.LINE_AA)
        else:
            cv2.polylines(self.image, [pts], True, color, thickness, lineType=cv2.LINE_AA)

    def obstacles(self, world, color=COLORS["red"], outline=None, margin: float = 0.0) -> None:
        """Draw a :class:`common.world.WorldMap`'s rectangles and polygons (with the outline
        of each grown by ``margin``) and its grid."""
        from common.world import Obstacle

        for ob in world.obstacles:
            if margin and isinstance(ob, Obstacle):
                grown = Obstacle(ob.cx, ob.cy, ob.half_w + margin, ob.half_h + margin, ob.angle)
                self.polygon(grown.corners(), outline or COLORS["yellow"], filled=False)
            elif margin:
                self._grown_outline(ob.corners(), margin, outline or COLORS["yellow"])
            self.polygon(ob.corners(), color, filled=True)
            if outline is not None:
                self.polygon(ob.corners(), outline, filled=False)
        if world.grid is not None:
            g = world.grid
            ys, xs = np.nonzero(g.occupied)
            pts = self.to_px(
                g.origin_x + (xs + 0.5) * g.resolution, g.origin_y + (ys + 0.5) * g.resolution
            )
            self.image[
                np.clip(pts[:, 1], 0, self.height - 1), np.clip(pts[:, 0], 0, self.width - 1)
            ] = color

    def polyline(self, points, color, thickness: int = 2, dashed: bool = False, label=None):
        """A path through world points (N, >=2)."""
        pts = np.asarray(points, dtype=float)
        if len(pts) < 2:
            return
        px = self.to_px(pts[:, 0], pts[:, 1])
        if dashed:
            for i in range(0, len(px) - 1, 2):
                cv2.line(self.image, tuple(px[i]), tuple(px[i + 1]), color, thickness, cv2.LINE_AA)
        else:
            cv2.polylines(self.image, [px], False, color, thickness, lineType=cv2.LINE_AA)
        if label:
            self.add_legend(label, color)

    def dots(self, points, color, radius: int = 3, label=None) -> None:
        pts = np.asarray(points, dtype=float).reshape(
            -1, np.shape(points)[-1] if len(np.shape(points)) > 1 else 2
        )
        for p in self.to_px(pts[:, 0], pts[:, 1]):
            cv2.circle(self.image, tuple(p), radius, color, -1, cv2.LINE_AA)
        if label:
            self.add_legend(label, color)

    def cross(self, x, y, color=COLORS["green"], size: int = 10, thickness: int = 3, label=None):
        u, v = self.to_px(x, y)[0]
        cv2.line(
            self.image, (u - size, v - size), (u + size, v + size), color, thickness, cv2.LINE_AA
        )
        cv2.line(
            self.image, (u - size, v + size), (u + size, v - size), color, thickness, cv2.LINE_AA
        )
        if label:
            self.add_legend(label, color)

    def circle(self, x, y, radius_m: float, color, thickness: int = 2) -> None:
        u, v = self.to_px(x, y)[0]
        cv2.circle(
            self.image,
            (u, v),
            max(1, int(round(radius_m * self.scale))),
            color,
            thickness,
            cv2.LINE_AA,
        )

    def pose(self, g, color, length_m: float = 0.05, label=None) -> None:
        """A pose as a dot with a heading arrow."""
        x, y, t = (float(v) for v in g[:3])
        p = self.to_px([x, x + length_m * math.cos(t)], [y, y + length_m * math.sin(t)])
        cv2.circle(self.image, tuple(p[0]), 5, color, -1, cv2.LINE_AA)
        cv2.arrowedLine(self.image, tuple(p[0]), tuple(p[1]), color, 2, cv2.LINE_AA, tipLength=0.3)
        if label:
            self.add_legend(label, color)

    def text(self, x, y, s: str, color=COLORS["black"], scale: float = 0.45) -> None:
        u, v = self.to_px(x, y)[0]
        cv2.putText(self.image, s, (int(u), int(v)), _FONT, scale, color, 1, cv2.LINE_AA)

    def add_legend(self, label: str, color) -> None:
        if (label, color) not in self._legend:
            self._legend.append((label, color))

    def finish(self, axes: bool = True) -> np.ndarray:
        """Draw the frame, metre ticks, title and legend; return the image."""
        img = self.image
        m = self.margin
        cv2.rectangle(img, (m, m), (self.width - m, self.height - m), COLORS["black"], 1)
        if axes:
            step = _nice_step((self.x1 - self.x0) / 6)
            for xv in np.arange(math.ceil(self.x0 / step) * step, self.x1 + 1e-9, step):
                u, v = self.to_px(xv, self.y0)[0]
                cv2.line(img, (u, v), (u, v + 5), COLORS["black"], 1)
                cv2.putText(
                    img, f"{xv:g}", (u - 10, v + 18), _FONT, 0.4, COLORS["black"], 1, cv2.LINE_AA
                )
            for yv in np.arange(math.ceil(self.y0 / step) * step, self.y1 + 1e-9, step):
                u, v = self.to_px(self.x0, yv)[0]
                cv2.line(img, (u - 5, v), (u, v), COLORS["black"], 1)
                cv2.putText(
                    img, f"{yv:g}", (u - 40, v + 4), _FONT, 0.4, COLORS["black"], 1, cv2.LINE_AA
                )
            cv2.putText(
                img,
                "x (m)",
                (self.width - m - 40, self.height - 8),
                _FONT,
                0.45,
                COLORS["black"],
                1,
                cv2.LINE_AA,
            )
            cv2.putText(img, "y (m)", (4, m - 8), _FONT, 0.45, COLORS["black"], 1, cv2.LINE_AA)
        if self.title:
            cv2.putText(img, self.title, (m, m - 18), _FONT, 0.6, COLORS["black"], 1, cv2.LINE_AA)
        _draw_legend(img, self._legend, _emptiest_corner(img, self._legend, m + 8, m + 8))
        return img


def _nice_step(raw: float) -> float:
    if raw <= 0:
        return 1.0
    exp10 = 10 ** math.floor(math.log10(raw))
    for f in (1, 2, 5, 10):
        if raw <= f * exp10:
            return f * exp10
    return 10 * exp10


def _legend_size(entries) -> tuple[int, int]:
    w = max(cv2.getTextSize(lbl, _FONT, 0.45, 1)[0][0] for lbl, _ in entries) + 40
    return w, 20 * len(entries) + 8


def _emptiest_corner(img, entries, x0: int, y0: int) -> tuple[int, int]:
    """The inner corner of the plot frame where the legend hides the least of the picture."""
    if not entries:
        return x0, y0
    w, h = _legend_size(entries)
    H, W = img.shape[:2]
    corners = [(x0, y0), (W - x0 - w, y0), (x0, H - y0 - h), (W - x0 - w, H - y0 - h)]

    def ink(c):
        x, y = c
        patch = img[max(y, 0) : max(y, 0) + h, max(x, 0) : max(x, 0) + w]
        return int((patch < 245).any(axis=-1).sum())

    return min(corners, key=ink)


def _draw_legend(img, entries, origin) -> None:
    if not entries:
        return
    x, y = origin
    w, h = _legend_size(entries)
    overlay = img.copy()
    cv2.rectangle(overlay, (x, y), (x + w, y + h), (255, 255, 255), -1)
    cv2.addWeighted(overlay, 0.8, img, 0.2, 0, img)
    cv2.rectangle(img, (x, y), (x + w, y + h), COLORS["grey"], 1)
    for i, (label, color) in enumerate(entries):
        cy = y + 16 + 20 * i
        cv2.line(img, (x + 6, cy - 4), (x + 26, cy - 4), color, 3, cv2.LINE_AA)
        cv2.putText(img, label, (x + 32, cy), _FONT, 0.45, COLORS["black"], 1, cv2.LINE_AA)


class TimePanel:
    """A line plot of quantities against time, with optional vertical event markers."""

    def __init__(self, width: int = 700, height: int = 300, title: str = "", ylabel: str = ""):
        self.width, self.height = width, height
        self.title, self.ylabel = title, ylabel
        self.series: list[tuple[np.ndarray, np.ndarray, tuple, str]] = []
        self.vlines: list[tuple[float, tuple, str]] = []

    def line(self, t: Sequence[float], values: Sequence[float], color, label: str = "") -> None:
        self.series.append((np.asarray(t, float), np.asarray(values, float), color, label))

    def vline(self, t: float, color, label: str = "") -> None:
        self.vlines.append((float(t), color, label))

    def render(self) -> np.ndarray:
        img = np.full((self.height, self.width, 3), 255, dtype=np.uint8)
        ml, mr, mt, mb = 60, 15, 35, 40
        ts = [s[0] for s in self.series if len(s[0])] + [np.array([v[0] for v in self.vlines])]
        ys = [s[1][np.isfinite(s[1])] for s in self.series if len(s[1])]
        allt = (
            np.concatenate([t for t in ts if len(t)])
            if any(len(t) for t in ts)
            else np.array([0, 1.0])
        )
        ally = np.concatenate(ys) if ys and any(len(y) for y in ys) else np.array([0, 1.0])
        t0, t1 = float(allt.min()), float(allt.max())
        y0, y1 = float(min(0.0, ally.min())), float(ally.max())
        if t1 <= t0:
            t1 = t0 + 1
        if y1 <= y0:
            y1 = y0 + 1
        y1 += 0.05 * (y1 - y0)

        def px(t, y):
            u = ml + (np.asarray(t) - t0) / (t1 - t0) * (self.width - ml - mr)
            v = self.height - mb - (np.asarray(y) - y0) / (y1 - y0) * (self.height - mt - mb)
            return u, v

        cv2.rectangle(img, (ml, mt), (self.width - mr, self.height - mb), COLORS["black"], 1)
        for tv in np.arange(
            math.ceil(t0 / _nice_step((t1 - t0) / 6)) * _nice_step((t1 - t0) / 6),
            t1 + 1e-9,
            _nice_step((t1 - t0) / 6),
        ):
            u, _ = px(tv, y0)
            cv2.putText(
                img,
                f"{tv:g}",
                (int(u) - 10, self.height - mb + 16),
                _FONT,
                0.4,
                COLORS["black"],
                1,
                cv2.LINE_AA,
            )
        ystep = _nice_step((y1 - y0) / 5)
        for yv in np.arange(math.ceil(y0 / ystep) * ystep, y1 + 1e-9, ystep):
            _, v = px(t0, yv)
            cv2.line(img, (ml, int(v)), (self.width - mr, int(v)), COLORS["light"], 1)
            cv2.putText(
                img, f"{yv:.3g}", (4, int(v) + 4), _FONT, 0.4, COLORS["black"], 1, cv2.LINE_AA
            )
        legend = []
        for tv, color, label in self.vlines:
            u, _ = px(tv, y0)
            cv2.line(img, (int(u), mt), (int(u), self.height - mb), color, 1, cv2.LINE_AA)
            if label and (label, color) not in legend:
                legend.append((label, color))
        for t, y, color, label in self.series:
            ok = np.isfinite(y)
            if ok.sum() >= 2:
                u, v = px(t[ok], y[ok])
                pts = np.stack([u, v], -1).round().astype(np.int32)
                cv2.polylines(img, [pts], False, color, 2, cv2.LINE_AA)
            if label:
                legend.append((label, color))
        cv2.putText(img, self.title, (ml, 22), _FONT, 0.55, COLORS["black"], 1, cv2.LINE_AA)
        cv2.putText(
            img,
            "time (s)",
            (self.width - mr - 70, self.height - 8),
            _FONT,
            0.45,
            COLORS["black"],
            1,
            cv2.LINE_AA,
        )
        if self.ylabel:
            cv2.putText(
                img, self.ylabel, (ml + 4, mt + 14), _FONT, 0.4, COLORS["grey"], 1, cv2.LINE_AA
            )
        _draw_legend(img, legend, (self.width - mr - 190, mt + 6))
        return img


def _pad(img: np.ndarray, h: int | None = None, w: int | None = None) -> np.ndarray:
    H, W = img.shape[:2]
    h, w = h or H, w or W
    out = np.full((h, w, 3), 255, dtype=np.uint8)
    out[:H, :W] = img
    return out


def hstack(images: Iterable[np.ndarray]) -> np.ndarray:
    """Place images side by side (padded to the tallest)."""
    imgs = list(images)
    h = max(i.shape[0] for i in imgs)
    return np.hstack([_pad(i, h=h) for i in imgs])


def vstack(images: Iterable[np.ndarray]) -> np.ndarray:
    """Place images one above the other (padded to the widest)."""
    imgs = list(images)
    w = max(i.shape[1] for i in imgs)
    return np.vstack([_pad(i, w=w) for i in imgs])


def save_png(path: str | Path, image: np.ndarray) -> Path:
    """Write ``image`` as PNG; raise OSError naming the path when it cannot be written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"cannot write PNG to {path}")
    return path
