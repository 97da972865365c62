"""Selection bias of the gait BILP and the cross-validated predictions that remove it
(``agents/gaits/holdout.py``), and ``discover``'s comparison of predicted and measured motion:
a warning for every gait outside its predicted interval, the rotation gait too."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from agents.gaits.discover import compare_library
from agents.gaits.holdout import apply_holdout, holdout
from agents.gaits.synthesis import Weights, cycle_edges, predict_cycle, synthesize
from agents.sim.variants import load_variant, model_primitives
from common.gaits import load_library
from common.primitives import Primitives


def _draws(true: Primitives, trials: int, seed: int) -> Primitives:
    """``trials`` tours of the model's edges: one draw of N(mu_e, Sigma_e) per edge each."""
    rng = np.random.default_rng(seed)
    chol = np.linalg.cholesky(true.cov + 1e-12 * np.eye(3))
    z = rng.standard_normal((trials, true.n_edges, 3))
    return Primitives.from_samples(true.mean[None] + np.einsum("mij,tmj->tmi", chol, z))


@pytest.fixture(scope="module")
def variant3():
    return model_primitives(load_variant("variant:3"))


@pytest.mark.slow
def test_identical_tours_have_no_optimism(variant3):
    same = Primitives.from_samples(np.repeat(variant3.mean[None], 3, axis=0) +
                                   np.random.default_rng(0).normal(0, 1e-9, (3, 240, 3)))  # fmt: skip
    result = synthesize(same)
    held = holdout(same, result)
    for label in result.labels:
        assert held[label].folds == 3
        assert np.allclose(held[label].optimism, 0.0, atol=1e-6)


def test_holdout_needs_three_tours(variant3):
    two = _draws(variant3, 2, 0)
    with pytest.raises(ValueError, match="at least 3"):
        holdout(two, synthesize(two))


@pytest.mark.slow
def test_apply_holdout_corrects_the_gaits_the_bilp_chose_and_keeps_the_derived(variant3):
    prims = _draws(variant3, 5, 1)
    result = synthesize(prims)
    before = {lb: np.array(result.by_label(lb).mean) for lb in result.labels}
    lines = apply_holdout(result, holdout(prims, result), 5)
    assert len(lines) == 5
    for label in result.labels:
        g = result.by_label(label)
        assert g.predicted_var is not None and np.all(g.predicted_var > 0)
        if g.source == "BILP":  # R and T1: selected on their own edges
            assert np.allclose(g.in_sample, before[label])
            assert not np.allclose(g.mean, before[label])
            assert "cross-validated" in g.to_gait().note
        else:  # T2..T4: T1 with the limb bits rotated, not selected on their edges
            assert g.in_sample is None and np.allclose(g.mean, before[label])


@pytest.mark.slow
def test_cross_validation_removes_the_selection_bias_of_r_and_t1(variant3):
    """On variant:3 (the issue's robot), over seeded sets of five tours: R's in-sample
    rotation and T1's in-sample progress overstate the true motion of the chosen cycles;
    the cross-validated predictions do not (measured: R +1.5 deg -> -0.1, T1 +0.29 cm ->
    +0.07 over 12 seeds)."""
    bias = {"in": [], "cv": []}
    for seed in range(8):
        prims = _draws(variant3, 5, seed)
        result = synthesize(prims)
        apply_holdout(result, holdout(prims, result), 5)
        for label in ("R", "T1"):
            g = result.by_label(label)
            true, _ = predict_cycle(variant3.mean, variant3.cov, cycle_edges(g.states, 16))
            if label == "R":
                q = lambda v, t=true: math.degrees(v[2]) * np.sign(t[2])  # noqa: E731
                scale = 1.0  # deg
            else:
                u = true[:2] / np.hypot(*true[:2])
                q = lambda v, u=u: 100 * float(v[:2] @ u)  # noqa: E731
                scale = 0.1  # cm, so both weigh alike
            bias["in"].append((q(g.in_sample) - q(true)) / scale)
            bias["cv"].append((q(g.mean) - q(true)) / scale)
    b_in, b_cv = np.mean(bias["in"]), np.mean(bias["cv"])
    assert b_in > 1.0  # the selection's optimism, in deg (R) and mm (T1)
    assert abs(b_cv) < 0.5 * b_in


@pytest.mark.slow
def test_every_gait_outside_its_interval_warns_the_rotation_gait_too(tmp_path, variant3):
    from agents.gaits.library_file import save_library

    prims = _draws(variant3, 5, 2)
    result = synthesize(prims)
    apply_holdout(result, holdout(prims, result), 5)
    path = save_library(result, tmp_path / "lib.toml")
    lib = load_library(path)
    # As measured: every gait as predicted, over 120 cycles, but R turning half as much.
    for label in result.labels:
        lib.gaits[label] = dataclasses.replace(lib[label], cycles_measured=120)
    r = lib["R"]
    lib.gaits["R"] = dataclasses.replace(r, mean=np.array([*r.mean[:2], r.mean[2] / 2]))
    lib.save(path)
    said: list[str] = []
    warnings = compare_library(result, path, Weights(), said.append)
    outside = [w for w in warnings if "outside its predicted interval" in w]
    assert len(outside) == 1 and outside[0].startswith("R measured dtheta")
    assert any("measured dx, dy cm, dth deg" in s for s in said)
