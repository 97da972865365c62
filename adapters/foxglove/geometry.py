"""Plain geometry of the view: rotations, the robot's drawing, circles, polygons, paths.

All in world metres (x right, y up, theta counter-clockwise from +x); nothing here knows
Foxglove. The robot's drawing follows the robot description: a hub and N limbs (four for
the paper's robot, three for its sibling), limb 1 along the body's +x axis and the others
360/N degrees apart counter-clockwise; a limb whose bit is 1 in the robot state is curled
(short and fat), else relaxed (long and thin).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from common.robot import state_bits

__all__ = [
    "yaw_quaternion",
    "limb_bits",
    "LimbShape",
    "limb_shapes",
    "circle_points",
    "triangulate",
    "PathTrail",
    "HUB_RADIUS",
]

# Drawing dimensions (m): the robot as the simulator draws it (a 5 cm hub, 11.5 cm limbs).
HUB_RADIUS = 0.05
LIMB_ROOT = 0.03  # where a limb leaves the hub, from the hub centre
LIMB_RELAXED_LENGTH = 0.115  # hub centre to tip, relaxed
LIMB_CURLED_LENGTH = 0.07  # hub centre to the knot, curled
LIMB_RELAXED_WIDTH = 0.035
LIMB_CURLED_WIDTH = 0.05


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of the rotation by ``theta`` rad about +z."""
    return (0.0, 0.0, math.sin(theta / 2.0), math.cos(theta / 2.0))


def limb_bits(state: int, limbs: int = 4) -> tuple[int, ...]:
    """Limb bits (limb 1 first) of robot state ``state`` (1..2^N for N ``limbs``): state m
    is m-1 in binary, limb 1 the most significant bit. Raises ValueError outside 1..2^N."""
    top = 1 << limbs
    if isinstance(state, bool) or not isinstance(state, int) or not 1 <= state <= top:
        raise ValueError(f"robot state {state!r} is not in 1..{top}")
    return state_bits(state, limbs)


@dataclass(frozen=True)
class LimbShape:
    """One limb in the body frame: a box from the hub along ``angle`` (rad), ``centre``
    its middle, ``length`` x ``width``; ``tip`` its end (where a curled limb's knot is)."""

    limb: int  # 1..N
    curled: bool
    angle: float
    centre: tuple[float, float]
    length: float
    width: float
    tip: tuple[float, float]


def limb_shapes(state: int | None, limbs: int = 4) -> list[LimbShape]:
    """The N ``limbs`` of robot state ``state`` (None: unknown, drawn relaxed)."""
    bits = limb_bits(state, limbs) if state is not None else (0,) * limbs
    out = []
    for k, bit in enumerate(bits):
        a = k * math.pi / 2 if limbs == 4 else k * 2.0 * math.pi / limbs
        end = LIMB_CURLED_LENGTH if bit else LIMB_RELAXED_LENGTH
        mid = (LIMB_ROOT + end) / 2
        c, s = math.cos(a), math.sin(a)
        out.append(
            LimbShape(
                limb=k + 1,
                curled=bool(bit),
                angle=a,
                centre=(mid * c, mid * s),
                length=end - LIMB_ROOT,
                width=LIMB_CURLED_WIDTH if bit else LIMB_RELAXED_WIDTH,
                tip=(end * c, end * s),
            )
        )
    return out


def circle_points(x: float, y: float, r: float, n: int = 48) -> list[tuple[float, float]]:
    """``n`` points on the circle of radius ``r`` around (x, y), counter-clockwise."""
    return [
        (x + r * math.cos(2 * math.pi * k / n), y + r * math.sin(2 * math.pi * k / n))
        for k in range(n)
    ]


def _cross(o, a, b) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _inside(p, a, b, c) -> bool:
    return _cross(a, b, p) >= 0 and _cross(b, c, p) >= 0 and _cross(c, a, p) >= 0


def triangulate(points: Sequence[Sequence[float]]) -> list[tuple[int, int, int]]:
    """Triangles (vertex indices) covering a simple polygon, by ear clipping.

    Works for convex and concave polygons in either orientation; a degenerate polygon
    (collinear vertices) gives the triangles found before it degenerates.
    """
    n = len(points)
    if n < 3:
        return []
    pts = [(float(p[0]), float(p[1])) for p in points]
    area = sum(pts[i][0] * pts[(i + 1) % n][1] - pts[(i + 1) % n][0] * pts[i][1] for i in range(n))
    idx = list(range(n)) if area > 0 else list(range(n))[::-1]  # counter-clockwise
    tris: list[tuple[int, int, int]] = []
    guard = 0
    while len(idx) > 3 and guard < 4 * n * n:
        guard += 1
        for k in range(len(idx)):
            i, j, m = idx[k - 1], idx[k], idx[(k + 1) % len(idx)]
            a, b, c = pts[i], pts[j], pts[m]
            if _cross(a, b, c) <= 1e-15:
                continue  # reflex or flat: not an ear
            if any(_inside(pts[q], a, b, c) for q in idx if q not in (i, j, m)):
                continue
            tris.append((i, j, m))
            del idx[k]
            break
        else:
            break  # no ear left: degenerate remainder
    if len(idx) == 3:
        tris.append((idx[0], idx[1], idx[2]))
    return tris


class PathTrail:
    """The measured path: the hub positions at least ``spacing`` m apart, and always the
    newest one last (it moves with the robot until the robot has gone ``spacing`` further).
    At most ``limit`` points: beyond, every other point is dropped and the spacing doubled,
    so a long run keeps its whole shape, coarser."""

    def __init__(self, spacing: float = 0.002, limit: int = 5000):
        if not spacing > 0 or limit < 3:
            raise ValueError("PathTrail needs spacing > 0 and limit >= 3")
        self.spacing = spacing
        self.limit = limit
        self.points: list[tuple[float, float]] = []

    def add(self, x: float, y: float) -> bool:
        """Add the newest position; True when the path changed."""
        p = (float(x), float(y))
        pts = self.points
        if pts and pts[-1] == p:
            return False
        if len(pts) >= 2 and math.hypot(p[0] - pts[-2][0], p[1] - pts[-2][1]) < self.spacing:
            pts[-1] = p
            return True
        pts.append(p)
        if len(pts) > self.limit:
            self.points = pts[:-1:2] + [pts[-1]]
            self.spacing *= 2
        return True
