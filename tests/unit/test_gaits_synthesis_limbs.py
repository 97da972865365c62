"""Gait synthesis for any number of limbs: the 8-state BILP against every cycle, symmetric
gaits turned by 360/N, a broken limb never curled, the command's robot and surface, and the
authors' gaits predicted beside ours."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from support import REFERENCE

from agents.gaits.authors import compare_with_authors, format_comparison, load_authors_gaits
from agents.gaits.library_file import read_record, save_libraries, save_library
from agents.gaits.synthesis import (
    SynthesisError,
    Weights,
    cycle_edges,
    predict_cycle,
    relaxed_states,
    synthesize,
)
from agents.gaits.synthetic import random_table, symmetric_table, table_with_best_cycle
from common import se2
from common.gaits import GaitError, load_libraries, load_library
from common.robot import load_robot, rotate_limbs, state_bits

THREE = load_robot("terresoro3")


def every_cycle(states):
    """Every simple cycle on ``states`` (each state at most once), lowest state first."""
    out = []
    for k in range(2, len(states) + 1):
        for sub in itertools.combinations(sorted(states), k):
            out += [[sub[0], *perm] for perm in itertools.permutations(sub[1:])]
    return out


def _incidence(prims, cycles) -> np.ndarray:
    """(cycles, m): z of every cycle."""
    z = np.zeros((len(cycles), prims.n_edges))
    for r, c in enumerate(cycles):
        z[r, cycle_edges(c, prims.n_states)] = 1.0
    return z


def _best(z, cost, A=None, bound=None):
    """The lowest cost over the cycles ``z`` whose |A z| is within ``bound`` (exhaustive)."""
    ok = np.ones(len(z), dtype=bool)
    if A is not None:
        ok = np.all(np.abs(z @ np.atleast_2d(A).T) <= np.asarray(bound) + 1e-9, axis=1)
    return float((z @ cost)[ok].min())


def _costs(prims, w: Weights):
    P = prims.mean[:, :2].T * 100
    th = prims.mean[:, 2]
    sp = (prims.cov[:, 0, 0] + prims.cov[:, 1, 1]) * 1e4
    st = prims.cov[:, 2, 2]
    return P, th, sp, st


def _check_against_every_cycle(prims, res, w, states):
    P, th, sp, st = _costs(prims, w)
    z = _incidence(prims, every_cycle(states))
    solved = {g.name: g for g in res.gaits}
    for phi_deg in w.directions_deg:
        phi = math.radians(phi_deg)
        cost = -w.alpha_t * (math.cos(phi) * P[0] + math.sin(phi) * P[1]) + w.beta_t * sp
        best = _best(z, cost + w.gamma_t, th, math.radians(w.eps_theta_deg))
        g = solved[f"trans{phi_deg:03.0f}"]
        assert g.objective == pytest.approx(best, abs=1e-6), (phi_deg, g.states)
    for name, a in (("rot_ccw", -w.alpha_theta), ("rot_cw", w.alpha_theta)):
        cost = a * th + w.beta_theta * st + w.gamma_theta
        best = _best(z, cost, P, [w.eps_p_cm, w.eps_p_cm])
        assert solved[name].objective == pytest.approx(best, abs=1e-6), name
    for g in res.gaits:
        # A valid cycle: every state once at most, every edge measured, on the allowed states.
        assert len(set(g.states)) == len(g.states) >= 2 and set(g.states) <= set(states)
        assert np.all(prims.n[cycle_edges(g.states, prims.n_states)] >= 2)


@pytest.mark.parametrize("seed", range(4))
def test_the_8_state_bilp_is_the_best_of_all_16064_cycles(seed):
    prims = random_table(3, seed)
    w = Weights(eps_theta_deg=8.0, gamma_t=[1.0, 0.3, 0.1, 0.5][seed])
    res = synthesize(prims, w)
    assert len(every_cycle(range(1, 9))) == 16064
    _check_against_every_cycle(prims, res, w, list(range(1, 9)))
    assert res.labels == ["R", "T1", "T2", "T3"] and res.limbs == 3


def test_the_best_cycle_of_a_table_with_a_known_optimum_and_its_predicted_motion():
    for cycle in ([5, 2, 7], [3, 8], [2, 6, 4, 7, 5]):
        prims = table_with_best_cycle(cycle, 3, seed=len(cycle), surface="carpet")
        res = synthesize(prims, Weights(directions_deg=[0.0, 90.0]))
        t1 = res.by_label("T1")
        assert t1.direction_deg == 0.0
        k = t1.states.index(cycle[0])
        assert t1.states[k:] + t1.states[:k] == cycle  # the same cycle, the same sense
        edges = cycle_edges(t1.states, 8)
        mean, cov = predict_cycle(prims.mean, prims.cov, edges)
        np.testing.assert_allclose(t1.mean, mean)
        np.testing.assert_allclose(t1.mean, [0.012 * len(cycle), 0.0, 0.0], atol=1e-12)
        np.testing.assert_allclose(t1.cov, cov)
        assert t1.period == pytest.approx(len(cycle) * 0.55)
        assert t1.to_gait().period == pytest.approx(len(cycle) * 0.55)


def test_symmetric_gaits_of_three_limbs_are_limb_rotations_pointing_120_and_240_deg_away(tmp_path):
    for seed in range(3):
        prims = symmetric_table(3, seed, surface="whiteboard")
        res = synthesize(prims)
        t1 = res.by_label("T1")
        heading = math.atan2(t1.mean[1], t1.mean[0])
        for k in (1, 2):
            tk = res.by_label(f"T{k + 1}")
            assert tk.states == rotate_limbs(t1.states, k, 3) and tk.solves == 0
            turned = np.array(se2.compose([0, 0, k * 2 * math.pi / 3], t1.mean))
            np.testing.assert_allclose(tk.mean[:2], turned[:2], atol=1e-12)
            assert tk.mean[2] == pytest.approx(t1.mean[2])
            away = math.degrees(math.atan2(tk.mean[1], tk.mean[0]) - heading) % 360
            assert away == pytest.approx(120 * k)
            assert tk.expected_direction_deg == pytest.approx(
                (math.degrees(math.atan2(t1.linear[1], t1.linear[0])) + 120 * k) % 360, abs=0.06
            )
    out = save_library(res, tmp_path / "wb.toml")
    rec = read_record(out)
    assert [s["expected_direction_deg"] for s in rec["solved"] if s["name"] in ("T2", "T3")] == [
        res.by_label("T2").expected_direction_deg,
        res.by_label("T3").expected_direction_deg,
    ]
    lib = load_library(out)
    assert (lib.robot, lib.surface) == ("terresoro3", "whiteboard")
    assert [g.label for g in lib] == ["R", "T1", "T2", "T3"]
    assert lib["T1"].period == pytest.approx(len(lib["T1"].states) * 0.55)


def _curls(state: int, limb: int, limbs: int) -> bool:
    from common.robot import state_bits as bits

    return bits(state, limbs)[limb - 1] == 1


@pytest.mark.parametrize("limb", [1, 2, 3])
def test_a_broken_limb_of_three_is_never_curled_and_every_direction_is_solved(limb):
    prims = random_table(3, 10 + limb)
    w = Weights(eps_theta_deg=10.0, eps_p_cm=1.5)
    res = synthesize(prims, w, broken_limb=limb)
    keep = relaxed_states(limb, 3)
    assert len(keep) == 4 and all(not _curls(s, limb, 3) for s in keep)
    for g in res.gaits:
        assert not any(_curls(s, limb, 3) for s in g.states), (g.name, g.states)
        assert g.source == "BILP" and g.solves >= 1  # solved, not rotated
    _check_against_every_cycle(prims, res, w, keep)
    t1 = res.by_label("T1")
    for k in (1, 2):
        tk = res.by_label(f"T{k + 1}")
        assert tk.direction_deg == pytest.approx((t1.direction_deg + 120 * k) % 360)
    assert res.provenance["broken_limb"] == limb and res.provenance["edges_allowed"] == 12
    assert "limb " + str(limb) + " broken" in res.library().description


@pytest.mark.parametrize("limb", [1, 2, 3, 4])
def test_a_broken_limb_of_four_on_the_reference_primitives(reference, limb):
    from common.primitives import load_reference_npz

    prims = load_reference_npz(reference / "motion_primitives.npz", drop_trials=(2,))
    res = synthesize(prims, broken_limb=limb)
    for g in res.gaits:
        assert all(state_bits(s, 4)[limb - 1] == 0 for s in g.states), (g.name, g.states)
    assert [g.name for g in res.gaits][-3:] == ["T2", "T3", "T4"]
    t1 = res.by_label("T1")
    for k in (1, 2, 3):
        assert res.by_label(f"T{k + 1}").direction_deg == (t1.direction_deg + 90 * k) % 360
    assert {g.label for g in res.library()} == {"R", "T1", "T2", "T3", "T4"}


def test_refusals_name_the_robot_and_the_limb():
    prims = random_table(3, 0)
    with pytest.raises(SynthesisError, match="broken limb 4: the robot's limbs are 1..3"):
        synthesize(prims, broken_limb=4)
    with pytest.raises(SynthesisError, match=r"robot 'terresoro4' has 16 states .* the "
                       r"primitives have 8 \(56 edges\)"):  # fmt: skip
        synthesize(prims, robot="terresoro4")
    with pytest.raises(SynthesisError, match="robot 'terresoro9'"):
        synthesize(prims, robot="terresoro9")
    with pytest.raises(SynthesisError, match="direction 0 deg, limb 1 kept relaxed: no single"):
        synthesize(prims, Weights(eps_theta_deg=0.0, directions_deg=[0.0]), broken_limb=1)


def _cli(argv, capsys):
    from agents.cli import main

    code = main(argv)
    return code, capsys.readouterr()


def test_the_command_takes_robot_and_surface_from_the_primitives_and_refuses_a_mismatch(
    tmp_path, capsys
):
    src = tmp_path / "carpet.json"
    table_with_best_cycle([5, 2, 7], 3, robot="terresoro3", surface="carpet").save(src)
    out = tmp_path / "lib.toml"
    code, io = _cli(["gaits", "synthesize", "--primitives", str(src), "-o", str(out)], capsys)
    assert code == 0, io.err
    assert "wrote" in io.err and "(R, T1, T2, T3)" in io.err
    lib = load_library(out)
    assert (lib.robot, lib.surface, lib.n_states) == ("terresoro3", "carpet", 8)
    assert [g.label for g in lib] == ["R", "T1", "T2", "T3"]
    code, io = _cli(["gaits", "synthesize", "--primitives", str(src), "-o", str(out),
                     "--robot-kind", "terresoro3", "--surface", "carpet"], capsys)  # fmt: skip
    assert code == 0, io.err
    for extra, message in (
        (["--surface", "whiteboard"], "--surface whiteboard: .*carpet.json holds the primitives "
         "of surface 'carpet'"),
        (["--robot-kind", "terresoro4"], "--robot-kind terresoro4: .*carpet.json holds the "
         "primitives of robot 'terresoro3' \\(8 states\\), not of 'terresoro4' \\(16 states\\)"),
        (["--broken-limb", "4"], "broken limb 4: the robot's limbs are 1..3"),
    ):  # fmt: skip
        code, io = _cli(["gaits", "synthesize", "--primitives", str(src), "-o",
                         str(tmp_path / "no.toml"), *extra], capsys)  # fmt: skip
        assert code == 2 and __import__("re").search(message, io.err), io.err
        assert not (tmp_path / "no.toml").exists()
    # A table that names no surface gets the one given; the broken limb stays relaxed.
    plain = tmp_path / "plain.json"
    random_table(3, 4, robot="terresoro3").save(plain)
    code, io = _cli(["gaits", "synthesize", "--primitives", str(plain), "-o", str(out),
                     "--surface", "black_mat", "--broken-limb", "2", "--set",
                     "synthesis.eps_theta_deg=10", "--set", "synthesis.eps_p_cm=1.5"], capsys)  # fmt: skip
    assert code == 0, io.err
    lib = load_library(out)
    assert lib.surface == "black_mat"
    assert all(state_bits(s, 3)[1] == 0 for g in lib for s in g.states)
    assert "--broken-limb 2" in read_record(out)["made_by"]


def test_a_four_limb_table_refuses_the_three_limb_robot(tmp_path, capsys):
    src = tmp_path / "four.json"
    random_table(4, 0, robot="terresoro4").save(src)
    code, io = _cli(["gaits", "synthesize", "--primitives", str(src), "-o",
                     str(tmp_path / "l.toml"), "--robot-kind", "terresoro3"], capsys)  # fmt: skip
    assert code == 2 and "not of 'terresoro3' (8 states)" in io.err


AUTHORS = {
    "A": {"states": [6, 3], "synthesized_for": "black_mat", "goal": "translation"},
    "Q": {"states": [7, 3], "synthesized_for": "carpet", "goal": "translation"},
    "T": {"states": [2, 6, 5, 3, 8, 4], "synthesized_for": "carpet", "goal": "rotation"},
    "G": {"states": [1, 8], "synthesized_for": None, "goal": "ad hoc"},
}


def test_the_authors_gaits_beside_ours_per_cycle_and_per_second(tmp_path, capsys):
    path = tmp_path / "gaits.json"
    path.write_text(json.dumps(AUTHORS))
    prims = table_with_best_cycle([5, 2, 7], 3, surface="carpet")
    res = synthesize(prims)
    rows = compare_with_authors(prims, load_authors_gaits(path), res)
    assert [(r.source, r.name) for r in rows] == [("BILP", "R"), ("BILP", "T1"), ("BILP", "T2"),
        ("BILP", "T3"), ("authors", "Q"), ("authors", "T"), ("authors", "A"), ("authors", "G")]  # fmt: skip
    for r in rows:
        mean, _ = predict_cycle(prims.mean, prims.cov, cycle_edges(r.states, 8))
        np.testing.assert_allclose(r.mean, mean)
        assert r.period == pytest.approx(len(r.states) * THREE.transition_time)
        assert r.speed == pytest.approx(math.hypot(*mean[:2]) / r.period)
        assert r.turn_rate == pytest.approx(mean[2] / r.period)
    t1 = rows[1]
    assert t1.distance == pytest.approx(0.036) and t1.speed == pytest.approx(0.036 / 1.65)
    text = format_comparison(rows, "carpet")
    assert "surface carpet" in text and "BILP: fastest translation per cycle T1 (3.60 cm)" in text
    # The command: --compare-authors prints the table, and --json carries it.
    src = tmp_path / "carpet.json"
    prims.save(src)
    code, io = _cli(["gaits", "synthesize", "--primitives", str(src), "-o", str(tmp_path / "l.toml"),
                     "--compare-authors", str(path), "--json"], capsys)  # fmt: skip
    assert code == 0, io.err
    doc = json.loads(io.out)
    assert [a["name"] for a in doc["authors"]] == ["R", "T1", "T2", "T3", "Q", "T", "A", "G"]
    assert doc["authors"][1]["speed"] == pytest.approx(0.036 / 1.65)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"A": {"states": [6, 9], "goal": "translation"}}))
    with pytest.raises(ValueError, match="gait 'A': key 'states' must be 2 or more states in 1..8"):
        load_authors_gaits(bad)


def test_the_shipped_authors_gaits_predicted_on_a_synthetic_table():
    path = REFERENCE / "three_limb" / "gaits.json"
    if not path.is_file():
        pytest.skip(f"reference data not found: {path}")
    gaits = load_authors_gaits(path)
    assert len(gaits) == 21 and {g.synthesized_for for g in gaits} == {
        "black_mat", "whiteboard", "carpet", None}  # fmt: skip
    prims = symmetric_table(3, 2, surface="carpet")
    rows = compare_with_authors(prims, gaits, synthesize(prims))
    carpet = [r.name for r in rows if r.source == "authors"][:6]
    assert carpet == ["Q", "R", "S", "T", "U", "V"]
    assert all(np.isfinite(r.mean).all() for r in rows)


def test_one_robots_syntheses_per_surface_in_one_file(tmp_path):
    surfaces = ("black_mat", "whiteboard", "carpet")
    results = [synthesize(symmetric_table(3, k, surface=s)) for k, s in enumerate(surfaces)]
    path = save_libraries(results, tmp_path / "terresoro3.toml", made_by="test")
    libs = load_libraries(path)
    assert libs.robot == "terresoro3" and libs.surfaces == list(surfaces)
    for r, s in zip(results, surfaces, strict=True):
        lib = libs[s]
        assert lib.name == s and [g.label for g in lib] == ["R", "T1", "T2", "T3"]
        np.testing.assert_array_equal(lib["T1"].mean, r.by_label("T1").mean)
        rec = read_record(path, surface=s)
        assert rec["made_by"] == "test" and rec["provenance"]["surface"] == s
        assert [g["name"] for g in rec["solved"]] == [g.name for g in r.gaits]
    one = save_libraries(results[:1], tmp_path / "one.toml")
    assert load_libraries(one).surfaces == ["black_mat"] and "[[library]]" in one.read_text()
    with pytest.raises(GaitError, match="two libraries for surface 'carpet'"):
        save_libraries([results[2], results[2]], tmp_path / "no.toml")
    with pytest.raises(GaitError, match="every synthesis needs its surface named"):
        save_libraries([synthesize(symmetric_table(3, 0))], tmp_path / "no.toml")
    assert not (tmp_path / "no.toml").exists()
