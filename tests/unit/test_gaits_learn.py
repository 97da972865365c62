"""Learning edge weights: from state-stamped recordings (real MCAP files written here), from
synthetic raw tracking with an extra held slot and a skipped transition, and from the five
real reference runs; bad inputs give clear errors."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from support import ROOT, terresoro_cmd

from agents.gaits.euler import euler_circuit
from agents.gaits.learn import LearnError, Trial, learn
from agents.gaits.learn_command import learn_recordings
from agents.gaits.raw_tours import Candidate, learn_raw, load_state_orders, run_from_tracking
from agents.gaits.segment import SegmentError, StateChange, edge_samples, poses_before
from agents.gaits.synthetic import random_edges, raw_tracking, stamped_tour, tour_messages
from agents.recorder.log_writer import LogWriter
from common.messages import Pose
from common.primitives import N_EDGES, edge_label, load_primitives

MM_PER_PX = 2.426


def write_tour_mcap(path, tours, edges, **kw):
    """A real MCAP file like `terresoro gaits tour` records (see tour_messages)."""
    msgs, drawn = tour_messages(tours, edges, **kw)
    log = LogWriter(path)
    for key, msg, when in msgs:
        log.write(key, msg.encode(), when)
    log.close()
    return drawn


def test_learning_recovers_known_edges_from_recorded_tours(tmp_path):
    edges = random_edges(3)
    tours = [euler_circuit(s) for s in range(4)]
    path = tmp_path / "tours.mcap"
    drawn = write_tour_mcap(path, tours, edges)
    prim = learn_recordings([path], say=lambda s: None)
    assert np.all(prim.n == 4)
    # The exact statistics of the drawn samples: mean, and covariance with ddof 1.
    samples = np.full((4, N_EDGES, 3), np.nan)
    for r, states in enumerate(tours):
        for k, (i, j) in enumerate(zip(states, states[1:], strict=False)):
            samples[r, edge_label(i, j) - 1] = drawn[r][k]
    np.testing.assert_allclose(prim.mean, samples.mean(axis=0), atol=2e-6)
    e = edge_label(3, 15) - 1
    np.testing.assert_allclose(prim.cov[e], np.cov(samples[:, e], rowvar=False, ddof=1), atol=1e-7)
    assert [t["used"] for t in prim.trials] == [True] * 4
    # Near the edges' true means (4 trials, noise 0.3 mm / 0.005 rad).
    assert np.abs(prim.mean - edges).max(axis=0).tolist() < [1.5e-3, 1.5e-3, 0.025]


def test_a_disagreeing_trial_is_reported_and_left_out_unless_kept(tmp_path):
    edges = random_edges(4)
    tours = [euler_circuit(s) for s in range(4)]
    path = tmp_path / "tours.mcap"
    write_tour_mcap(path, tours, edges)
    other = tmp_path / "other.mcap"  # a fifth tour, of another robot: unrelated edges
    write_tour_mcap(other, [euler_circuit(9)], random_edges(99), prefix="robotB-")
    prim = learn_recordings([path, other], say=lambda s: None)
    report = {t["source"]: t for t in prim.trials}
    bad = report["robotB-tour1"]
    assert not bad["used"] and "disagrees" in bad["reason"] and bad["agreement"] < 0.5
    assert all(t["used"] for k, t in report.items() if k != "robotB-tour1")
    assert np.all(prim.n == 4)
    kept = learn_recordings([path, other], keep_all=True, say=lambda s: None)
    assert np.all(kept.n == 5)
    assert "kept" in {t["source"]: t for t in kept.trials}["robotB-tour1"]["reason"]


@pytest.mark.system
def test_learn_from_sim_truth_and_cli_json_is_alone_on_stdout(tmp_path):
    edges = random_edges(5)
    path = tmp_path / "truth.mcap"
    write_tour_mcap(path, [euler_circuit(1), euler_circuit(2)], edges, topic="sim/truth")
    out = tmp_path / "prim.json"
    res = subprocess.run(
        terresoro_cmd("gaits", "learn", str(path), "--json", "-o", str(out)),
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)  # nothing else on stdout
    assert len(doc["edges"]) == 240 and {"from", "to", "mean", "cov", "n"} <= set(doc["edges"][0])
    assert [t["source"] for t in doc["trials"]] == ["tour1", "tour2"]
    assert "sim/truth" in res.stderr and "learned 240 of 240 edges" in res.stderr
    assert load_primitives(out).n.tolist() == [2] * 240


def test_a_tour_cut_short_gives_only_its_completed_edges(tmp_path):
    edges = random_edges(6)
    states = euler_circuit(0)
    t, g, change, _ = stamped_tour(states, edges)
    changes = [
        StateChange(tc, "tour1", 1, "state", s, k, True)
        for k, (tc, s) in enumerate(zip(change[:51], states[:51], strict=True))
    ]
    changes.append(StateChange(change[50] + 0.2, "tour1", 1, "error", 0, -1, True))
    samples = edge_samples(t, g, changes)
    # States 0..50 began; the one begun last never completed: edges 1..49.
    assert [s.index for s in samples] == list(range(1, 50))


@pytest.mark.system
def test_bad_inputs_give_clear_errors(tmp_path):
    edges = random_edges(7)
    t, g, change, _ = stamped_tour(euler_circuit(0), edges)
    g_bad = g.copy()
    g_bad[10, 1] = np.nan
    with pytest.raises(SegmentError, match="pose 10 .* not finite"):
        poses_before(t, g_bad, [t[20]])
    with pytest.raises(SegmentError, match=r"poses must be \(n, 3\)"):
        poses_before(t, g[:, :2], [t[20]])
    with pytest.raises(SegmentError, match="no state changes"):
        edge_samples(t, g, [StateChange(t[5], "x", 1, "done")])
    with pytest.raises(LearnError, match=r"must be \(240, 3\)"):
        Trial("t", np.zeros((239, 3)))
    half = np.full((N_EDGES, 3), np.nan)
    half[4, 0] = 1.0
    with pytest.raises(LearnError, match="edge label 5 has a partly missing sample"):
        Trial("t", half)
    with pytest.raises(LearnError, match="no trials"):
        learn([])
    # A recording with poses but no state changes: refused, with the file named.
    path = tmp_path / "no_states.mcap"
    log = LogWriter(path)
    for k in range(10):
        log.write("terresoro/r1/pose", Pose(x=0, y=0, theta=0, stamp=1e9 + k).encode(), 1e9 + k)
    log.close()
    res = subprocess.run(
        terresoro_cmd("gaits", "learn", str(path)), cwd=ROOT, capture_output=True, text=True,
        timeout=60,
    )  # fmt: skip
    assert res.returncode == 2 and str(path) in res.stderr and "no state changes" in res.stderr
    res = subprocess.run(
        terresoro_cmd("gaits", "learn", str(tmp_path / "missing.mcap")), cwd=ROOT,
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert res.returncode == 2 and "no such file" in res.stderr
    npz = tmp_path / "bad.npz"
    np.savez(npz, all_pt=np.zeros((500, 47)))
    with pytest.raises(LearnError, match=r"must be \(frames, 48\)"):
        from agents.gaits.raw_tours import load_tracking

        load_tracking(npz)
    a = raw_tracking(euler_circuit(0), edges, MM_PER_PX)[0]
    a[700, 4] = np.nan
    np.savez(npz, all_pt=a)
    with pytest.raises(LearnError, match="frame 700 has NaN"):
        load_tracking(npz)
    np.savez(npz, orders=np.ones((2, 241), dtype=int))
    with pytest.raises(LearnError, match="not an Euler tour"):
        load_state_orders(npz)


def test_raw_tracking_with_an_extra_slot_and_a_skip_costs_only_the_damaged_edges():
    edges = random_edges(8)
    tours = [euler_circuit(s) for s in range(5)]
    runs, drawn = [], []
    damaged = {1: dict(holds=(50,), skips=(120,))}
    for r in range(3):
        a, d = raw_tracking(
            tours[r], edges, MM_PER_PX, seed=r, lead_slots=9 + 2 * r, **damaged.get(r, {})
        )
        runs.append(run_from_tracking(a, MM_PER_PX, f"run{r}"))
        drawn.append(d)
    # Candidates in another order than the runs, with two tours nobody ran.
    cands = [Candidate(f"orders[{k}]", tuple(tours[k])) for k in (4, 2, 0, 3, 1)]
    trials, als = learn_raw(runs, cands)
    assert [t.info["order"] for t in trials] == ["orders[0]", "orders[1]", "orders[2]"]
    assert (als[1].holds, als[1].skips) == (1, 1) and als[1].held_after == [50]
    # The skip of state 120 removed edges 120 and 121; nothing else is lost.
    assert trials[1].info["untrusted_positions"] == [120, 121]
    assert trials[0].info["trusted"] == trials[2].info["trusted"] == 240
    for r, tr in enumerate(trials):
        lab = cands[[c.name for c in cands].index(tr.info["order"])].labels
        got = tr.samples[lab]
        ok = np.isfinite(got).all(axis=1)
        # Every trusted sample is its own edge's motion (2 frames' pixel noise apart).
        assert np.abs(got[ok] - drawn[r][ok]).max(axis=0).tolist() < [3e-4, 3e-4, 5e-3]
    prim = learn(trials)
    assert prim.n.min() >= 2 and all(t["used"] for t in prim.trials)


def test_a_run_that_began_the_circuit_elsewhere_is_found():
    from agents.gaits.raw_tours import rotated

    edges = random_edges(9)
    tours = [euler_circuit(s) for s in range(3)]
    cands = [Candidate(f"orders[{k}]", tuple(t)) for k, t in enumerate(tours)]
    executed = [list(tours[0]), list(tours[1]), list(rotated(cands[2], 100).states)]
    runs = [
        run_from_tracking(raw_tracking(t, edges, MM_PER_PX, seed=r)[0], MM_PER_PX, f"run{r}")
        for r, t in enumerate(executed)
    ]
    trials, _ = learn_raw(runs, cands)
    assert trials[2].info["order"] == "orders[2] from position 100"
    assert trials[2].info["trusted"] == 240


def test_the_five_reference_runs(reference):
    """Each real run matches a row of the published state orders; nearly every edge is
    trusted; the learned table has the kind of the other robot's (another robot and day)."""
    from agents.gaits.learn_command import compare, learn_npz

    files = sorted((reference / "euler_tours").glob("euler_*.npz"))
    prim = learn_npz(files, reference / "euler_tours/state_orders.npz", MM_PER_PX, say=print)
    rows = [t["order"].split(" = ")[0] for t in prim.trials]
    assert rows == [f"state_order[{k}]" for k in range(5)]  # each from the row's first state
    assert not any("from position" in t["order"] for t in prim.trials)
    assert all(t["trusted"] >= 220 and t["used"] for t in prim.trials)
    assert prim.trials[1]["holds"] == 1  # euler_2 holds one extra slot
    ref = load_primitives(reference / "motion_primitives.npz", drop_trials=[2])
    c = compare(prim, ref)
    assert all(c[k]["correlation"] > 0.75 for k in ("dx", "dy", "dtheta")), c
    agreement = [t["agreement"] for t in prim.trials]
    assert min(agreement) > 0.8


