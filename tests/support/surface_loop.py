"""Two surfaces for the supervisor's tests: the paper's library as ``mat`` and a slow
``carpet`` made from it, small worlds with a carpet patch, a robot that walks by the floor
under it, and a stand-in for the planner's several-library contract (issue 22, helper B's
``Planner(world, GaitLibraries)``) for as long as the real one is not there.

The carpet's gaits are the mat's, slower (a third of the translation, 40 % of the turn), and
its rotation gait R runs the mat's states in reverse: so a test sees that a chunk's states
come from the library of its step's surface. Each library also holds the other surface's R
as a gait of role ``other`` (measured here, not planned with), so that every cycle the
planner commands has a model on both surfaces and tells them apart.
"""

from __future__ import annotations

import copy
import dataclasses
from pathlib import Path

import numpy as np

from agents.planner.planner import Planner
from common import messages, se2
from common.gaits import GaitLibraries, GaitLibrary, load_library
from common.world import load_world
from support.supervisor_loop import loop

__all__ = [
    "two_surface_libraries",
    "surface_world",
    "world1_with_carpet",
    "FloorRobot",
    "SurfacePlannerStandIn",
    "spy",
    "drive",
]

PUBLISHED = load_library("published")


def _slow(g, xy: float, th: float, **changes):
    m = g.mean.copy()
    m[:2] *= xy
    m[2] *= th
    return dataclasses.replace(g, mean=m, **changes)


def two_surface_libraries() -> GaitLibraries:
    """``mat`` (the published library) and ``carpet`` (slower, R reversed), each with the
    other's R as a gait of role ``other``."""
    mat_r = PUBLISHED.rotation
    carpet_r = _slow(mat_r, 0.35, 0.4, states=tuple(reversed(mat_r.states)))
    mat = {g.name: g for g in PUBLISHED}
    carpet = {g.name: _slow(g, 0.35, 0.4) for g in PUBLISHED.translations}
    carpet[mat_r.name] = carpet_r
    # the other surface's R, as it moves on this one
    mat["Rc"] = dataclasses.replace(
        carpet_r, name="Rc", label="", role="other", mean=mat_r.mean.copy()
    )
    carpet["Rm"] = _slow(mat_r, 0.35, 0.4, name="Rm", label="", role="other")
    libs = GaitLibraries()
    libs.add(GaitLibrary("mat", mat, surface="mat"))
    libs.add(GaitLibrary("carpet", carpet, surface="carpet"))
    return libs


def surface_world(tmp: Path, layer: str = "both", name: str = "patch", floor: str = "mat"):
    """A 1.0 x 0.5 m floor of ``floor``, no obstacle, start (0.1, 0.25, 0), goal (0.8, 0.25),
    and a carpet strip across it at x 0.35..0.55 on ``layer`` (``floor``: the map does not
    know it); ``layer=""``: no strip (mat everywhere); ``layer=""`` and ``floor=""``: a world
    that names no surface at all."""
    text = (
        f'name = "{name}"\nwidth = 1.0\nheight = 0.5\nstart = [0.1, 0.25, 0.0]\n'
        "goal = [0.8, 0.25]\ngoal_radius = 0.03\n" + (f'surface = "{floor}"\n' if floor else "")
    )
    if layer:
        text += (
            '\n[[surface_region]]\nsurface = "carpet"\nrect = [0.35, -0.1, 0.55, 0.6]\n'
            f'layer = "{layer}"\n'
        )
    path = tmp / f"{name}-{layer or 'none'}-{floor or 'nofloor'}.toml"
    path.write_text(text)
    return load_world(path)


def world1_with_carpet(tmp: Path):
    """``(world1, world1 with a carpet strip over a black_mat floor)``: the three-limb
    robot's surfaces (the surface key goes before any table)."""
    plain = load_world("world1")
    path = tmp / "world1-carpet.toml"
    path.write_text(
        'surface = "black_mat"\n'
        + open(plain.path).read()
        + '\n[[surface_region]]\nsurface = "carpet"\nrect = [0.5, 0.0, 0.9, 1.2]\n'
    )
    return plain, load_world(path)


