"""Overhead-camera renderer: synthetic BGR frames of the floor, obstacles, goal and robot.

Pure numpy + OpenCV, no bus. The simulator publishes these frames on ``camera/frame`` and
the camera agent's tests and the Monte Carlo evaluator localize them in-process.

What a frame shows (paper, Sec. "Localization"): the floor with texture and uneven lighting
(a dark rubber mat; on a world with surfaces its **floor layer**, each surface with its look
of :mod:`agents.sim.floor_look`: a whiteboard near white and glossy, a carpet brown with fine
texture; a ``map``-only region is not on the floor and is not drawn), pink obstacles, a green goal cross, the orange body with its N limbs (four for the
paper's robot; limb 1 along the body's +x, the others 360/N degrees apart counter-clockwise;
a curled limb drawn short and round; limb bits from :func:`common.robot.state_bits`, limb 1
the most significant), the blue markers on the hub (the camera's layout, or the robot
description's when the camera's has another count: six for the three-limb robot), and a
dark tether from the hub to the image
edge drawn *over* the markers, so it really occludes them. The world is mapped to pixels by
a homography (mild perspective), then the frame is blurred and sensor noise is added.

API:

- :class:`CameraModel`: resolution and the world-metres -> pixel homography ``H``; loaded
  from the shipped calibration file ``worlds/sim_camera.json`` by :meth:`CameraModel.default`
  (or any calibration file without lens distortion by :meth:`CameraModel.from_file`, read by
  the camera agent's reader, so a bad file gets the camera's error).
- :data:`MARKER_LAYOUT`: body-frame marker positions (m), the same numbers as the
  ``marker_layout`` of ``worlds/sim_camera.json``, which the camera agent uses by default.
- :func:`render_frame` ``(world, pose, state, camera, rng, ..., robot=None)`` ->
  ``uint8 (h, w, 3)``; ``robot`` (a :class:`common.robot.Robot`, default the paper's
  four-limb robot) gives the limb count and the marker layout.

Speed: the static scene (floor, obstacles, goal) is drawn and blurred once per
(world, camera) and cached (the key holds the world's geometry and its surfaces); each frame copies it, draws the robot and tether, blurs the
robot's neighbourhood and adds noise taken at a random offset from a precomputed noise
bank, which keeps a 640x480 frame at a few milliseconds on one core.

Deterministic: the same ``rng`` seed gives the same frames (the cached textures come from
fixed seeds).
"""

from __future__ import annotations

import hashlib
import math
import zlib
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from agents.sim.floor_look import floor_look, look_image, region_masks
from common.calibration_file import DEFAULT_CALIBRATION, read_calibration_file
from common.world import Polygon

__all__ = [
    "CameraModel",
    "RenderError",
    "render_frame",
    "MARKER_LAYOUT",
    "MARKER_RADIUS",
    "HUB_RADIUS",
    "DEFAULT_CALIBRATION",
    "marker_points",
    "robot_marker_layout",
    "COLORS",
]


# Body frame (m): x forward, y left, origin at the hub centre (the pose the robot reports).
# Deliberately asymmetric so that no rotation maps the set onto itself: the camera can then
# tell the markers apart from one frame (after losing them) by fitting all assignments.
MARKER_LAYOUT: tuple[tuple[float, float], ...] = (
    (0.038, 0.0),
    (0.0, 0.032),
    (-0.030, 0.004),
    (0.004, -0.026),
)
MARKER_RADIUS = 0.010  # m (about 3 px at 640x480: small enough to be hidden by the tether)
HUB_RADIUS = 0.05  # m
LIMB_LENGTH = 0.115  # m from the hub centre, relaxed
LIMB_CURLED_LENGTH = 0.07  # m, curled limb (shorter, ends in a knot)
LIMB_BASE_HALF_WIDTH = 0.028
LIMB_TIP_HALF_WIDTH = 0.014
TETHER_WIDTH = 0.006  # m

# BGR colours of the scene (chosen to sit well inside the camera's default HSV ranges).
COLORS = {
    "mat": (58, 60, 62),
    "obstacle": (170, 80, 240),  # pink
    "goal": (60, 190, 40),  # green
    "body": (20, 120, 245),  # orange
    "marker": (215, 95, 20),  # blue
    "tether": (22, 22, 24),
}


class RenderError(ValueError):
    """A camera model or render request that is not valid; the text says which field."""


