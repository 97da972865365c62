"""Supervisor on a world of two surfaces (issue 22): identification after every cycle, the
``Surface`` message, the switch of library with its event and re-plan, and nothing of it
with one library. In-process: a robot walking by the floor's surface under it
(``tests/support/surface_loop.py``)."""

from __future__ import annotations

import numpy as np
import pytest
from support.supervisor_loop import SimRobot, kinds, run
from support.surface_loop import (
    FloorRobot,
    SurfacePlannerStandIn,
    drive,
    spy,
    surface_world,
    two_surface_libraries,
    world1_with_carpet,
)

from agents.planner.planner import Planner
from agents.planner.supervisor import Supervisor
from agents.planner.surface_tracking import SurfaceTracker, tracker_for
from common import messages
from common.config import Config, ConfigError, SupervisorSection, load_config
from common.gaits import GaitLibraries, load_library
from common.world import load_world

LIBS = two_surface_libraries()


@pytest.fixture(params=["stand-in", "lattice"])
def make_planner(request):
    """The planner across surfaces: the contract's stand-in, and the lattice's own once it
    is in this tree (issue 22's planner)."""
    if request.param == "stand-in":
        return lambda world: SurfacePlannerStandIn(world, LIBS)
    if not hasattr(Planner, "library_for"):
        pytest.skip("the planner across surfaces (issue 22) is not in this tree")
    return lambda world: spy(Planner(world, LIBS))


def _run(make_planner, tmp_path, layer, seed, cfg=None, noise=1.0):
    world = surface_world(tmp_path, layer)
    planner = make_planner(world)
    sup = Supervisor(None, LIBS, supervisor_section=cfg, planner=planner)
    robot = FloorRobot(world, LIBS, np.random.default_rng(seed), noise=noise)
    return sup, planner, robot, drive(sup, robot)


def _changes(log):
    return [m for m in kinds(log, messages.Event) if m.kind == "surface_changed"]


@pytest.mark.parametrize("seed", [0, 1])
def test_a_real_change_is_identified_switched_and_replanned_for(make_planner, tmp_path, seed):
    sup, planner, robot, log = _run(make_planner, tmp_path, "both", seed)
    assert sup.mode == "reached"
    surfaces = kinds(log, messages.Surface)
    # one Surface message per used cycle (every cycle but the first after a gait switch)
    assert len(surfaces) == len(robot.identified) > 0.8 * len(robot.walked)
    assert all(abs(sum(m.probabilities.values()) - 1) < 1e-9 for m in surfaces)
    assert {m.map_surface for m in surfaces} == {"mat", "carpet"}
    changes = _changes(log)
    assert changes, "the robot crossed the carpet and no switch came"
    first = changes[0]
    assert (first.data["from"], first.data["to"]) == ("mat", "carpet")
    assert set(first.data) >= {"from", "to", "probability", "cycles_since_change"}
    assert first.data["probability"] >= SupervisorSection().surface_threshold
    # within 5 cycles of the first cycle on carpet
    on_carpet = next(i for i, (_, floor) in enumerate(robot.identified) if floor == "carpet")
    switched_at = next(i for i, (m, _) in enumerate(robot.identified) if m.switched)
    assert 0 <= switched_at - on_carpet <= 5
    # every switch goes to the floor the robot walked in that cycle (motion evidence) or to
    # the one under it at the cycle's end, where the next cycle is walked and the re-plan
    # starts (a boundary the map has proved is taken on the map at the crossing:
    # docs/surfaces.md, "Trust per map region"); never to a floor it was not on. The
    # boundary may be crossed back and forth for real; the last switch is back to the mat
    # after the strip
    for (m, floor), landed in zip(robot.identified, robot.landed_at, strict=True):
        if m.switched:
            assert m.confident in (floor, landed), (m.confident, floor, landed)
    assert changes[-1].data["to"] == "mat"
    # each switch is followed by a re-plan on the identified surface, from the measured pose
    plans = kinds(log, messages.Plan)
    assert sum(p.reason == "surface_changed" for p in plans) >= 1
    # ... told the surface confident when it is made (the robot may have stepped back
    # within the chunk: then the switch back is in the same re-plan)
    confident, k, told = "mat", 0, []
    for msg in log:
        if isinstance(msg, messages.Surface):
            confident = msg.confident
        elif isinstance(msg, messages.Plan):
            reason, here, surfaces = planner.calls[k]
            k += 1
            if reason == "surface_changed":
                assert here == confident == surfaces[0]
                told.append(here)
    assert "carpet" in told


def test_chunks_take_the_states_of_their_steps_surface(make_planner, tmp_path):
    sup, planner, robot, log = _run(make_planner, tmp_path, "both", 0)
    # plan k (plan_id k) was made by the k-th call to the planner; walk each plan's steps
    plans = {p.plan_id: p for p in kinds(log, messages.Plan)}
    step_surfaces = {k: call[2] for k, call in enumerate(planner.calls, start=1)}
    rotations = {s: tuple(LIBS[s].rotation.states) for s in LIBS.surfaces}
    assert rotations["mat"] != rotations["carpet"]
    seen, cursor = set(), {}
    for cmd in kinds(log, messages.GaitCommand):
        steps = [(st.gait, st.cycles) for st in plans[cmd.plan_id].steps]
        i, done = cursor.get(cmd.plan_id, (0, 0))
        if done >= steps[i][1]:
            i, done = i + 1, 0
        assert steps[i][0] == cmd.gait
        surface = step_surfaces[cmd.plan_id][i]
        assert tuple(cmd.states) == tuple(LIBS[surface][cmd.gait].states)
        cursor[cmd.plan_id] = (i, done + cmd.cycles)
        seen.add(surface)
    assert seen == {"mat", "carpet"}


