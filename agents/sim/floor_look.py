"""How each floor surface looks to the simulated overhead camera (issue 22: the camera sees
the floor's surfaces).

The renderer (:mod:`agents.sim.render`) paints the world's **floor layer**: what the robot
really walks on (the floor's own ``surface`` outside every region, and the regions of layer
``both`` and ``floor``; a ``map``-only region is not on the floor and is not drawn), each
surface with its :class:`FloorLook`: a base colour (BGR), a coarse texture (blotches of
``coarse_cell`` pixels), a fine per-pixel texture, the scene's one lighting gradient (brighter
near the image centre, the same for every surface) and, for a glossy surface, a broad
highlight (the ceiling light's reflection, fixed in the image).

Every look stays clear of the camera's default HSV ranges (``common.config.CameraSection``:
blue markers S >= 120, pink obstacles and green goal S >= 80; the orange body, as the
renderer's tests segment it, S >= 150): a floor is low in saturation (S at most 65 on OpenCV's
0-255 scale before sensor noise), and the shipped looks' hues (warm greys and browns, OpenCV
hue 10-20) lie far from the goal's green (45-85), the markers' blue (100-130) and the
obstacles' pink (145-178), so that the sensor noise puts at most a stray pixel in a range
(as on the mat of before, whose darkest noisy pixels reach the goal's range about once a
frame), never a blob the camera keeps.
``tests/unit/test_floor_look.py`` checks each look's pixels against every range. The looks,
and why each is so:

| surface | base BGR | texture | why |
| --- | --- | --- | --- |
| ``black_mat`` | 58, 60, 62 | coarse 6 over 8 px blotches, fine 2.5 (grey levels), matte | the renderer's mat of before, pixel for pixel (a world that names no region renders as it always did); the three-limb robot's real mat is black rubber |
| ``default`` | the mat's | the mat's | the four-limb robot's floor of the reference trials is the dark rubber mat the renderer always drew |
| ``whiteboard`` | 186, 189, 191 | coarse 1.5 over 40 px (faint smudges), fine 0.8; glossy: +35 grey levels in a broad highlight | a white melamine board: near white (V 95-255: 255 under the highlight), smooth, shiny under the ceiling light; S under 12 |
| ``carpet`` | 92, 103, 118 | coarse 3 % over 3 px, fine 7 % (multiplicative), matte | a muted warm brown (S about 56, hue 13) with fine high-frequency fibres; the texture scales the colour, as a darker fibre is a darker brown, not a more saturated one. First tried at S 69 (BGR 86, 100, 118), whose darkest pixels reached S 75, too near the ranges' 80 |
| ``slippery`` | 144, 147, 150 | coarse 2 over 24 px, fine 1; glossy: +18 | synthetic: a polished light grey vinyl, smooth and a little shiny (a warm grey: a bluish one would sit at the markers' hue) |
| ``lopsided`` | 104, 121, 134 | coarse 7 % over 16 px, fine 2 % (multiplicative), matte | synthetic: a worn tan linoleum with broad uneven patches |
| ``rough`` | 96, 104, 112 | coarse 3 % over 2 px, fine 9 % (multiplicative), matte | synthetic: a grainy warm grey anti-slip rubber |
| any other name | HSV (one of hues 12, 16, 20, 134, 138; S 30; V 110-150) by a checksum of the name | coarse 4 % over 8 px, fine 2 % (multiplicative) | muted, at hues the sensor noise does not carry into a range; the same on every run and machine |

The ``""`` surface (a world that names none: the robot's default) is the mat. A world whose
floor is another surface (say ``carpet``, with no region) shows that surface everywhere.

Texture is additive grey for the mat (as the renderer always drew it) and multiplicative for
the others: an additive grey offset keeps ``max - min`` of the channels and so raises the
saturation of darker pixels, which on a coloured floor would push the darkest ones towards
the ranges; a multiplicative one keeps the hue and saturation of the base colour.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["FloorLook", "LOOKS", "floor_look", "look_image", "region_masks"]


@dataclass(frozen=True)
class FloorLook:
    """A surface's look: ``bgr`` base colour; ``coarse`` (grey levels, or a fraction of the
    colour when ``multiplicative``) of a texture of ``coarse_cell``-pixel blotches and
    ``fine`` of a per-pixel one; ``gloss`` grey levels of a broad highlight of width
    ``gloss_width`` (a fraction of the image)."""

    bgr: tuple[float, float, float]
    coarse: float
    coarse_cell: int
    fine: float
    gloss: float = 0.0
    gloss_width: float = 0.25
    multiplicative: bool = False


_MAT = FloorLook((58, 60, 62), 6.0, 8, 2.5)

# Texture amplitudes of a multiplicative look are percent of the colour: 7 is 7 %.
LOOKS: dict[str, FloorLook] = {
    "": _MAT,
    "black_mat": _MAT,
    "default": _MAT,
    "whiteboard": FloorLook((186, 189, 191), 1.5, 40, 0.8, gloss=35.0, gloss_width=0.22),
    "carpet": FloorLook((92, 103, 118), 3.0, 3, 7.0, multiplicative=True),
    "slippery": FloorLook((144, 147, 150), 2.0, 24, 1.0, gloss=18.0, gloss_width=0.3),
    "lopsided": FloorLook((104, 121, 134), 7.0, 16, 2.0, multiplicative=True),
    "rough": FloorLook((96, 104, 112), 3.0, 2, 9.0, multiplicative=True),
}


# Hues (OpenCV's 0-179) for names not in the table: warm browns and mauves, far from the goal's
# green (45-85), the markers' blue (100-130) and the obstacles' pink (145-178). At low
# saturation the sensor noise swings a pixel's hue widely: a floor of hue 30-40 or 90-95 at S 40
# put a hundred pixels a frame in the goal's range; these at S 30 put about one in ten frames
# (single pixels, which no blob or component test keeps).
_SAFE_HUES = (12, 16, 20, 134, 138)


def floor_look(name: str) -> FloorLook:
    """The look of surface ``name`` (module table); any other name a muted colour picked by
    a checksum of the name (the same on every run)."""
    look = LOOKS.get(name)
    if look is not None:
        return look
    crc = zlib.crc32(name.encode("utf-8"))
    hue = _SAFE_HUES[crc % len(_SAFE_HUES)]
    value = 110 + (crc >> 8) % 41
    bgr = cv2.cvtColor(np.uint8([[[hue, 30, value]]]), cv2.COLOR_HSV2BGR)[0, 0]
    return FloorLook(tuple(float(v) for v in bgr), 4.0, 8, 2.0, multiplicative=True)


def look_image(look: FloorLook, light: np.ndarray, r2: np.ndarray, rng) -> np.ndarray:
    """The floor of ``look`` over the whole frame, float32 (h, w, 3) BGR, unclipped:
    ``light`` is the lighting gradient (h, w), ``r2`` the squared normalized distance from
    its centre (the highlight's), ``rng`` draws the texture (coarse first, then fine).

    The mat's arithmetic is the renderer's of before, operation for operation, so that its
    frames keep their bytes."""
    h, w = light.shape
    cell = look.coarse_cell
    tex = cv2.resize(rng.normal(0, look.coarse, (h // cell + 1, w // cell + 1)), (w, h))
    tex += rng.normal(0, look.fine, (h, w))
    img = np.empty((h, w, 3), np.float32)
    if look.multiplicative:
        gain = (1.0 + tex / 100.0) * light
        for c in range(3):
            img[..., c] = look.bgr[c] * gain
    else:
        for c in range(3):
            img[..., c] = (look.bgr[c] + tex) * light
    if look.gloss > 0:
        # A broad highlight: white light added, so it is not tinted by the base colour.
        img += (look.gloss * np.exp(-r2 / (2.0 * look.gloss_width**2))).astype(np.float32)[
            ..., None
        ]
    return img


_SUPER = 4  # supersampling of the region outlines (anti-aliased edges)


def region_masks(world, world_to_pixel, width: int, height: int) -> list[tuple[str, np.ndarray]]:
    """The floor layer's regions of ``world`` in the image, in file order (the last one
    painted last: it wins, :mod:`common.world_surfaces`): ``[(surface, alpha)]``, ``alpha``
    the float32 (height, width) share of each pixel the region covers. ``map``-only regions
    are not on the floor and are left out. The outline is projected through
    ``world_to_pixel`` ((n, 2) metres -> (n, 2) pixels): a homography maps straight edges to
    straight edges, so filling the projected polygon (``_SUPER`` x ``_SUPER`` samples a pixel,
    averaged) is the region's exact image. Outlines are first clipped to the floor grown by
    half a metre (beyond it nothing is walked on, and far points could project behind the
    camera)."""
    out = []
    W, H = float(world.width), float(world.height)
    S = _SUPER
    for r in world.surfaces:
        if not r.on("floor"):
            continue
        pts = _clip_box(np.asarray(r.corners(), float), -0.5, -0.5, W + 0.5, H + 0.5)
        if len(pts) < 3:
            continue
        px = (world_to_pixel(pts) + 0.5) * S - 0.5  # pixel centres are integers at both scales
        big = np.zeros((height * S, width * S), np.uint8)
        cv2.fillPoly(big, [np.round(px * 16).astype(np.int32).reshape(-1, 1, 2)], 255,
                     cv2.LINE_8, 4)  # fmt: skip
        alpha = cv2.resize(big, (width, height), interpolation=cv2.INTER_AREA)
        if alpha.any():
            out.append((r.surface, alpha.astype(np.float32) / 255.0))
    return out


def _clip_box(pts: np.ndarray, x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    """Polygon ``pts`` (n, 2) clipped to the box (Sutherland-Hodgman)."""
    poly = [tuple(p) for p in pts]
    for axis, bound, keep_below in ((0, x0, False), (0, x1, True), (1, y0, False), (1, y1, True)):
        if not poly:
            break

        def inside(p, axis=axis, bound=bound, keep_below=keep_below):
            return p[axis] <= bound if keep_below else p[axis] >= bound

        out = []
        for k, cur in enumerate(poly):
            prev = poly[k - 1]
            if inside(cur) != inside(prev):
                t = (bound - prev[axis]) / (cur[axis] - prev[axis])
                out.append(tuple(prev[i] + t * (cur[i] - prev[i]) for i in range(2)))
            if inside(cur):
                out.append(cur)
        poly = out
    return np.array(poly, float).reshape(-1, 2)
