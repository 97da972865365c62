"""Planning across surfaces (issue 22): each lattice step predicted with the library of the
map's surface where it starts, a cost-to-go that knows a surface is slow, the identified
surface (``here``) over the map's area under the start, and with one surface exactly
today's plans."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.surface_libraries import libraries, renamed

from agents.evaluation.evaluate import world_clearance
from agents.planner.plan import GaitPlan
from agents.planner.planner import Planner
from agents.planner.surface_map import surface_speed
from common.config import Config
from common.gaits import GaitLibraries, GaitLibrary, load_library
from common.world import WorldMap, load_world
from common.world_surfaces import SurfaceError, region_from_table

PUB = load_library("published")
SHIPPED = ["world1", "world2", "world3", "world4", "narrow1", "narrow2", "narrow3"]
START, GOAL = (0.2, 0.5, 0.0), (1.4, 0.5)


def patch_world(rect, surface="carpet", floor="mat", layer="both") -> WorldMap:
    region = {"surface": surface, "rect": list(rect), "layer": layer}
    return WorldMap(
        name="patch",
        width=1.6,
        height=1.0,
        surface=floor,
        surfaces=[region_from_table(region, "test region")],
    )


def same_plan(a: GaitPlan, b: GaitPlan) -> None:
    """Bit for bit: steps, predicted poses and covariances, cost, search."""
    assert a.ok and b.ok
    assert a.steps == b.steps
    assert a.predicted.tobytes() == b.predicted.tobytes()
    assert a.covariance.tobytes() == b.covariance.tobytes()
    assert a.cost == b.cost
    assert (a.search, a.expansions, a.step_starts) == (b.search, b.expansions, b.step_starts)


def per_cycle(plan: GaitPlan) -> list[str]:
    return [g for g, n in plan.steps for _ in range(n)]


@pytest.mark.parametrize("mode", ["paper", pytest.param("risk", marks=pytest.mark.slow)])
def test_one_surface_plans_exactly_as_one_library(mode):
    """Every shipped world, start and a re-plan from a third of the way: a GaitLibrary, a
    one-surface GaitLibraries, and the same world naming that surface as its floor."""
    mat = renamed(PUB, "mat")
    for name in SHIPPED:
        w = load_world(name)
        section = dataclasses.replace(world_clearance(Config(), w).planner, mode=mode)
        floor = dataclasses.replace(w, surface="mat")
        planners = [
            Planner(w, PUB, section),
            Planner(w, libraries(mat), section),
            Planner(floor, libraries(mat), section),
            Planner(floor, libraries(mat, renamed(PUB, "carpet", 0.5)), section),
        ]
        first = [p.plan(w.start, w.goal, w.goal_radius) for p in planners]
        for plan in first[1:]:
            same_plan(first[0], plan)
        mid = tuple(first[0].predicted[len(first[0].predicted) // 3])
        again = [p.plan(mid, w.goal, w.goal_radius, "error_threshold") for p in planners]
        for plan in again[1:]:
            same_plan(again[0], plan)
        assert first[0].surfaces == [] and again[0].surfaces == []
        assert set(first[1].surfaces) == {"mat"} and len(first[1].surfaces) == len(first[1].steps)


def test_two_equal_surfaces_plan_as_one():
    """The per-surface machinery (a table per surface, a region raster) with two surfaces
    whose libraries are the same plans the same gait cycles and poses as one library."""
    w = load_world("world2")
    two = dataclasses.replace(
        w,
        surface="mat",
        surfaces=[region_from_table({"surface": "mat2", "rect": [0.5, 0.0, 1.2, 1.0]}, "r")],
    )
    one = Planner(w, PUB).plan(w.start, w.goal, w.goal_radius)
    many = Planner(two, libraries(renamed(PUB, "mat"), renamed(PUB, "mat2")))
    plan = many.plan(w.start, w.goal, w.goal_radius)
    assert per_cycle(plan) == per_cycle(one)
    assert plan.predicted.tobytes() == one.predicted.tobytes()
    assert plan.cost == pytest.approx(one.cost, rel=1e-12)
    assert {"mat", "mat2"} <= set(plan.surfaces)


def test_a_step_is_predicted_with_its_start_surface_library():
    """Steps starting on the carpet are predicted with the carpet's (slower) gaits."""
    w = patch_world([0.6, 0.0, 0.9, 1.0])  # the carpet spans the floor: it must be crossed
    slow = renamed(PUB, "carpet", 0.6)
    p = Planner(w, libraries(renamed(PUB, "mat"), slow))
    plan = p.plan(START, GOAL, 0.05)
    assert plan.ok, plan.no_plan_reason
    assert "carpet" in plan.surfaces
    step_of = [i for i, (_, n) in enumerate(plan.steps) for _ in range(n)]
    for k in plan.step_starts:  # each lattice step: the map's surface of its start cell
        r, c = p.costmap.cell_of(plan.predicted[k, 0], plan.predicted[k, 1])
        cell = p.surface_map.names[p.surface_map.index[int(r), int(c)]]
        assert plan.surfaces[step_of[k]] == cell
    k = 0
    for (gait, n), surface in zip(plan.steps, plan.surfaces, strict=True):
        lib = p.library_for(surface)
        step = np.diff(plan.predicted[k : k + n + 1, :2], axis=0)
        np.testing.assert_allclose(
            np.hypot(step[:, 0], step[:, 1]), np.hypot(*lib[gait].mean[:2]), rtol=1e-9
        )
        k += n
    assert p.library_for("carpet") is slow and p.library_for("") is p.library
    msg = plan.to_message(1)
    assert msg.surfaces == plan.surfaces