def test_status_names_the_surface_of_the_next_step(make_planner, tmp_path):
    sup, planner, robot, log = _run(make_planner, tmp_path, "both", 1)
    statuses = kinds(log, messages.SupervisorStatus)
    assert {s.surface for s in statuses} >= {"mat", "carpet"}
    assert sup.status(0.0).surface in ("mat", "carpet")


@pytest.mark.parametrize("noise", [1.0, 2.0])
def test_no_switch_on_noise(make_planner, tmp_path, noise):
    """Mat everywhere, the robot as noisy as its library says, and twice as noisy (and 1 mm
    pose noise): over about 500 cycles no switch (the change-point prior, and at noise 2 the
    filter's measured noise scale), though single cycles vary."""
    total = 0
    for seed in range(3):
        sup, _, robot, log = _run(make_planner, tmp_path, "", seed, noise=noise)
        assert sup.mode == "reached"
        assert not _changes(log)
        assert all(m.confident == "mat" for m, _ in robot.identified)
        total += len(robot.identified)
    assert total > 300


def test_the_map_can_be_wrong(make_planner, tmp_path):
    """The carpet is on the floor only: the map says mat; the switch comes from the motion,
    within 5 cycles, and the re-plan tells the planner the identified surface."""
    sup, planner, robot, log = _run(make_planner, tmp_path, "floor", 0)
    assert sup.mode == "reached"
    assert {m.map_surface for m, _ in robot.identified} == {"mat"}
    changes = _changes(log)
    assert changes and changes[0].data["to"] == "carpet"
    idx = next(i for i, (m, _) in enumerate(robot.identified) if m.switched)
    first_on_carpet = next(i for i, (_, f) in enumerate(robot.identified) if f == "carpet")
    assert idx - first_on_carpet <= 5
    assert any(
        c[:2] == ("surface_changed", "carpet") and c[2][0] == "carpet" for c in planner.calls
    )


def test_identification_off_plans_with_the_map_and_publishes_nothing(make_planner, tmp_path):
    cfg = SupervisorSection(identify_surface=False)
    sup, planner, robot, log = _run(make_planner, tmp_path, "both", 0, cfg=cfg)
    assert sup.tracker is None
    assert not kinds(log, messages.Surface) and not _changes(log)
    assert all(here is None for _, here, _ in planner.calls)
    assert sup.mode == "reached"


def test_one_library_has_no_tracker_and_no_surface_message():
    lib = load_library("published")
    world = load_world("world3")
    sup = Supervisor(world, lib)
    assert sup.tracker is None and sup.planning_surface == ""
    robot = SimRobot(world.start, np.random.default_rng(0))
    log, _ = run(sup, robot, world)
    assert not kinds(log, messages.Surface)
    assert not [e for e in kinds(log, messages.Event) if e.kind == "surface_changed"]
    assert all(s.surface == "" for s in kinds(log, messages.SupervisorStatus))
    # a planner holding one surface's library only: nothing to identify either
    one = GaitLibraries()
    one.add(LIBS["mat"])
    fake = type("P", (), {"libraries": one, "library": LIBS["mat"]})()
    assert tracker_for(fake, SupervisorSection()) is None


def test_bad_settings_name_the_key():
    for key, value in (("surface_threshold", 0.4), ("surface_hazard", 0.0)):
        cfg = SupervisorSection(**{key: value})
        with pytest.raises(ConfigError, match=f"'supervisor.{key}'"):
            SurfaceTracker(LIBS, cfg)
    with pytest.raises(ConfigError, match="'supervisor.surface_map_weight'"):
        SurfaceTracker(LIBS, SupervisorSection(surface_map_weight=1.5))


def test_config_knows_the_keys(tmp_path):
    f = tmp_path / "terresoro.toml"
    f.write_text("[supervisor]\nidentify_surface = false\nsurface_threshold = 0.95\n")
    cfg = load_config(f, ["supervisor.surface_hazard=0.05"])
    assert cfg.supervisor.identify_surface is False
    assert cfg.supervisor.surface_threshold == 0.95 and cfg.supervisor.surface_hazard == 0.05
    assert "surface_threshold = 0.95" in cfg.to_toml()
    with pytest.raises(ConfigError, match="'supervisor.surface_threshold' = 1.5"):
        load_config(f, ["supervisor.surface_threshold=1.5"])


def test_the_agent_takes_every_surfaces_library_on_a_world_with_surfaces(tmp_path):
    from agents.planner.agent import PlannerAgent, PlannerOptions, surface_libraries
    from agents.planner.planner import Planner
    from common.robot import load_robot

    three = load_robot("terresoro3")
    plain, surfaced = world1_with_carpet(tmp_path)
    world = surfaced.path
    assert surface_libraries(plain, "published", three) is None  # no surfaces: one library
    four = load_robot("terresoro4")
    assert surface_libraries(surfaced, "published", four) is None  # a file of one library
    got = surface_libraries(surfaced, "published", three)
    if hasattr(Planner, "library_for"):  # issue 22's planner is in
        assert got is not None and got.surfaces == ["black_mat", "whiteboard", "carpet"]
    else:  # the one-library planner: warned, planned with one library
        assert got is None
    cfg = Config()
    cfg.robot.kind = "terresoro3"
    agent = PlannerAgent(cfg, PlannerOptions(world=str(world)), bus=object())
    assert agent.libraries is got or agent.libraries.surfaces == got.surfaces
    assert (agent.sup.tracker is not None) == (got is not None)
