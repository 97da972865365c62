"""Another surface's gaits on this surface (agents/planner/cross_surface.py, issue 22): the
candidates they add, plans across surfaces that stop turning at every boundary, and every
one-surface plan as it was."""

import numpy as np
import pytest

from agents.planner import planner as planner_module
from agents.planner.cross_surface import cross_surface_library, foreign_translations
from agents.planner.planner import Planner
from common.gaits import load_libraries
from common.world import load_world


@pytest.fixture(scope="module")
def libs3():
    return load_libraries("terresoro3")


def test_foreign_translations_are_other_surfaces_translation_gaits(libs3):
    mat = libs3["black_mat"]
    names = foreign_translations(libs3, "black_mat")
    assert names  # the shipped three-limb library holds the others' gaits on the mat
    theirs = {
        tuple(g.states): s
        for s in libs3.surfaces
        if s != "black_mat"
        for g in libs3[s].translations
    }
    own = {tuple(g.states) for g in mat if g.role != "other"}
    for n in names:
        g = mat[n]
        assert g.role == "other" and tuple(g.states) in theirs and tuple(g.states) not in own
    # the carpet's rotation gait has a model on the mat, but it is no translation gait
    carpet_r = tuple(libs3["carpet"].rotation.states)
    assert all(tuple(mat[n].states) != carpet_r for n in names)
    # only the surfaces asked for lend their gaits
    wb = foreign_translations(libs3, "black_mat", among=["black_mat", "whiteboard"])
    assert wb and set(wb) < set(names)
    assert all(theirs[tuple(mat[n].states)] == "whiteboard" for n in wb)


def test_cross_surface_library_adds_them_as_translations_unchanged(libs3):
    mat = libs3["black_mat"]
    cross = cross_surface_library(libs3, "black_mat")
    names = foreign_translations(libs3, "black_mat")
    own = [g.name for g in mat.translations]
    assert [g.name for g in cross.translations] == own + names  # own first, same order
    assert cross.rotation is mat.rotation
    for n in names:
        assert cross[n].role == "translation"
        assert cross[n].states == mat[n].states
        assert np.array_equal(cross[n].mean, mat[n].mean)
        assert np.array_equal(cross[n].cov, mat[n].cov)
    assert mat[names[0]].role == "other"  # the shipped library is left as it was


def test_a_library_with_no_other_gaits_is_returned_as_it_is():
    libs4 = load_libraries("terresoro4_surfaces")  # every surface has the same gaits
    for s in libs4.surfaces:
        assert foreign_translations(libs4, s) == []
        assert cross_surface_library(libs4, s) is libs4[s]


def _cycles(plan):
    return sum(n for _, n in plan.steps)


def test_strip3_crosses_without_turning_at_each_boundary(libs3, monkeypatch):
    """strip3 (a whiteboard strip across the mat): with only each surface's own gaits the
    plan turns at the strip and crawls on the mat's slowest gait afterwards; with the
    others' gaits it goes on across with one gait and needs far fewer cycles."""
    w = load_world("strip3")
    plan = Planner(w, libs3).plan(w.start, w.goal, w.goal_radius)
    monkeypatch.setattr(planner_module, "cross_surface_library", lambda libs, s: libs[s])
    own = Planner(w, libs3).plan(w.start, w.goal, w.goal_radius)
    assert plan.ok and own.ok
    assert _cycles(plan) < 0.7 * _cycles(own)
    foreign = [
        (g, s) for (g, _), s in zip(plan.steps, plan.surfaces, strict=True) if g not in
        {t.name for t in libs3[s].translations} | {libs3[s].rotation.name}
    ]  # fmt: skip
    assert foreign  # some step walks another surface's gait
    for g, s in foreign:  # each one the library of its surface holds a model of
        assert libs3[s][g].role == "other"


@pytest.mark.parametrize("world", ["world1", "world3"])
def test_one_surface_plans_are_unchanged(libs3, world, monkeypatch):
    """A floor of one surface (a world without regions) plans with that surface's own
    gaits: the same plan as without the module, step for step and pose for pose."""
    w = load_world(world)
    plan = Planner(w, libs3).plan(w.start, w.goal, w.goal_radius)
    monkeypatch.setattr(planner_module, "cross_surface_library", lambda libs, s: libs[s])
    before = Planner(w, libs3).plan(w.start, w.goal, w.goal_radius)
    assert plan.ok and plan.steps == before.steps
    assert np.array_equal(plan.predicted, before.predicted)
    lib = libs3[w.surface or libs3.surfaces[0]]
    assert all(g in {t.name for t in lib if t.role != "other"} for g, _ in plan.steps)
