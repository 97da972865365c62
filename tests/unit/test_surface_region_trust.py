"""The map's trust per region (issue 22, ``patch3_carpet``; docs/surfaces.md "Trust per map
region"): a region the filter has confirmed is taken on the map at its boundary at once, one
that proved wrong is believed less, one never identified with confidence is the filter
before."""

from __future__ import annotations

import numpy as np
import pytest

from agents.planner import surface_tracking
from agents.planner.surface_filter import FilterOptions, SurfaceFilter, SurfaceModels
from agents.planner.surface_region_trust import RegionTrust
from agents.planner.surface_tracking import SurfaceTracker
from common.config import SupervisorSection
from common.world import Obstacle, WorldMap
from common.world_surfaces import SurfaceRegion

A = (6, 3)
COV = np.diag([0.003**2, 0.003**2, 0.02**2])  # about a nat a cycle: a weak gait
MAT, CARPET = [0.010, 0.0, 0.0], [0.015, 0.0, 0.0]
ON = FilterOptions(region_trust=True)  # the default (docs/surfaces.md)


def _models():
    return SurfaceModels({"mat": {A: (MAT, COV)}, "carpet": {A: (CARPET, COV)}})


def _visit(f, motion, prior, region, n):
    """Cross into ``region`` (map surface ``prior``) and walk ``n`` cycles of ``motion``."""
    first = f.update(A, motion, prior, crossed=True, region=region)
    rest = [f.update(A, motion, prior, region=region) for _ in range(n)]
    return first, rest


def _patch_walk(options):
    """Mat (region -1), the carpet patch (region 0, right), back, and into the patch again:
    the estimate at the second crossing into the patch."""
    f = SurfaceFilter(_models(), options, start="mat")
    for _ in range(20):
        f.update(A, MAT, "mat", region=-1)
    _visit(f, CARPET, "carpet", 0, 20)
    _visit(f, MAT, "mat", -1, 20)
    first, _ = _visit(f, CARPET, "carpet", 0, 0)
    return f, first


def test_a_confirmed_region_is_taken_on_the_map_at_the_crossing():
    f, est = _patch_walk(ON)
    assert not est.used  # the crossing cycle is still no evidence
    assert est.switched and est.confident == "carpet"
    assert est.map_weight > 0.95
    # without it the same crossing only leans to the map: the next cycle must decide
    _, before = _patch_walk(FilterOptions(region_trust=False))
    assert not before.switched and before.confident == "mat"
    assert before.probabilities["carpet"] < 0.9


