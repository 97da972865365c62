"""What happened in a closed-loop run, from its messages: the demo's progress and summary.

:class:`RunTracker` is fed the messages of one run (from the bus while it happens, or from
an MCAP log afterwards) and keeps what the summary reports: reached or why not, time, gait
cycles, re-plans, path length, closest approach to an obstacle, collisions.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from common.messages import (
    Event,
    GaitStatus,
    GaitStatusKind,
    Plan,
    Pose,
    SimTruth,
    SupervisorMode,
    SupervisorStatus,
)
from common.world import WorldMap

__all__ = ["RunTracker", "RunSummary"]

FINAL_MODES = ("reached", "failed")


@dataclass
class RunSummary:
    """The figures of one run (see :meth:`RunTracker.summary`)."""

    reached: bool
    outcome: str  # one sentence: reached, or why not
    sim_time: float  # s of simulated time from the first gait command to the end of the run
    wall_time: float
    gait_cycles: int
    replans: int
    plans: int
    path_length: float  # m, true hub path sampled at gait-cycle ends
    closest_approach: float  # m, body disc's edge to the nearest obstacle edge (inf: none)
    collisions: int
    final_distance: float  # m, true hub to goal at the end
    frames_note: str = ""

    def lines(self) -> list[str]:
        ca = (
            "n/a" if math.isinf(self.closest_approach) else f"{self.closest_approach * 1000:.0f} mm"
        )
        out = [
            f"outcome:           {self.outcome}",
            f"time:              {self.sim_time:.1f} s simulated from the first gait command "
            f"({self.wall_time:.1f} s wall)",
            f"gait cycles:       {self.gait_cycles}",
            f"re-plans:          {self.replans} ({self.plans} plans)",
            f"path length:       {self.path_length:.3f} m (true hub, per gait cycle)",
            f"closest approach:  {ca} (body edge to obstacle edge, as in eval)",
            f"collisions:        {self.collisions}",
            f"final distance:    {self.final_distance * 1000:.0f} mm to the goal",
        ]
        if self.frames_note:
            out.append(f"camera:            {self.frames_note}")
        return out


@dataclass
class RunTracker:
    """Accumulates a run's messages (call :meth:`feed` with each decoded message)."""

    world: WorldMap
    body_radius: float = 0.0  # m: closest approach from the body disc's edge (as eval)
    goal: tuple[float, float] | None = None
    last_status: SupervisorStatus | None = None
    last_truth: SimTruth | None = None
    last_pose: Pose | None = None
    gait: str = ""
    plans: int = 0
    collisions: int = 0
    path_length: float = 0.0  # m, between the true poses at cycle ends
    _last_cycle_xy: tuple[float, float] | None = None
    closest: float = math.inf
    first_command_sim: float | None = None
    end_sim: float | None = None  # sim time when the supervisor ended the run
    cycle_keys: set = field(default_factory=set)
    sim_started: Event | None = None
    sim_status: Event | None = None
    replan_events: int = 0

    def __post_init__(self) -> None:
        if self.goal is None and self.world.goal is not None:
            self.goal = tuple(self.world.goal)

    def feed(self, msg) -> None:
        if isinstance(msg, SimTruth):
            if self.last_truth is None:
                self._last_cycle_xy = (msg.x, msg.y)
            self.last_truth = msg
            self.collisions = max(self.collisions, msg.collisions)
            if self.world.obstacles and self.end_sim is None:
                edge = float(self.world.clearance(msg.x, msg.y)) - self.body_radius
                self.closest = min(self.closest, edge)
        elif isinstance(msg, SupervisorStatus):
            self.last_status = msg
            if msg.mode in FINAL_MODES and self.end_sim is None and self.last_truth:
                # The sim goes on while the demo waits for the last messages: the run's
                # time ends here, in the summary as in the last progress line.
                self.end_sim = self.last_truth.sim_time
            if msg.gait:
                self.gait = msg.gait
        elif isinstance(msg, GaitStatus):
            self.gait = msg.gait or self.gait
            if (
                msg.kind == GaitStatusKind.ACCEPTED
                and self.first_command_sim is None
                and self.last_truth
            ):
                self.first_command_sim = self.last_truth.sim_time
            if msg.kind == GaitStatusKind.CYCLE or (
                msg.kind == GaitStatusKind.DONE and msg.cycle > 0
            ):
                key = (msg.command_id, msg.gait, msg.cycle)
                if key not in self.cycle_keys and self.last_truth is not None:
                    # Per gait cycle: within a cycle the hub sways by each primitive.
                    t, last = self.last_truth, self._last_cycle_xy
                    if last is not None:
                        self.path_length += math.hypot(t.x - last[0], t.y - last[1])
                    self._last_cycle_xy = (t.x, t.y)
                self.cycle_keys.add(key)
        elif isinstance(msg, Plan):
            self.plans += 1
            if msg.goal:
                self.goal = (msg.goal[0], msg.goal[1])
        elif isinstance(msg, Pose):
            self.last_pose = msg
        elif isinstance(msg, Event):
            if msg.kind == "sim_started":
                self.sim_started = msg
            elif msg.kind == "sim_status":
                self.sim_status = msg
            elif msg.kind == "collision":
                self.collisions = max(self.collisions, int(msg.data.get("collisions", 0) or 0))

    @property
    def mode(self) -> str:
        return self.last_status.mode if self.last_status else "waiting"

    @property
    def finished(self) -> bool:
        return self.mode in FINAL_MODES

    def distance_to_goal(self) -> float | None:
        """True distance (m) when the sim's truth is known, else the supervisor's figure."""
        if self.last_truth is not None and self.goal is not None:
            return math.hypot(self.last_truth.x - self.goal[0], self.last_truth.y - self.goal[1])
        if self.last_status is not None:
            return self.last_status.distance_to_goal
        return None

    def sim_elapsed(self) -> float:
        """Simulated time (s) from the first gait command to now, or to the run's end."""
        if self.last_truth is None:
            return 0.0
        end = self.end_sim if self.end_sim is not None else self.last_truth.sim_time
        return max(0.0, end - (self.first_command_sim or 0.0))

    def progress_line(self, wall: float) -> str:
        d = self.distance_to_goal()
        st = self.last_status
        sim_t = self.sim_elapsed()
        return (
            f"[{wall:6.1f} s] sim {sim_t:6.1f} s  distance "
            + (f"{d:.3f} m" if d is not None else "  ?  ")
            + f"  gait {self.gait or '-':<2} cycles {len(self.cycle_keys):4d}"
            + f"  re-plans {st.replans if st else 0:3d}  collisions {self.collisions}  {self.mode}"
        )

    def summary(self, wall_time: float, why_not: str = "") -> RunSummary:
        st = self.last_status
        d = self.distance_to_goal()
        radius = self.world.goal_radius
        reached = st is not None and st.mode == SupervisorMode.REACHED
        if reached:
            outcome = f"reached the goal (within {radius * 1000:.0f} mm)"
        elif why_not:
            outcome = f"not reached: {why_not}"
        elif st is not None and st.mode == SupervisorMode.FAILED:
            outcome = f"not reached: the supervisor failed ({st.reason or 'no reason given'})"
        else:
            outcome = f"not reached: supervisor mode {self.mode}"
        sim_t = self.sim_elapsed()
        note = ""
        if self.sim_started is not None:
            note = self.sim_started.message.removeprefix("sim: ")
            if self.sim_status is not None:
                note += (
                    f"; achieved {self.sim_status.data.get('achieved_wall_fps', 0.0):.1f} fps wall"
                )
        return RunSummary(
            reached=reached,
            outcome=outcome,
            sim_time=sim_t,
            wall_time=wall_time,
            gait_cycles=len(self.cycle_keys),
            replans=st.replans if st else max(self.plans - 1, 0),
            plans=self.plans,
            path_length=self.path_length,
            closest_approach=self.closest,
            collisions=self.collisions,
            final_distance=float(d) if d is not None else float("nan"),
            frames_note=note,
        )


def true_path(truths: list[SimTruth]) -> np.ndarray:
    """(n, 3) array of the true poses."""
    return np.array([[t.x, t.y, t.theta] for t in truths]).reshape(-1, 3)
