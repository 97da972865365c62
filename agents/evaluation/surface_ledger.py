"""Where ``aware`` spends its cycles against the ceiling, cycle by cycle (issue 22,
``patch3_carpet``): a ledger of one closed loop.

:mod:`agents.evaluation.surface_trace` keeps one line per gait command; this keeps one
:class:`Cycle` per completed gait cycle of an arm that identifies (``aware``): the floor
under the true hub at the cycle's start and end, the library the running command's step
came from (``step``), the confident surface at its start and after its update, whether the
filter switched there and whether that switch went to a floor the robot was not on, the
map region at the cycle's end and how far the filter had confirmed it
(:mod:`agents.planner.surface_region_trust`), and whether the command is a rotation.
:func:`ledger_summary` sorts the cycles walked with another surface's library than the
floor's (not the crossing cycles themselves, which walk both) by cause:

- ``late``: the confident surface is the floor the robot left at its last crossing (the
  filter has not switched yet); ``late_first``: of those, after a crossing into a region
  the filter had not confirmed (the first crossing of that boundary, where region trust
  cannot act), ``late_confirmed`` the rest;
- ``false``: the confident surface is one the filter switched to while the floor under the
  hub was another (a false switch), until it switched back;
- ``stale``: the confident surface is the floor but the running command is still the old
  plan's (the switch's re-plan waits for the running chunk to end, at most
  ``chunk_cycles - 1`` cycles) or the plan's own prediction of where the robot is;

and counts the re-plans the switches made (``SURFACE_CHANGED``) with the rotation cycles of
the first command after each (a re-orientation for the new surface's gaits). Running
``truth`` through the same ledger gives its boundary re-plans' rotations to compare.

``veto_false=True`` (``--veto-false``): a counterfactual arm, the filter's switches to a floor
the hub is on neither at the cycle's start nor at its end are undone (the confident surface
stays): what the false switches cost, paired seed by seed against the filter as it is.

    python -m agents.evaluation.surface_ledger WORLD [--noise N] [--seeds K] [--first S]
                                               [--veto-false] [--truth] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
from dataclasses import asdict, dataclass

from agents.evaluation.evaluate import arm_planner, sim_model
from agents.evaluation.surface_trace import _TABLE_GAITS, _TracedRun
from common.config import Config
from common.messages import GaitStatusKind
from common.world import load_world

__all__ = ["Cycle", "ledger_run", "ledger_summary", "main"]


@dataclass
class Cycle:
    """One completed gait cycle as the ledger saw it."""

    n: int  # cycles completed after it (1 for the first)
    floor_start: str
    floor_end: str
    step: str  # the library the running command's step came from
    before: str  # the confident surface at the cycle's start ("": no tracker)
    after: str  # after its update
    switched: bool = False
    false_switch: bool = False  # to a floor under the hub neither at the start nor the end
    region: int | None = None  # the map region at the measured end (tracker.map_region)
    confirmed: float = 0.0  # c_r of that region before the update (RegionTrust.fractions)
    rotation: bool = False
    replan: str = ""  # the reason of a re-plan made at this cycle's end ("": none)
    scale: float = 1.0  # the filter's noise scale after the cycle (SurfaceEstimate.noise_scale)
    p_after: float = 1.0  # the confident surface's posterior after the cycle
    mixed: bool = False  # the true hub stood on more than one floor at the cycle's states
    updated: bool = False  # the tracker took the cycle (not the first after a gait change)


class _LedgerRun(_TracedRun):
    """The evaluator's loop, keeping a :class:`Cycle` per completed cycle."""

    def __init__(self, *args, veto_false: bool = False, **kwargs):
        super().__init__(*args, **kwargs)
        self.ledger: list[Cycle] = []
        self.veto_false = veto_false
        self._replans: list[tuple[int, str]] = []
        status = self.sup.on_gait_status
        self.sup.on_gait_status = lambda st, now: self._on_status(status, st, now)
        self._floors: set[str] = set()  # the floors under the hub at this cycle's states
        step = self.body.transition

        def transition(*a, **k):
            got = step(*a, **k)
            self._floors.add(self.true_surface())
            return got

        self.body.transition = transition

    def handle(self, outs) -> None:
        outs = list(outs)
        for m in outs:
            if getattr(m, "kind", None) == "replan" and hasattr(m, "data"):
                self._replans.append((self.cycles, str(m.data.get("reason", ""))))
        super().handle(outs)

    def _on_status(self, real, st, now):
        if st.kind != GaitStatusKind.CYCLE:
            return real(st, now)
        tr, cmd = self.sup.tracker, self.sup.command
        before = tr.confident if tr is not None else ""
        count = tr.filter.cycle if tr is not None and tr.started else -1
        region, confirmed = None, 0.0
        if tr is not None and self.sup.pose is not None:
            p = self.sup.pose
            region = tr.map_region(self.world, p[0], p[1])
            if tr.started:
                confirmed = tr.filter.regions.fractions(region)[0]
        step = cmd.surface if cmd is not None else ""
        states = tuple(cmd.states) if cmd is not None else ()
        out = real(st, now)
        after = tr.confident if tr is not None else ""
        fs, fe = self._cycle_floor, self.true_surface()
        switched = after != before and bool(before)
        false = switched and after not in (fs, fe)
        if false and self.veto_false:  # the counterfactual: the switch never happened
            tr.filter.confident = after = before
            out = [m for m in out if getattr(m, "kind", None) != "surface_changed"]
            if self.sup.pending is not None:
                self.sup.pending = None
            switched = False
        _, rot = self._model(fs, states)
        cyc = Cycle(
            self.cycles, fs, fe, step, before, after, switched, false, region, confirmed, rot
        )
        cyc.mixed = len(self._floors | {fs}) > 1
        cyc.updated = tr is not None and tr.started and tr.filter.cycle != count
        self._floors = set()
        if tr is not None and tr.last is not None:
            cyc.scale = float(tr.last.noise_scale)
            cyc.p_after = float(tr.last.probabilities.get(after, 0.0))
        self.ledger.append(cyc)
        return out

    def finish(self) -> list[Cycle]:
        """The ledger with each re-plan's reason on the cycle at whose end it was made."""
        at = {c.n: c for c in self.ledger}
        for n, reason in self._replans:
            if n in at:
                at[n].replan = reason
        return self.ledger