def test_a_region_never_confirmed_is_the_filter_before_bit_for_bit():
    rng = np.random.default_rng(5)
    on = SurfaceFilter(_models(), ON)  # uniform: cycles midway between never make it confident
    off = SurfaceFilter(_models(), FilterOptions(region_trust=False))
    for k in range(40):
        x = [0.0125 + rng.normal(0, 0.001), rng.normal(0, 0.003), rng.normal(0, 0.02)]
        prior, region = ("carpet", 0) if (k // 5) % 2 else ("mat", -1)
        a = on.update(A, x, prior, crossed=k > 0 and k % 5 == 0, region=region)
        b = off.update(A, x, prior, crossed=k > 0 and k % 5 == 0)
        assert a.probabilities == pytest.approx(b.probabilities, abs=0.0)
        assert a.map_weight == b.map_weight
    assert not on.regions.agree and not on.regions.disagree  # never confident: no count


def test_a_region_that_proved_wrong_is_believed_less_at_its_next_crossing():
    # region 1: the map says carpet, the floor is the mat (wrongmap's band)
    f = SurfaceFilter(_models(), ON, start="mat")
    for _ in range(20):
        f.update(A, MAT, "mat", region=-1)
    first, rest = _visit(f, MAT, "carpet", 1, 30)
    assert rest[-1].confident == "mat"
    _visit(f, MAT, "mat", -1, 5)
    again, _ = _visit(f, MAT, "carpet", 1, 0)
    assert again.map_weight < first.map_weight / 2
    assert not again.switched and again.probabilities["carpet"] < first.probabilities["carpet"]
    c, d = f.regions.fractions(1)
    assert c == 0 and d > 0.8
    # the floor outside, right all along, is confirmed: the two are kept apart
    assert f.regions.fractions(-1)[0] > 0.9


def test_leaving_a_region_that_is_not_confirmed_is_no_sure_change():
    # the band (region 0) the map has wrong, the floor outside (-1) confirmed: stepping out
    # of the band is today's boundary hazard, not the confirmed one
    f = SurfaceFilter(_models(), ON, start="mat")
    for _ in range(20):
        f.update(A, MAT, "mat", region=-1)
    f.update(A, MAT, "carpet", crossed=True, region=0)
    f.update(A, MAT, "carpet", region=0)
    assert f.regions.fractions(-1)[0] > 0.9 and f.regions.fractions(0)[0] == 0
    assert f._hazard(True, -1) == pytest.approx(0.9 * f.trust.value)
    g = SurfaceFilter(_models(), FilterOptions(region_trust=False), start="mat")
    assert f._hazard(True, -1) == pytest.approx(g._hazard(True, -1), rel=0.05)


def test_without_a_region_the_label_is_the_region():
    f, est = _patch_walk(ON)
    g = SurfaceFilter(_models(), ON, start="mat")
    for _ in range(20):
        g.update(A, MAT, "mat")
    for prior, motion in (("carpet", CARPET), ("mat", MAT)):
        g.update(A, motion, prior, crossed=True)
        for _ in range(20):
            g.update(A, motion, prior)
    est2 = g.update(A, CARPET, "carpet", crossed=True)
    assert est2.switched and est2.map_weight == pytest.approx(est.map_weight)


def test_region_trust_is_on_by_default_and_off_is_the_filter_before():
    assert FilterOptions().region_trust is True
    assert SupervisorSection().surface_region_trust is True
    f, est = _patch_walk(FilterOptions(region_trust=False))
    assert not est.switched and not f.regions.agree
    # the config key reaches the tracker's filter
    off = SupervisorSection(surface_region_trust=False)
    assert surface_tracking._options(off).region_trust is False
    assert surface_tracking._options(SupervisorSection()).region_trust is True


def test_a_confirmed_large_region_is_not_believed_inside_it_only_at_its_crossings():
    # the map says mat everywhere (region -1), a carpet the map does not know inside it
    # (the supervisor's map-is-wrong case): the confirmed floor must not hold the switch
    def switch_after(options):
        f = SurfaceFilter(_models(), options, start="mat")
        for _ in range(30):
            f.update(A, MAT, "mat", region=-1)
        for n in range(1, 60):
            if f.update(A, CARPET, "mat", region=-1).confident == "carpet":
                return n
        return 60

    assert switch_after(ON) == switch_after(FilterOptions(region_trust=False))


def test_region_trust_counts_only_confident_cycles():
    t = RegionTrust(2.0)
    t.update(0, "carpet", "carpet", 0.5, 0.9)  # not confident: nothing
    assert t.fractions(0) == (0.0, 0.0)
    t.update(0, "carpet", "carpet", 0.95, 0.9)
    t.update(0, "carpet", "mat", 0.95, 0.9)
    assert t.fractions(0) == pytest.approx((0.25, 0.25))
    assert t.weight(0, 0.8, 0.99) == pytest.approx(0.8 + 0.19 * 0.25 - 0.8 * 0.25)
    t.update(1, "mat", "mat", 0.95, 0.9)
    t.update(1, "mat", "mat", 0.95, 0.9)  # region 1: c = 0.5
    assert t.hazard(1, 0, 0.9, 0.99) == pytest.approx(0.9 + 0.09 * 0.25)  # the lesser side
    assert t.hazard(1, 2, 0.9, 0.99) == 0.9  # into a region never seen: today's
    assert t.fractions(None) == (0.0, 0.0)


@pytest.mark.parametrize(
    "field,value", [("region_weight", 1.5), ("region_hazard", 1.0), ("region_prior", 0.0)]
)
def test_region_options_are_checked(field, value):
    with pytest.raises(ValueError, match=field):
        FilterOptions(**{field: value}).validate()


def test_the_tracker_names_the_map_region_under_the_pose():
    patch = SurfaceRegion("carpet", Obstacle(1.0, 1.0, 0.5, 0.5, 0.0))
    inner = SurfaceRegion("whiteboard", Obstacle(1.0, 1.0, 0.1, 0.1, 0.0))
    w = WorldMap(name="t", width=3.0, height=3.0, surfaces=[patch, inner])
    assert SurfaceTracker.map_region(w, 0.2, 0.2) == -1
    assert SurfaceTracker.map_region(w, 0.7, 0.7) == 0
    assert SurfaceTracker.map_region(w, 1.0, 1.0) == 1  # the last region wins, as surface_at
    assert SurfaceTracker.map_region(WorldMap(name="t", width=3.0, height=3.0), 1.0, 1.0) is None
