"""``gaits synthesize --check-symmetry --cross-validate``: the symmetry check and the
predictions cross-validated over tours that ``discover`` runs, on the synthesis command
alone (issue 21): the lines on stderr, the table, the ``--json`` keys and the library."""

from __future__ import annotations

import json

import numpy as np
import pytest
from support.three_limb_table import three_limb_table

from agents.cli import main
from common.gaits import load_library

_table = three_limb_table


@pytest.fixture(scope="module")
def table(tmp_path_factory):
    return _table(5).save(tmp_path_factory.mktemp("t") / "prims.json")


def _run(capsys, *args) -> tuple[int, str, str]:
    rc = main(["gaits", "synthesize", *map(str, args)])
    got = capsys.readouterr()
    return rc, got.out, got.err


def test_without_the_flags_the_document_is_as_before(table, tmp_path, capsys):
    rc, out, err = _run(capsys, "--primitives", table, "-o", tmp_path / "l.toml", "--json")
    assert rc == 0
    doc = json.loads(out)
    assert set(doc) == {"gaits"}
    assert "symmetry" not in err and "cross-validation" not in err


def test_check_symmetry_replaces_the_rotated_gait_that_falls_short(table, tmp_path, capsys):
    out_file = tmp_path / "l.toml"
    rc, out, err = _run(capsys, "--primitives", table, "-o", out_file, "--json",
                        "--check-symmetry")  # fmt: skip
    assert rc == 0
    doc = json.loads(out)
    sym = {e["label"]: e for e in doc["symmetry"]}
    assert set(sym) == {"T2", "T3"}
    assert any(e["replaced"] for e in sym.values()), sym  # limb 1 is weak
    lib = load_library(out_file)
    for label, e in sym.items():
        assert e["replaced"] == (e["solved_speed"] * 0.6 > e["rotated_speed"])
        want = e["solved_states"] if e["replaced"] else e["rotated_states"]
        assert list(lib[label].states) == want
        assert f"{label} {' '.join(map(str, e['rotated_states']))} (T1 with limbs rotated)" in err
    assert "replaced:" in err and "symmetry: each rotated gait" in err


def _reference_npz(path, tours: int, seed: int = 0):
    """``tours`` draws of the default sim model's 240 edges in the reference .npz format
    (trials x 240 x 3: cm, rad, image axes y down), which keeps every tour's sample."""
    from agents.sim.model import load_model
    from agents.sim.variants import model_primitives

    true = model_primitives(load_model("default"))
    rng = np.random.default_rng(seed)
    chol = np.linalg.cholesky(true.cov + 1e-12 * np.eye(3))
    si = true.mean[None] + np.einsum("mij,tmj->tmi", chol, rng.standard_normal((tours, 240, 3)))
    np.savez(path, primitives=si / np.array([0.01, -0.01, -1.0]))
    return path


@pytest.mark.slow
def test_cross_validate_predicts_the_chosen_gaits_from_held_out_tours(tmp_path, capsys):
    src = _reference_npz(tmp_path / "tours.npz", 5)
    out_file = tmp_path / "l.toml"
    rc, out, err = _run(capsys, "--primitives", src, "-o", out_file, "--json",
                        "--check-symmetry", "--cross-validate")  # fmt: skip
    assert rc == 0
    cv = json.loads(out)["cross_validation"]
    assert cv["tours"] == 5 and set(cv["gaits"]) == {"R", "T1", "T2", "T3", "T4"}
    lib = load_library(out_file)
    corrected = [lb for lb, e in cv["gaits"].items() if e["corrected"]]
    assert "R" in corrected and "T1" in corrected
    for label, e in cv["gaits"].items():
        assert np.allclose(lib[label].mean, e["mean"])  # the library holds the prediction
        assert all(s > 0 for s in e["sd"])
        if e["corrected"]:
            assert e["folds"] == 5
            assert not np.allclose(e["in_sample"], e["mean"])
    assert "cross-validation over 5 tours: select on 4, predict the other" in err
    # The text output: the gait table, then the cross-validated predictions.
    rc, out, _ = _run(capsys, "--primitives", src, "-o", out_file, "--cross-validate")
    assert rc == 0 and "predictions cross-validated over 5 tours" in out
    assert out.index("objective") < out.index("predictions cross-validated")


def test_cross_validate_needs_the_tours_samples(table, tmp_path, capsys):
    rc, _, err = _run(capsys, "--primitives", table, "-o", tmp_path / "l.toml", "--cross-validate")
    assert rc == 2
    assert f"--cross-validate: {table} holds no per-tour samples" in err
    two = _reference_npz(tmp_path / "two.npz", 2)
    rc, _, err = _run(capsys, "--primitives", two, "-o", tmp_path / "l.toml", "--cross-validate")
    assert rc == 2
    assert f"--cross-validate: {two} holds the per-tour samples of 2 tours" in err
