"""``terresoro eval``: Monte Carlo evaluation of the closed loop, in-process.

No bus and no processes: each run couples the sim's :class:`~agents.sim.body.Body` (seeded)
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
(plus ``REACH_TOLERANCE``, 5 mm: what the camera resolves), with no collision. Open loop is the same supervisor with both re-planning policies off
(the initial plan, executed to its end). Each row reports success rate, collisions,
re-plans, gait cycles and time to goal (median, p90 over the successful runs).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from agents.planner.planner import Planner
from agents.planner.supervisor import Supervisor
from agents.sim.body import Body, BodyKnobs
from agents.sim.model import MotionModel, load_model
from common import messages, se2
from common.config import Config
from common.gaits import GaitLibrary, load_library
from common.world import WorldMap, load_world

__all__ = ["RunResult", "run_once", "evaluate", "format_table", "eval_main", "PAPER_REPLANS"]

PAPER_REPLANS = {"world1": 6, "world2": 6, "world3": 30}  # the paper's one run per world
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


class _Run:
    """The in-process loop of one run."""

    def __init__(self, world, library, model, planner, cfg: Config, seed, closed_loop, vision):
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
        )
        self.body = Body(model, world, world.start, state=1, knobs=knobs)
        self.rng = np.random.default_rng([seed, 0x5EED])
        ssec = dataclasses.replace(cfg.supervisor)
        if not closed_loop:
            ssec.replan_on_error = False
            ssec.replan_interval = 0
        self.sup = Supervisor(world, library, cfg.planner, ssec, planner=planner)
        self.t = 0.0
        self.queue: deque[messages.GaitCommand] = deque()
        self.mode = "idle"
        self.reason = ""
        self.reached_at: float | None = None
        self.reached_true = False
        self.cycles = 0
        self.poses_lost = 0
        self.state_duration = cfg.actuator.state_duration
        self.vision = None
        if vision:
            self.vision = _Vision(world, seed)

    # -- messages out of the supervisor -------------------------------------------------------
    def handle(self, outs) -> None:
        for m in outs:
            if isinstance(m, messages.GaitCommand):
                self.queue.append(m)
            elif isinstance(m, messages.Estop) and m.active:
                self.queue.clear()
            elif isinstance(m, messages.SupervisorStatus):
                self.mode, self.reason = m.mode, m.reason
                if m.mode == "reached" and self.reached_at is None:
                    self.reached_at = self.t
                    self.reached_true = self.true_distance() <= self.goal_radius + REACH_TOLERANCE
        # A status message is only emitted on changes; read the mode directly too.
        self.mode = self.sup.mode

    @property
    def goal_radius(self) -> float:
        return self.sup.goal[2] if self.sup.goal else self.world.goal_radius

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

        self.handle(self.sup.on_gait_status(status("accepted", 0, self.body.state), self.t))
        dur = cmd.state_duration or self.state_duration
        for c in range(cmd.cycles):
            for s in cmd.states:
                self.t += dur
                self.body.transition(s, dur)
                self.feed_pose()
                self.handle(self.sup.on_gait_status(status("state", c, s), self.t))
            self.cycles += 1
            self.handle(self.sup.on_gait_status(status("cycle", c + 1, cmd.states[-1]), self.t))
        self.handle(
            self.sup.on_gait_status(status("done", cmd.cycles, cmd.states[-1], True), self.t)
        )

    def run(self, max_cycles: int) -> None:
        self.handle(self.sup.on_bridge_alive(True, self.t))
        self.feed_pose()
        gx, gy = self.world.goal
        self.handle(self.sup.set_goal((gx, gy, self.world.goal_radius), self.t))
        idle = 0.0
        while self.mode not in ("reached", "failed") and self.cycles < max_cycles:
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

    def result(self, seed: int, closed_loop: bool, wall: float) -> RunResult:
        reached = self.mode == "reached"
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
        )


class _Vision:
    """Render a frame of the true scene and localize it, as the camera agent does."""

    def __init__(self, world: WorldMap, seed: int):
        from agents.camera.calibration import load_calibration
        from agents.camera.localizer import Localizer
        from agents.sim.render import CameraModel
        from common.config import CameraSection

        self.world = world
        self.camera = CameraModel.default()
        self.localizer = Localizer(load_calibration(), CameraSection(), source="eval")
        self.rng = np.random.default_rng([seed, 0xCA3])

    def measure(self, pose, state: int, t: float):
        from agents.sim.render import render_frame

        img = render_frame(self.world, pose, state, self.camera, self.rng)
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
) -> RunResult:
    """One seeded closed (or open) loop; deterministic for (world, config, seed)."""
    t0 = time.perf_counter()
    planner = planner or Planner(world, library, cfg.planner)
    r = _Run(world, library, model, planner, cfg, seed, closed_loop, vision)
    r.run(cfg.sim.eval_max_cycles)
    return r.result(seed, closed_loop, time.perf_counter() - t0)


def evaluate(
    world_name: str,
    cfg: Config,
    runs: int,
    *,
    seed: int = 0,
    closed_loop: bool = True,
    vision: bool = False,
    library: GaitLibrary | None = None,
    model: MotionModel | None = None,
    progress=None,
) -> list[RunResult]:
    """``runs`` seeded runs (seeds ``seed .. seed+runs-1``) on one world."""
    world = load_world(world_name)
    if world.start is None or world.goal is None:
        raise ValueError(f"world {world_name!r} needs a start and a goal to be evaluated")
    library = library or load_library(cfg.planner.gaits)
    model = model or load_model(cfg.sim.model)
    planner = Planner(world, library, cfg.planner)
    out = []
    for k in range(runs):
        out.append(
            run_once(
                world, library, model, cfg, seed + k,
                closed_loop=closed_loop, vision=vision, planner=planner,
            )
        )  # fmt: skip
        if progress is not None:
            progress(out[-1])
    return out


def summarize(results: list[RunResult]) -> dict:
    """The row of the table for one world and mode."""
    n = len(results)
    ok = [r for r in results if r.success]
    times = np.array([r.time for r in ok])
    return {
        "world": results[0].world if results else "",
        "loop": "closed" if results and results[0].closed_loop else "open",
        "runs": n,
        "success": len(ok) / n if n else 0.0,
        "reached": sum(r.reached for r in results) / n if n else 0.0,
        "runs_with_collision": sum(r.collisions > 0 for r in results),
        "collisions": sum(r.collisions for r in results),
        "replans_mean": float(np.mean([r.replans for r in results])) if n else 0.0,
        "replans_median": float(np.median([r.replans for r in results])) if n else 0.0,
        "cycles_median": float(np.median([r.cycles for r in results])) if n else 0.0,
        "time_median": float(np.median(times)) if len(times) else math.nan,
        "time_p90": float(np.percentile(times, 90)) if len(times) else math.nan,
        "final_distance_median": float(np.median([r.final_distance for r in results]))
        if n
        else 0.0,
        "poses_lost": sum(r.poses_lost for r in results),
        "wall_per_run": float(np.mean([r.wall for r in results])) if n else 0.0,
        "paper_replans": PAPER_REPLANS.get(results[0].world) if results else None,
        "failures": _failure_counts(results),
    }


def _failure_counts(results: list[RunResult]) -> dict[str, int]:
    out: dict[str, int] = {}
    for r in results:
        if r.success:
            continue
        if r.collisions and r.reached:
            key = "reached with a collision"
        elif r.reached:
            key = "declared reached, truly outside"
        else:
            # One bucket per kind of reason: numbers differ from run to run.
            key = re.sub(r"\d+(\.\d+)?", "N", (r.reason or r.mode or "unknown").split(":")[0])[:60]
        out[key] = out.get(key, 0) + 1
    return out


def _secs(v: float) -> str:
    """Seconds for the table; '-' when no run reached the goal."""
    return "-" if not math.isfinite(v) else f"{v:.0f}"


def format_table(rows: list[dict]) -> str:
    """A plain-text table of :func:`summarize` rows."""
    head = (
        f"{'world':<8} {'loop':<6} {'runs':>4} {'success':>8} {'collide':>8} "
        f"{'re-plans':>9} {'paper':>5} {'cycles':>7} {'t50 s':>7} {'t90 s':>7} {'s/run':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        paper = (
            r["paper_replans"] if r["paper_replans"] is not None and r["loop"] == "closed" else ""
        )
        lines.append(
            f"{r['world']:<8} {r['loop']:<6} {r['runs']:>4} {r['success']:>8.0%} "
            f"{r['runs_with_collision']:>8d} {r['replans_median']:>9.1f} {paper!s:>5} "
            f"{r['cycles_median']:>7.0f} {_secs(r['time_median']):>7} {_secs(r['time_p90']):>7} "
            f"{r['wall_per_run']:>6.2f}"
        )
        if r["failures"]:
            why = "; ".join(f"{k}: {v}" for k, v in sorted(r["failures"].items()))
            lines.append(f"{'':<8} failures: {why}")
    lines.append(
        "success = supervisor reached the goal with the true hub inside the radius and no "
        "collision; re-plans: median per run (paper: one run per world); t50/t90: time to "
        "goal (s of robot time) over successful runs"
    )
    return "\n".join(lines)


def eval_main(args, cfg: Config) -> int:
    """The command: evaluate each world closed and/or open loop and print the table."""
    import sys

    worlds = args.world or ["world1"]
    runs = args.runs if args.runs is not None else cfg.sim.eval_runs
    if runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    if args.open_loop and args.closed_loop:
        modes = [True, False]
    elif args.open_loop:
        modes = [False]
    elif args.closed_loop:
        modes = [True]
    else:
        modes = [True, False]
    library = load_library(cfg.planner.gaits)
    model = load_model(cfg.sim.model)
    rows = []
    for w in worlds:
        for closed in modes:
            done = [0]

            def progress(r, w=w, closed=closed, done=done):
                done[0] += 1
                if not args.json and sys.stderr.isatty():
                    sys.stderr.write(
                        f"\r{w} {'closed' if closed else 'open'} loop: {done[0]}/{runs} runs"
                    )
                    sys.stderr.flush()

            res = evaluate(
                w, cfg, runs, seed=args.seed, closed_loop=closed, vision=args.vision,
                library=library, model=model, progress=progress,
            )  # fmt: skip
            if not args.json and sys.stderr.isatty():
                sys.stderr.write("\r" + " " * 60 + "\r")
            row = summarize(res)
            rows.append(row)
            if args.json:
                print(json.dumps(_json_safe(row), allow_nan=False))
    if not args.json:
        vis = "vision (rendered frames, localized)" if args.vision else "noisy truth"
        print(
            f"terresoro eval: {runs} seeded runs per row, poses from {vis}, "
            f"robot model {model.name}, gaits {library.name}"
        )
        print(format_table(rows))
    return 0


def _json_safe(v):
    """NaN (no successful run to time) becomes null: JSON has no NaN."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    return v
