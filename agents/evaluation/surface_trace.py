"""Where a surface arm's cycles go: one closed loop traced command by command (issue 22).

The surface table (``docs/surface-eval.md``) gives each arm's median cycles; this says what
they were spent on. :func:`trace_run` runs one seeded closed loop of an arm exactly as
``terresoro eval --surfaces ARM`` does (the same setup, the same seed gives the same run)
and keeps, for every gait command the supervisor sent, the gait, the cycles run, the floor
under the true hub when it began and ended, the distance the hub moved and the distance the
gait's model predicted (the translation of ``cycles`` cycles of that gait composed, in the
library of the floor where it began: what a planner told the truth expects). :func:`summarize_trace` folds that
into cycles per floor and gait, the rotation cycles, and realized over predicted distance
per floor (does the library the planner trusts there move as the simulator does?), and for
an arm that identifies (``aware``) the cycles walked believing another surface than the
floor under the hub (``wrong_belief_cycles``: the commands that began and ended on one floor
while the confident surface at their start was another).

``--floor-lag K`` replaces ``aware``'s identification by the floor itself: the confident
surface becomes the floor under the true hub once it has been so at K updates in a row (K =
1: at the first cycle after the change, no false switch ever; the supervisor re-plans at
each switch as with the filter). It measures what identification costs: K = 1 on
``patch3_carpet`` is the ceiling's cycles, each cycle of lag adds some (``docs/surfaces.md``,
"Where `aware` lost its cycles").

    python -m agents.evaluation.surface_trace WORLD ARM [--robot-kind K] [--gaits G]
                                              [--noise N] [--seeds K] [--floor-lag K]
                                              [--json]

prints one line per run (``--json``: one JSON object a line).
"""

from __future__ import annotations

import argparse
import collections
import json
import sys
from dataclasses import dataclass

import numpy as np

from agents.evaluation.closed_loop import _Run
from agents.evaluation.evaluate import arm_planner, sim_model
from agents.planner.surface_tracking import SurfaceTracker
from common import messages
from common.config import Config
from common.gaits import GaitLibraries
from common.world import load_world

__all__ = ["Step", "trace_run", "summarize_trace", "main"]

# the gait file docs/make_surface_eval.py gives each robot (its libraries per surface)
_TABLE_GAITS = {"terresoro3": "published", "terresoro4": "terresoro4_surfaces"}


@dataclass
class Step:
    """One gait command as it ran."""

    gait: str  # the name floor_start's library gives the states sent ("NAME?": none)
    cycles: int
    floor_start: str  # the floor's surface under the true hub when the command began
    floor_end: str
    moved: float  # m, true hub displacement over the command
    predicted: float  # m, |translation| of the gait's cycles composed (floor_start's model
    # of the states sent; 0: it has none)
    rotation: bool  # a library's rotation gait (not a translation of floor_start's)
    believed: str = ""  # the confident surface when the command began ("": no tracker)


class FloorTracker(SurfaceTracker):
    """Identification replaced by the floor (``--floor-lag``): the confident surface is the
    floor under the true hub (``floor()``) once it has been that at ``lag`` updates in a
    row; the switch makes the supervisor's event and re-plan as the filter's does."""

    def __init__(self, tracker: SurfaceTracker, floor, lag: int):
        self.__dict__.update(tracker.__dict__)
        self.floor, self.lag = floor, max(1, int(lag))
        self._now, self._seen = floor(), []

    @property
    def confident(self) -> str:
        return self._now

    def observe(self, start_pose, end_pose, states, gait, world, source, now):
        before = self._now
        self._seen = (self._seen + [self.floor()])[-self.lag :]
        if len(self._seen) == self.lag and len(set(self._seen)) == 1:
            self._now = self._seen[0]
        if self._now == before:
            return [], False
        data = {"from": before, "to": self._now, "probability": 1.0}
        text = f"surface {before!r} -> {self._now!r} (the floor, {self.lag} updates late)"
        ev = messages.Event(
            kind="surface_changed", message=text, source=source,
            level=messages.EventLevel.INFO, data=data, stamp=now,
        )  # fmt: skip
        return [ev], True


class _TracedRun(_Run):
    """The evaluator's loop, keeping a :class:`Step` per command."""

    def __init__(self, *args, libraries, floor_lag: int = 0, **kwargs):
        super().__init__(*args, **kwargs)
        self.steps: list[Step] = []
        self._libs = libraries
        if floor_lag and self.sup.tracker is not None:
            self.sup.tracker = FloorTracker(self.sup.tracker, self.true_surface, floor_lag)

    def _model(self, surface: str, states):
        """The gait of ``states`` in ``surface``'s library (any role: another surface's gait
        has its model there as ``other``; None when it has none), and whether ``states`` are
        a rotation gait of some library and not this floor's translation. By states, not by
        name: each surface names its own gaits R, T1..TN."""
        libs = self._libs
        every = list(libs) if isinstance(libs, GaitLibraries) else [libs]
        key = tuple(int(v) for v in states)
        rot = any(tuple(lib.rotation.states) == key for lib in every)
        if isinstance(libs, GaitLibraries):
            if surface not in libs.surfaces:
                return None, rot
            libs = libs[surface]
        g = next((g for g in libs if tuple(g.states) == key), None)
        # a rotation elsewhere that is this floor's translation (the mat's R, states 7 2, is
        # the carpet's T2) walks as one here
        return g, rot and (g is None or g.role != "translation")

    def run_command(self, cmd) -> None:
        p0 = np.array(self.body.pose, dtype=float)
        floor0, c0 = self.true_surface(), self.cycles
        believed = self.sup.tracker.confident if self.sup.tracker is not None else ""
        super().run_command(cmd)
        p1 = np.array(self.body.pose, dtype=float)
        n = self.cycles - c0
        g, rot = self._model(floor0, cmd.states)
        predicted = 0.0
        if g is not None and n:  # n cycles composed (the chord, as ``moved`` is)
            d = g.displacement(float(n))
            predicted = float(np.hypot(d[0], d[1]))
        moved = float(np.hypot(p1[0] - p0[0], p1[1] - p0[1]))
        name = g.name if g is not None else f"{cmd.gait}?"  # the floor's name for the states
        end = self.true_surface()
        self.steps.append(Step(name, n, floor0, end, moved, predicted, rot, believed))


