"""The drift prior belongs to the library (docs/surfaces.md, "Decision: the drift prior
belongs to the library"): a gait file's ``[identification]`` table, parsed with clear errors,
taken by the surface filter for that file's surfaces; the four-limb synthetic surfaces state
that they do not drift, the real three-limb library states nothing and keeps the defaults.
And the four-limb wrong-map pair made as distinct as the real surfaces are (``rough``)."""

from __future__ import annotations

import importlib.util
import json

import numpy as np
import pytest
from support import ROOT

from agents.planner.surface_filter import FilterOptions, SurfaceFilter, SurfaceModels
from agents.sim.variants import NAMED, VariantParams
from common.gaits import GaitError, load_libraries, load_library
from common.world import load_world


def _script(path: str):
    spec = importlib.util.spec_from_file_location(path.replace("/", "_"), ROOT / path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


ONE_LIBRARY = """
[[gait]]
name = "R"
role = "rotation"
states = [1, 2]
motion = [0.0, 0.0, 0.1]
covariance = [[1e-6, 0, 0], [0, 1e-6, 0], [0, 0, 1e-4]]
[[gait]]
name = "T"
role = "translation"
states = [3, 4]
motion = [0.01, 0.0, 0.0]
covariance = [[1e-6, 0, 0], [0, 1e-6, 0], [0, 0, 1e-4]]
"""


def _write(tmp_path, table: str, body: str = ONE_LIBRARY):
    p = tmp_path / "lib.toml"
    p.write_text('name = "tiny"\n' + table + "\n" + body)
    return p


def test_an_identification_table_is_read_and_written_back(tmp_path):
    p = _write(
        tmp_path,
        "[identification]\ndrift_std = [0, 0, 0]\nmodel_std = [0.0002, 0.0002, 0.002]\n"
        "model_cycles = 0",
    )
    lib = load_library(p)
    assert lib.identification == {
        "drift_std": (0.0, 0.0, 0.0),
        "model_std": (0.0002, 0.0002, 0.002),
        "model_cycles": 0.0,
    }
    again = tmp_path / "again.toml"
    lib.save(again)
    assert load_library(again).identification == lib.identification
    # absent: nothing stated (the filter's defaults)
    assert load_library(_write(tmp_path, "")).identification == {}


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ("[identification]\ndrift = [0, 0, 0]", r"\[identification\]: unknown keys \['drift'\]"),
        ("[identification]\ndrift_std = [0, 0]", r"key 'drift_std' must be 3 numbers >= 0"),
        ("[identification]\nmodel_std = [0, -1, 0]", r"key 'model_std' must be 3 numbers"),
        ("[identification]\nmodel_std = [0, true, 0]", r"key 'model_std' must be 3 numbers"),
        ("[identification]\nmodel_cycles = -2", r"key 'model_cycles' must be a number >= 0"),
        ('identification = "none"', r"\[identification\]: must be a table"),
    ],
)
def test_a_bad_identification_table_is_refused_naming_file_and_key(tmp_path, table, match):
    p = _write(tmp_path, table)
    with pytest.raises(GaitError, match=match) as e:
        load_library(p)
    assert str(p) in str(e.value)


def _run_lengths(gaits: str):
    libs = load_libraries(gaits)
    f = SurfaceFilter(SurfaceModels.from_libraries(libs))
    return libs, f._runs


def test_the_filter_takes_the_four_limb_librarys_stated_prior_no_drift():
    libs, runs = _run_lengths("terresoro4_surfaces")
    ident = libs["default"].identification
    assert ident["drift_std"] == (0.0, 0.0, 0.0)
    assert np.all(runs.drift[runs.known] == 0.0)
    p0 = np.diag(np.square(ident["model_std"]))
    assert np.allclose(runs.p0[runs.known], p0)
    # the options' defaults (the real runs' drift) would have made the start 10x as wide
    o = FilterOptions()
    wide = np.diag(np.square(o.model_std)) + o.model_cycles * np.diag(np.square(o.drift_std))
    assert np.all(np.diag(wide) > 10 * np.diag(p0))


def test_the_three_limb_library_states_no_prior_and_keeps_the_defaults():
    libs, runs = _run_lengths("terresoro3")
    assert all(not lib.identification for lib in libs)
    o = FilterOptions()
    q = np.diag(np.square(o.drift_std))
    assert np.allclose(runs.drift[runs.known], q)
    assert np.allclose(runs.p0[runs.known], np.diag(np.square(o.model_std)) + o.model_cycles * q)


