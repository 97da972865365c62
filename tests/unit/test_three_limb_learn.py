"""Learning the three-limb robot per surface (``gaits learn --limbs 3``), the raw gait runs
offline (``gaits characterize --gait-npz``) and the prediction table: on synthetic marker
files whose truth is known, and on the real files (skipped without them)."""

from __future__ import annotations

import argparse
import json
import math

import numpy as np
import pytest
from support import REFERENCE

from agents.gaits.agreement import surface_report
from agents.gaits.characterize_runs import RUN_KEYS, characterize_runs_main
from agents.gaits.euler import euler_circuit
from agents.gaits.gait_cycles import GaitCycles
from agents.gaits.learn import LearnError
from agents.gaits.learn_command import learn_main
from agents.gaits.marker_tours import check_robot_file, learn_marker_tours
from agents.gaits.prediction import gait_edges, predict_gait, prediction_table
from common import se2
from common.primitives import Primitives, edge_label
from common.robot import load_robot

ROBOT = load_robot("terresoro3")
THREE = REFERENCE / "three_limb"
TOURS = THREE / "euler_tours"
ORDERS = TOURS / "state_orders.npz"
SPREAD = np.array([0.0003, 0.0003, 0.005])  # m, m, rad: how much one transition varies


def _need_data():
    if not ORDERS.exists():
        pytest.skip(f"three-limb reference data not found under {THREE}")


# -- synthetic tours ---------------------------------------------------------------------------


def _tour_file(path, states, edges, period, seed, surface="sim", row=1, perm=None):
    """A marker file of a hub that executes ``states`` (one per ``period`` s after a 2 s
    still start), moving by ``edges[label]`` (body frame; plus a random ``SPREAD``: no two
    transitions are alike) in the 0.25 s after each state
    boundary; frames at 31.25 a second with dropped ones, the 6 markers in column order
    ``perm``."""
    rng = np.random.default_rng(seed)
    slots = len(states)
    t = 3.0 + np.cumsum(rng.choice([0.032, 0.064], p=[0.85, 0.15], size=3000))
    t0 = t[0] + 2.0
    t = t[t < t0 + slots * period + 1.5]
    pairs = zip(states, states[1:], strict=False)
    steps = [np.zeros(3)] + [edges[edge_label(a, b, 8) - 1] for a, b in pairs]
    steps = (
        np.array(steps) + rng.normal(0, SPREAD, (len(steps), 3)) * (np.arange(slots) > 0)[:, None]
    )
    poses = [np.array([0.4, 0.3, 0.0])]
    for s in steps:
        poses.append(se2.compose(poses[-1], s))
    poses = np.array(poses)
    k = np.clip(np.floor((t - t0) / period), -1, slots - 1).astype(int)
    phase = np.clip((t - t0 - k * period) / 0.25, 0.0, 1.0)
    phase = np.where(k < 0, 0.0, phase * phase * (3 - 2 * phase))
    step = steps[np.maximum(k, 0)]
    pose = se2.compose(poses[np.maximum(k, 0)], step * phase[:, None])
    lay = ROBOT.markers()
    c, s = np.cos(pose[:, 2])[:, None], np.sin(pose[:, 2])[:, None]
    xy = np.stack([c * lay[:, 0] - s * lay[:, 1], s * lay[:, 0] + c * lay[:, 1]], axis=-1)
    xy = xy + pose[:, None, :2] + rng.normal(0, 0.00005, (len(t), 6, 2))
    px = xy[:, perm if perm is not None else rng.permutation(6)] * 1000.0
    tracking = np.zeros((len(t), 42))
    tracking[:, :18] = np.concatenate([px, np.zeros((len(t), 6, 1))], axis=2).reshape(len(t), 18)
    meta = {"surface": surface, "mm_per_px": 1.0, "kind": "euler_tour", "state_order_row": row}
    np.savez(path, tracking=tracking, t=t, meta=json.dumps(meta))
    return path


@pytest.fixture(scope="module")
def synthetic(tmp_path_factory):
    d = tmp_path_factory.mktemp("tours")
    rng = np.random.default_rng(3)
    edges = rng.uniform([-0.008, -0.008, -0.12], [0.008, 0.008, 0.12], size=(56, 3))
    rows = [euler_circuit(seed, 8) for seed in range(3)]
    np.savez(d / "state_orders.npz", state_orders=np.array(rows))
    files = [
        _tour_file(d / f"euler_{r + 1}.npz", rows[r], edges, p, r, row=r + 1)
        for r, p in enumerate((0.551, 0.556, 0.560))
    ]
    return d, files, edges


