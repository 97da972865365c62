"""One closed (or open) loop of the evaluation, in-process and seeded.

No bus and no processes: a run couples the sim's :class:`~agents.sim.body.Body` (seeded)
with the planner's pure :class:`~agents.planner.supervisor.Supervisor` through an in-process
stand-in for the legacy bridge and board, on a simulated clock:

- a gait command runs state by state, ``state_duration`` s each; every limb change moves
  the body by a primitive draw (obstacles are physical, collisions counted);
- after every state the supervisor gets a measured pose: the true pose plus Gaussian
  noise (``[sim] eval_pose_noise`` m, a tenth of it in rad), or with ``--vision`` the pose
  the camera's :class:`~agents.camera.localizer.Localizer` finds in a frame rendered by
  :func:`agents.sim.render.render_frame` (no pose when it loses track);
- the bridge's statuses: ``accepted``, ``state``, ``cycle`` per completed cycle, ``done``;
  like the published firmware, a running command is never interrupted (an estop drops the
  queued ones).

Success: the supervisor reports ``reached`` while the true hub is within the goal radius
(plus ``REACH_TOLERANCE``, 5 mm: what the camera resolves), with no collision. Open loop is
the same supervisor with both re-planning policies off (the initial plan, executed to its
end).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from agents.evaluation.surface_arms import TruthPlanner
from agents.planner.planner import Planner
from agents.planner.supervisor import Supervisor
from agents.sim.body import Body, BodyKnobs
from agents.sim.floor import world_floor
from agents.sim.model import MotionModel
from common import messages, se2
from common.config import Config
from common.gaits import GaitLibrary
from common.messages import GaitStatusKind, SupervisorMode
from common.world import WorldMap
from common.world_surfaces import Layer

__all__ = ["RunResult", "run_once", "REACH_TOLERANCE", "IDLE_LIMIT"]

# A camera resolves the hub to a few millimetres: a goal declared reached from a measured
# pose counts when the true hub is within the radius plus this.
REACH_TOLERANCE = 0.005  # m
IDLE_LIMIT = 30.0  # s of sim time with nothing to run before a run is declared over


@dataclass
class RunResult:
    """One seeded run."""

    world: str
    seed: int
    closed_loop: bool
    success: bool
    reached: bool  # the supervisor said so
    mode: str
    reason: str
    collisions: int
    replans: int
    cycles: int
    time: float  # s of sim time (to reaching the goal, or to the end)
    final_distance: float  # m, true hub to goal at the end
    poses_lost: int = 0
    wall: float = 0.0
    closest_approach: float = math.inf  # m, body disc edge to the nearest obstacle (min)
    surprises: int = 0  # re-plans for surprise
    first_replan_cycle: int | None = None  # gait cycles run when the first re-plan came
    # share of measured cycles outside the plan's 1 - surprise_risk region (any policy)
    surprise_share: float = 0.0
    # surfaces (issue 22): the supervisor's switches of the confident surface (its
    # ``surface_changed`` events); where the map is wrong, the gait cycles completed when the
    # hub first stood where the floor is not what the map says, and those from then to the
    # first switch to the floor's surface there (None: never entered, or never switched)
    surface_switches: int = 0
    # of those, the switches to a surface that was under the true hub neither at the start
    # nor at the end of the cycle that made them (a switch onto the wrong surface)
    wrong_switches: int = 0
    wrong_map_entry: int | None = None
    switch_delay: int | None = None
    arm: str = ""


class _Run:
    """The in-process loop of one run."""

    def __init__(
        self, world, library, model, planner, cfg: Config, seed, closed_loop, vision,
        truth_here=False,
    ):  # fmt: skip
        self.world = world
        self.library = library
        self.cfg = cfg
        sc = cfg.sim
        knobs = BodyKnobs(
            noise_scale=sc.noise_scale,
            limb_asymmetry=tuple(sc.limb_asymmetry),
            drift=sc.drift,
            drift_time=sc.drift_time,
            seed=seed,
            broken_limb=sc.broken_limb,  # as the sim agent's body ([sim] broken_limb)
        )
        # A world with surfaces: the body walks on each surface's model, as in the simulator.
        floor = world_floor(world, cfg.robot.description())
        self.body = Body(model, world, world.start, state=1, knobs=knobs, floor=floor)
        self.rng = np.random.default_rng([seed, 0x5EED])
        ssec = dataclasses.replace(cfg.supervisor)
        if not closed_loop:
            ssec.replan = "threshold"
            ssec.replan_on_error = False
            ssec.replan_interval = 0
        self._truth = None
        if truth_here:  # the ceiling: every plan told the true surface under the hub
            planner = self._truth = TruthPlanner(planner, self.true_surface)
        self.sup = Supervisor(world, library, cfg.planner, ssec, planner=planner)
        self.t = 0.0
        self.queue: deque[messages.GaitCommand] = deque()
        self.mode = SupervisorMode.IDLE
        self.reason = ""
        self.reached_at: float | None = None
        self.reached_true = False
        self.cycles = 0
        self.poses_lost = 0
        self.state_duration = cfg.actuator.state_duration
        self.vision = None
        if vision:
            self.vision = _Vision(world, seed, cfg.robot.description())
        self.closest = math.inf
        self._costmap = planner.costmap
        self.events: list[messages.Event] = []
        self.first_replan: int | None = None
        self.switches: list[tuple[int, str]] = []  # (cycles completed, surface switched to)
        self.wrong_switches = 0  # switches to a surface not under the hub (RunResult)
        self._cycle_floor = ""  # the floor's surface under the hub when the cycle began
        # (cycles completed, floor surface) when the hub first stood where the map is wrong
        self.wrong_entry: tuple[int, str] | None = None
        self._map_wrong = any(r.layer != Layer.BOTH for r in world.surfaces)

    # -- messages out of the supervisor -------------------------------------------------------
    def handle(self, outs) -> None:
        for m in outs:
            if isinstance(m, messages.GaitCommand):
                self.queue.append(m)
            elif isinstance(m, messages.Estop) and m.active:
                self.queue.clear()
            elif isinstance(m, messages.Event) and m.kind == "replan":
                self.events.append(m)
                if self.first_replan is None:
                    self.first_replan = self.cycles
            elif isinstance(m, messages.Event) and m.kind == "surface_changed":
                to = str(m.data.get("to", ""))
                self.switches.append((self.cycles, to))
                self.wrong_switches += to not in (self._cycle_floor, self.true_surface())
            elif isinstance(m, messages.SupervisorStatus):
                self.mode, self.reason = m.mode, m.reason
                if m.mode == SupervisorMode.REACHED and self.reached_at is None:
                    self.reached_at = self.t
                    self.reached_true = self.true_distance() <= self.goal_radius + REACH_TOLERANCE
        # A status message is only emitted on changes; read the mode directly too.
        self.mode = self.sup.mode

    @property
    def goal_radius(self) -> float:
        return self.sup.goal[2] if self.sup.goal else self.world.goal_radius

    def true_surface(self) -> str:
        """The surface under the true hub, on the floor layer (what the body walks on)."""
        x, y = float(self.body.pose[0]), float(self.body.pose[1])
        return self.world.surface_at(x, y, layer="floor")

    def _track_wrong_map(self) -> None:
        """Note the first time the hub stands where the floor's surface is not the map's."""
        if not self._map_wrong or self.wrong_entry is not None:
            return
        x, y = float(self.body.pose[0]), float(self.body.pose[1])
        floor = self.world.surface_at(x, y, layer="floor")
        if floor != self.world.surface_at(x, y, layer="map"):
            self.wrong_entry = (self.cycles, floor)

    def switch_delay(self) -> int | None:
        """Cycles from the hub entering the wrong-map region to the first switch to its
        floor surface (the cycle of the entry counts: a switch at the end of it is 1)."""
        if self.wrong_entry is None:
            return None
        at, floor = self.wrong_entry
        for cycles, to in self.switches:
            if to == floor and cycles > at:
                return cycles - at
        return None

    def true_distance(self) -> float:
        gx, gy = self.world.goal
        return math.hypot(self.body.pose[0] - gx, self.body.pose[1] - gy)

    def measure(self):
        if self.vision is not None:
            p = self.vision.measure(self.body.pose, self.body.state, self.t)
            if p is None:
                self.poses_lost += 1
            return p
        n = self.cfg.sim.eval_pose_noise
        x, y, th = self.body.pose
        return messages.Pose(
            x=float(x + self.rng.normal(0, n)),
            y=float(y + self.rng.normal(0, n)),
            theta=float(se2.wrap(th + self.rng.normal(0, n * 10))),
            stamp=self.t,
        )

    def feed_pose(self) -> None:
        p = self.measure()
        if p is not None:
            self.handle(self.sup.on_pose(p, self.t))
        self.handle(self.sup.tick(self.t))

    # -- the bridge and board stand-in --------------------------------------------------------
    def run_command(self, cmd: messages.GaitCommand) -> None:
        cid = cmd.command_id

        def status(kind, cycle, state, done=False):
            return messages.GaitStatus(
                gait=cmd.gait, cycle=cycle, state=state, done=done, kind=kind,
                cycles=cmd.cycles, command_id=cid, stamp=self.t,
            )  # fmt: skip

        self.handle(
            self.sup.on_gait_status(status(GaitStatusKind.ACCEPTED, 0, self.body.state), self.t)
        )
        dur = cmd.state_duration or self.state_duration
        for c in range(cmd.cycles):
            self._cycle_floor = self.true_surface()
            for s in cmd.states:
                self.t += dur
                self.body.transition(s, dur)
                self._track_clearance()
                self._track_wrong_map()
                self.feed_pose()
                self.handle(self.sup.on_gait_status(status("state", c, s), self.t))
            self.cycles += 1
            self.handle(
                self.sup.on_gait_status(status(GaitStatusKind.CYCLE, c + 1, cmd.states[-1]), self.t)
            )
            if self._truth is not None:  # the ceiling re-plans at a boundary (surface_arms)
                self.handle(self._truth.boundary_replan(self.sup, self.t))
        self.handle(
            self.sup.on_gait_status(status("done", cmd.cycles, cmd.states[-1], True), self.t)
        )

    def _track_clearance(self) -> None:
        """Closest approach of the body disc's edge to an obstacle. The cost map's distance
        (cell centres) screens out poses far from everything; near ones get the exact one."""
        x, y = float(self.body.pose[0]), float(self.body.pose[1])
        cm = self._costmap
        rough = float(cm.margin_at(x, y)) + cm.clearance - self.body.model.body_radius
        if rough - 2 * cm.resolution > min(self.closest, 0.1):
            return
        self.closest = min(self.closest, self.body.clearance(x, y))

    def run(self, max_cycles: int) -> None:
        self.handle(self.sup.on_bridge_alive(True, self.t))
        self.feed_pose()
        gx, gy = self.world.goal
        self.handle(self.sup.set_goal((gx, gy, self.world.goal_radius), self.t))
        idle = 0.0
        while (
            self.mode not in (SupervisorMode.REACHED, SupervisorMode.FAILED)
            and self.cycles < max_cycles
        ):
            if self.queue:
                idle = 0.0
                self.run_command(self.queue.popleft())
                continue
            # Nothing to run: time passes, poses keep coming (the supervisor may resume).
            self.t += self.state_duration
            idle += self.state_duration
            self.feed_pose()
            if idle > IDLE_LIMIT and not self.queue:
                break

    def _surprise_share(self) -> float:
        d2 = [h.surprise for h in self.sup.history if h.surprise is not None]
        return sum(d > self.sup.surprise_limit for d in d2) / len(d2) if d2 else 0.0

    def result(self, seed: int, closed_loop: bool, wall: float) -> RunResult:
        reached = self.mode == SupervisorMode.REACHED
        collisions = self.body.collisions
        if not reached and not self.reason and self.cycles >= self.cfg.sim.eval_max_cycles:
            self.reason = f"gave up after {self.cycles} gait cycles"
        return RunResult(
            world=self.world.name,
            seed=seed,
            closed_loop=closed_loop,
            success=bool(reached and self.reached_true and collisions == 0),
            reached=reached,
            mode=self.mode,
            reason=self.sup.reason if not reached else "",
            collisions=collisions,
            replans=self.sup.replans,
            cycles=self.cycles,
            time=self.reached_at if self.reached_at is not None else self.t,
            final_distance=self.true_distance(),
            poses_lost=self.poses_lost,
            wall=wall,
            closest_approach=self.closest,
            first_replan_cycle=self.first_replan,
            surprise_share=self._surprise_share(),
            surprises=sum(
                1 for e in self.events if e.kind == "replan" and e.data.get("reason") == "surprise"
            ),
            surface_switches=len(self.switches),
            wrong_switches=self.wrong_switches,
            wrong_map_entry=self.wrong_entry[0] if self.wrong_entry is not None else None,
            switch_delay=self.switch_delay(),
        )


class _Vision:
    """Render a frame of the true scene and localize it, as the camera agent does."""

    def __init__(self, world: WorldMap, seed: int, robot=None):
        from agents.camera.calibration import load_calibration
        from agents.camera.localizer import Localizer
        from agents.sim.render import CameraModel
        from common.config import CameraSection

        self.world = world
        self.camera = CameraModel.default()
        self.robot = robot  # the robot drawn and localized (None: the paper's)
        heading = world.start[2] if world.start is not None else 0.0
        self.localizer = Localizer(
            load_calibration(), CameraSection(), source="eval", robot=robot,
            initial_heading=heading,
        )  # fmt: skip
        self.rng = np.random.default_rng([seed, 0xCA3])

    def measure(self, pose, state: int, t: float):
        from agents.sim.render import render_frame

        img = render_frame(self.world, pose, state, self.camera, self.rng, robot=self.robot)
        est = self.localizer.step(img, t)
        self.localizer.take_events()
        return est.to_message(source="eval") if est is not None else None


def run_once(
    world: WorldMap,
    library: GaitLibrary,
    model: MotionModel,
    cfg: Config,
    seed: int,
    *,
    closed_loop: bool = True,
    vision: bool = False,
    planner: Planner | None = None,
    truth_here: bool = False,
) -> RunResult:
    """One seeded closed (or open) loop; deterministic for (world, config, seed).
    ``library`` may be a :class:`~common.gaits.GaitLibraries` (a library per surface);
    ``truth_here``: every plan is told the true surface under the hub (the ceiling arm of
    :mod:`agents.evaluation.surface_arms`)."""
    t0 = time.perf_counter()
    planner = planner or Planner(world, library, cfg.planner)
    r = _Run(world, library, model, planner, cfg, seed, closed_loop, vision, truth_here)
    r.run(cfg.sim.eval_max_cycles)
    return r.result(seed, closed_loop, time.perf_counter() - t0)