def test_a_stated_prior_for_an_unknown_surface_is_refused():
    m = {"a": {(1, 2): ([0.01, 0, 0], np.eye(3) * 1e-6)}}
    with pytest.raises(ValueError, match="unknown surface 'b'"):
        SurfaceModels(m, {"b": {"drift_std": (0, 0, 0)}})
    with pytest.raises(ValueError, match=r"unknown drift prior keys \['hazard'\]"):
        SurfaceModels(m, {"a": {"hazard": 0.1}})


def _cycles(lib, gait, n, seed, noise=1.0):
    g = lib[gait]
    rng = np.random.default_rng(seed)
    cov = noise**2 * g.cov + 2.0 * np.diag([1e-6, 1e-6, 1e-4])  # the evaluation's pose error
    return g, rng.multivariate_normal(g.mean, cov, size=n)


def _switch_after(libs, before, real, gait, seed, noise=1.0, prior=None):
    """Cycles of ``real``'s gait fed to a filter sure of ``before`` (the map saying
    ``prior``): the update at which it switches to ``real`` (None within 40)."""
    f = SurfaceFilter(SurfaceModels.from_libraries(libs))
    f.reset(before)
    g, xs = _cycles(libs[real], gait, 40, seed, noise)
    for k, x in enumerate(xs, 1):
        est = f.update(g.states, x, prior)
        if est.switched and est.confident == real:
            return k
    return None


@pytest.mark.parametrize("noise", [1.0, 2.0])
def test_the_filter_switches_to_rough_within_five_cycles_under_a_map_that_says_lopsided(noise):
    libs = load_libraries("terresoro4_surfaces")
    got = [_switch_after(libs, "default", "rough", "G", s, noise, "lopsided") for s in range(20)]
    assert all(k is not None for k in got), got
    assert np.median(got) <= 5, got


def test_the_subtle_pair_does_not_switch_within_five_cycles_on_the_median():
    # the bound is an average (Wald's): single runs may switch sooner on a lucky draw
    libs = load_libraries("terresoro4_surfaces")
    got = [_switch_after(libs, "default", "slippery", "G", s, 1.0, "lopsided") for s in range(20)]
    assert np.median([40 if k is None else k for k in got]) > 5, got


def test_rough_is_a_new_named_variant_and_the_others_are_unchanged():
    assert NAMED["slippery"] == VariantParams(
        seed=102, sigma_p=0.0, sigma_theta=0.0, grip=0.7, noise=1.3
    )
    assert NAMED["lopsided"] == VariantParams(
        seed=107, sigma_p=0.0005, sigma_theta=0.002, limb_gains=(0.0, -0.15, 0.0, 0.15), grip=0.8
    )
    r = NAMED["rough"]
    r.validate()
    assert r.grip > 1.0 and r.turn > 0.0 and r.noise == 1.0


def test_wrongmap4_has_rough_under_the_band_and_the_subtle_world_the_old_pair():
    w, s = load_world("wrongmap4"), load_world("wrongmap4_subtle")
    x, y = (w.start[0] + w.goal[0]) / 2, w.start[1]
    assert (w.surface_at(x, y, "map"), w.surface_at(x, y, "floor")) == ("lopsided", "rough")
    assert (s.surface_at(x, y, "map"), s.surface_at(x, y, "floor")) == ("lopsided", "slippery")


BOUND = _script("docs/surface-eval-bound.py")


def test_the_bound_gives_the_new_pair_two_nats_a_cycle_and_the_subtle_one_no_chance():
    o = FilterOptions()
    for noise in (1.0, 2.0):
        rough = list(BOUND.rows("wrongmap4", noise, o, 0.001))
        assert len(rough) == 5 and min(k for _, k, *_ in rough) >= 2.0, rough
        subtle = list(BOUND.rows("wrongmap4_subtle", noise, o, 0.001))
        assert min(n for _, _, n, _, _ in subtle) > 5.0, subtle


def test_the_bound_checks_a_pair_of_ones_own_and_names_a_bad_one(capsys):
    assert BOUND.main(["--pair", "terresoro4_surfaces:slippery:rough", "--noise", "1"]) == 0
    out = capsys.readouterr().out
    assert out.count("| slippery -> rough | 1 |") == 5 and "4 surfaces" in out
    with pytest.raises(SystemExit, match="no library for surface 'carpet'"):
        BOUND.main(["--pair", "terresoro4_surfaces:default:carpet"])
    with pytest.raises(SystemExit, match="GAITS:BEFORE:REAL"):
        BOUND.main(["--pair", "terresoro4_surfaces:default"])
    with pytest.raises(SystemExit, match="--worlds"):
        BOUND.main(["--worlds", "nowhere"])


