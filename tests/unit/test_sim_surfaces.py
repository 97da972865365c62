"""The simulator walks on a world's surfaces (issue 22): each transition by the motion model of
the surface under the hub on the floor layer, for both robots; a world naming no surface
moves exactly as before; a surface the simulator has no model of is refused, naming the
ones it has; the evaluator's body walks on them too."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from agents.sim.body import Body, BodyKnobs
from agents.sim.floor import SYNTHETIC_SURFACES, sim_surfaces, surface_model, world_floor
from agents.sim.model import ModelError, load_model
from agents.sim.simulation import Simulation
from common.gaits import load_libraries, load_library
from common.robot import load_robot
from common.world import WorldMap, load_world
from common.world_surfaces import region_from_table

R3 = load_robot("terresoro3")
R4 = load_robot()


def _world(floor: str, regions=(), **kw) -> WorldMap:
    base = load_world("world1")
    regs = [region_from_table(t, f"test region #{k + 1}") for k, t in enumerate(regions)]
    return dataclasses.replace(base, obstacles=[], surface=floor, surfaces=regs, **kw)


def test_a_world_without_surfaces_moves_the_body_exactly_as_before():
    # Poses pinned from the body before surfaces existed (commit f915e55): same seeds, same
    # state sequence, the same poses bit for bit.
    w = load_world("world1")
    assert world_floor(w, R4) is None
    b = Body(load_model("default"), w, w.start, knobs=BodyKnobs(seed=7, drift=0.05))
    for g in load_library("published"):
        b.run_states(g.states, cycles=5)
    assert [float(v) for v in b.pose] == [
        0.2277125294621156,
        0.354795161194456,
        1.9300606394594109,
    ]
    assert (b.collisions, b.transitions, b.surface) == (0, 85, "")
    b3 = Body(load_model("terresoro3_carpet", robot=R3), w, w.start, knobs=BodyKnobs(seed=11))
    carpet = load_libraries("terresoro3")["carpet"]
    for g in [carpet.rotation, *carpet.translations]:  # the planned gaits (not role "other")
        b3.run_states(g.states, cycles=6)
    assert [float(v) for v in b3.pose] == [
        0.29577591299718664,
        0.17899812885059427,
        -0.9444640629643324,
    ]


def test_one_surface_everywhere_moves_as_that_surfaces_model_alone():
    """A floor of one surface draws the same random numbers as the plain body."""
    m = load_model("terresoro3_whiteboard", robot=R3)
    w = _world("whiteboard")
    plain = Body(m, w, w.start, knobs=BodyKnobs(seed=5))
    floored = Body(m, w, w.start, knobs=BodyKnobs(seed=5), floor=world_floor(w, R3))
    for body in (plain, floored):
        for _ in range(10):
            body.run_states((4, 7, 2, 5))
    np.testing.assert_array_equal(plain.pose, floored.pose)


@pytest.mark.parametrize(
    ("robot", "floor", "patch"),
    [(R3, "black_mat", "carpet"), (R4, "default", "slippery"), (R4, "slippery", "lopsided")],
)
def test_each_transition_moves_by_the_model_of_the_surface_under_the_hub(robot, floor, patch):
    # The patch covers x >= 1.0 on the floor; with no noise a draw is the edge's mean.
    w = _world(floor, [{"surface": patch, "rect": [1.0, 0.0, 2.04, 1.14]}])
    fl = world_floor(w, robot)
    a, b = surface_model(robot, floor), surface_model(robot, patch)
    assert not np.allclose(a.mean, b.mean)
    body = Body(a, w, (0.5, 0.5, 0.0), knobs=BodyKnobs(noise_scale=0.0), floor=fl)
    s = body.transition(2)
    assert s.surface == floor
    np.testing.assert_allclose(s.drawn, a.mean[0, 1])
    body.pose = np.array([1.5, 0.5, 0.0])
    s = body.transition(1)
    assert (s.surface, body.surface, body.surface_changes) == (patch, patch, 1)
    np.testing.assert_allclose(s.drawn, b.mean[1, 0])


def test_the_floor_layer_moves_the_body_and_the_map_layer_does_not():
    w = _world(
        "black_mat",
        [
            {"surface": "carpet", "rect": [0.0, 0.0, 1.0, 1.14], "layer": "map"},
            {"surface": "whiteboard", "rect": [1.0, 0.0, 2.0, 1.14], "layer": "floor"},
        ],
    )
    fl = world_floor(w, R3)
    assert sorted(fl.models) == ["black_mat", "whiteboard"]  # the map's carpet is not walked on
    assert fl.surface_at(0.5, 0.5) == "black_mat" and w.surface_at(0.5, 0.5) == "carpet"
    assert fl.surface_at(1.5, 0.5) == "whiteboard" and w.surface_at(1.5, 0.5) == "black_mat"


def test_a_surface_the_simulator_has_no_model_of_is_refused_naming_the_ones_it_has():
    w = _world("black_mat", [{"surface": "ice", "rect": [1.0, 0.0, 2.0, 1.0]}])
    with pytest.raises(ModelError, match=r"'ice'.*'black_mat', 'whiteboard', 'carpet'"):
        world_floor(w, R3)
    with pytest.raises(ModelError, match="ice"):
        Simulation(load_model("terresoro3_black_mat", robot=R3), w, t0=0.0, robot=R3)
    with pytest.raises(ModelError, match=r"'black_mat'.*'default', 'slippery', 'lopsided'"):
        world_floor(w, R4)  # the four-limb robot has its synthetic surfaces only
    assert sim_surfaces(R4) == list(SYNTHETIC_SURFACES)


def test_the_simulation_reports_each_crossing_onto_another_surface():
    w = _world("default", [{"surface": "slippery", "rect": [0.5, 0.0, 2.0, 1.14]}])
    sim = Simulation(load_model("default"), w, start=(0.45, 0.5, 0.0), t0=0.0, robot=R4)
    assert sim.hub_surface == "default"
    g = load_library("published")["G"]  # a translation gait: walks along +x here
    heading = np.arctan2(g.mean[1], g.mean[0])
    sim.body.pose[2] = -heading
    t = 0.0
    for _ in range(30):
        for s in g.states:
            t += 0.45
            sim.on_limb_state(s, wall=t / sim.speed)
    crossings = sim.take_crossings()
    assert crossings and crossings[0].to_surface == "slippery"
    assert crossings[0].from_surface == "default" and crossings[0].pose[0] >= 0.5
    assert sim.take_crossings() == []


def test_the_evaluators_body_walks_on_the_worlds_surfaces():
    from agents.evaluation.closed_loop import _Run
    from agents.planner.planner import Planner
    from common.config import Config

    cfg = Config()
    w = _world("default", [{"surface": "slippery", "rect": [0.5, 0.0, 2.0, 1.14]}])
    w = dataclasses.replace(w, goal=(0.6, 0.3))
    lib = load_library("published")
    r = _Run(w, lib, load_model("default"), Planner(w, lib), cfg, 1, True, False)
    assert r.body.floor is not None and sorted(r.body.floor.models) == ["default", "slippery"]


def test_the_floors_point_test_agrees_with_the_worlds_surface_at():
    w = _world(
        "black_mat",
        [
            {"surface": "carpet", "rect": [0.2, 0.1, 1.3, 0.9]},
            {"surface": "whiteboard", "points": [[0.5, 0.2], [1.8, 0.4], [1.1, 1.1], [0.9, 0.5]]},
            {"surface": "black_mat", "rect": [0.6, 0.3, 0.8, 0.6], "layer": "floor"},
            {"surface": "whiteboard", "rect": [0.0, 0.0, 0.4, 0.4], "layer": "map"},
        ],
    )
    fl = world_floor(w, R3)
    rng = np.random.default_rng(3)
    for x, y in rng.uniform([0, 0], [w.width, w.height], (2000, 2)):
        assert fl.surface_at(x, y) == w.surface_at(x, y, "floor"), (x, y)
    assert fl.surface_at(0.2, 0.5) == "carpet"  # on the rectangle's edge: inside, as contains


def test_a_simulation_given_no_robot_walks_as_the_robot_of_its_model():
    w = _world("black_mat", [{"surface": "carpet", "rect": [1.0, 0.0, 2.0, 1.14]}])
    sim = Simulation(load_model("terresoro3_black_mat", robot=R3), w, t0=0.0)
    assert sorted(sim.floor.models) == ["black_mat", "carpet"]


def test_the_sim_agent_tells_a_crossing_as_an_event():
    from agents.sim.agent import _crossing
    from agents.sim.simulation import SurfaceCrossing

    e = _crossing(SurfaceCrossing(12.0, [0.9, 0.5, 0.1], "default", "slippery", 1))
    assert e.kind == "surface_crossed" and e.source == "sim"
    assert "from default onto slippery" in e.message
    assert e.data == {
        "pose": [0.9, 0.5, 0.1], "from": "default", "to": "slippery", "crossings": 1,
        "sim_time": 12.0,
    }  # fmt: skip
    type(e).decode(e.encode())  # a valid Event on the wire
