"""The floor the simulated body walks on: a motion model per surface of a world's floor.

Issue 22, "The simulator walks on them": a world may name surfaces
(:mod:`common.world_surfaces`); the body moves each transition by the motion model of the
surface under its hub on the world's **floor** layer (what the robot really walks on, which
the map may get wrong). The model of a surface:

- the three-limb robot (``terresoro3``): ``models/terresoro3_<surface>.json``, the 56
  primitives learned from that surface's real Euler tours (``black_mat``, ``whiteboard``,
  ``carpet``);
- the paper's four-limb robot (``terresoro4``): **synthetic** surfaces named after the
  simulator's variants (:data:`SYNTHETIC_SURFACES`): ``default`` is the shipped default
  model (the floor of the reference trials), ``slippery`` and ``lopsided`` the variants of
  :mod:`agents.sim.variants` (less grip, more spread; a weaker limb 2, a stronger limb 4
  and less grip), ``rough`` the variant as distinct from the default as the real carpet is
  from the real mat (more grip and a twist on every step). None of them drifts: a
  variant's means are fixed, the same at every cycle of a run. No real four-limb data of several surfaces exists: these are made up to
  exercise the planner and the surface filter, and documented as such;
- any other robot: its shipped ``models/<robot>_<surface>.json``.

A world that names no surface gives no :class:`Floor` (None): the body moves exactly as
before, by its one model. A world naming a surface the simulator has no model of is refused
(:class:`~agents.sim.model.ModelError`) before anything runs, naming the surfaces it has.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from agents.sim.model import DEFAULT_ROBOT, ModelError, MotionModel, load_model, robot_surfaces
from common.world import WorldMap

__all__ = ["SYNTHETIC_SURFACES", "Floor", "sim_surfaces", "surface_model", "world_floor"]

# The paper's robot's synthetic surfaces -> the model (a variant name) that moves it there.
SYNTHETIC_SURFACES: dict[str, str] = {
    "default": "default",
    "slippery": "slippery",
    "lopsided": "lopsided",
    "rough": "rough",
}


def sim_surfaces(robot) -> list[str]:
    """The surfaces the simulator has a motion model of for ``robot``."""
    if robot.name == DEFAULT_ROBOT:
        return list(SYNTHETIC_SURFACES)
    return robot_surfaces(robot)


# (robot name, states, surface) -> model: the evaluator builds a body per run, and a
# variant is made anew on every load (the body never changes a model).
_CACHE: dict[tuple[str, int, str], MotionModel] = {}


def surface_model(robot, surface: str) -> MotionModel:
    """The motion model of ``robot`` on ``surface`` (module doc); raises ModelError naming
    the surfaces the simulator has."""
    key = (robot.name, robot.n_states, surface)
    if key not in _CACHE:
        _CACHE[key] = _load_surface_model(robot, surface)
    return _CACHE[key]


def _load_surface_model(robot, surface: str) -> MotionModel:
    have = sim_surfaces(robot)
    if surface not in have:
        raise ModelError(
            f"the simulator has no motion model of robot {robot.name!r} on surface "
            f"{surface!r}: it has {', '.join(map(repr, have)) or 'none'}"
        )
    if robot.name == DEFAULT_ROBOT:
        m = load_model(SYNTHETIC_SURFACES[surface])
        m.surface = surface
    else:
        m = load_model(f"{robot.name}_{surface}", robot=robot)
    m.check_robot(robot)
    return m


@dataclass
class Floor:
    """A world's floor layer and the motion model of each of its surfaces."""

    world: WorldMap
    models: dict[str, MotionModel]

    def __post_init__(self) -> None:
        # The floor's regions, the last first (it wins), as plain-float point tests: the
        # body asks once a transition, and numpy on one point costs ~10 us a region.
        self._tests = [
            (r.surface, _point_test(r.shape))
            for r in reversed(self.world.surfaces)
            if r.on("floor")
        ]

    @property
    def default(self) -> MotionModel:
        """The model of the floor's own surface (outside every region)."""
        return self.models[self.world.surface]

    def surface_at(self, x: float, y: float) -> str:
        """The surface under the hub at ``(x, y)`` on the floor layer: the same answer as
        ``world.surface_at(x, y, layer="floor")``, faster."""
        x, y = float(x), float(y)
        for surface, inside in self._tests:
            if inside(x, y):
                return surface
        return self.world.surface


def _point_test(shape):
    """``inside(x, y) -> bool`` for a region's shape: a rotated rectangle or a polygon,
    with the same rule as its ``contains`` (edges count as inside the rectangle; the polygon
    by the even-odd rule)."""
    from common.world import Obstacle

    if isinstance(shape, Obstacle):
        c, s = math.cos(shape.angle), math.sin(shape.angle)
        cx, cy, hw, hh = shape.cx, shape.cy, shape.half_w, shape.half_h

        def inside_rect(x: float, y: float) -> bool:
            dx, dy = x - cx, y - cy
            return abs(c * dx + s * dy) <= hw and abs(-s * dx + c * dy) <= hh

        return inside_rect
    pts = [(float(a), float(b)) for a, b in shape.points]

    def inside_polygon(x: float, y: float) -> bool:
        inside = False
        for k in range(len(pts)):
            (x0, y0), (x1, y1) = pts[k - 1], pts[k]
            if y0 != y1 and (y0 > y) != (y1 > y) and x < x0 + (y - y0) * (x1 - x0) / (y1 - y0):
                inside = not inside
        return inside

    return inside_polygon


def world_floor(world: WorldMap, robot) -> Floor | None:
    """The :class:`Floor` of ``world`` for ``robot`` (a :class:`common.robot.Robot`), or None
    when the world names no surface. Raises ModelError naming the world, the surfaces it
    names that the simulator has no model of, and the ones it has."""
    if not world.surface and not world.surfaces:
        return None
    names = world.surface_names("floor")
    have = sim_surfaces(robot)
    bad = [n for n in names if n not in have]
    if bad:
        raise ModelError(
            f"world {world.path or world.name!r}: the simulator has no motion model of robot "
            f"{robot.name!r} on surface{'s' if len(bad) > 1 else ''} "
            f"{', '.join(map(repr, bad))}: it has {', '.join(map(repr, have)) or 'none'}"
        )
    models = {n: surface_model(robot, n) for n in names}
    return Floor(world, models)
