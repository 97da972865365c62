"""Gait synthesis: the BILP against exhaustive enumeration, valid cuts, predictions, errors."""

from __future__ import annotations

import itertools
import json
import math
import subprocess

import numpy as np
import pytest
from support import ROOT, terresoro_cmd

from agents.gaits.bilp import BilpError, cycles_of, solve_cycle, subtour_cuts
from agents.gaits.library_file import read_record
from agents.gaits.synthesis import (
    SynthesisError,
    Weights,
    cycle_edges,
    predict_cycle,
    rotate_limbs,
    synthesize,
)
from common import se2
from common.gaits import load_library
from common.primitives import N_EDGES, Primitives, edge_label


def simple_cycles(states, max_len):
    """Every simple cycle on ``states`` with 2..max_len states, each once (lowest first)."""
    out = []
    for k in range(2, max_len + 1):
        for sub in itertools.combinations(sorted(states), k):
            first, rest = sub[0], sub[1:]
            out += [[first, *perm] for perm in itertools.permutations(rest)]
    return out


def random_primitives(rng, subset, trials=4) -> Primitives:
    """Random edge motions on the edges among ``subset`` (1-based); the rest unmeasured."""
    mean = np.zeros((N_EDGES, 3))
    mean[:, :2] = rng.normal(0.0, 0.006, (N_EDGES, 2))
    mean[:, 2] = rng.normal(0.02, 0.06, N_EDGES)
    spread = rng.uniform(0.3, 1.5, (N_EDGES, 1)) * np.array([0.002, 0.002, 0.02])
    s = mean + spread * rng.standard_normal((trials, N_EDGES, 3))
    inside = np.zeros(N_EDGES, dtype=bool)
    for i, j in itertools.permutations(subset, 2):
        inside[edge_label(i, j) - 1] = True
    s[:, ~inside] = np.nan
    return Primitives.from_samples(s)


def _objectives(prims, w):
    """Per candidate objective of every direction and rotation sense, by enumeration."""
    P = prims.mean[:, :2].T * 100
    th = prims.mean[:, 2]
    sp = (prims.cov[:, 0, 0] + prims.cov[:, 1, 1]) * 1e4
    st = prims.cov[:, 2, 2]
    return P, th, sp, st


@pytest.mark.parametrize("seed", range(12))
def test_synthesis_matches_exhaustive_enumeration_of_cycles(seed):
    # The instance is restricted to 5 of the 16 states (every edge leaving that set is
    # unmeasured, so the BILP may not use it): every cycle it can choose then has at most
    # 5 states, and enumerating the 84 simple cycles on those 5 states is exhaustive.
    # The 5 states are closed under rotating the limb bits (state 1 or 16 and one orbit of
    # four), so that T2..T4 exist too.
    rng = np.random.default_rng(seed)
    orbits = ([2, 3, 5, 9], [4, 7, 10, 13], [8, 12, 14, 15])
    subset = sorted([int(rng.choice([1, 16]))] + orbits[seed % 3])
    prims = random_primitives(rng, subset)
    w = Weights(gamma_t=float(rng.choice([0.05, 0.3, 1.0])), gamma_theta=0.2, eps_theta_deg=12.0)
    w.eps_p_cm = 1.5
    P, th, sp, st = _objectives(prims, w)
    cands = simple_cycles(subset, 5)
    assert len(cands) == 84
    res = synthesize(prims, w)
    solved = {g.name: g for g in res.gaits}
    for phi_deg in w.directions_deg:
        phi = math.radians(phi_deg)
        best = math.inf
        for cyc in cands:
            e = cycle_edges(cyc)
            if abs(th[e].sum()) <= math.radians(w.eps_theta_deg) + 1e-9:
                c = -w.alpha_t * (math.cos(phi) * P[0, e] + math.sin(phi) * P[1, e])
                best = min(best, float((c + w.beta_t * sp[e] + w.gamma_t).sum()))
        g = solved[f"trans{phi_deg:03.0f}"]
        assert g.objective == pytest.approx(best, abs=1e-6), (phi_deg, g.states)
        assert set(g.states) <= set(subset) and len(set(g.states)) == len(g.states)
    for name, a in (("rot_ccw", -w.alpha_theta), ("rot_cw", w.alpha_theta)):
        best = math.inf
        for cyc in cands:
            e = cycle_edges(cyc)
            if np.all(np.abs(P[:, e].sum(axis=1)) <= w.eps_p_cm + 1e-9):
                best = min(best, float((a * th[e] + w.beta_theta * st[e] + w.gamma_theta).sum()))
        assert solved[name].objective == pytest.approx(best, abs=1e-6)


def _disjoint_cycles(rng, states, sizes):
    perm = [int(v) for v in rng.permutation(states)]
    out, k = [], 0
    for n in sizes:
        out.append(perm[k : k + n])
        k += n
    return out


