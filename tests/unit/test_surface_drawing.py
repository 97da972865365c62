"""Surfaces drawn everywhere (issue 22): one fixed colour per surface, map-only and
floor-only regions told apart in the legend, in ``plan --png``, ``log plot`` (the demo's
figure) and the Foxglove scene; a world without surfaces draws exactly as before."""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from adapters.foxglove.scene import surface_entities, world_entities
from agents.planner import draw
from agents.planner.planner import Planner
from agents.recorder.plot import plot_run
from common import messages
from common.gaits import load_libraries, load_library
from common.surface_style import SURFACE_COLORS, draw_surfaces, surface_color, surface_rgba
from common.world import load_world


def _pixels(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba()).copy()


def _legend(fig) -> set[str]:
    return {t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().texts}


def _plan_figure(world, library):
    p = Planner(world, library, record=True)
    return draw.draw_plan(p, p.plan(world.start, world.goal, world.goal_radius))


def test_every_surface_has_one_fixed_colour():
    shipped = ["black_mat", "whiteboard", "carpet", "default", "slippery", "lopsided"]
    assert [surface_color(s) for s in shipped] == [SURFACE_COLORS[s] for s in shipped]
    assert len({surface_color(s) for s in shipped}) == len(shipped)
    # another name: the same colour every time (a checksum, not Python's salted hash)
    assert surface_color("tape") == surface_color("tape") == "#4682b4"
    assert surface_rgba("carpet", 0.5)[3] == 0.5


@pytest.mark.slow  # over 2 s: the full suite runs it, the fast lane does not
def test_a_world_without_surfaces_gives_the_same_plan_png_pixel_for_pixel(monkeypatch):
    w = load_world("world1")
    lib = load_library("published")
    drawn = _pixels(_plan_figure(w, lib))
    monkeypatch.setattr(draw, "draw_surfaces", lambda *a, **k: [])
    np.testing.assert_array_equal(drawn, _pixels(_plan_figure(w, lib)))
    from matplotlib.figure import Figure

    assert draw_surfaces(Figure().add_subplot(), w) == []


def test_the_plan_png_shows_the_maps_surfaces_and_what_the_map_does_not_know(monkeypatch):
    w = load_world("wrongmap3")
    lib = load_libraries("terresoro3")["black_mat"]
    fig = _plan_figure(w, lib)
    legend = _legend(fig)
    assert {"floor: black_mat", "map says whiteboard", "floor is carpet, map does not know"} <= (
        legend
    )
    monkeypatch.setattr(draw, "draw_surfaces", lambda *a, **k: [])
    assert not np.array_equal(_pixels(fig), _pixels(_plan_figure(w, lib)))


@pytest.mark.parametrize("name", ["patch4_slippery", "strip3"])
def test_the_log_plot_colours_the_floor_per_surface(name):
    w = load_world(name)
    fig = plot_run([w.to_message()])
    floor, region = w.surface, w.surfaces[0].surface
    assert {f"floor: {floor}", region} <= _legend(fig)
    scene = fig.axes[0]
    fills = [p.get_facecolor()[:3] for p in scene.patches]
    assert any(np.allclose(c, surface_rgba(region)[:3]) for c in fills)


def test_the_log_plot_of_a_world_without_surfaces_has_no_surface_patch():
    fig = plot_run([load_world("world1").to_message()])
    assert not any(t.startswith("floor:") for t in _legend(fig))


# sha256 of the encoded entities of world1 and world3 before surfaces existed (f915e55)
BEFORE = {
    "world1": "6af9606cf12737a4b1393be37648093e7de670c5ec4583cdeb0b15cef2576522",
    "world3": "7c7f4e0fcfd6335e59f9694f4e0409c04fe2556ebc4b54e65b704632cda3d3e4",
}


@pytest.mark.parametrize("name", sorted(BEFORE))
def test_the_foxglove_scene_of_a_world_without_surfaces_is_unchanged(name):
    entities = world_entities(load_world(name).to_message(), 12.5)
    assert len(entities) == 1
    assert hashlib.sha256(entities[0].encode()).hexdigest() == BEFORE[name]
    assert surface_entities(load_world(name).to_message(), 12.5) == []


def test_the_foxglove_scene_colours_each_surface_area_of_the_world_message():
    msg = load_world("wrongmap3").to_message()
    entities = world_entities(msg, 1.0)
    assert len(entities) == 2
    data = entities[1].encode()
    for text in (b"surfaces", b"floor: black_mat", b"map says whiteboard"):
        assert text in data
    assert b"floor is carpet, map does not know" in data
    # one filled area for the floor, one for the floor-only band (the map-only one hatched)
    one = messages.World(name="one", width=1.0, height=1.0, surface="carpet")
    assert len(surface_entities(one, 1.0)) == 1
    assert len(data) > len(surface_entities(one, 1.0)[0].encode())
