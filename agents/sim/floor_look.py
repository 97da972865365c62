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
obstacles' pink (145-178), so that not even the sensor noise puts a floor pixel in a range.
``tests/unit/test_floor_look.py`` checks each look's pixels against every range. The looks,
and why each is so:

| surface | base BGR | texture | why |
| --- | --- | --- | --- |
| ``black_mat`` | 58, 60, 62 | coarse 6 over 8 px blotches, fine 2.5 (grey levels), matte | the renderer's mat of before, pixel for pixel (a world that names no region renders as it always did); the three-limb robot's real mat is black rubber |
| ``default`` | the mat's | the mat's | the four-limb robot's floor of the reference trials is the dark rubber mat the renderer always drew |
| ``whiteboard`` | 186, 189, 191 | coarse 1.5 over 40 px (faint smudges), fine 0.8; glossy: +35 grey levels in a broad highlight | a white melamine board: near white (V 95-255: 255 under the highlight), smooth, shiny under the ceiling light; S under 12 |
| ``carpet`` | 92, 103, 118 | coarse 3 % over 3 px, fine 7 % (multiplicative), matte | a muted warm brown (S about 56, hue 13) with fine high-frequency fibres; the texture scales the colour, as a darker fibre is a darker brown, not a more saturated one |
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

__all__ = ["FloorLook", "LOOKS", "floor_look", "look_image", "floor_coverage"]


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


_SUPER = 2  # supersampling of the surface boundaries (anti-aliased edges)


def floor_coverage(world, pixel_to_world, width: int, height: int) -> list[tuple[str, np.ndarray]]:
    """The floor layer of ``world`` in the image: ``[(surface, alpha)]``, ``alpha`` the
    float32 (height, width) share of each pixel on that surface (summing to 1), the floor's
    own surface first. Each pixel's surface is the simulator's rule
    (:func:`common.world_surfaces.surface_raster` on layer ``"floor"``: the region listed
    last wins), sampled ``_SUPER`` x ``_SUPER`` times a pixel so that edges are anti-aliased.
    ``pixel_to_world`` maps (n, 2) pixels to (n, 2) world metres."""
    from common.world_surfaces import surface_raster

    S = _SUPER
    off = (np.arange(S) + 0.5) / S - 0.5  # sub-pixel centres; pixel centres are integers
    us = (np.arange(width)[:, None] + off[None, :]).ravel()
    vs = (np.arange(height)[:, None] + off[None, :]).ravel()
    uu, vv = np.meshgrid(us, vs)
    xy = pixel_to_world(np.column_stack([uu.ravel(), vv.ravel()]))
    names, index = surface_raster(world.surface, world.surfaces, "floor", xy[:, 0], xy[:, 1])
    index = index.reshape(height * S, width * S)
    out = []
    for k, name in enumerate(names):
        hit = (index == k).astype(np.float32)
        if not hit.any():
            continue
        alpha = cv2.resize(hit, (width, height), interpolation=cv2.INTER_AREA)
        out.append((name, alpha))
    return out
