"""Planner: cost map, wavefront cost-to-go, lattice search (shipped worlds, random fields)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from agents.planner.costmap import build_costmap
from agents.planner.lattice import LatticeOptions, Primitives, rotation_limit
from agents.planner.planner import Planner
from agents.planner.wavefront import Wavefront
from common import se2
from common.config import PlannerSection
from common.gaits import load_library
from common.world import Grid, Obstacle, Polygon, WorldMap, load_world

LIB = load_library("published")
WORLDS = ["world1", "world2", "world3", "world4"]


@pytest.fixture(scope="module")
def planners():
    return {w: Planner(load_world(w), LIB) for w in WORLDS}


def integrate_exactly(start, steps, library, per_cycle=20):
    """Dense poses along the plan's gait motions, from each gait's mean per-cycle motion
    (independently of the planner: compose the exact exponential in small sub-steps)."""
    g = np.asarray(start, dtype=float)
    dense, ends = [g], [g]
    for name, n in steps:
        gait = library[name]
        sub = se2.exp(gait.twist * (gait.period / per_cycle))
        for _ in range(n):
            for _ in range(per_cycle):
                g = se2.compose(g, sub)
                dense.append(g)
            ends.append(g)
    return np.array(dense), np.array(ends)


def check_plan(planner, plan, library=LIB):
    """Collision-free when integrated exactly, ends within delta_goal, library gaits only."""
    assert plan.ok, plan.no_plan_reason
    names = {g.name for g in library}
    assert all(g in names and n >= 1 for g, n in plan.steps)
    dense, ends = integrate_exactly(plan.start, plan.steps, library)
    np.testing.assert_allclose(ends[:, :2], plan.predicted[:, :2], atol=1e-9)
    np.testing.assert_allclose(se2.wrap(ends[:, 2] - plan.predicted[:, 2]), 0, atol=1e-9)
    cm = planner.costmap
    # Never inside an obstacle, and never deeper into the occupied margin than a cell.
    assert not planner.world.in_obstacle(dense[:, 0], dense[:, 1]).any()
    d = -cm.decay_length * np.log(cm.cost_at(dense[:, 0], dense[:, 1]))
    assert d.min() >= cm.clearance - 2 * cm.resolution, d.min()
    end = plan.predicted[-1]
    assert math.hypot(end[0] - plan.goal[0], end[1] - plan.goal[1]) <= plan.goal_radius


@pytest.mark.parametrize("name", WORLDS)
def test_shipped_worlds_plan(planners, name):
    w = load_world(name)
    p = planners[name]
    plan = p.plan(w.start, w.goal, w.goal_radius)
    check_plan(p, plan)
    # The plan message validates (1 + cycles predicted poses) and round-trips.
    msg = plan.to_message(plan_id=7)
    back = type(msg).decode(msg.encode())
    assert back.plan_id == 7 and len(back.predicted) == 1 + plan.cycles
    assert [(s.gait, s.cycles) for s in back.steps] == plan.steps


def test_replan_reuses_cost_to_go(planners):
    w = load_world("world3")
    p = planners["world3"]
    p.plan(w.start, w.goal, w.goal_radius)
    before = p.wavefront.computed
    plan = p.plan((0.4, 0.6, 1.0), w.goal, w.goal_radius, reason="error_threshold")
    assert p.wavefront.computed == before
    assert plan.reason == "error_threshold"
    check_plan(p, plan)


def test_rotation_limit_is_the_papers():
    # |xi_R_omega| Q_R = 0.188 rad per cycle: 8 * 0.188 = 1.504 < pi/2 <= 9 * 0.188.
    assert rotation_limit(LIB) == 8
    prim = Primitives(LIB, LatticeOptions())
    assert list(prim.n_r) == list(range(0, 9))
    assert list(Primitives(LIB, LatticeOptions(allow_no_rotation=False)).n_r) == list(range(1, 9))
    # End poses are g_R(n_R) * g_Ti(n_T) from the exact exponential.
    r, t = LIB.rotation, LIB.translations[2]
    expect = se2.compose(se2.exp(r.twist * 3 * r.period), se2.exp(t.twist * 5 * t.period))
    np.testing.assert_allclose(prim.trans[3, 2, prim.end_index[4]], expect, atol=1e-12)


def test_without_n_r_zero_every_translation_follows_a_rotation():
    w = load_world("world3")
    section = PlannerSection(allow_no_rotation=False)
    p = Planner(w, LIB, section)
    plan = p.plan(w.start, w.goal, w.goal_radius)
    check_plan(p, plan)
    rot = LIB.rotation.name
    kinds = [g == rot for g, _ in plan.steps]
    assert kinds[0] and all(a != b for a, b in zip(kinds, kinds[1:], strict=False))


def test_greedy_dead_end_falls_back_to_best_first(planners):
    # world1: the greedy descent stalls at the top of the first wall; the best-first
    # search over the same lattice still finds the way around it.
    w = load_world("world1")
    p = planners["world1"]
    plan = p.plan(w.start, w.goal, w.goal_radius)
    assert plan.search == "best_first"
    check_plan(p, plan)


def test_costmap_decays_radially():
    w = WorldMap("box", 1.0, 1.0, [Obstacle(0.5, 0.5, 0.1, 0.1)])
    cm = build_costmap(w, 0.005, decay_length=0.05, threshold=math.exp(-1))
    assert cm.clearance == pytest.approx(0.05)
    assert cm.cost_at(0.5, 0.5) == 1.0
    c = [float(cm.cost_at(0.6 + d, 0.5)) for d in (0.01, 0.03, 0.07, 0.2)]
    assert c == sorted(c, reverse=True)
    assert cm.occupied_at(0.63, 0.5) and not cm.occupied_at(0.67, 0.5)
    assert float(cm.cost_at(0.7, 0.5)) == pytest.approx(math.exp(-0.1 / 0.05), rel=0.1)
    assert cm.occupied_at(0.02, 0.5) and cm.occupied_at(-1.0, 0.5)  # floor edge, off floor
    with pytest.raises(ValueError, match="occupied_threshold"):
        build_costmap(w, 0.005, 0.05, 1.5)


def test_wavefront_is_a_geodesic_distance():
    w = WorldMap("wall", 1.0, 1.0, [Obstacle(0.5, 0.4, 0.02, 0.4)])
    cm = build_costmap(w, 0.01, 0.02)
    wf = Wavefront(cm)
    f = wf.cost_to_go((0.2, 0.2))
    # Same side of the wall: 8-connected distance is within 8.3 % of Euclidean.
    d = float(f[cm.cell_of(0.2, 0.6)])
    assert 0.4 <= d <= 0.4 * 1.083 + 0.02
    # Other side: around the wall's top, longer than the straight line.
    around = float(f[cm.cell_of(0.8, 0.2)])
    assert around > 1.2
    assert np.isinf(f[cm.occupied]).all()
    wf.cost_to_go((0.2, 0.2))
    assert wf.computed == 1  # second call came from the cache


def test_walled_off_goal_is_unreachable_at_once():
    box = [
        Obstacle(1.0, 0.75, 0.25, 0.02),
        Obstacle(1.0, 0.25, 0.25, 0.02),
        Obstacle(0.75, 0.5, 0.02, 0.25),
        Obstacle(1.25, 0.5, 0.02, 0.25),
    ]
    w = WorldMap("box", 2.0, 1.0, box)
    p = Planner(w, LIB)
    plan = p.plan((0.2, 0.5, 0.0), (1.0, 0.5), 0.05)
    assert plan.status == "no_plan" and plan.no_plan_reason.startswith("goal_unreachable")
    assert plan.expansions == 0
    msg = plan.to_message(1)
    assert msg.status == "no_plan" and msg.steps == []


def test_no_plan_reasons():
    w = load_world("world3")
    p = Planner(w, LIB)
    ob = w.obstacles[0]
    plan = p.plan((ob.cx, ob.cy, 0.0), w.goal, 0.05)
    assert plan.no_plan_reason.startswith("start_in_collision")
    plan = p.plan(w.start, (ob.cx, ob.cy), 0.05)
    assert plan.no_plan_reason.startswith("goal_in_obstacle")
    plan = p.plan(w.start, (5.0, 5.0), 0.05)
    assert plan.no_plan_reason.startswith("goal_in_obstacle")
    tight = Planner(w, LIB, PlannerSection(max_expansions=3))
    plan = tight.plan(w.start, w.goal, 0.05)
    assert plan.no_plan_reason.startswith("lattice_exhausted")
    assert "limit" in plan.no_plan_reason
    with pytest.raises(ValueError, match="start"):
        p.plan((0.1, math.nan, 0.0), w.goal)


def test_start_in_the_margin_can_leave_it():
    w = load_world("world3")
    p = Planner(w, LIB)
    ob = w.obstacles[4]  # the right-hand block; stand 25 mm left of its edge
    start = (ob.cx - ob.half_w - 0.025, ob.cy, math.pi)
    assert p.costmap.occupied_at(start[0], start[1])
    plan = p.plan(start, (1.2, 0.6), 0.05)
    assert plan.ok, plan.no_plan_reason
    dense, _ = integrate_exactly(plan.start, plan.steps, LIB)
    assert not w.in_obstacle(dense[:, 0], dense[:, 1]).any()


def test_start_in_the_margin_by_a_corner_can_leave_it(planners):
    # From a closed-loop run (eval world2, seed 12): the robot drifted to 45 mm of the first
    # obstacle's corner; every way out crossed a cell one diagonal closer by the grid's
    # reckoning, and the search found no plan ("lattice exhausted").
    p = planners["world2"]
    start = (0.69528634, 0.32453933, 3.11137152)
    assert p.costmap.occupied_at(start[0], start[1])
    plan = p.plan(start, (1.5, 0.8), 0.05, "recovery")
    assert plan.ok, plan.no_plan_reason
    dense, _ = integrate_exactly(plan.start, plan.steps, LIB)
    assert not p.world.in_obstacle(dense[:, 0], dense[:, 1]).any()
    assert p.world.clearance(dense[:, 0], dense[:, 1]).min() > 0.035


def test_start_within_goal_radius_is_an_empty_plan():
    w = load_world("world3")
    plan = Planner(w, LIB).plan((0.95, 0.61, 0.0), w.goal, 0.05)
    assert plan.ok and plan.steps == [] and len(plan.predicted) == 1


def test_grid_world_from_a_message():
    # A camera-style world: an occupancy grid at 1 cm, sent as a World message.
    occ = np.zeros((60, 100), dtype=bool)
    occ[10:45, 45:52] = True  # a wall from below
    w = WorldMap("grid", 1.0, 0.6, grid=Grid(occ, 0.01))
    back = WorldMap.from_message(type(w.to_message()).decode(w.to_message().encode()))
    p = Planner(back, LIB)
    plan = p.plan((0.2, 0.2, 0.0), (0.8, 0.2), 0.05)
    check_plan(p, plan)
    assert max(plan.predicted[:, 1]) > 0.45  # went over the wall's top end


def test_polygon_world_from_a_message():
    # A non-convex obstacle: an L whose notch faces the start, so the way round is long.
    ell = Polygon(((0.45, 0.1), (0.55, 0.1), (0.55, 0.5), (0.35, 0.5), (0.35, 0.42), (0.45, 0.42)))
    w = WorldMap("ell", 1.0, 0.8, [ell])
    back = WorldMap.from_message(type(w.to_message()).decode(w.to_message().encode()))
    assert back.obstacles == [ell]
    from agents.planner.costmap import rasterize

    occ = rasterize(back, 0.005)  # cell (i, j) centred at ((j + 0.5) * 0.005, (i + 0.5) * ...)
    assert occ[int(0.46 / 0.005), int(0.4 / 0.005)]  # the L's arm is in the map
    assert not occ[int(0.3 / 0.005), int(0.4 / 0.005)]  # its notch is not
    np.testing.assert_array_equal(occ, back.rasterize(0.005).occupied)
    p = Planner(back, LIB)
    plan = p.plan((0.2, 0.3, 0.0), (0.8, 0.3), 0.05)
    check_plan(p, plan)
    assert ell.distance(plan.predicted[:, 0], plan.predicted[:, 1]).min() > 0.02


def random_field(rng, n):
    obs = []
    for _ in range(n):
        obs.append(
            Obstacle(
                rng.uniform(0.3, 1.7),
                rng.uniform(0.1, 1.0),
                rng.uniform(0.02, 0.2),
                rng.uniform(0.02, 0.3),
                rng.uniform(-0.5, 0.5),
            )
        )
    return WorldMap(f"random{n}", 2.0, 1.1, obs)


@pytest.mark.slow
def test_random_obstacle_fields():
    rng = np.random.default_rng(4)
    section = PlannerSection(max_expansions=3000)
    counts = {"ok": 0, "goal_unreachable": 0, "lattice_exhausted": 0, "other": 0}
    trials = 20
    for _ in range(trials):
        w = random_field(rng, int(rng.integers(3, 12)))
        p = Planner(w, LIB, section)
        free = ~p.costmap.occupied
        rows, cols = np.nonzero(free)
        pick = rng.choice(len(rows), size=2, replace=False)
        xs, ys = p.costmap.centre_of(rows[pick], cols[pick])
        start = (float(xs[0]), float(ys[0]), float(rng.uniform(-math.pi, math.pi)))
        goal = (float(xs[1]), float(ys[1]))
        plan = p.plan(start, goal, 0.05)
        if plan.ok:
            counts["ok"] += 1
            check_plan(p, plan)
        else:
            code = plan.no_plan_reason.split(":")[0]
            counts[code if code in counts else "other"] += 1
            if code == "goal_unreachable":
                assert plan.expansions == 0
                assert not np.isfinite(p.cost_to_go(goal)[p.costmap.cell_of(*start[:2])])
    print(f"random fields: {counts}")
    assert counts["other"] == 0
    # Every goal the wavefront reaches is planned, bar a rare discretisation miss.
    assert counts["ok"] >= 0.9 * (trials - counts["goal_unreachable"])


@pytest.mark.slow  # over 2 s: the full suite runs it, the fast lane does not
def test_cli_plan_json_and_png(tmp_path, capsys):
    from agents.cli import main

    png = tmp_path / "plan.png"
    assert main(["plan", "--world", "world3", "--json", "--png", str(png)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["status"] == "ok" and out["world"] == "world3"
    assert len(out["predicted"]) == 1 + out["cycles"]
    import cv2

    img = cv2.imread(str(png))
    assert img is not None and img.shape == (840, 1400, 3)
    pdf = tmp_path / "plan.pdf"
    assert main(["plan", "--world", "world3", "--png", str(pdf)]) == 0
    assert pdf.read_bytes().startswith(b"%PDF-")
    assert main(["plan", "--world", "world3", "--png", str(tmp_path / "plan.gif")]) == 2
    assert "unknown figure format '.gif'" in capsys.readouterr().err
    assert main(["plan", "--world", "world3", "--goal", "0.43,0.33"]) == 1
    assert "goal_in_obstacle" in capsys.readouterr().out
    assert main(["plan", "--world", "world3", "--start", "1,2"]) == 2
    assert "--start must be 3 comma-separated numbers" in capsys.readouterr().err
    assert main(["plan", "--world", "nowhere"]) == 2
    assert "not found" in capsys.readouterr().err


def test_plan_figure_draws_the_plan_over_the_cost_map():
    from matplotlib import colormaps
    from support.pixels import near, rgb

    from agents.planner.draw import draw_plan
    from common.figures import to_rgb

    world = load_world("world3")
    planner = Planner(world, LIB, record=True)
    plan = planner.plan(world.start, world.goal, world.goal_radius)
    fig = draw_plan(planner, plan)
    img = to_rgb(fig)
    assert img.shape == (840, 1400, 3)
    (ax,) = [a for a in fig.axes if a.get_label() == "plan"]
    on_plan = [near(img, ax, x, y, rgb("planned"), r=1) for x, y, _ in plan.predicted]
    assert sum(on_plan) >= 0.9 * len(on_plan)
    assert near(img, ax, *world.goal, rgb("goal"), r=1)
    ob = world.obstacles[0]
    assert near(img, ax, *ob.corners().mean(axis=0), rgb("obstacle"))
    # Far from the plan and the obstacles the figure shows the cost map's own colour.
    cm = planner.costmap
    rows, cols = np.nonzero(~cm.occupied)
    xs, ys = cm.centre_of(rows, cols)
    far = np.hypot(xs[:, None] - plan.predicted[:, 0], ys[:, None] - plan.predicted[:, 1])
    far = far.min(axis=1) > 0.3
    k = int(np.flatnonzero(far)[len(np.flatnonzero(far)) // 2])
    want = np.round(np.array(colormaps["viridis"](cm.cost[rows[k], cols[k]])[:3]) * 255)
    assert near(img, ax, xs[k], ys[k], want, tol=30)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert {"plan", "start g0", "goal", "explored T1"} <= set(labels)


def _path_at_x(plan, x):
    """y of the predicted path where it crosses abscissa x (first crossing)."""
    p = plan.predicted
    i = int(np.nonzero(p[:, 0] >= x)[0][0])
    return float(p[i, 1])


def test_shipped_scenarios_reproduce_the_papers_maneuvers(planners):
    plans = {}
    for name in WORLDS:
        w = load_world(name)
        plans[name] = (w, planners[name].plan(w.start, w.goal, w.goal_radius))
    # world1: a zig around one obstacle (over the top end of the first wall).
    w, plan = plans["world1"]
    wall = w.obstacles[0]
    assert _path_at_x(plan, wall.cx) > wall.cy + wall.half_h
    # world2: a zig-zag: below the first obstacle, then above the second.
    w, plan = plans["world2"]
    a, b = w.obstacles
    assert _path_at_x(plan, a.cx) < a.cy - a.half_h
    assert _path_at_x(plan, b.cx) > b.cy + b.half_h
    # world3: through the gap between the lower and the upper obstacle.
    w, plan = plans["world3"]
    below, above = w.obstacles[1], w.obstacles[2]
    y = _path_at_x(plan, (below.cx + above.cx) / 2)
    assert below.cy + below.half_h < y < above.cy - above.half_h
    # world4: through the gap between two offset obstacles: over one, under the other.
    w, plan = plans["world4"]
    a, b = w.obstacles
    assert _path_at_x(plan, a.cx) > a.cy + a.half_h
    assert _path_at_x(plan, b.cx) < b.cy - b.half_h


def test_rasterize_matches_the_worlds_own():
    from agents.planner.costmap import rasterize

    for name in WORLDS:
        w = load_world(name)
        np.testing.assert_array_equal(rasterize(w, 0.005), w.rasterize(0.005).occupied)
    occ = np.zeros((30, 50), dtype=bool)
    occ[5:9, 20:40] = True
    g = WorldMap("g", 0.5, 0.3, [Obstacle(0.1, 0.1, 0.03, 0.05, 0.4)], grid=Grid(occ, 0.01))
    np.testing.assert_array_equal(rasterize(g, 0.004), g.rasterize(0.004).occupied)


def test_plan_on_the_reference_obstacle_image(reference):
    """The paper plans on a binary image: the reference world2.png gives the same
    configuration space as the rectangles of worlds.json, up to a cell or two."""
    from agents.planner.image_world import world_from_image

    img_world = world_from_image(reference / "world2.png")
    rect_world = load_world("world2")
    assert img_world.width == pytest.approx(rect_world.width)
    a = Planner(img_world, LIB)
    b = Planner(rect_world, LIB)
    differ = np.mean(a.costmap.occupied != b.costmap.occupied)
    assert differ < 0.01, differ
    plan = a.plan(rect_world.start, rect_world.goal, rect_world.goal_radius)
    check_plan(a, plan)
    assert not rect_world.in_obstacle(plan.predicted[:, 0], plan.predicted[:, 1]).any()


def test_image_world_scale_origin_and_errors(tmp_path):
    import cv2

    from agents.planner.image_world import world_from_image

    img = np.zeros((40, 60), dtype=np.uint8)
    img[0:10, 0:5] = 255  # top-left block (image rows run down)
    path = tmp_path / "obst.png"
    cv2.imwrite(str(path), img)
    w = world_from_image(path, mm_per_px=10.0, origin=(0.1, 0.2))
    assert w.width == pytest.approx(0.7) and w.height == pytest.approx(0.6)
    assert w.in_obstacle(0.12, 0.58) and not w.in_obstacle(0.12, 0.22)
    with pytest.raises(ValueError, match="cannot read obstacle image"):
        world_from_image(tmp_path / "none.png")
    with pytest.raises(ValueError, match="mm per pixel"):
        world_from_image(path, mm_per_px=0)
