"""The simulated body: model derivation, gait consistency with the library, determinism,
physical obstacles and the knobs."""

from __future__ import annotations

import numpy as np
import pytest

from agents.sim.body import Body, BodyKnobs, TimedBody
from agents.sim.derive_model import DAMAGED_TRIALS, compose_edges, cycle_edges, derive
from agents.sim.model import (
    ModelError,
    load_model,
    primitive_edge,
    primitive_label,
)
from common import se2
from common.gaits import load_library
from common.primitives import load_reference_npz
from common.world import Obstacle, Polygon, WorldMap


@pytest.fixture(scope="module")
def model():
    return load_model("default")


@pytest.fixture(scope="module")
def library():
    return load_library("published")


def test_label_formula_matches_readme():
    assert primitive_label(3, 15) == 44
    labels = [primitive_label(i, j) for i in range(1, 17) for j in range(1, 17) if i != j]
    assert sorted(labels) == list(range(1, 241))
    for lab in range(1, 241):
        assert primitive_label(*primitive_edge(lab)) == lab
    with pytest.raises(ModelError, match="distinct"):
        primitive_label(4, 4)


def test_shipped_model_is_the_derivation_of_the_reference(reference, model, library):
    path = reference / "motion_primitives.npz"
    fresh = derive(load_reference_npz(path, drop_trials=DAMAGED_TRIALS), library)
    np.testing.assert_allclose(fresh.mean, model.mean, atol=1e-12)
    np.testing.assert_allclose(fresh.cov, model.cov, atol=1e-15)
    # A primitive outside every gait keeps the mean of trials 1, 2, 4, 5 converted from cm
    # and image axes (y down) to m and y up.
    i, j = 2, 3  # 2 -> 3 is in no gait of the published library
    raw = np.load(path)["primitives"][[0, 1, 3, 4], primitive_label(i, j) - 1]
    np.testing.assert_allclose(model.mean[i - 1, j - 1], raw.mean(0) * [0.01, -0.01, -1.0])


def test_corrected_gait_edges_compose_to_the_library(model, library):
    for g in library:
        edges = cycle_edges(g.states)
        composed = compose_edges([model.mean[i - 1, j - 1] for i, j in edges])
        np.testing.assert_allclose(composed, g.mean, atol=1e-9, err_msg=g.name)


@pytest.mark.parametrize("name", ["G", "B", "K"])
def test_gait_over_120_cycles_matches_library_within_spread(model, library, name):
    g = library[name]
    body = Body(model, None, (0.0, 0.0, 0.0), state=g.states[-1], knobs=BodyKnobs(seed=7))
    per_cycle = []
    for _ in range(120):
        p0 = body.pose.copy()
        body.run_states(g.states, 1)
        per_cycle.append(se2.between(p0, body.pose))
    per_cycle = np.array(per_cycle)
    sd = np.sqrt(np.diag(g.cov))
    # The measured mean is within one published standard deviation of the published mean,
    # and within 4 standard errors of it (n = 120).
    err = np.abs(per_cycle.mean(axis=0) - g.mean)
    assert np.all(err < sd), (err, sd)
    assert np.all(err < 4 * sd / np.sqrt(120)), (err, sd)
    # The spread is the library's spread (within sampling error of 120 draws).
    ratio = per_cycle.std(axis=0, ddof=1) / sd
    assert np.all((ratio > 0.75) & (ratio < 1.3)), ratio


def test_same_seed_same_run_other_seed_other_run(model):
    def run(seed):
        b = Body(model, None, (0.5, 0.5, 0.3), state=1, knobs=BodyKnobs(seed=seed, drift=0.05))
        for s in [3, 15, 1, 16, 7, 5, 11, 14, 2, 8, 1] * 5:
            b.transition(s)
        return b.pose.copy()

    np.testing.assert_array_equal(run(3), run(3))
    assert not np.allclose(run(3), run(4))


def test_zero_noise_gives_the_means(model, library):
    g = library["G"]
    b = Body(model, None, (0.0, 0.0, 0.0), state=g.states[-1], knobs=BodyKnobs(noise_scale=0.0))
    b.run_states(g.states, 10)
    np.testing.assert_allclose(b.pose, se2.exp(se2.log(g.mean) * 10), atol=1e-9)


def test_obstacle_stops_the_body_and_counts_collisions(model, library):
    g = library["G"]  # T1 moves along +x of the body
    world = WorldMap("wall", 1.0, 1.0, obstacles=[Obstacle(0.6, 0.5, 0.02, 0.4)])
    b = Body(model, world, (0.4, 0.5, 0.0), state=g.states[-1], knobs=BodyKnobs(seed=1))
    b.run_states(g.states, 150)  # ~1 m of motion if nothing were in the way
    r = model.body_radius
    assert b.collisions > 0
    assert not b.blocked(b.pose[0], b.pose[1])
    assert b.pose[0] < 0.58 - r + 1e-9
    # Free motion the other way collides with nothing.
    free = Body(model, world, (0.4, 0.5, np.pi), state=g.states[-1], knobs=BodyKnobs(seed=1))
    free.run_states(g.states, 20)
    assert free.collisions == 0


def test_polygon_obstacle_stops_the_body(model, library):
    g = library["G"]
    wedge = Polygon(((0.6, 0.1), (0.65, 0.9), (0.58, 0.9)))  # a thin slanted wall
    world = WorldMap("wedge", 1.0, 1.0, obstacles=[wedge])
    b = Body(model, world, (0.4, 0.5, 0.0), state=g.states[-1], knobs=BodyKnobs(seed=1))
    b.run_states(g.states, 150)
    assert b.collisions > 0
    assert wedge.distance(b.pose[0], b.pose[1]) >= model.body_radius - 1e-9
    assert b.pose[0] < 0.6


def test_limb_asymmetry_scales_motion(model, library):
    g = library["G"]
    base = Body(model, None, state=g.states[-1], knobs=BodyKnobs(noise_scale=0.0))
    weak = Body(
        model,
        None,
        state=g.states[-1],
        knobs=BodyKnobs(noise_scale=0.0, limb_asymmetry=(-0.5, -0.5, -0.5, -0.5)),
    )
    base.run_states(g.states, 20)
    weak.run_states(g.states, 20)
    assert np.hypot(*weak.pose[:2]) < 0.7 * np.hypot(*base.pose[:2])
    with pytest.raises(ValueError, match="limb_asymmetry"):
        Body(model, knobs=BodyKnobs(limb_asymmetry=(0.0, 0.0, 2.0, 0.0)))


def test_timed_body_moves_during_motion_time(model):
    tb = TimedBody(Body(model, None, (0.0, 0.0, 0.0), state=1, knobs=BodyKnobs(seed=2)))
    step = tb.set_state(3, 10.0)
    assert step is not None
    mid = tb.pose_at(10.0 + model.motion_time / 2)
    end = tb.pose_at(10.0 + model.motion_time + 0.01)
    np.testing.assert_allclose(end, step.end)
    d_mid = np.hypot(*(mid[:2] - step.start[:2]))
    d_end = np.hypot(*(end[:2] - step.start[:2]))
    assert 0.0 < d_mid < d_end
    curl = tb.curl_at(10.0 + model.motion_time / 2)
    assert curl[2] == pytest.approx(0.5)  # state 3 = 0010: limb 3 is curling


def test_bad_model_file_is_named(tmp_path):
    p = tmp_path / "m.json"
    p.write_text('{"format": "terresoro-motion-model", "primitives": []}')
    with pytest.raises(ModelError, match="240 primitives"):
        load_model(p)
    with pytest.raises(ModelError, match="not found"):
        load_model("no-such-model")