@dataclass
class CameraModel:
    """An overhead camera: ``width`` x ``height`` pixels and ``H``, the 3x3 homography that
    maps world metres (x, y, 1) to pixels (u, v, 1) (u right, v down)."""

    width: int = 640
    height: int = 480
    H: np.ndarray = field(default_factory=lambda: np.eye(3))
    marker_layout: tuple[tuple[float, float], ...] = MARKER_LAYOUT
    name: str = "sim"

    def __post_init__(self) -> None:
        self.H = np.asarray(self.H, dtype=float)
        if self.H.shape != (3, 3) or not np.all(np.isfinite(self.H)):
            raise RenderError("camera homography must be a finite 3x3 matrix")
        if abs(np.linalg.det(self.H)) < 1e-12:
            raise RenderError("camera homography is singular")
        if not (8 <= int(self.width) <= 16384 and 8 <= int(self.height) <= 16384):
            raise RenderError(f"camera size {self.width}x{self.height} is out of range")
        self.width, self.height = int(self.width), int(self.height)
        self.H_inv = np.linalg.inv(self.H)

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def from_file(cls, path: str | Path) -> CameraModel:
        """The camera of calibration file ``path`` (the format of ``docs/camera.md``): its
        ``width``, ``height``, ``homography``, and ``marker_layout`` when it has one.

        Read by :func:`common.calibration_file.read_calibration_file`, the camera agent's
        reader, so a bad file raises its CalibrationError with the text ``load_calibration``
        gives. A file with lens distortion raises RenderError: frames are drawn through the
        homography alone, and the camera would undistort pixels that were never distorted.
        """
        f = read_calibration_file(path)
        if f.camera_matrix is not None and any(f.dist_coeffs):
            raise RenderError(
                f"calibration file {f.path}: has lens distortion ('dist_coeffs'), which the "
                f"renderer does not draw; use a calibration without it for simulated frames"
            )
        return cls(
            width=f.width,
            height=f.height,
            H=np.array(f.homography),
            marker_layout=tuple(f.marker_layout) or MARKER_LAYOUT,
            name=f.name,
        )

    @classmethod
    def default(cls) -> CameraModel:
        """The simulator's camera, from the shipped ``worlds/sim_camera.json``."""
        return cls.from_file(DEFAULT_CALIBRATION)

    @classmethod
    def fit_floor(
        cls,
        floor_w: float,
        floor_h: float,
        width: int = 640,
        height: int = 480,
        *,
        margin: float = 0.03,
        tilt: float = 0.06,
    ) -> CameraModel:
        """A camera that sees a ``floor_w`` x ``floor_h`` m floor filling the image with a
        ``margin`` (fraction) and a mild perspective ``tilt`` (the far edge ``tilt`` narrower),
        e.g. for other resolutions. World y up maps to pixel v down."""
        s = min(width * (1 - 2 * margin) / floor_w, height * (1 - 2 * margin) / floor_h)
        cu, cv = width / 2, height / 2
        hw, hh = floor_w * s / 2, floor_h * s / 2
        k = tilt * hw
        dst = np.array(
            [
                [cu - hw, cv + hh],
                [cu + hw, cv + hh],
                [cu + hw - k, cv - hh],
                [cu - hw + k, cv - hh],
            ],
            dtype=np.float64,
        )
        src = np.array([[0, 0], [floor_w, 0], [floor_w, floor_h], [0, floor_h]], dtype=np.float64)
        H = cv2.getPerspectiveTransform(src.astype(np.float32), dst.astype(np.float32))
        return cls(width=width, height=height, H=H)

    def scaled(self, width: int, height: int) -> CameraModel:
        """The same view at another resolution (the homography scaled with the image)."""
        S = np.diag([width / self.width, height / self.height, 1.0])
        return CameraModel(width, height, S @ self.H, self.marker_layout, self.name)

    # -- projection ------------------------------------------------------------------------
    def world_to_pixel(self, pts) -> np.ndarray:
        """(n, 2) world metres -> (n, 2) pixels."""
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        q = p @ self.H[:, :2].T + self.H[:, 2]
        return q[:, :2] / q[:, 2:3]

    def pixel_to_world(self, pts) -> np.ndarray:
        """(n, 2) pixels -> (n, 2) world metres (points on the floor plane)."""
        p = np.asarray(pts, dtype=float).reshape(-1, 2)
        q = p @ self.H_inv[:, :2].T + self.H_inv[:, 2]
        return q[:, :2] / q[:, 2:3]

    def key(self) -> bytes:
        return np.float64([self.width, self.height, *self.H.ravel()]).tobytes()