def test_synthetic_tours_give_their_56_edges(synthetic):
    d, files, edges = synthetic
    prim, _ = learn_marker_tours(files, d / "state_orders.npz", ROBOT)
    assert (prim.n_states, prim.robot, prim.surface) == (8, "terresoro3", "sim")
    assert (prim.n == 3).all()
    assert (np.abs(prim.mean - edges) < 4 * SPREAD / math.sqrt(3)).all()
    r = prim.provenance["agreement"]
    assert r["edges_trusted"] == 56 and r["outliers"] == []
    assert min(r["axis_agreement"].values()) > 0.99
    clocks = prim.provenance["clock_s"]
    np.testing.assert_allclose(clocks, [0.551, 0.556, 0.560], atol=0.001)


def test_two_surfaces_in_one_call_are_refused(synthetic, tmp_path):
    d, files, edges = synthetic
    other = _tour_file(tmp_path / "euler_9.npz", euler_circuit(0, 8), edges, 0.55, 9, "carpet")
    with pytest.raises(LearnError, match="different surfaces.*carpet: .*euler_9.npz; sim: "):
        learn_marker_tours([files[0], other], d / "state_orders.npz", ROBOT)


def test_a_marker_file_with_four_limbs_is_refused(synthetic):
    _, files, _ = synthetic
    with pytest.raises(LearnError, match=r"euler_1.npz: a marker tracking file .* give --limbs 3"):
        check_robot_file(files[0], load_robot("terresoro4"))


def test_the_report_names_an_outlier_trial():
    rng = np.random.default_rng(0)
    truth = rng.normal(0, 0.01, (56, 3))
    s = truth + rng.normal(0, 0.001, (4, 56, 3))
    s[3] = rng.normal(0, 0.01, (56, 3))  # another robot's trial
    trials = [
        {"source": f"t{k}", "used": k != 3, "reason": "x" if k == 3 else ""} for k in range(4)
    ]
    p = Primitives.from_samples(s[:3], trials, robot="terresoro3", surface="mat")
    p.all_samples = s
    r = surface_report(p)
    assert r["outliers"] == ["t3"] and r["edges_trusted"] == 56
    assert all(v > 0.95 for v in r["axis_agreement"].values())
    s2 = s[:3].copy()
    s2[1:, 5] = np.nan  # one trial left on edge 6
    r = surface_report(Primitives.from_samples(s2, trials[:3], robot="terresoro3"))
    assert r["edges_trusted"] == 55
    assert r["untrusted_edges"][0]["from"] == 1 and r["untrusted_edges"][0]["n"] == 1


# -- prediction --------------------------------------------------------------------------------


def test_the_prediction_composes_the_cycle_in_se2():
    rng = np.random.default_rng(1)
    mean = rng.normal(0, 0.01, (56, 3))
    p = Primitives(mean, np.zeros((56, 3, 3)), np.full(56, 5), robot="terresoro3")
    states = (3, 4, 2, 6)
    assert gait_edges(states, 8)[0] == edge_label(6, 3, 8) - 1
    want = np.zeros(3)
    for a, b in [(6, 3), (3, 4), (4, 2), (2, 6)]:
        want = se2.compose(want, mean[edge_label(a, b, 8) - 1])
    got, cov = predict_gait(p, states)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.allclose(cov, 0)
    cycles = rng.normal(want, 0.001, (40, 3))
    run = GaitCycles("x.npz", "mat", "E", states, cycles, 0.55, 0.0)
    (row,) = prediction_table([run], {"mat": p})
    assert row.own and row.cycles == 40
    np.testing.assert_allclose(row.error, want - cycles.mean(axis=0))
    p.n[edge_label(2, 6, 8) - 1] = 0
    with pytest.raises(ValueError, match="edge 2 -> 6 of gait"):
        predict_gait(p, states)


# -- the real files ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def tables():
    _need_data()
    return {
        s: learn_marker_tours(sorted((TOURS / s).glob("euler_*.npz")), ORDERS, ROBOT)[0]
        for s in ("black_mat", "whiteboard", "carpet")
    }


@pytest.mark.slow  # learns the three surfaces (~2-5 s, once per module)
def test_every_surface_gives_its_56_edges(tables):
    for s, p in tables.items():
        r = p.provenance["agreement"]
        assert p.surface == s and p.n_states == 8
        assert r["edges_trusted"] == 56, f"{s}: {r['untrusted_edges']}"
        assert r["outliers"] == [], s
        # The README: trials agree at a median per-axis correlation of about 0.75-0.94.
        assert min(r["axis_agreement"].values()) > 0.7, s


