"""Composed gait models against characterized runs, and their widening
(agents/gaits/identify_composed.py)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from support import ROOT

from agents.gaits.identify_composed import (
    COMPOSED_SCALE,
    composed_model,
    composition_error,
    composition_scale,
    markdown_table,
)
from agents.gaits.prediction import predict_gait
from common.primitives import load_primitives

STATES = (6, 3)  # gait A of the three-limb data


@pytest.fixture(scope="module")
def mat():
    return load_primitives(ROOT / "agents/sim/models/terresoro3_black_mat.json")


def _run(cycles: np.ndarray) -> SimpleNamespace:
    return SimpleNamespace(
        gait="A", surface="black_mat", states=STATES, per_cycle=cycles, mean=cycles.mean(axis=0)
    )


def test_scale_one_is_the_bilp_prediction_and_k_multiplies_the_covariance(mat):
    mean, cov = predict_gait(mat, STATES)
    m1, c1 = composed_model(mat, STATES, 1.0)
    np.testing.assert_array_equal(m1, mean)
    np.testing.assert_allclose(c1, 0.5 * (cov + cov.T), rtol=0, atol=0)
    mk, ck = composed_model(mat, STATES, 3.7)
    np.testing.assert_array_equal(mk, mean)
    np.testing.assert_allclose(ck, 3.7 * c1, rtol=1e-15)
    # never surer than the primitives say
    np.testing.assert_allclose(composed_model(mat, STATES, 0.5)[1], c1, rtol=0, atol=0)
    assert composed_model(mat, STATES)[1] == pytest.approx(COMPOSED_SCALE * c1)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_scale_is_refused_naming_it(mat, bad):
    with pytest.raises(ValueError, match="scale must be a number > 0"):
        composed_model(mat, STATES, bad)


def test_nees_is_one_for_cycles_the_composed_model_describes_and_grows_with_an_offset(mat):
    mean, cov = composed_model(mat, STATES, 1.0)
    rng = np.random.default_rng(3)
    cycles = rng.multivariate_normal(mean, cov, size=4000)
    honest = composition_error(_run(cycles), mat)
    assert honest.nees == pytest.approx(1.0, abs=0.06)
    np.testing.assert_allclose(honest.error, mean - cycles.mean(axis=0))
    # the cycles 2 sd away on every axis: NEES = 1 + d' S^-1 d / 3
    d = 2.0 * np.sqrt(np.diag(cov))
    off = composition_error(_run(cycles + d), mat)
    want = 1.0 + float(d @ np.linalg.solve(cov, d)) / 3.0
    assert off.nees == pytest.approx(want, rel=0.06)
    np.testing.assert_allclose(off.error_in_spread, off.error / cycles.std(axis=0, ddof=1))
    assert composition_scale([honest, off]) == pytest.approx((honest.nees + off.nees) / 2)
    # a scale is never below 1, and the table has a row per run with its NEES
    assert composition_scale([honest]) >= 1.0
    table = markdown_table([honest, off])
    assert table.count("\n| A | black_mat |") == 2 and f"{off.nees:.2f}" in table
    assert off.to_json()["nees"] == off.nees


def test_no_run_no_scale():
    with pytest.raises(ValueError, match="no run given"):
        composition_scale([])
