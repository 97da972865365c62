"""A world that gains surfaces later, or loses them (issue 22's online gaps): the supervisor
given the gait file's libraries (``libraries=``) switches between one library and every
surface's on a world message, with identification, the world's re-plan and an event.
In-process, on the two-surface setup of ``tests/support/surface_loop.py``."""

from __future__ import annotations

import numpy as np
from support.supervisor_loop import kinds
from support.surface_loop import FloorRobot, drive, surface_world, two_surface_libraries

from agents.planner.supervisor import Supervisor
from common import messages
from common.config import SupervisorSection

LIBS = two_surface_libraries()


def _events(log, kind):
    return [m for m in kinds(log, messages.Event) if m.kind == kind]


def _world_at_cycle(sup, world, cycle: int):
    """An ``after_cycle`` hook for :func:`drive` that hands ``world`` to the supervisor (as a
    World message, as the bus brings it) after the robot's ``cycle``-th cycle."""
    seen = {"cycles": 0}

    def hook(_got, t):
        seen["cycles"] += 1
        if seen["cycles"] == cycle:
            return sup.on_world(world.to_message(), t)
        return []

    return hook


def _drive_with_world(sup, robot, world, cycle):
    """:func:`drive`, the world message arriving after ``cycle`` cycles; the log and the
    index in it of the ``world`` event of that message."""
    log = drive(sup, robot, after_cycle=_world_at_cycle(sup, world, cycle))
    worlds = [i for i, m in enumerate(log) if isinstance(m, messages.Event) and m.kind == "world"]
    assert len(worlds) == 1, "the world message was not taken"
    return log, worlds[0]


def test_a_world_that_brings_surfaces_switches_to_every_surfaces_library(tmp_path):
    plain = surface_world(tmp_path, "", floor="")  # names no surface
    patched = surface_world(tmp_path, "both")  # a carpet strip on the map and the floor
    sup = Supervisor(plain, LIBS["mat"], libraries=LIBS)
    assert sup.tracker is None and sup.planner.libraries is None  # one library, as always
    robot = FloorRobot(patched, LIBS, np.random.default_rng(0))
    log, at = _drive_with_world(sup, robot, patched, cycle=2)
    assert sup.mode == "reached"
    before, after = log[:at], log[at:]
    assert not kinds(before, messages.Surface)
    assert all(not p.surfaces or set(p.surfaces) == {"mat"} for p in kinds(before, messages.Plan))
    (switch,) = _events(log, "surface_libraries")
    assert switch.data == {"surfaces": ["mat", "carpet"], "library": "mat", "identify": True}
    assert "names surfaces" in switch.message and "identifying" in switch.message
    # the world's re-plan, with its reason, comes after the switch
    plans = kinds(after, messages.Plan)
    assert plans[0].reason == "world_changed"
    # ... planned across the strip, identified on it, and its chunks take the carpet's states
    assert {s for p in plans for s in p.surfaces} == {"mat", "carpet"}
    assert kinds(after, messages.Surface)
    assert [e.data["to"] for e in _events(after, "surface_changed")][:1] == ["carpet"]
    carpet_r = tuple(LIBS["carpet"].rotation.states)
    assert any(tuple(c.states) == carpet_r for c in kinds(after, messages.GaitCommand))


def test_a_world_that_takes_the_surfaces_away_switches_back_to_one_library(tmp_path):
    patched = surface_world(tmp_path, "both")
    plain = surface_world(tmp_path, "", floor="")
    sup = Supervisor(patched, LIBS["mat"], libraries=LIBS)
    assert sup.tracker is not None and sup.planner.libraries is LIBS
    robot = FloorRobot(plain, LIBS, np.random.default_rng(1))  # mat everywhere, for real
    log, at = _drive_with_world(sup, robot, plain, cycle=3)
    assert sup.mode == "reached"
    assert kinds(log[:at], messages.Surface)  # identified while the world had surfaces
    after = log[at:]
    (switch,) = _events(log, "surface_libraries")
    assert switch.data == {"surfaces": [], "library": "mat", "identify": False}
    assert "names no surface" in switch.message
    assert sup.tracker is None and sup.planner.libraries is None
    assert not kinds(after, messages.Surface)
    plans = kinds(after, messages.Plan)
    assert plans and plans[0].reason == "world_changed"
    assert all(not p.surfaces or set(p.surfaces) <= {"", "mat"} for p in plans)
    mat = {tuple(g.states) for g in LIBS["mat"]}
    assert all(tuple(c.states) in mat for c in kinds(after, messages.GaitCommand))
    assert all(s.surface == "" for s in kinds(after, messages.SupervisorStatus))


def test_identification_off_switches_libraries_without_a_tracker(tmp_path):
    plain = surface_world(tmp_path, "", floor="")
    patched = surface_world(tmp_path, "both")
    cfg = SupervisorSection(identify_surface=False)
    sup = Supervisor(plain, LIBS["mat"], supervisor_section=cfg, libraries=LIBS)
    out = sup.on_world(patched.to_message(), 0.0)
    (switch,) = _events(out, "surface_libraries")
    assert switch.data["identify"] is False and "identification off" in switch.message
    assert sup.tracker is None and sup.planner.libraries is LIBS
    # a second world with surfaces is a new world, not a new switch
    moved = surface_world(tmp_path, "floor", name="patch2")
    out = sup.on_world(moved, 1.0)
    assert [e.kind for e in kinds(out, messages.Event)] == ["world"]
    assert sup.planner.libraries is LIBS and sup.world.name == "patch2"


def test_without_the_files_libraries_a_world_with_surfaces_keeps_one_library(tmp_path):
    """Today's supervisor (no ``libraries=``): nothing switches."""
    sup = Supervisor(surface_world(tmp_path, "", floor=""), LIBS["mat"])
    out = sup.on_world(surface_world(tmp_path, "both"), 0.0)
    assert not _events(out, "surface_libraries")
    assert sup.tracker is None and sup.planner.libraries is None


def test_a_world_naming_a_surface_without_a_library_is_rejected_and_nothing_switches(tmp_path):
    plain = surface_world(tmp_path, "", floor="")
    sup = Supervisor(plain, LIBS["mat"], libraries=LIBS)
    planner = sup.planner
    ice = tmp_path / "ice.toml"
    ice.write_text(open(plain.path).read() + 'surface = "ice"\n')
    from common.world import load_world

    out = sup.on_world(load_world(ice), 0.0)
    (rejected,) = _events(out, "world_rejected")
    assert "ice" in rejected.message
    assert sup.planner is planner and sup.world is plain and sup.tracker is None
