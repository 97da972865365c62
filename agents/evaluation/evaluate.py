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

The sweep (``--planner paper,risk --replan threshold,surprise --noise 0.5,1,2,3``) runs
every combination on every world with the same seeds, and reports each figure with a 95%
confidence interval (:mod:`agents.evaluation.intervals`): success and runs with a collision
(Wilson score), closest approach of the body's edge to an obstacle, re-plans and gait cycles
to the goal (mean, Student t; cycles over successful runs). ``--plot`` draws them against
the noise (:mod:`agents.evaluation.plot`).
"""

from __future__ import annotations

import copy
import dataclasses
import json
import math
import re
import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from agents.evaluation import intervals
from agents.planner.planner import Planner
from agents.planner.supervisor import Supervisor
from agents.sim.body import Body, BodyKnobs
from agents.sim.model import MotionModel, load_model
from common import messages, se2
from common.config import Config
from common.gaits import GaitLibrary, load_library
from common.messages import SupervisorMode
from common.world import WorldMap, load_world

__all__ = [
    "RunResult",
    "Variant",
    "run_once",
    "evaluate",
    "summarize",
    "format_table",
    "compare",
    "eval_main",
    "PAPER_REPLANS",
]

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
    closest_approach: float = math.inf  # m, body disc edge to the nearest obstacle (min)
    surprises: int = 0  # re-plans for surprise
    first_replan_cycle: int | None = None  # gait cycles run when the first re-plan came
    # share of measured cycles outside the plan's 1 - surprise_risk region (any policy)
    surprise_share: float = 0.0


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
            ssec.replan = "threshold"
            ssec.replan_on_error = False
            ssec.replan_interval = 0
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
            self.vision = _Vision(world, seed)
        self.closest = math.inf
        self._costmap = planner.costmap
        self.events: list[messages.Event] = []
        self.first_replan: int | None = None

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
                self._track_clearance()
                self.feed_pose()
                self.handle(self.sup.on_gait_status(status("state", c, s), self.t))
            self.cycles += 1
            self.handle(self.sup.on_gait_status(status("cycle", c + 1, cmd.states[-1]), self.t))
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
    cfg = world_clearance(cfg, world)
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


def world_clearance(cfg: Config, world: WorldMap) -> Config:
    """``cfg`` planning with the world's own ``dilation`` as the cost map's clearance (the
    narrow-passage worlds: 25 mm); unchanged when the world sets none or the same (worlds
    1-4: 50 mm, the default)."""
    thr = cfg.planner.occupied_threshold
    clearance = cfg.planner.decay_length * math.log(1.0 / thr)
    if world.dilation <= 0 or abs(world.dilation - clearance) < 1e-9:
        return cfg
    out = copy.deepcopy(cfg)
    out.planner.decay_length = world.dilation / math.log(1.0 / thr)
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
        "success_ci": list(intervals.wilson(len(ok), n)[1:]),
        "collision_rate": intervals.wilson(sum(r.collisions > 0 for r in results), n)[0],
        "collision_rate_ci": list(intervals.wilson(sum(r.collisions > 0 for r in results), n)[1:]),
        "closest_mean": intervals.mean_interval([r.closest_approach for r in results])[0],
        "closest_ci": list(intervals.mean_interval([r.closest_approach for r in results])[1:]),
        "closest_min": min((r.closest_approach for r in results), default=math.inf),
        "replans_ci": list(intervals.mean_interval([r.replans for r in results])[1:]),
        "cycles_mean": intervals.mean_interval([r.cycles for r in ok])[0],
        "cycles_ci": list(intervals.mean_interval([r.cycles for r in ok])[1:]),
        "surprises_mean": float(np.mean([r.surprises for r in results])) if n else 0.0,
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


@dataclass(frozen=True)
class Variant:
    """One setting of the sweep: planner mode, re-planning policy, gait noise, learning."""

    planner: str
    replan: str
    noise: float
    learn: bool = False
    closed_loop: bool = True

    def config(self, cfg: Config) -> Config:
        c = copy.deepcopy(cfg)
        c.planner.mode = self.planner
        c.supervisor.replan = self.replan
        c.supervisor.learn_gaits = self.learn
        c.sim.noise_scale = self.noise
        return c

    @property
    def label(self) -> str:
        return f"{self.planner}+{self.replan}" + ("+learn" if self.learn else "")


def _ci(lo_hi, fmt: str, scale: float = 1.0) -> str:
    lo, hi = lo_hi
    if not (math.isfinite(lo) and math.isfinite(hi)):
        return "-"
    return f"{lo * scale:{fmt}}-{hi * scale:{fmt}}"


def _num(v: float, fmt: str, scale: float = 1.0) -> str:
    return "-" if not math.isfinite(v) else f"{v * scale:{fmt}}"


def format_table(rows: list[dict]) -> str:
    """A plain-text table of :func:`summarize` rows, with 95% confidence intervals."""
    head = (
        f"{'world':<8} {'variant':<22} {'noise':>5} {'loop':<6} {'runs':>4} "
        f"{'success':>7} {'(95% CI)':>9} {'collided':>8} {'(95% CI)':>9} "
        f"{'closest mm':>10} {'(95% CI)':>11} {'re-plans':>8} {'(95% CI)':>11} "
        f"{'cycles':>6} {'(95% CI)':>9} {'s/run':>6}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['world']:<8} {r.get('variant', ''):<22} {r.get('noise', math.nan):>5g} "
            f"{r['loop']:<6} {r['runs']:>4} "
            f"{r['success']:>7.0%} {_ci(r['success_ci'], '.0f', 100):>9} "
            f"{r['collision_rate']:>8.0%} {_ci(r['collision_rate_ci'], '.0f', 100):>9} "
            f"{_num(r['closest_mean'], '.1f', 1000):>10} {_ci(r['closest_ci'], '.1f', 1000):>11} "
            f"{r['replans_mean']:>8.1f} {_ci(r['replans_ci'], '.1f'):>11} "
            f"{_num(r['cycles_mean'], '.0f'):>6} {_ci(r['cycles_ci'], '.0f'):>9} "
            f"{r['wall_per_run']:>6.2f}"
        )
        if r["failures"]:
            why = "; ".join(f"{k}: {v}" for k, v in sorted(r["failures"].items()))
            lines.append(f"{'':<8} failures: {why}")
    lines.append(
        "success = supervisor reached the goal with the true hub inside the radius and no "
        "collision; collided = runs with a collision; closest = body edge to an obstacle "
        "(mean of each run's minimum); re-plans: mean per run (paper: 6, 6, 30 on worlds "
        "1-3, one run each); cycles: mean gait cycles to the goal over successful runs; "
        "intervals: Wilson (rates), Student t (means)"
    )
    return "\n".join(lines)


def format_markdown(rows: list[dict]) -> str:
    """The closed-loop rows as a Markdown table (for docs), intervals in brackets."""
    out = [
        "| world | noise | variant | runs | success | collided | closest mm | re-plans | cycles |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        if r["loop"] != "closed":
            continue
        out.append(
            f"| {r['world']} | {r.get('noise', math.nan):g} | {r.get('variant', '')} | "
            f"{r['runs']} | {r['success']:.0%} [{_ci(r['success_ci'], '.0f', 100)}] | "
            f"{r['collision_rate']:.0%} [{_ci(r['collision_rate_ci'], '.0f', 100)}] | "
            f"{_num(r['closest_mean'], '.1f', 1000)} [{_ci(r['closest_ci'], '.1f', 1000)}] | "
            f"{r['replans_mean']:.1f} [{_ci(r['replans_ci'], '.1f')}] | "
            f"{_num(r['cycles_mean'], '.0f')} [{_ci(r['cycles_ci'], '.0f')}] |"
        )
    return "\n".join(out)


BASELINE = ("paper", "threshold")
CANDIDATE = ("risk", "surprise")


def compare(rows: list[dict], noises=(2.0, 3.0)) -> list[str]:
    """The issue's target, per world and over all worlds, at each noise in ``noises``:
    risk+surprise against paper+threshold: fewer collisions, no lower success, at most 20%
    more gait cycles (means over the successful runs; over all worlds, the mean of the
    worlds' ratios, so that a planner is not charged for succeeding where runs are long)."""

    def key(r):
        return (r["world"], r.get("noise"), r.get("planner"), r.get("replan"), r.get("learn"))

    by = {key(r): r for r in rows if r["loop"] == "closed"}
    out = []
    for noise in noises:
        learns = sorted({k[4] for k in by if k[2:4] == CANDIDATE})
        for learn in learns:
            tot = {"b": [0, 0, 0], "c": [0, 0, 0]}  # runs, successes, runs with a collision
            ratios = []
            worlds = sorted({k[0] for k in by if k[1] == noise})
            for w in worlds:
                b = by.get((w, noise, *BASELINE, False))
                c = by.get((w, noise, *CANDIDATE, learn))
                if b is None or c is None:
                    continue
                for t, r in (("b", b), ("c", c)):
                    tot[t][0] += r["runs"]
                    tot[t][1] += round(r["success"] * r["runs"])
                    tot[t][2] += r["runs_with_collision"]
                if math.isfinite(b["cycles_mean"]) and math.isfinite(c["cycles_mean"]):
                    ratios.append(c["cycles_mean"] / b["cycles_mean"])
                out.append(_verdict(f"{w} noise {noise:g}", b, c, learn))
            if tot["b"][0]:
                agg = {
                    t: {"runs": v[0], "success": v[1] / v[0], "runs_with_collision": v[2]}
                    for t, v in tot.items()
                }
                agg["b"]["cycles_mean"] = 1.0 if ratios else math.nan
                agg["c"]["cycles_mean"] = float(np.mean(ratios)) if ratios else math.nan
                out.append(_verdict(f"ALL worlds noise {noise:g}", agg["b"], agg["c"], learn))
    return out


def _verdict(where: str, b: dict, c: dict, learn: bool) -> str:
    ratio = c["cycles_mean"] / b["cycles_mean"] if b["cycles_mean"] else math.nan
    # Rates, not counts: the two rows may have different numbers of runs.
    rc, rb = (r["runs_with_collision"] / r["runs"] for r in (c, b))
    fewer = rc < rb or rc == rb == 0
    if math.isfinite(ratio):
        cycles, short = f"cycles x{ratio:.2f}", ratio <= 1.2
    elif not math.isfinite(b["cycles_mean"]):  # nothing to compare with: not held against it
        cycles, short = "cycles n/a (paper: no success)", True
    else:
        cycles, short = "cycles n/a (no success)", False
    ok = fewer and c["success"] >= b["success"] and short
    name = "risk+surprise" + ("+learn" if learn else "")
    return (
        f"{where:<24} {name}: collided {c['runs_with_collision']}/{c['runs']} vs "
        f"{b['runs_with_collision']}/{b['runs']}, success {c['success']:.0%} vs "
        f"{b['success']:.0%}, {cycles}  -> {'met' if ok else 'NOT met'}"
    )


def _split(text, kind, choices=None):
    vals = [v.strip() for v in str(text).split(",") if v.strip()]
    if not vals:
        raise ValueError(f"--{kind} needs at least one value")
    if choices is not None:
        bad = [v for v in vals if v not in choices]
        if bad:
            raise ValueError(f"--{kind}: {bad} not among {list(choices)}")
    return vals


def variants_from_args(args, cfg: Config) -> list[Variant]:
    """Every combination of --planner, --replan, --noise and --learn (defaults from cfg),
    closed loop, plus open loop where asked."""
    from agents.planner.lattice import MODES
    from agents.planner.replan_policy import REPLAN_POLICIES

    planners = _split(args.planner or cfg.planner.mode, "planner", MODES)
    replans = _split(args.replan or cfg.supervisor.replan, "replan", REPLAN_POLICIES)
    try:
        noises = [float(v) for v in _split(args.noise or str(cfg.sim.noise_scale), "noise")]
    except ValueError as e:
        raise ValueError(f"--noise must be numbers >= 0 separated by commas: {e}") from None
    if any(not (math.isfinite(n) and n >= 0) for n in noises):
        raise ValueError(f"--noise must be numbers >= 0, got {args.noise!r}")
    default_learn = "on" if cfg.supervisor.learn_gaits else "off"
    learns = [v == "on" for v in _split(args.learn or default_learn, "learn", ("off", "on"))]
    sweep = any(
        v is not None for v in (args.planner, args.replan, args.noise, args.learn, args.variants)
    )
    if args.open_loop and args.closed_loop:
        loops = [True, False]
    elif args.open_loop:
        loops = [False]
    elif args.closed_loop or sweep:
        loops = [True]
    else:
        loops = [True, False]
    out = []
    if args.variants:
        picked = []
        for v in _split(args.variants, "variants"):
            parts = v.split("+")
            if (
                len(parts) not in (2, 3)
                or parts[0] not in MODES
                or parts[1] not in (REPLAN_POLICIES)
                or (len(parts) == 3 and parts[2] != "learn")
            ):
                raise ValueError(
                    f"--variants: {v!r} is not PLANNER+REPLAN[+learn], e.g. risk+surprise+learn"
                )
            picked.append((parts[0], parts[1], len(parts) == 3))
        return [Variant(p, r, n, learn, True) for n in noises for p, r, learn in picked]
    for noise in noises:
        for closed in loops:
            if not closed:  # open loop: the initial plan run to its end, per planner
                out += [Variant(p, "threshold", noise, False, False) for p in planners]
                continue
            for p in planners:
                for r in replans:
                    for learn in learns:
                        out.append(Variant(p, r, noise, learn, True))
    return out


def _task(job):
    """One (world, variant) cell of the sweep (module level: runs in worker processes)."""
    world, variant, cfg, runs, seed, vision = job
    res = evaluate(
        world, variant.config(cfg), runs, seed=seed,
        closed_loop=variant.closed_loop, vision=vision,
    )  # fmt: skip
    row = summarize(res)
    row.update(
        variant=variant.label, planner=variant.planner, replan=variant.replan,
        noise=variant.noise, learn=variant.learn,
    )  # fmt: skip
    return row


def eval_main(args, cfg: Config) -> int:
    """The command: evaluate each world for every variant; print the table (and plot)."""
    import sys

    if args.from_json:
        rows = load_rows(args.from_json)
        print(f"terresoro eval: {len(rows)} rows from {', '.join(args.from_json)}")
        print(format_markdown(rows) if args.markdown else format_table(rows))
        for line in compare(rows):
            print(line)
        if args.plot:
            from agents.evaluation.plot import plot_sweep

            plot_sweep(rows, args.plot)
            print(f"figure: {args.plot}")
        return 0
    worlds = args.world or ["world1"]
    for w in worlds:  # a bad name fails here, before any run
        load_world(w)
    runs = args.runs if args.runs is not None else cfg.sim.eval_runs
    if runs < 1:
        raise ValueError(f"--runs must be >= 1, got {runs}")
    jobs = max(1, int(args.jobs or 1))
    variants = variants_from_args(args, cfg)
    tasks = [(w, v, cfg, runs, args.seed, args.vision) for w in worlds for v in variants]
    tty = not args.json and sys.stderr.isatty()
    t0 = time.perf_counter()
    rows: list[dict] = []

    def note(row):
        rows.append(row)
        if args.json:
            print(json.dumps(_json_safe(row), allow_nan=False), flush=True)
        if tty or args.progress:
            left = (time.perf_counter() - t0) / len(rows) * (len(tasks) - len(rows))
            sys.stderr.write(
                f"{len(rows)}/{len(tasks)} {row['world']} {row['variant']} noise "
                f"{row['noise']:g}: success {row['success']:.0%}, collided "
                f"{row['runs_with_collision']}/{row['runs']} (about {left / 60:.0f} min left)\n"
            )
            sys.stderr.flush()

    if jobs == 1:
        for t in tasks:
            note(_task(t))
    else:
        import multiprocessing

        with multiprocessing.get_context("fork").Pool(jobs) as pool:
            for row in pool.imap(_task, tasks):
                note(row)
    if not args.json:
        vis = "vision (rendered frames, localized)" if args.vision else "noisy truth"
        print(
            f"terresoro eval: {runs} seeded runs per row (seeds {args.seed}..."
            f"{args.seed + runs - 1}), poses from {vis}, robot model "
            f"{load_model(cfg.sim.model).name}, gaits {load_library(cfg.planner.gaits).name}"
        )
        print(format_table(rows))
        for line in compare(rows):
            print(line)
    if args.plot:
        from agents.evaluation.plot import plot_sweep

        plot_sweep(rows, args.plot)
        if not args.json:
            print(f"figure: {args.plot}")
    return 0


def load_rows(paths) -> list[dict]:
    """Rows printed by ``--json`` (one object a line), from several files, sorted by world,
    noise and variant; null figures become NaN again. A bad line is refused with its file
    and line number."""
    rows = []
    for path in paths:
        try:
            lines = open(path, encoding="utf-8").read().splitlines()
        except OSError as e:
            raise ValueError(f"cannot read eval rows {path}: {e.strerror or e}") from None
        for n, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                row["world"], row["runs"], row["success"]  # noqa: B018 (must be there)
            except (json.JSONDecodeError, KeyError, TypeError) as e:
                raise ValueError(f"{path}:{n}: not a row of terresoro eval --json ({e})") from None
            rows.append({k: v if k == "failures" else _nan_back(v) for k, v in row.items()})
    rows.sort(key=lambda r: (r["world"], r.get("noise") or 0.0, r.get("variant", "")))
    return rows


def _nan_back(v):
    if v is None:
        return math.nan
    if isinstance(v, list):
        return [_nan_back(x) for x in v]
    return v


def _json_safe(v):
    """NaN (no successful run to time) and infinity (no obstacle near) become null, in
    lists too: JSON has neither."""
    if isinstance(v, float) and not math.isfinite(v):
        return None
    if isinstance(v, dict):
        return {k: _json_safe(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_json_safe(x) for x in v]
    return v