EVAL = _script("docs/make_surface_eval.py")


def _row(world, noise, arm, runs):
    return {"world": world, "noise": noise, "arm": arm, "runs": runs}


def test_merge_replaces_the_cells_run_and_keeps_the_others_in_table_order():
    old = [_row(w, n, a, 50) for w in ("wrongmap3", "wrongmap4") for n in (1.0, 2.0)
           for a in ("aware", "one", "truth")]  # fmt: skip
    new = [_row("wrongmap4", 1.0, a, 3) for a in ("truth", "aware")]
    new += [_row("wrongmap4_subtle", 1.0, "aware", 3)]
    got = EVAL.merged(old, new)
    keys = [(r["world"], r["noise"], r["arm"]) for r in got]
    assert len(got) == 13 and keys[:6] == [(r["world"], r["noise"], r["arm"]) for r in old[:6]]
    assert keys[6:9] == [("wrongmap4", 1.0, a) for a in ("aware", "one", "truth")]
    assert [r["runs"] for r in got[6:9]] == [3, 50, 3]
    assert keys[-1] == ("wrongmap4_subtle", 1.0, "aware")


def test_merge_refuses_an_unreadable_json_naming_it(tmp_path):
    bad = tmp_path / "x.json"
    bad.write_text(json.dumps({"not": "rows"}))
    with pytest.raises(SystemExit, match=r"--merge .*x.json: not a list of rows"):
        EVAL.read_rows(bad, "--merge")


def test_the_eval_table_states_the_bound_under_the_wrong_map_worlds():
    rows = [_row("wrongmap4_subtle", 1.0, "aware", 3), _row("strip4", 1.0, "aware", 3)]
    lines = EVAL.bound_lines(rows)
    assert len(lines) == 1 and lines[0].startswith("wrongmap4_subtle noise 1: the bound")
    assert "no detector switches within 5 cycles" in lines[0]


def test_wrong_switches_are_counted_per_100_cycles_and_shown_for_aware_only():
    from agents.evaluation.closed_loop import RunResult
    from agents.evaluation.surface_report import surface_markdown
    from agents.evaluation.surface_summary import surface_figures

    def run(seed, cycles, switches, wrong):
        return RunResult(
            world="patch3_mat", seed=seed, closed_loop=True, success=True, reached=True,
            mode="reached", reason="", collisions=0, replans=1, cycles=cycles,
            time=cycles * 2.0, final_distance=0.01, surface_switches=switches,
            wrong_switches=wrong,
        )  # fmt: skip

    f = surface_figures([run(0, 150, 6, 2), run(1, 50, 1, 0)])
    assert f["wrong_switches_per_100"] == 1.0  # 2 wrong in 200 cycles
    row = {"world": "patch3_mat", "noise": 1.0, "runs": 2, "success": 1.0, "success_ci": [0.3, 1.0]}
    row |= {"collision_free": 1.0, "collision_free_ci": [0.3, 1.0], "replans_mean": 1.0}
    row |= {"switches_mean": 3.5, "cycles_success_median": 100.0}
    md = surface_markdown([row | {"arm": "aware"} | f, row | {"arm": "one"} | f])
    assert "| 3.5 | 1.0 | - |" in md.splitlines()[2]  # aware: switches, wrong, no wrong map
    assert "| 3.5 | - | - |" in md.splitlines()[3]  # the other arms: not counted
    assert "| 3.5 | - | - |" in surface_markdown([row | {"arm": "aware"}])  # an old row


def test_a_closed_loop_switch_onto_the_surface_under_the_hub_is_not_wrong():
    from agents.evaluation.evaluate import evaluate
    from agents.evaluation.sweep import Variant
    from common.config import Config

    cfg = Config()
    cfg.robot.kind, cfg.planner.gaits = "terresoro4", "terresoro4_surfaces"
    cfg = Variant("paper", "threshold", 1.0, arm="aware").config(cfg)
    r = evaluate("wrongmap4", cfg, 1, seed=2, arm="aware")[0]
    # the switch onto rough on the band is right: fewer wrong switches than switches
    assert r.switch_delay is not None and r.wrong_switches < r.surface_switches, r
