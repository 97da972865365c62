"""The selection's optimism replayed on simulated tours (``agents/gaits/selection_bootstrap.py``):
the correction that cross-validation over tours cannot make when every fold picks the same
cycle (issue 21), on seeded sets of five tours of a three-limb table whose truth is known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.three_limb_table import three_limb_table as _table

from agents.gaits.holdout import apply_holdout, holdout
from agents.gaits.selection_bootstrap import bootstrap_optimism
from agents.gaits.synthesis import cycle_edges, predict_cycle, synthesize


def _progress(v, truth) -> float:
    """Progress along the true direction of motion, mm a cycle."""
    u = truth[:2] / np.hypot(*truth[:2])
    return 1000.0 * float(np.asarray(v)[:2] @ u)


def test_the_bootstrap_is_seeded_and_measures_along_the_gaits_own_motion():
    prims = _table(5, 3)
    result = synthesize(prims, robot="terresoro3")
    a = bootstrap_optimism(prims, result, replicates=3, seed=1)
    b = bootstrap_optimism(prims, result, replicates=3, seed=1)
    for label in result.labels:
        assert np.array_equal(a[label].optimism, b[label].optimism)
        assert a[label].folds == 3
    t1, r = result.by_label("T1"), result.by_label("R")
    # A translation gait's optimism lies along its own motion, a rotation's on its turn.
    o = a["T1"].optimism
    assert o[2] == 0 and abs(o[0] * t1.mean[1] - o[1] * t1.mean[0]) < 1e-12
    assert np.all(a["R"].optimism[:2] == 0)
    assert math.copysign(1, a["R"].optimism[2]) == math.copysign(1, r.mean[2]) or (
        a["R"].optimism[2] == 0
    )


@pytest.mark.slow
def test_where_every_fold_picks_the_same_cycle_the_bootstrap_still_corrects():
    """Cross-validation's optimism is zero by construction when every fold chooses the
    library's cycle (the mean over folds of mean_-k - x_k is nil): the bootstrap's is not,
    and takes off most of the in-sample bias of T1 on those data sets."""
    truth = _table(4000, 999)  # the table's means, to 1/sqrt(4000) of the noise
    agree_in, agree_bs, all_in, all_bs = [], [], [], []
    for seed in range(12):
        prims = _table(5, seed)
        result = synthesize(prims, robot="terresoro3")
        held, boot = holdout(prims, result), bootstrap_optimism(prims, result)
        g = result.by_label("T1")
        true, _ = predict_cycle(truth.mean, truth.cov, cycle_edges(g.states, 8))
        before = np.array(g.mean)
        apply_holdout(result, held, 5, boot=boot)
        e_in = _progress(before, true) - _progress(true, true)
        e_bs = _progress(g.mean, true) - _progress(true, true)
        all_in.append(e_in)
        all_bs.append(e_bs)
        if held["T1"].changed == 0:
            assert abs(_progress(held["T1"].optimism, true)) < 0.05  # blind: ~0 mm
            agree_in.append(e_in)
            agree_bs.append(e_bs)
    print(f"T1 bias, mm a cycle: in-sample {np.mean(all_in):+.2f}, bootstrapped "
          f"{np.mean(all_bs):+.2f}; where every fold agreed ({len(agree_in)} sets) "
          f"{np.mean(agree_in):+.2f} -> {np.mean(agree_bs):+.2f}")  # fmt: skip
    assert len(agree_in) >= 2
    assert np.mean(agree_in) > 0.5  # the optimism cross-validation left
    assert np.mean(agree_bs) < 0.75 * np.mean(agree_in)
    assert abs(np.mean(all_bs)) < 0.6 * np.mean(all_in)