def ledger_run(world_name: str, cfg: Config, arm: str, seed: int, veto_false: bool = False):
    """One closed loop of ``arm`` on ``world_name`` as ``terresoro eval`` runs it (the same
    seed gives the same run as the table's); returns (RunResult, [:class:`Cycle`])."""
    world = load_world(world_name)
    cfg, library, planner = arm_planner(world, cfg, arm)
    r = _LedgerRun(
        world, library, sim_model(cfg), planner, cfg, seed, True, False,
        truth_here=arm == "truth", libraries=library, veto_false=veto_false,
    )  # fmt: skip
    r.run(cfg.sim.eval_max_cycles)
    result = r.result(seed, True, 0.0)
    result.arm = arm
    return result, r.finish()


def ledger_summary(cycles: list[Cycle], confirmed_at: float = 0.5) -> dict:
    """The cycles walked with another surface's library than the floor's, by cause (module
    docstring), and the switches' re-plans with the rotation cycles of the command after
    each. A crossing into a region whose ``c_r`` was under ``confirmed_at`` is a first
    crossing (region trust moves the boundary hazard halfway at ``c = 0.5``)."""
    out = dict.fromkeys(("late_first", "late_confirmed", "false", "stale", "other", "crossing"), 0)
    # every cycle walked with another library than the floor's (``truth`` has them too: a
    # plan's step predicted on one floor and walked on another, a chunk before a re-plan)
    out["wrong_library"] = sum(
        1 for c in cycles if c.step and c.step != c.floor_start and c.floor_start == c.floor_end
    )
    out["rotation"] = sum(c.rotation for c in cycles)
    last_floor, first = None, True  # the floor before the last crossing; was it unconfirmed
    in_false = False  # the belief at the cycle's start came from a false switch
    for c in cycles:
        wrong = bool(c.step) and c.step != c.floor_start
        if c.floor_start != c.floor_end:
            out["crossing"] += 1
            last_floor, first = c.floor_start, c.confirmed < confirmed_at
        elif wrong and c.before == c.floor_start:
            out["stale"] += 1
        elif wrong and in_false:
            out["false"] += 1
        elif wrong and c.before == last_floor:
            out["late_first" if first else "late_confirmed"] += 1
        elif wrong:
            out["other"] += 1
        if c.switched:  # what the belief of the next cycle's start comes from
            in_false = c.false_switch
    switches = [c for c in cycles if c.switched]
    out["switches"] = len(switches)
    out["false_switches"] = sum(c.false_switch for c in switches)
    out.update(_replan_rotations(cycles))
    return out