def test_subtour_cuts_remove_the_multi_cycle_solution_and_never_a_single_cycle():
    tails = np.array([i for i in range(16) for j in range(16) if i != j])
    heads = np.array([j for i in range(16) for j in range(16) if i != j])
    index = {(int(t), int(h)): k for k, (t, h) in enumerate(zip(tails, heads, strict=True))}

    def z_of(cycles):
        z = np.zeros(len(tails))
        for c in cycles:
            for a, b in zip(c, c[1:] + c[:1], strict=True):
                z[index[(a, b)]] = 1.0
        return z

    rng = np.random.default_rng(3)
    pool = list(range(7))
    singles = [z_of([c]) for c in simple_cycles(pool, 7)]  # all 1,957 cycles on 7 states
    singles += [
        z_of([[int(v) for v in rng.permutation(16)[: rng.integers(2, 17)]]]) for _ in range(500)
    ]
    for sizes in ([2, 2], [2, 3], [3, 4], [2, 2, 3], [2, 5]):
        cyc = _disjoint_cycles(rng, pool, sizes)
        z = z_of(cyc)
        edges = cycles_of(np.flatnonzero(z), tails, heads)
        assert len(edges) == len(sizes)
        cuts = np.array(subtour_cuts(edges, tails, heads, 16))
        assert np.all(cuts @ z < -1 + 1e-9)  # every cut removes this solution
        lhs = cuts @ np.array(singles).T
        assert lhs.min() >= -1 - 1e-9  # ... and keeps every single cycle


def test_bilp_needs_cuts_on_a_two_triangle_instance():
    # Two cheap 2-cycles (0 1) and (2 3) and an expensive link between them: without cuts
    # the optimum is both 2-cycles; the single-cycle optimum is one of them alone.
    n = 4
    tails = np.array([i for i in range(n) for j in range(n) if i != j])
    heads = np.array([j for i in range(n) for j in range(n) if i != j])
    cost = np.full(len(tails), 5.0)
    for a, b, c in ((0, 1, -3.0), (1, 0, -3.0), (2, 3, -2.0), (3, 2, -2.5)):
        cost[(tails == a) & (heads == b)] = c
    sol = solve_cycle(cost, tails, heads, n)
    assert sorted(sol.states) == [0, 1] and sol.objective == pytest.approx(-6.0)
    assert sol.cuts > 0 and sol.solves == 2


def test_prediction_is_the_se2_product_with_first_order_covariance():
    rng = np.random.default_rng(5)
    means = np.array([[0.01, 0.004, 0.3], [0.006, -0.008, 0.5], [-0.004, 0.01, -0.2]])
    covs = np.array(
        [np.diag([4e-6, 1e-6, 2e-4]), np.diag([1e-6, 3e-6, 1e-4]), np.diag([2e-6, 2e-6, 3e-4])]
    )
    g, cov = predict_cycle(means, covs, [0, 1, 2])
    exact = se2.compose(se2.compose(means[0], means[1]), means[2])
    assert np.allclose(g, exact)
    n = 40000
    draws = [rng.multivariate_normal(means[k], covs[k], n) for k in range(3)]
    mc = se2.compose(se2.compose(draws[0], draws[1]), draws[2])
    emp = np.cov(mc, rowvar=False)
    assert np.allclose(np.diag(emp), np.diag(cov), rtol=0.1)


def test_symmetric_gaits_rotate_limb_bits_as_the_published_library_does():
    lib = load_library("published")
    g = lib["G"].states
    assert [tuple(rotate_limbs(g, k)) for k in (1, 2, 3)] == [lib[n].states for n in "IJK"]


def test_bad_inputs_give_clear_errors():
    tails = np.array([0, 1, 1, 2, 2, 0])
    heads = np.array([1, 0, 2, 1, 0, 2])
    with pytest.raises(BilpError, match=r"cost\[2\] is nan"):
        solve_cycle([1, 1, np.nan, 1, 1, 1], tails, heads, 3)
    with pytest.raises(BilpError, match=r"shape \(6,\)"):
        solve_cycle([1, 1, 1], tails, heads, 3)
    with pytest.raises(BilpError, match="turn: no single cycle satisfies the bounds"):
        solve_cycle(np.ones(6), tails, heads, 3, A=np.ones((1, 6)), lo=[-1], hi=[1], what="turn")
    with pytest.raises(BilpError, match="invalid"):
        solve_cycle(np.ones(6), tails, heads, 3, A=np.ones((1, 6)), lo=[1], hi=[-1])
    rng = np.random.default_rng(0)
    prims = random_primitives(rng, [1, 2, 3, 4])
    with pytest.raises(
        SynthesisError, match="translation gait for direction 0 deg: no single cycle"
    ):
        synthesize(prims, Weights(eps_theta_deg=0.0, directions_deg=[0.0]))
    with pytest.raises(SynthesisError, match="alpha_t must be finite"):
        synthesize(prims, Weights(alpha_t=math.nan))
    bad = Primitives(prims.mean, prims.cov.copy(), prims.n)
    e = edge_label(1, 2) - 1
    bad.cov[e] = np.nan
    with pytest.raises(SynthesisError, match="edge 1 -> 2: measured 4 times but its variance"):
        synthesize(bad)