def test_across_the_carpet_when_faster_around_it_when_not():
    """A carpet patch on the straight way to the goal: a little slower, the plan crosses it;
    five times slower with a short way round, the plan goes round."""
    patch = [0.6, 0.3, 0.9, 0.7]
    mat = renamed(PUB, "mat")
    across = Planner(patch_world(patch), libraries(mat, renamed(PUB, "carpet", 0.8)))
    plan = across.plan(START, GOAL, 0.05)
    assert plan.ok and "carpet" in plan.surfaces
    around = Planner(patch_world(patch), libraries(mat, renamed(PUB, "carpet", 0.2)))
    plan2 = around.plan(START, GOAL, 0.05)
    assert plan2.ok and set(plan2.surfaces) == {"mat"}
    w = patch_world(patch)
    on = [w.surface_at(x, y) == "carpet" for x, y, _ in plan2.predicted]
    on_direct = [w.surface_at(x, y) == "carpet" for x, y, _ in plan.predicted]
    assert sum(on) < 0.3 * sum(on_direct)
    ys = plan2.predicted[:, 1]
    assert ys.max() > patch[3] or ys.min() < patch[1]  # it went round
    # The cost-to-go knows: at the start, C_go is larger with the slower carpet.
    assert around.cost_to_go(GOAL)[100, 40] > across.cost_to_go(GOAL)[100, 40]


def test_cost_to_go_is_slowness_weighted_and_one_surface_is_the_papers():
    w = patch_world([0.6, 0.0, 0.9, 1.0])
    mat = renamed(PUB, "mat")
    p = Planner(w, libraries(mat, renamed(PUB, "carpet", 0.5)))
    paper = Planner(w, PUB).cost_to_go(GOAL)
    field = p.cost_to_go(GOAL)
    r, c = p.costmap.cell_of(START[0], START[1])
    # The straight line crosses 0.3 m of carpet at half speed: 0.3 m more.
    extra = field[int(r), int(c)] - paper[int(r), int(c)]
    assert extra == pytest.approx(0.3, abs=0.02)
    assert surface_speed(p.library_for("carpet")) == pytest.approx(0.5 * surface_speed(mat))
    # Equally fast surfaces: the paper's field, the same array.
    same = Planner(w, libraries(mat, renamed(PUB, "carpet")))
    assert same.cost_to_go(GOAL).tobytes() == paper.tobytes()


def test_here_overrides_the_maps_area_under_the_start():
    """The map says carpet under the robot; the filter says mat: that carpet area is planned
    as mat. A world without surfaces is one area: ``here`` holds everywhere."""
    w = patch_world([0.0, 0.0, 0.9, 1.0])  # the start is on the (map's) carpet
    mat, carpet = renamed(PUB, "mat"), renamed(PUB, "carpet", 0.5)
    p = Planner(w, libraries(mat, carpet))
    trusted = p.plan(START, GOAL, 0.05)
    assert trusted.surfaces[0] == "carpet"
    told = p.plan(START, GOAL, 0.05, here="mat")
    assert set(told.surfaces) == {"mat"}
    same_plan(told, Planner(dataclasses.replace(w, surfaces=[]), mat).plan(START, GOAL, 0.05))
    assert p.plan(START, GOAL, 0.05, here="carpet").steps == trusted.steps
    # Beyond the area the map holds: the carpet strip cuts the mat in two; told "carpet"
    # on the left mat, the left mat is carpet and the right one still mat.
    w2 = patch_world([0.6, 0.0, 0.9, 1.0])
    p2 = Planner(w2, libraries(mat, carpet))
    plan2 = p2.plan(START, GOAL, 0.05, here="carpet")
    starts = np.cumsum([0] + [n for _, n in plan2.steps])[:-1]
    for k, surface in zip(starts, plan2.surfaces, strict=True):
        assert surface == ("mat" if plan2.predicted[k, 0] > 0.9 else "carpet")
    assert set(plan2.surfaces) == {"mat", "carpet"}
    bare = load_world("world3")
    p3 = Planner(bare, libraries(mat, carpet))
    plan = p3.plan(bare.start, bare.goal, bare.goal_radius, here="carpet")
    same_plan(plan, Planner(bare, carpet).plan(bare.start, bare.goal, bare.goal_radius))
    assert set(plan.surfaces) == {"carpet"}
    with pytest.raises(SurfaceError, match="sand"):
        p3.plan(bare.start, bare.goal, bare.goal_radius, here="sand")