@pytest.mark.system
def test_the_reference_table_imports_as_is_and_its_damaged_trial_is_left_out(reference, tmp_path):
    src = reference / "motion_primitives.npz"
    out = tmp_path / "ref.json"
    res = subprocess.run(
        terresoro_cmd("gaits", "learn", str(src), "--json", "-o", str(out)), cwd=ROOT,
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    doc = json.loads(res.stdout)
    used = [t["used"] for t in doc["trials"]]
    assert used == [True, True, False, True, True]  # trial 3 (index 2), as the README says
    assert "disagrees" in doc["trials"][2]["reason"] and "[2]" in doc["trials"][2]["source"]
    raw = np.load(src)["primitives"]
    e = doc["edges"][43]  # label 44: 3 -> 15
    assert (e["from"], e["to"], e["n"]) == (3, 15, 4)
    want = np.delete(raw, 2, axis=0)[:, 43].mean(axis=0) * [0.01, -0.01, -1.0]  # cm -> m, y up
    np.testing.assert_allclose(e["mean"], want, atol=1e-12)
    png = tmp_path / "ref.png"
    kept = subprocess.run(
        terresoro_cmd("gaits", "learn", str(src), "--keep-all", "--json", "--png", str(png)),
        cwd=ROOT,
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert all(t["used"] for t in json.loads(kept.stdout)["trials"])
    import cv2

    img = cv2.imread(str(png))
    assert img is not None and img.shape[1] > 2 * img.shape[0]  # three panels side by side