class FloorRobot:
    """A robot that moves each cycle by the gait of the commanded states on the floor's
    surface under its hub (layer ``floor``), sampled from that gait's spread."""

    def __init__(self, world, libs: GaitLibraries, rng, pose_noise=0.001, noise=1.0):
        self.world, self.libs, self.rng = world, libs, rng
        self.g = np.asarray(world.start, dtype=float)
        self.pose_noise = pose_noise
        self.noise = noise  # times each gait's standard deviations
        self.walked: list[str] = []  # the floor's surface of every cycle
        # every Surface message with the floor's surface of the cycle it came after
        self.identified: list[tuple[messages.Surface, str]] = []
        self.landed: list[str] = []  # the floor's surface under the hub after every cycle
        self.landed_at: list[str] = []  # ... of the cycle each of ``identified`` came after

    def gait_on(self, surface: str, states):
        states = tuple(int(s) for s in states)
        return next(g for g in self.libs[surface] if tuple(g.states) == states)

    def cycle(self, states) -> None:
        surface = self.world.surface_at(self.g[0], self.g[1], layer="floor") or "mat"
        g = self.gait_on(surface, states)
        self.walked.append(surface)
        d = self.rng.multivariate_normal(g.mean, g.cov * self.noise**2)
        self.g = se2.compose(self.g, d)
        self.landed.append(self.world.surface_at(self.g[0], self.g[1], layer="floor") or "mat")

    def measure(self) -> messages.Pose:
        n = self.rng.normal(0, self.pose_noise, 3)
        return messages.Pose(x=self.g[0] + n[0], y=self.g[1] + n[1], theta=self.g[2] + n[2] * 5)


class SurfacePlannerStandIn:
    """The planner contract of issue 22 as far as the supervisor uses it: ``libraries``,
    ``library`` (the default surface's), ``library_for``, and ``plan(..., here=)`` whose
    plan carries ``surfaces`` (one per step). It plans the whole way with the library of
    the surface where the plan starts (``here``, else the map's): enough to drive the
    supervisor, not the lattice's per-step prediction. ``calls`` keeps each plan's
    ``(reason, here, surfaces)``, as :func:`spy` does for the real planner."""

    def __init__(self, world, libs: GaitLibraries, section=None):
        self.libraries = libs
        self.library = libs[libs.surfaces[0]]
        self._planners = {s: Planner(world, libs[s], section) for s in libs.surfaces}
        self.calls: list[tuple[str, str | None, list[str]]] = []

    @property
    def world(self):
        return self._planners[self.library.surface].world

    @property
    def costmap(self):
        return self._planners[self.library.surface].costmap

    def set_world(self, world) -> None:
        for p in self._planners.values():
            p.set_world(world)

    def library_for(self, surface: str) -> GaitLibrary:
        return self.libraries[surface or self.library.surface]

    def with_library(self, library):
        other = copy.copy(self)
        return other

    def plan(self, start, goal, radius=None, reason="initial", start_cov=None, *, here=None):
        surface = here or self.world.surface_at(start[0], start[1]) or self.library.surface
        plan = self._planners[surface].plan(start, goal, radius, reason, start_cov)
        plan.surfaces = [surface] * len(plan.steps)
        self.calls.append((str(reason), here, list(plan.surfaces)))
        return plan


def spy(planner):
    """``planner`` keeping, like the stand-in, ``calls``: each plan's ``(reason, here,
    surfaces)`` (plan k of a supervisor is call k)."""
    planner.calls = []
    plan = planner.plan

    def recorded(start, goal, radius=None, reason="initial", start_cov=None, *, here=None):
        got = plan(start, goal, radius, reason, start_cov, here=here)
        planner.calls.append((str(reason), here, list(got.surfaces)))
        return got

    planner.plan = recorded
    return planner


def drive(sup, robot: FloorRobot, max_cycles: int = 600, after_cycle=None):
    """The closed loop of ``sup`` and ``robot`` to the world's goal (the bridge's statuses
    played by :func:`support.supervisor_loop.loop`); returns every message the supervisor
    put out, in order, and keeps each ``Surface`` message with the floor's surface of its
    cycle in ``robot.identified``. ``after_cycle``: as :func:`~support.supervisor_loop.loop`'s."""
    world = robot.world

    def step(cmd):
        robot.cycle(cmd.states)
        return robot.measure()

    def seen(got, t):
        got_surfaces = [m for m in got if isinstance(m, messages.Surface)]
        robot.identified += [(m, robot.walked[-1]) for m in got_surfaces]
        robot.landed_at += [robot.landed[-1]] * len(got_surfaces)
        return after_cycle(got, t) if after_cycle is not None else []

    goal = (world.goal[0], world.goal[1], world.goal_radius)
    return loop(sup, step, max_cycles, goal=goal, start_pose=robot.measure(), after_cycle=seen)