def _replan_rotations(cycles: list[Cycle]) -> dict:
    """The surface re-plans and the rotation cycles that open the plan after each; of those,
    the re-plans made on a false switch (the last switch of the chunk went to a floor the
    hub was not on, and the belief is still not the floor) and their rotation cycles."""
    n = rot = n_false = rot_false = 0
    for k, c in enumerate(cycles):
        if c.replan != "surface_changed":
            continue
        opening = 0
        for nxt in cycles[k + 1 :]:
            if not nxt.rotation:
                break
            opening += 1
        n, rot = n + 1, rot + opening
        chunk = [x for x in cycles[max(0, k - 2) : k + 1] if x.switched]
        if chunk and chunk[-1].false_switch and c.after != c.floor_end:
            n_false, rot_false = n_false + 1, rot_false + opening
    return {
        "surface_replans": n,
        "rotation_after_replans": rot,
        "false_replans": n_false,
        "rotation_after_false_replans": rot_false,
    }


def main(argv=None) -> int:
    """The command line of the module docstring: one JSON line a seed, then the medians."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("world")
    ap.add_argument("--robot-kind", default="terresoro3", help="[robot] kind (terresoro3)")
    ap.add_argument("--noise", type=float, default=2.0, help="[sim] noise_scale (2)")
    ap.add_argument("--seeds", type=int, default=50, help="seeds (50)")
    ap.add_argument("--first", type=int, default=0, help="first seed (0)")
    ap.add_argument("--veto-false", action="store_true", help="undo the false switches")
    ap.add_argument("--truth", action="store_true", help="also run truth, paired")
    ap.add_argument("--cycles", action="store_true", help="print every cycle (--json rows)")
    args = ap.parse_args(argv)
    cfg = Config()
    cfg.robot.kind = args.robot_kind
    cfg.planner.gaits = _TABLE_GAITS.get(args.robot_kind, cfg.planner.gaits)
    cfg.sim.noise_scale = args.noise
    rows = []
    for seed in range(args.first, args.first + args.seeds):
        res, cyc = ledger_run(args.world, cfg, "aware", seed, args.veto_false)
        row = {"seed": seed, "success": res.success, "cycles": res.cycles}
        row.update(ledger_summary(cyc))
        if args.truth:
            tres, tcyc = ledger_run(args.world, cfg, "truth", seed)
            row["truth"] = tres.cycles if tres.success else None
            got = ledger_summary(tcyc)  # truth identifies nothing: its belief is ""
            for k in ("wrong_library", "crossing", "surface_replans", "rotation_after_replans"):
                row[f"truth_{k}"] = got[k]
            row["truth_rotation"] = got["rotation"]
        if args.cycles:
            row["ledger"] = [asdict(c) for c in cyc]
        rows.append(row)
        print(json.dumps(row), flush=True)
    for k in [k for k in rows[0] if isinstance(rows[0][k], int | float) and k != "seed"]:
        vals = [r[k] for r in rows if r.get(k) is not None]
        if vals:
            print(
                f"{k}: median {statistics.median(vals):g}, mean {statistics.fmean(vals):.2f}",
                file=sys.stderr,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