def robot_marker_layout(layout, robot=None) -> tuple[tuple[float, float], ...]:
    """The markers on the hub: ``layout`` (a camera's or a calibration's) when it has as many
    markers as ``robot`` (or no robot is given), else the robot description's layout (the
    four-limb sim camera's four markers cannot be the three-limb robot's six)."""
    layout = tuple(tuple(float(v) for v in p) for p in layout)
    if robot is None or len(layout) == robot.marker_count:
        return layout
    return tuple(robot.marker_layout)


def marker_points(pose, layout=MARKER_LAYOUT) -> np.ndarray:
    """World positions (n, 2) of the body-frame ``layout`` points at ``pose`` (x, y, theta)."""
    x, y, th = (float(v) for v in pose)
    c, s = math.cos(th), math.sin(th)
    L = np.asarray(layout, dtype=float).reshape(-1, 2)
    return L @ np.array([[c, s], [-s, c]]) + [x, y]


# ---------------------------------------------------------------------------------------------
# Static scene (cached).

_SHIFT = 4  # fixed-point bits for sub-pixel drawing
_SCALE = 1 << _SHIFT
_NOISE_PAD = 32
_SUPER = 4  # supersampling of the robot's patch
_cache: OrderedDict[bytes, dict] = OrderedDict()


def _fixed(px: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(px) * _SCALE).astype(np.int32).reshape(-1, 1, 2)


def _circle(cx: float, cy: float, r: float, n: int = 24) -> np.ndarray:
    a = np.linspace(0, 2 * math.pi, n, endpoint=False)
    return np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])


def _world_key(world) -> bytes:
    if world is None:
        return b"none"
    parts = [world.name, world.width, world.height, world.goal]
    parts += [
        o.points if isinstance(o, Polygon) else (o.cx, o.cy, o.half_w, o.half_h, o.angle)
        for o in world.obstacles
    ]
    if world.grid is not None:
        g = world.grid
        parts += [g.resolution, g.origin_x, g.origin_y, hashlib.sha1(g.occupied.tobytes()).digest()]
    return repr(parts).encode()


def _surfaces_key(world) -> bytes:
    """The floor layer's part of the cache key: the floor's surface and every region
    (surface, layer, outline) with their looks, so that the same world with other surfaces
    (or a surface with another look) is another scene."""
    if world is None or not world.has_surfaces:
        return b""
    parts = [world.surface, floor_look(world.surface)]
    parts += [
        (r.surface, r.layer.value, r.corners().tolist(), floor_look(r.surface))
        for r in world.surfaces
    ]
    return repr(parts).encode()


def _floor(world, camera: CameraModel, rng) -> np.ndarray:
    """The floor layer as the camera sees it (:mod:`agents.sim.floor_look`), float32 BGR:
    each surface's look under the one lighting gradient, blended at the boundaries."""
    h, w = camera.height, camera.width
    yy, xx = np.mgrid[0:h, 0:w]
    r2 = ((xx - w * 0.45) / w) ** 2 + ((yy - h * 0.55) / h) ** 2
    light = 1.15 - 0.55 * r2
    floor = floor_look(world.surface if world is not None else "")
    # The floor's own surface takes the scene's seed first: a world without regions draws
    # the texture it always did (the mat's bytes of before).
    img = look_image(floor, light, r2, rng)
    if world is None or not any(r.on("floor") for r in world.surfaces):
        return img
    seed = int(rng.integers(0, 2**32))
    base, parts = img, {}
    for name, alpha in region_masks(world, camera.world_to_pixel, w, h):
        look = floor_look(name)
        if name not in parts:  # the floor's own texture runs on under a region of its look
            parts[name] = (
                base
                if look is floor
                else look_image(
                    look, light, r2, np.random.default_rng([seed, zlib.crc32(name.encode())])
                )
            )
        a = alpha[..., None]
        img = img + a * (parts[name] - img)  # painted over: the last region wins
    return img