def trace_run(world_name: str, cfg: Config, arm: str, seed: int, floor_lag: int = 0):
    """One closed loop of ``arm`` (``aware``, ``one``, ``truth``) on ``world_name`` with
    ``cfg`` (as :func:`agents.evaluation.evaluate.evaluate` sets it up); ``floor_lag`` K > 0:
    ``aware``'s identification replaced by the floor, K updates late (:class:`FloorTracker`).
    Returns (:class:`~agents.evaluation.closed_loop.RunResult`, [:class:`Step`])."""
    world = load_world(world_name)
    if world.start is None or world.goal is None:
        raise ValueError(f"world {world_name!r} needs a start and a goal to be traced")
    cfg, library, planner = arm_planner(world, cfg, arm)
    r = _TracedRun(
        world, library, sim_model(cfg), planner, cfg, seed, True, False,
        truth_here=arm == "truth", libraries=library, floor_lag=floor_lag,
    )  # fmt: skip
    r.run(cfg.sim.eval_max_cycles)
    result = r.result(seed, True, 0.0)
    result.arm = arm
    return result, r.steps


def summarize_trace(steps: list[Step]) -> dict:
    """Cycles per floor and per ``floor:gait``, the rotation cycles, and per floor the
    realized over the predicted distance of its translation commands that began and ended
    on it (one that crosses a boundary walks two models), and the cycles of such commands
    begun believing another surface (``wrong_belief_cycles``; 0 without identification)."""
    per_floor: collections.Counter = collections.Counter()
    per_gait: collections.Counter = collections.Counter()
    moved: collections.Counter = collections.Counter()
    pred: collections.Counter = collections.Counter()
    rotation = wrong = 0
    for s in steps:
        if s.believed and s.floor_end == s.floor_start != s.believed:
            wrong += s.cycles
        per_floor[s.floor_start] += s.cycles
        per_gait[f"{s.floor_start}:{s.gait}"] += s.cycles
        if s.rotation:
            rotation += s.cycles
        elif s.predicted > 0 and s.floor_end == s.floor_start:  # one floor: one model
            moved[s.floor_start] += s.moved
            pred[s.floor_start] += s.predicted
    ratio = {f: round(moved[f] / pred[f], 3) for f in pred if pred[f] > 0}
    return {
        "cycles_per_floor": dict(per_floor),
        "cycles_per_gait": dict(sorted(per_gait.items())),
        "rotation_cycles": rotation,
        "moved_over_predicted": ratio,
        "wrong_belief_cycles": wrong,
    }


def main(argv=None) -> int:
    """The command line of the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("world")
    ap.add_argument("arm", choices=["aware", "one", "truth"])
    ap.add_argument("--robot-kind", default="terresoro3", help="[robot] kind (terresoro3)")
    ap.add_argument(
        "--gaits",
        default="",
        help="[planner] gaits (default: the robot's libraries per surface, as the table's)",
    )
    ap.add_argument("--noise", type=float, default=1.0, help="[sim] noise_scale (1)")
    ap.add_argument("--seeds", type=int, default=5, help="seeds 0..K-1 (5)")
    ap.add_argument(
        "--floor-lag", type=int, default=0,
        help="aware: identification replaced by the floor, K updates late (0: the filter)",
    )  # fmt: skip
    ap.add_argument("--json", action="store_true", help="one JSON object a run")
    args = ap.parse_args(argv)
    cfg = Config()  # the defaults, as docs/make_surface_eval.py's runs
    cfg.robot.kind = args.robot_kind
    cfg.planner.gaits = args.gaits or _TABLE_GAITS.get(args.robot_kind, cfg.planner.gaits)
    cfg.sim.noise_scale = args.noise
    cycles = []
    for seed in range(args.seeds):
        res, steps = trace_run(args.world, cfg, args.arm, seed, args.floor_lag)
        row = {"seed": seed, "success": res.success, "cycles": res.cycles}
        row.update(replans=res.replans, switches=res.surface_switches)
        row.update(summarize_trace(steps))
        cycles.append(res.cycles)
        print(json.dumps(row) if args.json else _line(row), flush=True)
    print(f"median cycles {float(np.median(cycles)):g} over {len(cycles)} runs", file=sys.stderr)
    return 0


def _line(row: dict) -> str:
    gaits = ", ".join(f"{k} {v}" for k, v in row["cycles_per_gait"].items())
    ratio = ", ".join(f"{k} {v:.2f}" for k, v in row["moved_over_predicted"].items())
    ok = "ok" if row["success"] else "FAILED"
    return (
        f"seed {row['seed']}: {ok}, {row['cycles']} cycles ({row['rotation_cycles']} rotating, "
        f"{row['wrong_belief_cycles']} believing another surface; {row['replans']} re-plans, "
        f"{row['switches']} switches); "
        f"{gaits}; moved/predicted {ratio}"
    )


if __name__ == "__main__":
    raise SystemExit(main())
