"""The surface filter (agents/planner/surface_filter.py): change-point detection over the
surfaces with drifting models, the fixed-model baseline, the drift fit."""

import dataclasses

import numpy as np
import pytest

from agents.planner.surface_drift import fit_drift
from agents.planner.surface_filter import (
    FilterOptions,
    SurfaceFilter,
    SurfaceModels,
)
from common.gaits import load_libraries

A = (6, 3)
NOISE = 0.0006  # m: the 0.06 cm cycle-to-cycle noise


def _models(mat=0.0067, carpet=0.0040, drift=None):
    cov = np.diag([NOISE**2, NOISE**2, 0.003**2])
    return SurfaceModels(
        {
            "mat": {A: ([mat, 0.0, 0.0], cov, drift)},
            "carpet": {A: ([carpet, 0.0, 0.0], cov, drift)},
        }
    )


def _drifting_mat(rng, n=60, start=0.0067, end=0.0032):
    # the gait H on the mat: 0.67 cm a cycle at first, 0.32 cm by the end
    dx = np.linspace(start, end, n) + rng.normal(0, NOISE, n)
    return np.stack([dx, rng.normal(0, NOISE, n), rng.normal(0, 0.003, n)], axis=1)


def _run(f, xs, states=A, prior=None):
    return [f.update(states, x, prior) for x in xs]


def test_a_slow_drift_is_followed_where_fixed_models_switch():
    rng = np.random.default_rng(1)
    xs = _drifting_mat(rng)
    drift = np.diag([0.0002**2, 0.0002**2, 0.001**2])
    drifting = _run(SurfaceFilter(_models(drift=drift), start="mat"), xs)
    fixed = _run(SurfaceFilter(_models(), FilterOptions(drift=False), start="mat"), xs)
    # the fixed models see the mat's drifted cycles nearer the carpet's mean and switch
    assert any(e.confident == "carpet" for e in fixed)
    assert all(e.confident == "mat" for e in drifting)


def test_a_jump_is_detected_within_a_few_cycles():
    rng = np.random.default_rng(2)
    mat = _drifting_mat(rng, 30, 0.0067, 0.0050)
    carpet = np.stack(
        [0.013 + rng.normal(0, NOISE, 20), rng.normal(0, NOISE, 20), rng.normal(0, 0.003, 20)],
        axis=1,
    )
    models = _models(mat=0.0067, carpet=0.013)
    est = _run(SurfaceFilter(models, start="mat"), np.concatenate([mat, carpet]))
    switch = [k for k, e in enumerate(est) if e.switched]
    assert switch and 30 <= switch[0] <= 33, switch
    assert len(switch) == 1  # and it does not switch back
    assert est[-1].probabilities["carpet"] > 0.99
    # the run length restarts at the change and grows after it
    assert est[-1].cycles_since_change < 20 <= est[29].cycles_since_change


def test_one_odd_cycle_does_not_switch_but_a_high_hazard_does():
    rng = np.random.default_rng(3)
    xs = np.stack([0.0067 + rng.normal(0, NOISE, 20), np.zeros(20), np.zeros(20)], axis=1)
    xs[10, 0] = 0.0040  # one cycle right on the carpet's mean
    est = _run(SurfaceFilter(_models(), start="mat"), xs)
    assert not any(e.switched for e in est)
    jumpy = FilterOptions(hazard=0.5, threshold=0.6)
    est = _run(SurfaceFilter(_models(), jumpy, start="mat"), xs)
    assert est[10].confident == "carpet"  # without the change-point prior, noise switches it


def test_the_map_prior_weighs_a_new_segment():
    x = [0.00535, 0.0, 0.0]  # halfway between the two models

    def carpet(prior):
        return SurfaceFilter(_models(), start="mat").update(A, x, prior).probabilities["carpet"]

    assert carpet("carpet") > carpet(None) > carpet("mat")
    assert carpet({"carpet": 1.0}) == pytest.approx(carpet("carpet"))
    assert carpet("tile") == pytest.approx(carpet(None))  # a surface with no model: no prior
    no_map = FilterOptions(map_weight=0.0)
    assert SurfaceFilter(_models(), no_map, start="mat").update(A, x, "carpet").probabilities[
        "carpet"
    ] == pytest.approx(carpet(None))


