"""The simulator's core without the bus: a body in a world, a sim clock, frame pacing.

:class:`Simulation` turns limb-state changes (from the emulated board; states 1..2^N of the
robot description, which must be the motion model's) into body motion at
simulated time ``t_sim = speed * (t_wall - t0)``, renders overhead frames
(:func:`agents.sim.render.render_frame`) and reports collisions. :class:`FramePacer` decides
when the next frame is due: ``fps`` frames per second of *sim* time, but above speed 1 never more than
``max_wall_fps`` per wall second (above ``--speed 1`` two cores cannot render and localize
600 frames a second), and measures the rate it achieved.

A world that names surfaces gets a :class:`agents.sim.floor.Floor`: the body walks on each
surface's motion model (the world's surfaces win over ``model``, which then only serves a
world without surfaces), and :class:`SurfaceCrossing` records each time the hub ends a
primitive on another surface than before. A surface the simulator has no model of is
refused at construction, naming the ones it has.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from agents.sim.body import Body, BodyKnobs, Step, TimedBody
from agents.sim.floor import world_floor
from agents.sim.model import MotionModel
from common.world import WorldMap

__all__ = ["Simulation", "FramePacer", "Collision", "SurfaceCrossing"]


@dataclass
class Collision:
    """A primitive that the body could not complete: it stopped against an obstacle."""

    sim_time: float
    pose: list[float]
    from_state: int
    to_state: int
    fraction: float
    count: int


@dataclass
class SurfaceCrossing:
    """The hub ended a primitive on another surface of the floor than it was on."""

    sim_time: float
    pose: list[float]
    from_surface: str
    to_surface: str
    count: int  # crossings so far


@dataclass
class FramePacer:
    """When frames are due, in wall time, and the rate achieved."""

    fps: float = 30.0  # frames per second of sim time
    speed: float = 1.0
    max_wall_fps: float = 15.0
    _next: float = 0.0
    _times: list[float] = field(default_factory=list)

    def __post_init__(self) -> None:
        if not (self.fps > 0 and self.speed > 0 and self.max_wall_fps > 0):
            raise ValueError(
                f"fps ({self.fps}), speed ({self.speed}) and max_wall_fps "
                f"({self.max_wall_fps}) must all be > 0"
            )

    @property
    def wall_interval(self) -> float:
        """Wall seconds between frames (the wall-time bound applies above speed 1 only)."""
        if self.speed <= 1.0:
            return 1.0 / (self.fps * self.speed)
        return max(1.0 / (self.fps * self.speed), 1.0 / self.max_wall_fps)

    @property
    def target_wall_fps(self) -> float:
        return 1.0 / self.wall_interval

    @property
    def sim_fps(self) -> float:
        """Frames per second of sim time it aims at (below ``fps`` when bounded)."""
        return self.target_wall_fps / self.speed

    def due(self, now: float) -> bool:
        """Whether a frame is due at wall time ``now``; if so, it is counted as rendered."""
        if now < self._next:
            return False
        # Skip rather than burst when late: the next frame is one interval from now.
        self._next = max(self._next + self.wall_interval, now)
        if now - self._next > self.wall_interval:
            self._next = now + self.wall_interval
        self._times.append(now)
        if len(self._times) > 300:
            del self._times[:150]
        return True

    def wait_time(self, now: float) -> float:
        return max(self._next - now, 0.0)

    def achieved_wall_fps(self) -> float:
        """Frames per wall second over the recent frames (0 before two frames)."""
        t = self._times
        if len(t) < 2 or t[-1] <= t[0]:
            return 0.0
        return (len(t) - 1) / (t[-1] - t[0])


class Simulation:
    """A body in a world with a sim clock. Not thread-safe: the agent serialises calls."""

    def __init__(
        self,
        model: MotionModel,
        world: WorldMap,
        *,
        speed: float = 1.0,
        knobs: BodyKnobs | None = None,
        start=None,
        state: int = 1,
        t0: float | None = None,
        render_seed: int | None = None,
        robot=None,
    ):
        if not (math.isfinite(speed) and speed > 0):
            raise ValueError(f"speed must be > 0, got {speed}")
        start = (
            start
            if start is not None
            else (world.start or (world.width / 2, world.height / 2, 0.0))
        )
        if robot is not None:
            model.check_robot(robot)
        self.robot = robot  # a common.robot.Robot (None: the paper's four-limb robot)
        self.world = world
        self.speed = float(speed)
        self.knobs = knobs or BodyKnobs()
        # (no robot given: the robot whose model it is)
        self.floor = world_floor(world, robot or _robot_of(model))
        self.body = Body(model, world, start, state=state, knobs=self.knobs, floor=self.floor)
        self.hub_surface = self.body.surface  # "" without surfaces
        self.crossings: list[SurfaceCrossing] = []
        self._taken = 0
        if self.body.blocked(start[0], start[1]):
            raise ValueError(
                f"start pose {tuple(round(v, 3) for v in start)} of world {world.name!r} puts "
                f"the body (radius {model.body_radius} m) in an obstacle or off the floor"
            )
        self.timed = TimedBody(self.body)
        self.t0 = time.time() if t0 is None else t0
        seed = self.knobs.seed if render_seed is None else render_seed
        self.render_rng = np.random.default_rng([seed, 0xF4A3])
        self.min_clearance = self.body.clearance(start[0], start[1])
        self.collisions: list[Collision] = []
        self._camera = None

    def sim_time(self, wall: float | None = None) -> float:
        """Simulated seconds since the start (``speed`` x wall seconds)."""
        wall = time.time() if wall is None else wall
        return max(wall - self.t0, 0.0) * self.speed

    def on_limb_state(
        self, state: int, wall: float | None = None
    ) -> tuple[Step | None, Collision | None]:
        """The board entered ``state`` now: start its primitive. Returns it and any collision."""
        t = self.sim_time(wall)
        step = self.timed.set_state(state, t)
        if step is None:
            return None, None
        c = self.body.clearance(step.end[0], step.end[1])
        self.min_clearance = min(self.min_clearance, c)
        hit = None
        if step.collided:
            hit = Collision(
                sim_time=t,
                pose=[float(v) for v in step.end],
                from_state=step.from_state,
                to_state=step.to_state,
                fraction=step.fraction,
                count=self.body.collisions,
            )
            self.collisions.append(hit)
        self._track_surface(t, step)
        return step, hit

    def _track_surface(self, t: float, step: Step) -> None:
        if self.floor is None:
            return
        now = self.floor.surface_at(step.end[0], step.end[1])
        if now != self.hub_surface:
            self.crossings.append(
                SurfaceCrossing(
                    sim_time=t,
                    pose=[float(v) for v in step.end],
                    from_surface=self.hub_surface,
                    to_surface=now,
                    count=len(self.crossings) + 1,
                )
            )
            self.hub_surface = now

    def take_crossings(self) -> list[SurfaceCrossing]:
        """The crossings not taken yet (the agent publishes each as an event)."""
        out, self._taken = self.crossings[self._taken :], len(self.crossings)
        return out

    def pose(self, wall: float | None = None) -> np.ndarray:
        """True hub pose now (interpolated during a primitive)."""
        return self.timed.pose_at(self.sim_time(wall))

    def render(self, pose, camera=None) -> np.ndarray:
        """A BGR frame of the scene with the body at ``pose``."""
        from agents.sim.render import CameraModel, render_frame

        if camera is None:
            if self._camera is None:
                self._camera = CameraModel.default()
            camera = self._camera
        return render_frame(
            self.world, pose, self.body.state, camera, self.render_rng, robot=self.robot
        )


def _robot_of(model: MotionModel):
    from common.robot import load_robot

    return load_robot(model.robot)
