"""``learn_gaits`` with a library per surface (issue 22's online gaps): each measured cycle
counts for the surface the filter is confident of at that cycle, each surface's statistics
are blended into that surface's library, and the ``gait_stats`` event reports them per
surface. In-process, on the two-surface setup of ``tests/support/surface_loop.py``."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.supervisor_loop import kinds
from support.surface_loop import FloorRobot, drive, surface_world, two_surface_libraries

from agents.planner.gait_stats import GaitStats
from agents.planner.supervisor import Supervisor
from common import messages
from common.config import SupervisorSection
from common.gaits import GaitLibraries, GaitLibrary

LIBS = two_surface_libraries()
SLOWER = 0.6  # the real carpet's translation gaits (their motion), of what its library says


def _slower_carpet() -> GaitLibraries:
    """The floor the robot walks: the mat as its library says, a carpet slower still."""
    carpet = {}
    for g in LIBS["carpet"]:
        m = g.mean.copy()
        if g.role == "translation":
            m *= SLOWER
        carpet[g.name] = dataclasses.replace(g, mean=m)
    real = GaitLibraries()
    real.add(LIBS["mat"])
    real.add(GaitLibrary("carpet", carpet, surface="carpet"))
    return real


def _run(tmp_path, layer="both", seed=0, **cfg):
    world = surface_world(tmp_path, layer)
    section = SupervisorSection(learn_gaits=True, learn_prior_cycles=5, **cfg)
    sup = Supervisor(world, LIBS, supervisor_section=section)
    # half the library's spread and a quiet camera: a few dozen cycles tell the speeds apart
    rng = np.random.default_rng(seed)
    robot = FloorRobot(world, _slower_carpet(), rng, pose_noise=2e-4, noise=0.5)
    return sup, robot, drive(sup, robot)


@pytest.mark.parametrize("layer", ["both", "floor"])
def test_each_cycle_counts_for_the_surface_confident_at_it(tmp_path, layer):
    """On the map's strip and on one the map does not know: as many cycles per surface in
    the statistics as Surface messages confident of it (one per measured cycle)."""
    sup, robot, log = _run(tmp_path, layer)
    assert sup.mode == "reached"
    surfaces = kinds(log, messages.Surface)
    confident = {s: sum(m.confident == s for m in surfaces) for s in LIBS.surfaces}
    assert confident["carpet"] > 0 and confident["mat"] > 0
    per = sup.gait_stats.by_surface()
    counted = {s: sum(d["cycles"] for d in per.get(s, {}).values()) for s in LIBS.surfaces}
    assert counted == confident
    # the carpet's statistics are the carpet's: its translation gaits as slow as the real
    # carpet's (SLOWER of its library), far from the mat's; cycle-weighted over the gaits,
    # in the turn (dtheta), the largest part of these gaits' motion
    walked = {"carpet": 0.0, "library": 0.0, "mat": 0.0}
    for name, figures in per["carpet"].items():
        if LIBS["carpet"][name].role != "translation":
            continue
        n = figures["cycles"]
        walked["carpet"] += n * abs(figures["mean"][2])
        walked["library"] += n * abs(LIBS["carpet"][name].mean[2])
        walked["mat"] += n * abs(LIBS["mat"][name].mean[2])
    assert walked["library"] > 0
    assert walked["carpet"] < 0.8 * walked["library"]
    assert walked["carpet"] < 0.4 * walked["mat"]


def test_each_surfaces_statistics_are_blended_into_its_own_library(tmp_path):
    sup, robot, log = _run(tmp_path, "both", seed=1)
    assert sup.mode == "reached"
    learned = sup.plan_libraries  # of the last plan
    assert learned is not None and learned.surfaces == LIBS.surfaces
    # the statistics it was blended from: the gait_stats event of that plan
    (stats,) = [e.data for e in kinds(log, messages.Event) if e.kind == "gait_stats"][-1:]
    moved = 0
    for surface in LIBS.surfaces:
        for g in LIBS[surface]:
            figures = stats.get(surface, {}).get(g.name)
            got = learned[surface][g.name]
            assert tuple(got.states) == tuple(g.states)  # the commands do not change
            if figures is None or figures["cycles"] < 2:
                assert np.allclose(got.mean, g.mean)  # nothing measured: as the library
                continue
            # the blend of this surface's cycles (n0 = 5) and nobody else's
            n = figures["cycles"]
            mean = (5 * g.mean + n * np.asarray(figures["mean"])) / (5 + n)
            assert np.allclose(got.mean, mean, atol=1e-6), (surface, g.name)
            moved += surface == "carpet" and g.role == "translation"
    assert moved, "no carpet translation was measured"
    # the plans were made with them: each chunk's states are its step's surface's
    plans = {p.plan_id: p for p in kinds(log, messages.Plan)}
    for cmd in kinds(log, messages.GaitCommand):
        names = {st.gait for st in plans[cmd.plan_id].steps}
        assert cmd.gait in names


def test_the_gait_stats_event_reports_per_surface(tmp_path):
    sup, robot, log = _run(tmp_path, "both", seed=0)
    events = [e for e in kinds(log, messages.Event) if e.kind == "gait_stats"]
    assert events
    last = events[-1]
    assert set(last.data) == {"mat", "carpet"}
    for gaits in last.data.values():
        for figures in gaits.values():
            assert set(figures) == {"cycles", "mean", "std"}
    assert last.message.startswith("measured cycles per surface: ")
    assert "mat: " in last.message and "carpet: " in last.message
    assert last.message.endswith("(planning with them)")


def test_identification_off_counts_the_step_surface(tmp_path):
    """No filter: a cycle counts for the surface its step was planned on (the map's)."""
    sup, robot, log = _run(tmp_path, "both", seed=0, identify_surface=False)
    assert sup.mode == "reached" and not kinds(log, messages.Surface)
    per = sup.gait_stats.by_surface()
    assert set(per) == {"mat", "carpet"}


def test_stats_by_surface_and_blend_of_one_surface():
    stats = GaitStats()
    rng = np.random.default_rng(0)
    for _ in range(20):
        stats.add("G@carpet", [0.01, 0.0, 0.0] + rng.normal(0, 1e-4, 3))
        stats.add("G@mat", [0.03, 0.0, 0.0] + rng.normal(0, 1e-4, 3))
    assert set(stats.by_surface()) == {"mat", "carpet"}
    assert stats.by_surface()["carpet"]["G"]["cycles"] == 20
    blended = stats.library(LIBS["carpet"], 0, "carpet")
    assert abs(blended["G"].mean[0] - 0.01) < 1e-3
    assert np.allclose(stats.library(LIBS["carpet"], 0)["G"].mean, LIBS["carpet"]["G"].mean)