def test_a_surface_without_a_library_is_refused_naming_both():
    libs = libraries(renamed(PUB, "mat"), renamed(PUB, "carpet"))
    sand = patch_world([0.6, 0.0, 0.9, 1.0], surface="sand")
    with pytest.raises(SurfaceError, match=r"'sand'.*'mat', 'carpet'"):
        Planner(sand, libs)
    p = Planner(patch_world([0.6, 0.0, 0.9, 1.0]), libs)
    with pytest.raises(SurfaceError, match="sand"):
        p.set_world(sand)
    assert p.world.surfaces[0].surface == "carpet"  # kept the world it had
    with pytest.raises(SurfaceError, match="gravel"):
        Planner(load_world("world3"), libs, surface="gravel")
    # One library (a GaitLibrary, or a file of one unnamed library) serves any surface.
    assert Planner(sand, PUB).plan(START, GOAL, 0.05).ok
    unnamed = GaitLibraries(robot=PUB.robot)
    unnamed.add(PUB)
    assert Planner(sand, unnamed).plan(START, GOAL, 0.05).surfaces == []


def test_a_gait_missing_on_a_surface_is_not_planned_there():
    """The carpet's library has no K: no step of K starts on the carpet."""
    w = patch_world([0.6, 0.0, 0.9, 1.0])
    p = Planner(w, libraries(renamed(PUB, "mat"), renamed(PUB, "carpet", 0.8, drop=("K",))))
    plan = p.plan(START, GOAL, 0.05)
    assert plan.ok and "carpet" in plan.surfaces
    assert all(
        g != "K" for (g, _), s in zip(plan.steps, plan.surfaces, strict=True) if s == "carpet"
    )


def test_the_default_surface_is_the_worlds_floor_else_the_argument_else_the_first():
    libs = libraries(renamed(PUB, "mat"), renamed(PUB, "carpet", 0.5))
    bare = load_world("world3")
    assert Planner(bare, libs).surface == "mat"
    assert Planner(bare, libs, surface="carpet").library is libs["carpet"]
    carpet_floor = patch_world([0.6, 0.0, 0.9, 1.0], surface="mat", floor="carpet")
    assert Planner(carpet_floor, libs).surface == "carpet"
    plan = Planner(bare, libs, surface="carpet").plan(bare.start, bare.goal, bare.goal_radius)
    assert set(plan.surfaces) == {"carpet"}


CARPET_WORLD = """name = "carpet_patch"
width = 1.6
height = 1.0
start = [0.2, 0.5, 0.0]
goal = [1.4, 0.5]
surface = "black_mat"

[[surface_region]]
surface = "{surface}"
rect = [0.6, 0.3, 0.9, 0.7]
"""