def _background(world, camera: CameraModel, blur: float) -> dict:
    # The seed comes from the world's geometry and the camera, as before; the cache key also
    # holds the floor's surfaces (else a scene of the same world without them would be reused).
    seed_key = hashlib.sha1(_world_key(world) + camera.key() + repr(blur).encode()).digest()
    key = hashlib.sha1(seed_key + _surfaces_key(world)).digest()
    hit = _cache.get(key)
    if hit is not None:
        _cache.move_to_end(key)
        return hit
    h, w = camera.height, camera.width
    seed = int.from_bytes(seed_key[:4], "little")
    rng = np.random.default_rng(seed)
    # The floor: each surface's look (the mat: grey rubber with coarse texture) under a
    # lighting gradient (brighter at the centre).
    img = np.clip(_floor(world, camera, rng), 0, 255).astype(np.uint8)
    # Outside the floor: a darker surround, so the floor edge is visible.
    if world is not None:
        floor = camera.world_to_pixel(
            [[0, 0], [world.width, 0], [world.width, world.height], [0, world.height]]
        )
        mask = np.zeros((h, w), np.uint8)
        cv2.fillPoly(mask, [_fixed(floor)], 255, cv2.LINE_AA, _SHIFT)
        dark = (img * 0.55).astype(np.uint8)
        img = np.where(mask[..., None] > 127, img, dark)
        for ob in world.obstacles:
            cv2.fillPoly(
                img,
                [_fixed(camera.world_to_pixel(ob.corners()))],
                COLORS["obstacle"],
                cv2.LINE_AA,
                _SHIFT,
            )
        if world.grid is not None:
            g = world.grid
            occ = g.occupied.astype(np.uint8) * 255
            rows, cols = occ.shape
            # Grid cell index (col, row) -> world -> pixel, then warp the occupancy in.
            G = np.array(
                [[g.resolution, 0, g.origin_x], [0, g.resolution, g.origin_y], [0, 0, 1.0]]
            )
            warped = cv2.warpPerspective(occ, camera.H @ G, (w, h), flags=cv2.INTER_LINEAR)
            img[warped > 127] = COLORS["obstacle"]
        if world.goal is not None:
            gx, gy = world.goal[:2]
            arm, half = 0.05, 0.01  # the goal cross: 10 cm arms, 2 cm bars
            for hw_, hh_ in ((arm, half), (half, arm)):
                rect = [[gx - hw_, gy - hh_], [gx + hw_, gy - hh_], [gx + hw_, gy + hh_]]
                rect.append([gx - hw_, gy + hh_])
                cv2.fillPoly(
                    img, [_fixed(camera.world_to_pixel(rect))], COLORS["goal"], cv2.LINE_AA, _SHIFT
                )
    if blur > 0:
        img = cv2.GaussianBlur(img, (0, 0), blur)
    # Noise bank: frames take a random crop, so per-frame noise costs two saturating adds.
    nrng = np.random.default_rng(seed ^ 0x5EED)
    noise = nrng.normal(0, 1, (h + _NOISE_PAD, w + _NOISE_PAD, 3)).astype(np.float32)
    entry = {"img": img, "noise": noise, "scaled": {}}
    _cache[key] = entry
    while len(_cache) > 8:
        _cache.popitem(last=False)
    return entry