@pytest.mark.slow  # learns the three surfaces (~2-5 s, once per module)
def test_carpet_differs_from_the_mat_beyond_the_trial_noise(tables):
    mat, carpet = tables["black_mat"], tables["carpet"]

    def z(a, b):  # per edge and axis: difference of the means in standard errors
        va = np.diagonal(a.cov, axis1=1, axis2=2) / a.n[:, None]
        vb = np.diagonal(b.cov, axis1=1, axis2=2) / b.n[:, None]
        return np.abs(a.mean - b.mean) / np.sqrt(va + vb)

    # Two mat trials agree: their samples correlate per axis as trials of one surface do.
    pair = mat.provenance["agreement"]["pairs"][0]
    assert min(pair[k] for k in ("dx", "dy", "dtheta")) > 0.7, pair
    # The mat split in two halves of its trials: the halves differ within their noise.
    s = mat.samples
    half_a, half_b = Primitives.from_samples(s[:2]), Primitives.from_samples(s[2:])
    assert np.nanmedian(z(half_a, half_b)) < 1.5
    # Carpet against the mat: far beyond it, and the translations no longer correlate.
    assert np.nanmedian(z(mat, carpet)[:, :2]) > 2.5
    for k in (0, 1):
        assert np.corrcoef(mat.mean[:, k], carpet.mean[:, k])[0, 1] < 0.5


@pytest.mark.slow  # learns the three surfaces (~2-5 s, once per module)
def test_permuting_the_marker_columns_gives_the_same_table(tables, tmp_path):
    files = []
    for f in sorted((TOURS / "whiteboard").glob("euler_*.npz")):
        with np.load(f) as d:
            a, t, meta = d["tracking"].copy(), d["t"], str(d["meta"])
        perm = [4, 0, 5, 2, 1, 3]
        a[:, :18] = a[:, :18].reshape(len(a), 6, 3)[:, perm].reshape(len(a), 18)
        np.savez(tmp_path / f.name, tracking=a, t=t, meta=meta)
        files.append(tmp_path / f.name)
    p, _ = learn_marker_tours(files, ORDERS, ROBOT)
    ref = tables["whiteboard"]
    np.testing.assert_array_equal(p.n, ref.n)
    np.testing.assert_allclose(p.mean, ref.mean, atol=1e-9)


@pytest.mark.slow  # learns the three surfaces (~2-5 s, once per module)
def test_the_shipped_models_are_what_learning_gives(tables):
    from support import ROOT

    from common.primitives import load_primitives

    for s, p in tables.items():
        m = load_primitives(ROOT / f"agents/sim/models/terresoro3_{s}.json")
        assert (m.robot, m.surface, m.n_edges) == ("terresoro3", s, 56)
        np.testing.assert_allclose(m.mean, p.mean, atol=1e-12)
        np.testing.assert_array_equal(m.n, p.n)


def _args(**kw):
    base = dict(recordings=[], euler_npz=None, state_orders=None, mm_per_px=None, poses="auto",
                keep_all=False, out=None, png=None, json=False, compare=None, compare_drop=[])  # fmt: skip
    return argparse.Namespace(**(base | kw))


def test_limbs_3_on_a_four_limb_raw_file_is_refused(capsys):
    four = REFERENCE / "euler_tours/euler_1.npz"
    if not four.exists():
        pytest.skip(f"four-limb reference data not found under {REFERENCE}")
    rc = learn_main(_args(euler_npz=[str(four)], state_orders=str(ORDERS)), ROBOT)
    assert rc == 2
    err = capsys.readouterr().err
    assert "euler_1.npz: a four-limb raw tracking file" in err and "drop --limbs 3" in err


def test_the_learn_json_is_the_table_with_its_report(synthetic, capsys):
    d, files, _ = synthetic
    args = _args(euler_npz=[str(f) for f in files], state_orders=str(d / "state_orders.npz"),
                 json=True)  # fmt: skip
    assert learn_main(args, ROBOT) == 0
    out, err = capsys.readouterr()
    doc = json.loads(out)
    assert doc["states"] == 8 and doc["robot"] == "terresoro3" and doc["surface"] == "sim"
    assert len(doc["edges"]) == 56
    assert doc["provenance"]["agreement"]["edges_trusted"] == 56
    assert "surface sim: 56 of 56 edges trusted" in err