def test_a_gait_no_two_surfaces_know_tells_nothing():
    f = SurfaceFilter(_models(), start="mat")
    before = f.p.copy()
    e = f.update((1, 2), [0.05, 0.0, 0.0])
    assert not e.used and e.log_likelihood == {}
    assert e.confident == "mat" and np.allclose(f.p.sum(), 1.0)
    assert f.p[0] <= before[0]  # only the hazard moved it


def test_reset_and_bad_input():
    f = SurfaceFilter(_models(), start="mat")
    f.reset("carpet")
    assert f.confident == "carpet" and f.p[1] == 1.0
    with pytest.raises(ValueError, match="unknown surface 'tile'"):
        f.reset("tile")
    with pytest.raises(ValueError, match="motion must be 3 finite numbers"):
        f.update(A, [0.0, float("nan"), 0.0])
    with pytest.raises(ValueError, match="hazard"):
        SurfaceFilter(_models(), FilterOptions(hazard=0.0))
    with pytest.raises(ValueError, match="drift_std"):
        SurfaceFilter(_models(), FilterOptions(drift_std=(0.1, -1.0, 0.0)))
    with pytest.raises(ValueError, match="mat gait \\[6, 3\\]: mean must be 3 numbers"):
        SurfaceModels({"mat": {A: ([0.0, 0.0], np.eye(3))}})


def test_run_lengths_past_max_run_are_merged():
    rng = np.random.default_rng(4)
    xs = _drifting_mat(rng, 40, 0.0067, 0.0067)
    f = SurfaceFilter(_models(), FilterOptions(max_run=10), start="mat")
    est = _run(f, xs)
    assert est[-1].cycles_since_change == 10 and est[-1].confident == "mat"
    assert np.isclose(sum(est[-1].probabilities.values()), 1.0)


def test_fit_drift_recovers_noise_and_drift():
    rng = np.random.default_rng(5)
    n, r, q = 4000, 0.0006, 0.0002
    mu = np.cumsum(rng.normal(0, q, (n, 3)), axis=0)
    x = mu + rng.normal(0, r, (n, 3))
    fit = fit_drift(x)
    assert np.allclose(np.sqrt(np.diag(fit.noise)), r, rtol=0.15)
    assert np.allclose(np.sqrt(np.diag(fit.drift)), q, rtol=0.25)
    with pytest.raises(ValueError, match="at least 8"):
        fit_drift(x[:3])


def test_from_libraries_finds_every_gait_on_every_surface_of_the_shipped_library():
    libs = load_libraries("terresoro3")
    models = SurfaceModels.from_libraries(libs)
    gaits = {tuple(g.states) for s in libs.surfaces for g in libs[s]}
    for s in libs.surfaces:
        assert set(models.models[s]) == gaits
        assert all(g.role != "other" for g in [libs[s].rotation, *libs[s].translations])
        for g in libs[s]:
            mean, cov = models.model(s, g.states)
            assert np.array_equal(mean, g.mean) and np.array_equal(cov, g.cov)


def test_fixed_and_drift_agree_where_nothing_drifts():
    rng = np.random.default_rng(6)
    xs = np.stack([0.0067 + rng.normal(0, NOISE, 30), np.zeros(30), np.zeros(30)], axis=1)
    o = FilterOptions(model_std=(0.0, 0.0, 0.0), drift_std=(0.0, 0.0, 0.0))
    a = _run(SurfaceFilter(_models(), o, start="mat"), xs)
    b = _run(SurfaceFilter(_models(), dataclasses.replace(o, drift=False), start="mat"), xs)
    pa = [e.probabilities["mat"] for e in a]
    pb = [e.probabilities["mat"] for e in b]
    assert np.allclose(pa, pb, atol=1e-9)