def _noise_planes(entry: dict, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    planes = entry["scaled"].get(sigma)
    if planes is None:
        n = entry["noise"] * sigma
        planes = (
            np.clip(n, 0, 255).round().astype(np.uint8),
            np.clip(-n, 0, 255).round().astype(np.uint8),
        )
        entry["scaled"][sigma] = planes
    return planes


# ---------------------------------------------------------------------------------------------
# The robot.


def _limb_polygon(k: int, curled: bool, limbs: int = 4) -> np.ndarray:
    """Body-frame outline of limb ``k`` (0..N-1, limb 1 along +x, then counter-clockwise
    360/N degrees apart)."""
    a = k * math.pi / 2 if limbs == 4 else k * 2.0 * math.pi / limbs
    if curled:
        L, tip = LIMB_CURLED_LENGTH, LIMB_BASE_HALF_WIDTH * 0.95
    else:
        L, tip = LIMB_LENGTH, LIMB_TIP_HALF_WIDTH
    local = np.array(
        [
            [HUB_RADIUS * 0.6, -LIMB_BASE_HALF_WIDTH],
            [L, -tip],
            [L + tip * 0.6, 0.0],
            [L, tip],
            [HUB_RADIUS * 0.6, LIMB_BASE_HALF_WIDTH],
        ]
    )
    if curled:
        # A curled limb is a short, fat stub ending in a round knot.
        local = np.vstack(
            [local[:1], _circle(L - tip * 0.3, 0.0, tip, 12)[[9, 10, 11, 0, 1, 2, 3]], local[-1:]]
        )
    c, s = math.cos(a), math.sin(a)
    return local @ np.array([[c, s], [-s, c]])


def _body_to_world(pts: np.ndarray, pose) -> np.ndarray:
    x, y, th = pose
    c, s = math.cos(th), math.sin(th)
    return np.asarray(pts) @ np.array([[c, s], [-s, c]]) + [x, y]


def _tether_end(camera: CameraModel, start_px: np.ndarray, direction: float) -> np.ndarray:
    """Where the ray from ``start_px`` along image angle ``direction`` leaves the image."""
    d = np.array([math.cos(direction), math.sin(direction)])
    ts = []
    for i, lim in ((0, camera.width), (1, camera.height)):
        if abs(d[i]) > 1e-9:
            for edge in (-2.0, lim + 2.0):
                t = (edge - start_px[i]) / d[i]
                if t > 0:
                    ts.append(t)
    return start_px + d * (min(ts) if ts else 1.0)


def render_frame(
    world,
    pose,
    state: int,
    camera: CameraModel | None = None,
    rng: np.random.Generator | None = None,
    *,
    tether: bool = True,
    tether_via: list | None = None,
    tether_anchor: tuple[float, float] | None = None,
    tether_width: float = TETHER_WIDTH,
    noise: float = 3.0,
    blur: float = 0.7,
    flicker: float = 0.02,
    robot=None,
) -> np.ndarray:
    """Render one overhead frame (BGR ``uint8``, ``camera.height`` x ``camera.width``).

    - ``world``: a :class:`common.world.WorldMap` (obstacles, goal, the floor's surfaces) or
      None for a bare mat.
    - ``pose``: the hub pose (x m, y m, theta rad) in the world frame.
    - ``state``: robot state 1..2^N; curled limbs (bit 1) are drawn curled.
    - ``camera``: the :class:`CameraModel` (default: the shipped sim camera).
    - ``rng``: a ``numpy.random.Generator`` (noise, flicker); same seed, same frames.
    - ``tether``: draw the tether from the hub to the image edge (towards
      ``tether_anchor``, a pixel point, default the middle of the top edge), passing over the
      world points ``tether_via`` first (e.g. over markers, to occlude them on purpose).
    - ``noise``: sensor noise sigma (grey levels), ``blur``: Gaussian blur sigma (pixels),
      ``flicker``: relative sigma of a global brightness change per frame (lighting).
    - ``robot``: the :class:`common.robot.Robot` drawn (None: the paper's four-limb robot
      with the camera's marker layout): its limbs, and its markers unless the camera's
      layout has as many (:func:`robot_marker_layout`).
    """
    from common.robot import state_bits  # the bit order the whole project shares

    if camera is None:
        camera = _default_camera()
    if rng is None:
        rng = np.random.default_rng(0)
    pose = _checked_pose(pose)
    limbs = 4 if robot is None else robot.limbs
    try:
        bits = state_bits(state, limbs)
    except ValueError as exc:
        raise RenderError(f"state: {exc}") from None
    entry = _background(world, camera, blur)
    img = entry["img"].copy()

    # Robot: limbs, hub, markers; all in world metres projected through the homography.
    polys = [_body_to_world(_limb_polygon(k, bool(bits[k]), limbs), pose) for k in range(limbs)]
    hub = _body_to_world(_circle(0.0, 0.0, HUB_RADIUS, 32), pose)
    body_px = [camera.world_to_pixel(p) for p in polys] + [camera.world_to_pixel(hub)]
    markers = marker_points(pose, robot_marker_layout(camera.marker_layout, robot))
    marker_px = [camera.world_to_pixel(_circle(mx, my, MARKER_RADIUS, 20)) for mx, my in markers]
    tether_px, thick = None, 0.0
    if tether:
        tether_px, thick = _tether_path(camera, pose, tether_via, tether_anchor, tether_width)
        # Outside the robot's patch the tether is drawn at image resolution.
        cv2.polylines(
            img,
            [_fixed(tether_px)],
            False,
            COLORS["tether"],
            max(1, round(thick)),
            cv2.LINE_AA,
            _SHIFT,
        )
    _draw_robot(img, camera, body_px, marker_px, tether_px, thick, blur)
    _sensor(img, camera, entry, rng, noise, flicker)
    return img


def _checked_pose(pose) -> tuple[float, float, float]:
    try:
        pose = tuple(float(v) for v in pose)
    except (TypeError, ValueError):
        raise RenderError(f"pose must be (x, y, theta), got {pose!r}") from None
    if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
        raise RenderError(f"pose must be three finite numbers (x, y, theta), got {pose!r}")
    return pose


def _tether_path(camera: CameraModel, pose, via, anchor, width: float):
    """The tether's polyline in pixels (hub, the ``via`` world points, the image edge
    towards ``anchor``) and its width in pixels."""
    hub_px = camera.world_to_pixel([pose[:2]])[0]
    path = [hub_px]
    if via:
        path += list(camera.world_to_pixel(via))
    anchor = np.array(anchor if anchor else (camera.width * 0.5, -10.0))
    last = path[-1]
    direction = math.atan2(anchor[1] - last[1], anchor[0] - last[0])
    path.append(_tether_end(camera, last, direction))
    # Width in pixels from the local scale of the homography at the hub.
    scale = np.linalg.norm(camera.world_to_pixel([[pose[0] + 0.01, pose[1]]]) - hub_px) / 0.01
    return np.array(path), width * scale


def _draw_robot(img, camera: CameraModel, body_px, marker_px, tether_px, thick, blur) -> None:
    """Draw the robot (and the tether over it) into ``img`` in the patch it covers."""
    allpx = np.vstack(body_px)
    lo = np.floor(allpx.min(axis=0)).astype(int) - 6
    hi = np.ceil(allpx.max(axis=0)).astype(int) + 6
    x0, y0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
    x1, y1 = min(int(hi[0]), camera.width), min(int(hi[1]), camera.height)
    if not (x1 > x0 and y1 > y0):
        return
    # The robot is drawn 4x supersampled and averaged down: OpenCV's anti-aliased fill
    # is coarse across scanlines, which would bias marker centroids by ~0.1 px.
    S = _SUPER
    roi = img[y0:y1, x0:x1]
    big = cv2.resize(roi, ((x1 - x0) * S, (y1 - y0) * S), interpolation=cv2.INTER_NEAREST)
    off = np.array([x0, y0], float)

    def sup(p):
        return _fixed((np.asarray(p) - off) * S + (S - 1) / 2)

    for p in body_px:  # one call per polygon: one call fills overlaps even-odd
        cv2.fillPoly(big, [sup(p)], COLORS["body"], cv2.LINE_AA, _SHIFT)
    for p in marker_px:
        cv2.fillPoly(big, [sup(p)], COLORS["marker"], cv2.LINE_AA, _SHIFT)
    if tether_px is not None:
        cv2.polylines(
            big,
            [sup(tether_px)],
            False,
            COLORS["tether"],
            max(1, round(thick * S)),
            cv2.LINE_AA,
            _SHIFT,
        )
    small = cv2.resize(big, (x1 - x0, y1 - y0), interpolation=cv2.INTER_AREA)
    # Blur what was drawn this frame (the static scene is blurred already).
    if blur > 0:
        small = cv2.GaussianBlur(small, (0, 0), blur)
    roi[:] = small


def _sensor(img, camera: CameraModel, entry: dict, rng, noise: float, flicker: float) -> None:
    """The sensor's noise and the lighting's flicker, in place (noise draws first)."""
    if noise > 0:
        plus, minus = _noise_planes(entry, float(noise))
        oy, ox = (int(v) for v in rng.integers(0, _NOISE_PAD, 2))
        h, w = camera.height, camera.width
        cv2.add(img, plus[oy : oy + h, ox : ox + w], dst=img)
        cv2.subtract(img, minus[oy : oy + h, ox : ox + w], dst=img)
    if flicker > 0:
        gain = float(rng.normal(1.0, flicker))
        if abs(gain - 1.0) > 1e-3:
            cv2.convertScaleAbs(img, dst=img, alpha=gain)


_DEFAULT_CAMERA: list[CameraModel] = []


def _default_camera() -> CameraModel:
    if not _DEFAULT_CAMERA:
        _DEFAULT_CAMERA.append(CameraModel.default())
    return _DEFAULT_CAMERA[0]