def test_characterize_json_has_the_issues_layout(capsys):
    run = THREE / "gait_runs/carpet/gait_A_L.npz"
    if not run.exists():
        pytest.skip(f"three-limb reference data not found under {THREE}")
    args = argparse.Namespace(gait_npz=[str(run)], json=True)
    assert characterize_runs_main(args, ROBOT) == 0
    doc = json.loads(capsys.readouterr().out)
    assert list(doc) == ["runs"] and len(doc["runs"]) == 1
    r = doc["runs"][0]
    assert tuple(r) == RUN_KEYS
    assert r["source"] == str(run) and r["states"] == [6, 3] and r["cycles"] == 60
    assert len(r["mean"]) == 3 and np.shape(r["cov"]) == (3, 3)
    assert np.shape(r["per_cycle"]) == (60, 3)
    np.testing.assert_allclose(np.mean(r["per_cycle"], axis=0), r["mean"])
    # The README: gait A goes about twice as far per cycle on carpet as on the mat, and turns.
    assert math.hypot(*r["mean"][:2]) > 0.012 and abs(r["mean"][2]) > 0.05
    assert characterize_runs_main(args, load_robot("terresoro4")) == 2
    assert "give --limbs 3" in capsys.readouterr().err


@pytest.mark.slow  # learns the three surfaces (~2-5 s, once per module)
def test_each_surface_predicts_gait_a_best_on_its_own(tables):
    from agents.gaits.gait_cycles import gait_cycles

    runs = [gait_cycles(THREE / f"gait_runs/{s}/gait_A_L.npz", ROBOT) for s in tables]
    preds = prediction_table(runs, tables)
    for s in ("black_mat", "carpet"):
        own = [p for p in preds if p.run_surface == s and p.own][0]
        other = [p for p in preds if p.run_surface == s and not p.own]
        # Carpet's A is predicted from carpet, the mat's from the mat (or the similar
        # whiteboard), not from the other floor: 5.9 mm against 22.6 mm on carpet.
        far = [p for p in other if {p.table_surface, s} == {"black_mat", "carpet"}][0]
        assert own.translation_error < far.translation_error / 2, (s, own, far)


def test_the_cli_takes_limbs_or_robot_kind(synthetic, capsys, tmp_path):
    from agents.cli import main

    d, files, _ = synthetic
    common = ["gaits", "learn", "--euler-npz", *map(str, files), "--state-orders",
              str(d / "state_orders.npz")]  # fmt: skip
    out = tmp_path / "p.json"
    assert main([*common, "--robot-kind", "terresoro3", "-o", str(out)]) == 0
    by_kind = json.loads(out.read_text())
    assert main([*common, "--limbs", "3", "-o", str(out)]) == 0
    assert json.loads(out.read_text())["edges"] == by_kind["edges"]
    capsys.readouterr()
    assert main([*common, "--limbs", "4", "--robot-kind", "terresoro3"]) == 2
    assert "--limbs 4 but --robot-kind terresoro3 has 3 limbs" in capsys.readouterr().err
    assert main([*common, "--limbs", "5"]) == 2
    assert "no shipped robot has 5 limbs" in capsys.readouterr().err
    assert main(common) == 2  # the default robot has four limbs
    assert "give --limbs 3" in capsys.readouterr().err


def test_characterize_needs_a_gait_or_runs(capsys):
    from agents.cli import main

    assert main(["gaits", "characterize"]) == 2
    assert "--gait NAME is required (or --gait-npz FILE...)" in capsys.readouterr().err


def test_mm_per_px_overrides_the_files_scale(synthetic, tmp_path):
    d, files, edges = synthetic
    wrong = []
    for f in files:  # the same pixels, a file that says 3 mm a pixel (they are 1 mm)
        with np.load(f) as z:
            meta = json.loads(str(z["meta"])) | {"mm_per_px": 3.0}
            np.savez(tmp_path / f.name, tracking=z["tracking"], t=z["t"], meta=json.dumps(meta))
        wrong.append(tmp_path / f.name)
    ref, _ = learn_marker_tours(files, d / "state_orders.npz", ROBOT)
    p, _ = learn_marker_tours(wrong, d / "state_orders.npz", ROBOT, mm_per_px=1.0)
    assert p.provenance["mm_per_px"] == [1.0]
    np.testing.assert_allclose(p.mean, ref.mean, atol=1e-12)
    with pytest.raises(LearnError, match="--mm-per-px must be > 0"):
        learn_marker_tours(files, d / "state_orders.npz", ROBOT, mm_per_px=0.0)
