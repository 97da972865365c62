"""common.primitives: edge labels, statistics over trials, the JSON file, the reference npz."""

from __future__ import annotations

import json

import numpy as np
import pytest

from common.primitives import (
    N_EDGES,
    Primitives,
    PrimitivesError,
    edge_label,
    edge_of,
    load_primitives,
)


def test_labels_match_the_reference_readme_and_invert():
    assert edge_label(3, 15) == 44
    assert [edge_of(edge_label(i, j)) for i in (1, 16) for j in (2, 15)] == [
        (1, 2),
        (1, 15),
        (16, 2),
        (16, 15),
    ]
    assert sorted(edge_label(*edge_of(k)) for k in range(1, N_EDGES + 1)) == list(
        range(1, N_EDGES + 1)
    )
    with pytest.raises(PrimitivesError, match="distinct"):
        edge_label(4, 4)


def test_statistics_and_json_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    s = rng.normal(size=(4, N_EDGES, 3)) * 0.01
    s[1:, 7] = np.nan  # edge 8 measured once: a mean, no covariance
    s[:, 9] = np.nan  # edge 10 never measured
    p = Primitives.from_samples(s)
    assert p.n[0] == 4 and p.n[7] == 1 and p.n[9] == 0
    np.testing.assert_allclose(p.cov[0], np.cov(s[:, 0], rowvar=False, ddof=1))
    assert np.isnan(p.cov[7]).all() and np.isnan(p.mean[9]).all()
    q = load_primitives(p.save(tmp_path / "p.json"))
    np.testing.assert_allclose(q.mean[p.n > 0], p.mean[p.n > 0])
    np.testing.assert_array_equal(q.n, p.n)
    doc = json.loads((tmp_path / "p.json").read_text())
    assert len(doc["edges"]) == N_EDGES - 1


def test_bad_files_are_refused_with_the_path(tmp_path):
    f = tmp_path / "x.json"
    f.write_text('{"format": "terresoro-primitives", "edges": [{"from": 1, "to": 1}]}')
    with pytest.raises(PrimitivesError, match=r"x\.json: edges\[0\]"):
        load_primitives(f)
    f.write_text("[]")
    with pytest.raises(PrimitivesError, match="not a terresoro-primitives"):
        load_primitives(f)
    with pytest.raises(PrimitivesError, match="samples must have shape"):
        Primitives.from_samples(np.zeros((2, 10, 3)))


def test_reference_npz_is_converted_to_si_and_y_up(reference):
    path = reference / "motion_primitives.npz"
    raw = np.load(path)["primitives"]
    p = load_primitives(path, drop_trials=[2])
    kept = raw[[0, 1, 3, 4]]
    np.testing.assert_allclose(p.mean[:, 0], kept[:, :, 0].mean(0) / 100)
    np.testing.assert_allclose(p.mean[:, 1], -kept[:, :, 1].mean(0) / 100)
    np.testing.assert_allclose(p.mean[:, 2], -kept[:, :, 2].mean(0))
    assert (p.n == 4).all() and [t["used"] for t in p.trials] == [True, True, False, True, True]


def test_tables_of_any_number_of_states_round_trip_with_robot_and_surface(tmp_path):
    """Eight states (the three-limb robot): 56 edges, labels by the three-limb README's
    formula, and robot and surface kept through the file; a four-limb file has no such keys."""
    from common.primitives import Primitives, edge_label, edge_of, load_primitives, n_edges

    assert n_edges(8) == 56 and edge_label(2, 1, 8) == 8 and edge_label(1, 8, 8) == 7
    assert [edge_of(edge_label(i, j, 8), 8) for i in (1, 8) for j in (3, 5)] == [
        (1, 3),
        (1, 5),
        (8, 3),
        (8, 5),
    ]
    rng = np.random.default_rng(0)
    samples = rng.normal(size=(4, 56, 3)) * 0.01
    samples[1, 10] = np.nan
    table = Primitives.from_samples(samples, robot="terresoro3", surface="carpet")
    assert table.n_states == 8 and table.n_edges == 56 and table.n[10] == 3
    back = load_primitives(table.save(tmp_path / "p.json"))
    assert (back.n_states, back.robot, back.surface) == (8, "terresoro3", "carpet")
    np.testing.assert_allclose(back.mean, table.mean)
    four = Primitives.from_samples(rng.normal(size=(2, 240, 3)))
    doc = four.to_dict()
    assert not {"states", "robot", "surface"} & set(doc)
    with pytest.raises(PrimitivesError, match="55 edges is no complete digraph"):
        Primitives.from_samples(np.zeros((2, 55, 3)))
