"""A cycle over one of the map's boundaries (issue 22, docs/surfaces.md "Where `aware` lost
its cycles"): the filter takes it as a change (``boundary_hazard`` times the map's trust) and
not as evidence (it walked part on each floor); the tracker flags it from the map's surface
at its last update."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from support.surface_loop import two_surface_libraries

from agents.planner.surface_filter import FilterOptions, SurfaceFilter, SurfaceModels
from agents.planner.surface_tracking import SurfaceTracker
from common.config import SupervisorSection

A = (6, 3)
COV = np.diag([0.003**2, 0.003**2, 0.02**2])  # wide models: one cycle tells little


def _models():
    # two surfaces whose gait differs by 5 mm a cycle against 3 mm of noise: about a nat a
    # cycle, a weak gait (the whiteboard's T3 on patch3_carpet's mat and carpet)
    return SurfaceModels(
        {"mat": {A: ([0.010, 0.0, 0.0], COV)}, "carpet": {A: ([0.015, 0.0, 0.0], COV)}}
    )


def test_a_crossing_cycle_is_a_change_to_the_maps_surface_and_no_evidence():
    f = SurfaceFilter(_models(), start="mat")
    for _ in range(20):
        f.update(A, [0.010, 0.0, 0.0], "mat")
    # the crossing cycle fits the mat's (the floor it left) exactly
    est = f.update(A, [0.010, 0.0, 0.0], "carpet", crossed=True)
    assert not est.used
    # the change prior: 0.9 x trust 1, the map's carpet weighted 0.8 (+ 0.2 / 2)
    assert est.probabilities["carpet"] == pytest.approx(0.9 * 0.9, abs=0.02)
    # the next cycles on the carpet pass the threshold at once
    est = f.update(A, [0.015, 0.0, 0.0], "carpet")
    assert est.confident == "carpet" and est.switched


def test_without_the_boundary_the_same_cycles_take_many_more_to_switch():
    def cycles_to_switch(opts, crossed):
        f = SurfaceFilter(_models(), opts, start="mat")
        for _ in range(20):
            f.update(A, [0.010, 0.0, 0.0], "mat")
        f.update(A, [0.010, 0.0, 0.0], "carpet", crossed=crossed)
        for n in range(1, 60):
            if f.update(A, [0.015, 0.0, 0.0], "carpet").confident == "carpet":
                return n
        return 60

    assert cycles_to_switch(FilterOptions(), True) == 1
    assert cycles_to_switch(FilterOptions(), False) > 5  # 9 here
    # boundary_hazard 0: the flag is ignored, the filter before
    assert cycles_to_switch(FilterOptions(boundary_hazard=0.0), True) == cycles_to_switch(
        FilterOptions(), False
    )


def test_boundary_hazard_off_is_bit_for_bit_the_filter_without_the_flag():
    rng = np.random.default_rng(3)
    off = SurfaceFilter(_models(), FilterOptions(boundary_hazard=0.0), start="mat")
    plain = SurfaceFilter(_models(), start="mat")
    for k in range(40):
        x = [0.0125 + rng.normal(0, 0.003), rng.normal(0, 0.003), rng.normal(0, 0.02)]
        prior = "carpet" if k >= 20 else "mat"
        a = off.update(A, x, prior, crossed=k == 20)
        b = plain.update(A, x, prior)
        assert a.probabilities == pytest.approx(b.probabilities, abs=0.0)


def test_the_maps_trust_scales_the_boundary_hazard():
    f = SurfaceFilter(_models(), start="mat")
    f.trust.value = 0.25  # the map has been wrong under the robot
    est = f.update(A, [0.010, 0.0, 0.0], "carpet", crossed=True)
    w = 0.8 * 0.25  # the map's weight in the new segment's label
    assert est.probabilities["carpet"] == pytest.approx(0.9 * 0.25 * (w + (1 - w) / 2), abs=0.02)


def test_boundary_hazard_is_checked():
    with pytest.raises(ValueError, match="boundary_hazard"):
        FilterOptions(boundary_hazard=1.0).validate()
    with pytest.raises(ValueError, match="boundary_hazard"):
        FilterOptions(boundary_hazard=-0.1).validate()


@dataclasses.dataclass
class _World:
    """A map: carpet for x >= 0.5, the default elsewhere."""

    has_surfaces: bool = True

    def surface_at(self, x, y):
        return "carpet" if x >= 0.5 else "mat"


def _tracker():
    libs = two_surface_libraries()
    return SurfaceTracker(libs, SupervisorSection(), default=libs.surfaces[0]), libs


def test_the_tracker_flags_a_crossing_since_its_last_update():
    tracker, libs = _tracker()
    if set(libs.surfaces) != {"mat", "carpet"}:
        pytest.skip(f"the test's map names mat and carpet, the libraries {libs.surfaces}")
    seen = []
    orig = tracker.filter.update

    def spy(states, motion, prior=None, crossed=False, region=None, **kw):
        seen.append((prior, crossed))
        return orig(states, motion, prior, crossed=crossed, region=region, **kw)

    tracker.filter.update = spy
    states = tuple(libs["mat"].translations[0].states)
    world = _World()
    poses = [(0.40, 0.0, 0.0), (0.45, 0.0, 0.0), (0.48, 0.0, 0.0), (0.52, 0.0, 0.0)]
    for a, b in zip(poses, poses[1:], strict=False):
        tracker.update(a, b, states, world)
    # a cycle the supervisor did not hand over (0.52 -> 0.56) and then one on the carpet
    # from 0.56: no crossing in it, but one since the last update (at 0.52: already carpet)
    tracker.update((0.56, 0.0, 0.0), (0.60, 0.0, 0.0), states, world)
    assert seen == [("mat", False), ("mat", False), ("carpet", True), ("carpet", False)]
    # the last update was on the mat; the next one ends on the carpet: a crossing, though
    # its own start (a skipped cycle later) is on the carpet already
    tracker.update((0.60, 0.0, 0.0), (0.40, 0.0, 0.0), states, world)
    tracker.update((0.55, 0.0, 0.0), (0.58, 0.0, 0.0), states, world)
    assert seen[-2:] == [("mat", True), ("carpet", True)]


def _walked(n=20, **options):
    f = SurfaceFilter(_models(), FilterOptions(**options), start="mat")
    for _ in range(n):
        f.update(A, [0.010, 0.0, 0.0], "mat", region=-1)
    return f


def test_a_cycle_that_stood_on_a_confirmed_region_in_between_is_no_evidence():
    """``mixed_cycles`` (off by default: docs/surfaces.md says why): a cycle that began and
    ended on the mat of the map but stood on the carpet patch (map region 0) in between, a
    robot turning on the patch's edge, is no evidence where region trust has confirmed both
    sides, as a crossing cycle, and no change either (on ``patch3_carpet`` at noise 2 such
    cycles made 22 of 39 false switches)."""
    f, plain, blind = (_walked(mixed_cycles=True) for _ in range(3))
    for g in (f, plain, blind):
        g.regions.agree[0] = 10.0  # the patch, identified as carpet for 10 cycles
    assert f.regions.fractions(-1)[0] > 0.5  # the floor confirmed by the 20 cycles
    # a cycle that fits the carpet's model: evidence for it when not mixed
    est = f.update(A, [0.016, 0.0, 0.0], "mat", region=-1, mixed=(0,))
    ref = plain.update(A, [0.016, 0.0, 0.0], "mat", region=-1)
    assert ref.used and ref.probabilities["carpet"] > 2 * est.probabilities["carpet"]
    assert not est.used
    # no change expected either: as a cycle of a gait no surface knows (the everywhere-hazard)
    unknown = blind.update((9, 9), [0.016, 0.0, 0.0], "mat", region=-1)
    assert est.probabilities == pytest.approx(unknown.probabilities, abs=1e-12)


def test_a_cycle_mixed_with_a_region_not_confirmed_stays_evidence():
    """Where the map is not proved right on the other side (a wrong map's band, never
    identified as the map says: ``wrongmap4``'s robot on the band's edge learns the band's
    floor from those cycles), or region trust is off, a mixed cycle is evidence as before."""
    f = _walked(mixed_cycles=True)
    assert f.update(A, [0.016, 0.0, 0.0], "mat", region=-1, mixed=(0,)).used
    on = {"mixed_cycles": True}
    for options in ({**on, "region_trust": False}, {**on, "boundary_mixed": False}, {}):
        g = _walked(**options)  # {}: the default, mixed_cycles off
        g.regions.agree[0] = 10.0
        assert g.update(A, [0.016, 0.0, 0.0], "mat", region=-1, mixed=(0,)).used
    with pytest.raises(ValueError, match="mixed_confirmed"):
        FilterOptions(mixed_confirmed=1.5).validate()


def test_the_tracker_flags_a_pose_on_another_surface_between_two_updates():
    tracker, libs = _tracker()
    if set(libs.surfaces) != {"mat", "carpet"}:
        pytest.skip(f"the test's map names mat and carpet, the libraries {libs.surfaces}")
    seen = []
    orig = tracker.filter.update

    def spy(states, motion, prior=None, crossed=False, region=None, mixed=()):
        seen.append((prior, crossed, mixed))
        return orig(states, motion, prior, crossed=crossed, region=region, mixed=mixed)

    tracker.filter.update = spy
    states = tuple(libs["mat"].translations[0].states)
    world = _World()
    tracker.update((0.40, 0.0, 0.0), (0.44, 0.0, 0.0), states, world)
    # the poses the supervisor measured within the next cycle: out over the edge and back
    for x in (0.46, 0.51, 0.47):
        tracker.note_pose(world, (x, 0.0, 0.0))
    tracker.update((0.44, 0.0, 0.0), (0.47, 0.0, 0.0), states, world)
    # within the next one, the mat only
    for x in (0.45, 0.46):
        tracker.note_pose(world, (x, 0.0, 0.0))
    tracker.update((0.47, 0.0, 0.0), (0.46, 0.0, 0.0), states, world)
    # the region the mixed cycle stood on (a map without a list of regions: its label)
    assert seen == [("mat", False, ()), ("mat", False, ("carpet",)), ("mat", False, ())]


def test_the_supervisor_hands_every_measured_pose_to_the_tracker(tmp_path):
    from support.surface_loop import SurfacePlannerStandIn, surface_world

    from agents.planner.supervisor import Supervisor

    libs = two_surface_libraries()
    world = surface_world(tmp_path, "both")  # a carpet strip at x 0.35..0.55
    sup = Supervisor(None, libs, planner=SurfacePlannerStandIn(world, libs))
    assert sup.tracker is not None
    sup.on_pose((0.30, 0.25, 0.0), 0.0)
    assert sup.tracker.between == {("mat", -1)}
    sup.on_pose((0.45, 0.25, 0.0), 0.1)
    assert sup.tracker.between == {("mat", -1), ("carpet", 0)}
