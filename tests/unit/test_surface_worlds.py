"""The shipped worlds with surfaces and the four-limb robot's per-surface library (issue 22):
made by their scripts (the files are what the scripts make), every surface one the robot's
libraries and the simulator know, the way from start to goal crossing the other surface,
and the map wrong where the wrongmap worlds say so."""

from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from support import ROOT

from agents.sim.floor import sim_surfaces, world_floor
from common.robot import load_robot
from common.robot_gaits import planner_libraries
from common.world import load_world


def _script(path: str):
    spec = importlib.util.spec_from_file_location(path.replace("/", "_"), ROOT / path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


WORLDS = _script("worlds/make_surface_worlds.py")
LIBRARY = {"terresoro3": "published", "terresoro4": "terresoro4_surfaces"}


def test_the_shipped_surface_worlds_are_what_their_script_makes(capsys):
    assert WORLDS.main(["--check"]) == 0, capsys.readouterr().out


@pytest.mark.slow
def test_the_four_limb_surface_library_is_what_its_script_makes(capsys):
    mod = _script("gaits/make_terresoro4_surfaces.py")
    assert mod.main(["--check"]) == 0, capsys.readouterr().out


@pytest.mark.parametrize("name", sorted(WORLDS.WORLDS))
def test_each_surface_world_is_its_robots_and_crosses_another_surface(name):
    robot = load_robot(WORLDS.WORLDS[name][0])
    w = load_world(name)
    libs = planner_libraries(LIBRARY[robot.name], robot)
    for s in w.all_surface_names():
        assert s in libs.surfaces and s in sim_surfaces(robot), s
    assert world_floor(w, robot) is not None
    assert not w.in_obstacle(w.start[0], w.start[1], margin=0.05)
    # start and goal on the floor's own surface; the straight way between them is not
    xs = np.linspace(w.start[0], w.goal[0], 200)
    ys = np.linspace(w.start[1], w.goal[1], 200)
    for layer in ("map", "floor"):
        assert w.surface_at(w.start[0], w.start[1], layer) == w.surface
        assert w.surface_at(w.goal[0], w.goal[1], layer) == w.surface
    names, index = w.surface_index(xs, ys, "floor")
    assert len(set(index.tolist())) == 2, names
    assert 0.4 <= math.dist(w.start[:2], w.goal) <= 0.7  # sized for ~100-150 cycles


@pytest.mark.parametrize("name", [n for n in WORLDS.WORLDS if n.startswith("wrongmap")])
def test_the_wrong_map_worlds_say_one_surface_where_the_floor_is_another(name):
    w = load_world(name)
    x, y = (w.start[0] + w.goal[0]) / 2, w.start[1]
    on_map, on_floor = w.surface_at(x, y, "map"), w.surface_at(x, y, "floor")
    assert w.surface not in (on_map, on_floor) and on_map != on_floor