@pytest.mark.system
def test_synthesize_command_prints_json_alone_and_writes_a_loadable_library(tmp_path, reference):
    out = tmp_path / "lib.toml"
    r = subprocess.run(
        terresoro_cmd(
            "gaits", "synthesize", "--primitives", str(reference / "motion_primitives.npz"),
            "--drop-trial", "3", "-o", str(out), "--json", "--set", "synthesis.gamma_t=0.8",
            "--png", str(tmp_path / "synth.png"),
        ),
        capture_output=True, text=True, timeout=120, cwd=ROOT,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    names = [g["name"] for g in doc["gaits"]]
    assert names[:8] == [f"trans{d:03d}" for d in range(0, 360, 45)]
    assert names[8:] == ["rot_ccw", "rot_cw", "T2", "T3", "T4"]
    labels = {g["label"]: g for g in doc["gaits"] if g["label"]}
    assert sorted(labels) == ["R", "T1", "T2", "T3", "T4"]
    assert labels["R"]["kind"] == "rotation" and "alpha_theta" in labels["R"]
    assert all(len(g["predicted"]["mean"]) == 3 for g in doc["gaits"])
    for g in doc["gaits"]:
        extra = "direction_deg" if g["kind"] == "translation" else "alpha_theta"
        assert set(g) == {"name", "kind", "states", extra, "objective", "predicted", "label"}
    assert "wrote" in r.stderr
    png = (tmp_path / "synth.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20000
    lib = load_library(out)
    assert lib.rotation.states == tuple(labels["R"]["states"])
    assert lib["T1"].mean == pytest.approx(labels["T1"]["predicted"]["mean"])
    rec = read_record(out)
    assert rec["weights"]["gamma_t"] == 0.8
    assert [g["name"] for g in rec["solved"]] == names
    assert all(g["source"] == "BILP" and g["solves"] >= 1 for g in rec["solved"][:10])
    assert [t["used"] for t in rec["provenance"]["trials"]] == [True, True, False, True, True]


@pytest.mark.system
def test_synthesize_command_refuses_a_bad_file(tmp_path):
    bad = tmp_path / "p.npz"
    np.savez(bad, primitives=np.zeros((3, 10, 3)))
    r = subprocess.run(
        terresoro_cmd("gaits", "synthesize", "--primitives", str(bad), "-o", str(tmp_path / "l.toml")),
        capture_output=True, text=True, timeout=60, cwd=ROOT,
    )  # fmt: skip
    assert r.returncode == 2
    assert str(bad) in r.stderr and "(trials, 240, 3)" in r.stderr
    assert not (tmp_path / "l.toml").exists()


def test_long_gaits_need_cuts_and_warn_where_se2_and_linear_sums_differ(reference):
    # gamma 0.1 on the reference primitives: the rotation optimum is a long cycle found only
    # after subtour cuts, and its SE(2) motion is far from the small-angle linear sum.
    from common.primitives import load_reference_npz

    prims = load_reference_npz(reference / "motion_primitives.npz", drop_trials=(2,))
    w = Weights(gamma_t=0.1, gamma_theta=0.1, directions_deg=[90.0])
    res = synthesize(prims, w)
    r = res.by_label("R")
    assert len(r.states) >= 10 and r.cuts > 0
    assert np.all(np.abs(r.linear[:2]) <= w.eps_p_cm / 100 + 1e-12)
    assert np.hypot(*(r.mean[:2] - r.linear[:2])) > 0.005
    assert any(msg.startswith(f"R {r.states}") for msg in res.warnings)
    assert r.mean[2] == pytest.approx(r.linear[2])  # rotations add up exactly in SE(2)


def test_synthesize_reads_a_learned_primitives_file_in_process(tmp_path, capsys):
    from agents.cli import main

    rng = np.random.default_rng(11)
    src = tmp_path / "learned.json"
    random_primitives(rng, [1, 2, 3, 5, 9]).save(src)
    out = tmp_path / "lib.toml"
    assert main(["gaits", "synthesize", "--primitives", str(src), "-o", str(out),
                 "--set", "synthesis.eps_theta_deg=12", "--set", "synthesis.eps_p_cm=1.5"]) == 0  # fmt: skip
    text = capsys.readouterr()
    assert "T1" in text.out and "edges measured fewer than 2 times are not used" in text.err
    assert {g.label for g in load_library(out)} == {"R", "T1", "T2", "T3", "T4"}
    assert main(["gaits", "synthesize", "--primitives", str(src), "--drop-trial", "1"]) == 2
    assert "--drop-trial and --drop-outliers apply to .npz files only" in capsys.readouterr().err