def test_cli_plan_uses_the_robots_library_per_surface(tmp_path, capsys):
    import json

    from agents.cli import main

    world = tmp_path / "carpet.toml"
    world.write_text(CARPET_WORLD.format(surface="carpet"))
    kind = ["--robot-kind", "terresoro3"]
    assert main(["plan", "--world", str(world), *kind, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    surfaces = [s["surface"] for s in out["steps"]]
    assert set(surfaces) <= {"black_mat", "carpet", "whiteboard"} and "black_mat" in surfaces
    assert main(["plan", "--world", str(world), *kind]) == 0
    text = capsys.readouterr().out
    assert "one per surface (black_mat, whiteboard, carpet)" in text and "surface" in text
    # The identified surface over the whole of a world that names none.
    assert main(["plan", "--world", "world3", *kind, "--here", "carpet", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert {s["surface"] for s in out["steps"]} == {"carpet"}
    # A surface the robot has no library for: refused, naming both (exit 2).
    world.write_text(CARPET_WORLD.format(surface="sand"))
    assert main(["plan", "--world", str(world), *kind]) == 2
    err = capsys.readouterr().err
    assert "'sand'" in err and "'black_mat', 'whiteboard', 'carpet'" in err


def test_risk_mode_predicts_each_steps_covariance_with_its_surface():
    """A carpet whose gaits spread 4x as much: the plan's covariance grows by the carpet's
    noise on the carpet's steps."""
    from agents.planner import uncertainty
    from common.config import PlannerSection

    mat = renamed(PUB, "mat")
    noisy = renamed(PUB, "carpet", 0.8)
    noisy = GaitLibrary(
        "carpet",
        {g.name: dataclasses.replace(g, cov=16 * g.cov) for g in noisy},
        robot=PUB.robot,
        surface="carpet",
    )
    w = patch_world([0.6, 0.0, 0.9, 1.0])
    p = Planner(w, libraries(mat, noisy), PlannerSection(mode="risk"))
    plan = p.plan(START, GOAL, 0.05)
    assert plan.ok and plan.mode == "risk" and "carpet" in plan.surfaces
    libs = [p.library_for(s) for s in plan.surfaces]
    want = uncertainty.predict_covariance(p.pose_cov, plan.steps, libs)
    assert plan.covariance.tobytes() == want.tobytes()
    mat_only = uncertainty.predict_covariance(p.pose_cov, plan.steps, mat)
    assert np.trace(plan.covariance[-1]) > 1.5 * np.trace(mat_only[-1])


def test_with_library_keeps_the_world_and_follows_the_libraries():
    w = patch_world([0.6, 0.0, 0.9, 1.0])
    p = Planner(w, libraries(renamed(PUB, "mat"), renamed(PUB, "carpet", 0.6)))
    one = p.with_library(PUB)
    assert one.libraries is None and one.costmap is p.costmap
    assert one.plan(START, GOAL, 0.05).surfaces == []
    faster = p.with_library(libraries(renamed(PUB, "mat"), renamed(PUB, "carpet", 0.9)))
    assert faster.costmap is p.costmap and faster.library_for("carpet") is not p.library_for(
        "carpet"
    )
    assert "carpet" in faster.plan(START, GOAL, 0.05).surfaces
    assert p.libraries is not None and "carpet" in p.plan(START, GOAL, 0.05).surfaces


@pytest.mark.parametrize(
    ("world", "gaits", "across"),
    [
        ("patch3_whiteboard", "terresoro3", True),  # 0.88 of the carpet's speed: across
        ("patch3_mat", "terresoro3", False),  # 0.52: around
        ("patch4_slippery", "terresoro4_surfaces", False),  # 0.70: around
    ],
)
def test_shipped_patch_worlds_across_or_around(world, gaits, across):
    """The shipped patch worlds (worlds/make_surface_worlds.py): the plan crosses the patch
    where that is faster and keeps (mostly) off it where it is not, against the plan of the
    floor's library alone, which goes straight over it."""
    from common.gaits import load_libraries

    w = load_world(world)
    libs = load_libraries(gaits)
    plan = Planner(w, libs).plan(w.start, w.goal, w.goal_radius)
    blind = Planner(w, libs[w.surface]).plan(w.start, w.goal, w.goal_radius)
    assert plan.ok and blind.ok
    patch = w.surfaces[0]

    def on_patch(p):
        return int(patch.contains(p.predicted[:, 0], p.predicted[:, 1]).sum())

    if across:
        assert patch.surface in plan.surfaces
    else:  # it may clip the patch's edge, no more
        assert on_patch(plan) < 0.6 * on_patch(blind)


def test_a_plan_pickles_with_its_covariance():
    import pickle

    w = load_world("world3")
    plan = Planner(w, PUB).plan(w.start, w.goal, w.goal_radius)
    back = pickle.loads(pickle.dumps(plan))
    assert back.covariance.tobytes() == plan.covariance.tobytes()
    assert back.steps == plan.steps and back.covariance.shape == (1 + plan.cycles, 3, 3)


def test_the_plan_figure_draws_each_step_with_its_surfaces_gaits():
    """plan --png's dense path follows each step's own library: it ends where the plan's
    predicted poses end (drawn with the floor's gaits, the carpet steps would fall short)."""
    from agents.planner.draw import _fine_path

    w = patch_world([0.6, 0.0, 0.9, 1.0])
    p = Planner(w, libraries(renamed(PUB, "mat"), renamed(PUB, "carpet", 0.6)))
    plan = p.plan(START, GOAL, 0.05)
    assert plan.ok and "carpet" in plan.surfaces
    np.testing.assert_allclose(_fine_path(p, plan)[-1], plan.predicted[-1][:2], atol=1e-9)