def _noisy_crossing(rng, noise, on_mat=150, on_carpet=40):
    """A strip crossing at ``noise`` times the models' standard deviations: mat, carpet,
    mat again (2 real changes, at cycles ``on_mat`` and ``on_mat + on_carpet``)."""
    sd = np.array([NOISE, NOISE, 0.003]) * noise
    parts = []
    for mean, n in ((0.0067, on_mat), (0.0025, on_carpet), (0.0067, on_mat)):
        parts.append(np.array([mean, 0.0, 0.0]) + rng.normal(0, 1, (n, 3)) * sd)
    return np.concatenate(parts)


def _crossing_filter(opts=None):
    return SurfaceFilter(_models(mat=0.0067, carpet=0.0025), opts, start="mat")


def _switch_cycles(est):
    return [i for i, e in enumerate(est) if e.switched]


@pytest.mark.parametrize("seed", [7, 8])
def test_the_noise_scale_keeps_a_noisy_crossing_at_its_two_switches(seed):
    """A robot three times as noisy as its models say (about the variance ratio of noise 2
    on the simulator, where the pose's error adds to the gaits'): with the measured noise
    scale a strip crossing makes its 2 switches, where it crosses; the same cycles with the
    scale held at 1 (the filter before) switch back and forth on noise."""
    xs = _noisy_crossing(np.random.default_rng(seed), 3.0)
    fixed = _run(_crossing_filter(FilterOptions(noise_scale=False, map_trust=False)), xs)
    learned = _run(_crossing_filter(), xs)
    assert len(_switch_cycles(fixed)) >= 8
    on, off = _switch_cycles(learned)
    assert 150 <= on < 160 and 190 <= off < 200  # the crossing's, within a few cycles
    # the variance ratio measured against the models' noise plus the floor: about 4.5
    assert 3.0 < np.median([e.noise_scale for e in learned[30:]]) < 6.0


def test_the_noise_scale_stays_at_one_where_the_models_are_right():
    """Cycles as noisy as the models say, with a change of floor in them: the scale stays
    near 1 (the change is not taken for noise) and the change is found within 5 cycles."""
    xs = _noisy_crossing(np.random.default_rng(3), 1.0, on_mat=60, on_carpet=30)[:90]
    est = _run(_crossing_filter(), xs)
    (at,) = _switch_cycles(est)
    assert 60 <= at < 65 and est[-1].confident == "carpet"
    assert max(e.noise_scale for e in est) < 1.6


def test_the_map_loses_weight_where_it_has_been_wrong():
    """The map says carpet where the robot walks on the mat: the cycles fit the carpet's
    model worse than the mat's and the map's reliability falls from 1; where the map says
    mat it stays near 1; ``map_trust=False`` keeps the map's full weight."""
    xs = _noisy_crossing(np.random.default_rng(4), 1.0, on_mat=40, on_carpet=0)[:40]
    wrong = _run(_crossing_filter(), xs, prior="carpet")
    right = _run(_crossing_filter(), xs, prior="mat")
    held = _run(_crossing_filter(FilterOptions(map_trust=False)), xs, prior="carpet")
    assert wrong[-1].map_trust < 0.3
    assert right[-1].map_trust > 0.9
    assert all(e.map_trust == 1.0 for e in held)
    # the weaker map pulls a new segment less: the mat holds more of the posterior
    assert wrong[-1].probabilities["mat"] >= held[-1].probabilities["mat"]


def test_the_new_settings_are_checked():
    for bad in (
        {"scale_cycles": 0.5},
        {"scale_prior": 0.0},
        {"scale_max": 0.9},
        {"trust_cycles": float("nan")},
        {"trust_prior": -1.0},
    ):
        name = next(iter(bad))
        with pytest.raises(ValueError, match=name):
            SurfaceFilter(_models(), FilterOptions(**bad))
