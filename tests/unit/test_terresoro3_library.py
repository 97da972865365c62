"""The shipped three-limb gait libraries (gaits/terresoro3.toml, gaits/make_terresoro3.py)."""

from __future__ import annotations

import copy
import importlib.util
import tomllib

import numpy as np
import pytest
from support import ROOT

from agents.gaits.synthesis import Weights, synthesize
from common.gaits import load_libraries, load_library
from common.primitives import load_primitives


def _script():
    spec = importlib.util.spec_from_file_location("make_t3", ROOT / "gaits/make_terresoro3.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_shipped_file_is_what_the_script_makes():
    mod = _script()
    shipped = (ROOT / "gaits/terresoro3.toml").read_text(encoding="utf-8")
    assert shipped == mod.library_text(), "rerun: python gaits/make_terresoro3.py"


def test_three_surfaces_each_the_bilp_of_its_table():
    libs = load_libraries("terresoro3")
    assert libs.robot == "terresoro3"
    assert libs.surfaces == ["black_mat", "whiteboard", "carpet"]
    for s in libs.surfaces:
        lib = load_library("terresoro3", surface=s)
        assert lib.surface == s and lib.n_states == 8
        prims = load_primitives(ROOT / f"agents/sim/models/terresoro3_{s}.json")
        want = synthesize(prims, Weights(), surface=s).library(s)
        planned = [g for g in lib if g.role != "other"]  # the other surfaces' gaits follow
        assert [g.label for g in planned] == [g.label for g in want]
        for got, exp in zip(planned, want, strict=True):
            assert got.states == exp.states, (s, got.label)
            np.testing.assert_allclose(got.mean, exp.mean, atol=1e-12)
    # the surfaces' libraries are not one library copied three times
    states = {s: load_library("terresoro3", surface=s)["T1"].states for s in libs.surfaces}
    assert len(set(states.values())) > 1


def test_every_surface_holds_every_gait_the_others_composed_from_its_primitives():
    from agents.gaits.prediction import predict_gait

    libs = load_libraries("terresoro3")
    every = {tuple(g.states) for s in libs.surfaces for g in libs[s] if g.role != "other"}
    for s in libs.surfaces:
        lib = libs[s]
        assert {tuple(g.states) for g in lib} == every, s
        prims = load_primitives(ROOT / f"agents/sim/models/terresoro3_{s}.json")
        own = {tuple(g.states) for g in lib if g.role != "other"}
        for g in lib:
            if g.role != "other":
                continue
            assert tuple(g.states) not in own and g.cycles_measured == 0 and not g.label
            assert "composed from" in g.note and s in g.note
            mean, cov = predict_gait(prims, g.states)
            np.testing.assert_allclose(g.mean, mean, atol=1e-12)
            np.testing.assert_allclose(g.cov, 0.5 * (cov + cov.T), atol=1e-15)
        # the planner's gaits are the BILP's alone
        assert {g.role for g in [lib.rotation, *lib.translations]} == {"rotation", "translation"}


def _own_only(data: dict) -> dict:
    out = copy.deepcopy(data)
    for lib in out["library"]:
        lib["gait"] = [g for g in lib["gait"] if g.get("role") != "other"]
    return out


def test_widening_the_other_gaits_changes_their_covariance_and_note_alone():
    mod = _script()
    shipped = tomllib.loads((ROOT / "gaits/terresoro3.toml").read_text(encoding="utf-8"))
    again = _own_only(shipped)
    mod.other_gaits(again)  # the shipped scale: the file's own 'other' gaits
    assert again == shipped
    assert mod.OTHER_SCALE == 1.0
    wide = _own_only(shipped)
    mod.other_gaits(wide, scale=3.7)
    n_other = 0
    for lib, want in zip(wide["library"], shipped["library"], strict=True):
        assert [g["name"] for g in lib["gait"]] == [g["name"] for g in want["gait"]]
        for g, w in zip(lib["gait"], want["gait"], strict=True):
            if w.get("role") != "other":
                assert g == w  # every planned gait's entry as it was, to the byte
                continue
            n_other += 1
            assert "not widened" in w["note"] and "widened x3.7" in g["note"]
            assert {k: v for k, v in g.items() if k not in ("covariance", "note")} == {
                k: v for k, v in w.items() if k not in ("covariance", "note")
            }
            np.testing.assert_allclose(g["covariance"], 3.7 * np.array(w["covariance"]), rtol=1e-14)
    assert n_other == 18


def test_the_script_refuses_a_scale_that_is_no_widening(capsys):
    mod = _script()
    with pytest.raises(SystemExit):
        mod.main(["--widen-other", "0", "--check"])
    assert "--widen-other must be > 0" in capsys.readouterr().err
