"""Robot variants: seeded and named, the knobs they bake in, and what they are for (the
published library still works on `lopsided`, the robot's own synthesized library is faster)."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest
from support import ROOT, terresoro_cmd

from agents.cli import build_parser
from agents.cli.flags import robot_overrides
from agents.demo.demo import DemoOptions, agent_commands
from agents.evaluation.evaluate import evaluate, summarize
from agents.gaits.synthesis import synthesize
from agents.sim.model import ModelError, load_model
from agents.sim.variants import VariantParams, make_variant, model_primitives
from common.config import Config
from common.gaits import load_library
from common.primitives import edge_label


def test_seeded_variants_are_reproducible_and_differ_from_each_other_and_the_default():
    base = load_model("default")
    a, b, c = load_model("variant:7"), load_model("variant:7"), load_model("variant:8")
    assert a.name == "variant:7" and "variant:7" in a.description
    np.testing.assert_array_equal(a.mean, b.mean)
    assert not np.allclose(a.mean, c.mean)
    assert not np.allclose(a.mean, base.mean)
    for name in ("lopsided", "slippery"):
        assert load_model(name).name == name
    with pytest.raises(ModelError, match="'variant:x': not a variant.*SEED an integer"):
        load_model("variant:x")


def test_asymmetry_and_surface_scale_the_edges_they_should():
    base = load_model("default")
    p = VariantParams(seed=1, sigma_p=0.0, sigma_theta=0.0, limb_gains=(0.0, -0.5, 0.0, 0.2))
    v = make_variant(base, p)
    # 1 -> 5 changes limb 2 only (0000 -> 0100); 1 -> 6 changes limbs 2 and 4.
    np.testing.assert_allclose(v.mean[0, 4, :2], 0.5 * base.mean[0, 4, :2])
    np.testing.assert_allclose(v.mean[0, 5, :2], 0.85 * base.mean[0, 5, :2])
    np.testing.assert_allclose(v.mean[..., 2], base.mean[..., 2])
    s = make_variant(base, VariantParams(seed=1, sigma_p=0, sigma_theta=0, grip=0.5, turn=0.01))
    np.testing.assert_allclose(s.mean[0, 4], base.mean[0, 4] * [0.5, 0.5, 1] + [0, 0, 0.01])
    np.testing.assert_allclose(s.cov[0, 4][:2, :2], 0.25 * base.cov[0, 4][:2, :2])


def test_true_means_as_primitives():
    m = load_model("lopsided")
    prims = model_primitives(m)
    np.testing.assert_array_equal(prims.mean[edge_label(3, 15) - 1], m.mean[2, 14])
    np.testing.assert_array_equal(prims.cov[edge_label(15, 1) - 1], m.cov[14, 0])


@pytest.mark.slow
def test_published_library_works_on_lopsided_but_its_own_library_needs_fewer_cycles():
    model = load_model("lopsided")
    own = synthesize(model_primitives(model)).library("lopsided-own")
    cfg = Config()
    pub = summarize(evaluate("world1", cfg, 3, library=load_library("published"), model=model))
    mine = summarize(evaluate("world1", cfg, 3, library=own, model=model))
    assert pub["success"] == 1.0 and mine["success"] == 1.0, (pub, mine)
    assert mine["cycles_median"] < 0.7 * pub["cycles_median"], (mine, pub)


@pytest.mark.system
def test_robot_model_and_gaits_flags_reach_the_agents_and_the_evaluator(tmp_path):
    lib = tmp_path / "lib.toml"
    lib.write_text((ROOT / "gaits" / "published.toml").read_text())
    assert build_parser().parse_args(["sim", "--robot-model", "variant:3"]).model == "variant:3"
    args = build_parser().parse_args(["demo", "--robot-model", "lopsided", "--gaits", str(lib)])
    sets = robot_overrides(args)
    assert sets == ["sim.model=lopsided", f"planner.gaits={lib.resolve()}"]
    cmds = dict(agent_commands(DemoOptions(overrides=tuple(sets)), "tcp/127.0.0.1:1", 2, lib))
    assert (
        "sim.model=lopsided" in cmds["sim"] and f"planner.gaits={lib.resolve()}" in cmds["planner"]
    )
    r = subprocess.run(
        terresoro_cmd("eval", "--robot-model", "slippery", "--gaits", str(lib), "--runs", "1",
                      "--closed-loop", "--world", "world3"),
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert f"robot model slippery, gaits {load_library(lib).name}" in r.stdout
