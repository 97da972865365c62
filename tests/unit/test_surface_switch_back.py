"""A switch and its switch back within one chunk make no re-plan (issue 22, ``patch3_carpet``
at noise 2; docs/surfaces.md, "`patch3_carpet` at noise 2 with region trust on"): the
re-plan a switch asks for waits for the running chunk, and when the confident surface is
back to the one the plan was made on by then, it is dropped. A switch that holds to the
chunk's end is re-planned for as before."""

from __future__ import annotations

import numpy as np
from support.supervisor_loop import kinds
from support.surface_loop import (
    FloorRobot,
    SurfacePlannerStandIn,
    drive,
    surface_world,
    two_surface_libraries,
)

from agents.planner.supervisor import Supervisor
from common import messages

LIBS = two_surface_libraries()


class _OneFalseSwitch:
    """The supervisor's tracker, but at its first update after ``after`` updates whose
    cycle is ``which`` of the running chunk (``"inside"``: one with a cycle still to run;
    ``"last"``: the chunk's last), the confident surface is made ``carpet`` (a false switch
    on a floor that is mat everywhere). The filter, sure of the mat, switches back by
    itself at its next update."""

    def __init__(self, tracker, sup, which: str, after: int = 6):
        self._t, self._sup, self.which, self.after = tracker, sup, which, after
        self.n, self.forced_at = 0, None

    def __getattr__(self, name):
        return getattr(self._t, name)

    @property
    def confident(self):
        return self._t.confident

    def observe(self, start, end, states, gait, world, source, now):
        out, switched = self._t.observe(start, end, states, gait, world, source, now)
        self.n += 1
        cmd = self._sup.command
        inside = cmd is not None and cmd.completed < cmd.cycles
        want = inside if self.which == "inside" else (cmd is not None and not inside)
        if self.forced_at is None and not switched and self.n > self.after and want:
            self._t.filter.confident = "carpet"
            self.forced_at = self.n
            return out, True
        return out, switched


def _drive(tmp_path, which: str):
    world = surface_world(tmp_path, "")  # mat everywhere: the filter never switches itself
    planner = SurfacePlannerStandIn(world, LIBS)
    sup = Supervisor(None, LIBS, planner=planner)
    robot = FloorRobot(world, LIBS, np.random.default_rng(0))
    switches = []

    def after_cycle(got, t):
        if not isinstance(sup.tracker, _OneFalseSwitch) and sup.tracker is not None:
            sup.tracker = _OneFalseSwitch(sup.tracker, sup, which)
        switches.append(sup.tracker.confident if sup.tracker is not None else "")
        return []

    log = drive(sup, robot, after_cycle=after_cycle)
    return sup, planner, log, switches


def test_a_switch_back_within_the_chunk_drops_its_replan(tmp_path):
    sup, planner, log, seen = _drive(tmp_path, "inside")
    assert sup.mode == "reached"
    assert sup.tracker.forced_at is not None, "the scripted switch never came"
    # the filter switched back to the mat at the next update, within the same chunk
    assert "carpet" in seen and seen[-1] == "mat"
    i = seen.index("carpet")
    assert seen[i + 1] == "mat"
    # ... and no re-plan was made for either switch
    assert not [c for c in planner.calls if c[0] == "surface_changed"]
    plans = kinds(log, messages.Plan)
    assert not [p for p in plans if p.reason == "surface_changed"]


def test_a_switch_that_holds_to_the_chunks_end_is_replanned_for(tmp_path):
    sup, planner, log, seen = _drive(tmp_path, "last")
    assert sup.mode == "reached"
    assert sup.tracker.forced_at is not None
    told = [c[1] for c in planner.calls if c[0] == "surface_changed"]
    # the chunk ended believing carpet: re-planned on it; then back on the mat: again
    assert told[:2] == ["carpet", "mat"]
