"""The simulated three-limb robot: an 8-state motion model (a primitives table is a model),
the body's limb bits and transition time, the robot's model per surface, the refusal of a
model whose state count is not the robot's, variants, and the simulation it runs in.

The real per-surface tables (``agents/sim/models/terresoro3_<surface>.json``) are another
engineer's; these tests use the synthetic table of ``support.three_limb``."""

from __future__ import annotations

import math

import numpy as np
import pytest
from support.three_limb import cycle_motion, synthetic_table

from agents.sim import model as model_mod
from agents.sim.agent import _simulation
from agents.sim.body import Body, BodyKnobs, TimedBody
from agents.sim.model import ModelError, load_model, model_from_primitives, robot_model
from agents.sim.simulation import Simulation
from agents.sim.variants import load_variant, make_variant, model_primitives, variant_params
from common import se2
from common.config import SimSection
from common.robot import load_robot
from common.world import load_world

R3 = load_robot("terresoro3")


@pytest.fixture()
def table_file(tmp_path):
    p = tmp_path / "terresoro3_synthetic.json"
    synthetic_table().save(p)
    return p


def test_a_primitives_table_of_the_three_limb_robot_is_its_motion_model(table_file):
    table = synthetic_table()
    m = load_model(table_file)
    assert (m.n_states, m.limbs, m.n_primitives) == (8, 3, 56)
    assert (m.robot, m.surface) == ("terresoro3", "synthetic")
    assert m.transition_time == pytest.approx(0.55)
    assert m.motion_time == pytest.approx(0.40 / 0.45 * 0.55)
    for label in (1, 19, 56):
        i, j = R3.primitive_of(label)
        mu, cov = m.primitive(i, j)
        np.testing.assert_allclose(mu, table.mean[label - 1])
        np.testing.assert_allclose(cov, table.cov[label - 1] + model_mod.RIDGE)
    # The model's own file format round-trips its 8 states.
    out = table_file.with_name("as_model.json")
    m.save(out)
    back = load_model(out)
    np.testing.assert_allclose(back.mean, m.mean)
    assert (back.n_states, back.robot, back.transition_time) == (8, "terresoro3", 0.55)


def test_a_table_with_an_edge_never_measured_is_refused_naming_it(table_file):
    table = synthetic_table()
    table.n[table.label(3, 7) - 1] = 0
    with pytest.raises(ModelError, match=r"never measured: 3 -> 7"):
        model_from_primitives(table, name="holed")
    table = synthetic_table()
    table.cov[4] = np.nan  # one sample: the median covariance fills in
    m = model_from_primitives(table, name="one-sample")
    assert "median covariance" in m.description and np.isfinite(m.cov).all()


def test_the_body_moves_by_the_eight_state_model(table_file):
    m = load_model(table_file)
    body = Body(m, None, (0.0, 0.0, 0.0), knobs=BodyKnobs(noise_scale=0.0))
    assert body.bits[5] == (1, 0, 0) and body.bits[8] == (1, 1, 1)
    steps = body.run_states([2, 4, 8, 1], cycles=3)
    assert len(steps) == 12
    want = se2.identity()
    for _ in range(3):
        want = se2.compose(want, cycle_motion(synthetic_table(), [2, 4, 8, 1]))
    np.testing.assert_allclose(body.pose, want, atol=1e-12)
    assert body.sim_time == pytest.approx(12 * 0.55)  # the robot's transition time
    with pytest.raises(ModelError, match=r"state 9 is not a state .*1\.\.8, 3 limbs"):
        body.transition(9)


def test_limb_asymmetry_is_one_factor_per_limb(table_file):
    m = load_model(table_file)
    weak = Body(m, None, knobs=BodyKnobs(noise_scale=0.0, limb_asymmetry=(-0.5, 0.0, 0.0)))
    plain = Body(m, None, knobs=BodyKnobs(noise_scale=0.0))
    a, b = weak.transition(5), plain.transition(5)  # 1 -> 5 curls limb 1 alone
    np.testing.assert_allclose(a.drawn[:2], 0.5 * b.drawn[:2])
    with pytest.raises(ValueError, match="limb_asymmetry must be 3 numbers"):
        Body(m, None, knobs=BodyKnobs(limb_asymmetry=(0.1, 0.0, 0.0, 0.0)))


def test_timed_body_curls_three_limbs(table_file):
    timed = TimedBody(Body(load_model(table_file), None, knobs=BodyKnobs(noise_scale=0.0)))
    timed.set_state(7, 1.0)  # 110
    assert timed.curl_at(1.0) == (0.0, 0.0, 0.0)
    assert timed.curl_at(5.0) == (1.0, 1.0, 0.0)


def test_the_robots_model_per_surface_and_its_default_surface(monkeypatch, tmp_path):
    monkeypatch.setattr(model_mod, "MODELS_DIR", tmp_path)
    with pytest.raises(
        ModelError, match=r"no motion model of robot 'terresoro3'.*shipped surfaces: none"
    ):
        robot_model("default", R3)
    synthetic_table(surface="carpet").save(tmp_path / "terresoro3_carpet.json")
    synthetic_table(1, surface="black_mat").save(tmp_path / "terresoro3_black_mat.json")
    assert model_mod.robot_surfaces(R3) == ["black_mat", "carpet"]  # the README's order
    assert robot_model("default", R3).surface == "black_mat"
    assert robot_model("default", R3, "carpet").surface == "carpet"
    with pytest.raises(ModelError, match=r"surface 'whiteboard'.*black_mat, carpet"):
        robot_model("default", R3, "whiteboard")
    # The four-limb robot keeps its one unnamed surface: the shipped default model.
    monkeypatch.undo()
    assert robot_model("default", load_robot()).name == "default"


def test_a_model_whose_state_count_is_not_the_robots_is_refused(table_file):
    with pytest.raises(ModelError, match=r"has 16 states .* robot 'terresoro3' has 8"):
        robot_model(str(model_mod.MODELS_DIR / "default.json"), R3)
    with pytest.raises(ModelError, match=r"has 8 states .* robot 'terresoro4' has 16"):
        robot_model(str(table_file), load_robot())
    world = load_world("world1")
    with pytest.raises(ModelError, match="robot 'terresoro3' has 8"):
        Simulation(load_model("default"), world, robot=R3)


def test_variants_of_the_three_limb_model(table_file):
    base = load_model(table_file)
    v = make_variant(base, variant_params("variant:5"))
    assert v.n_states == 8 and v.robot == "terresoro3" and v.transition_time == 0.55
    assert not np.allclose(v.mean, base.mean)
    prims = model_primitives(v)
    assert prims.n_states == 8 and prims.robot == "terresoro3"
    np.testing.assert_allclose(prims.mean[0], v.mean[0, 1])
    # variant:SEED of the four-limb robot is unchanged by the robot argument's default.
    np.testing.assert_allclose(load_variant("variant:5").mean, load_variant("variant:5", None).mean)


def test_the_sim_agent_builds_a_three_limb_simulation(table_file):
    sc = SimSection(model=str(table_file), frames=True)
    sim, _, camera = _simulation(sc, R3)
    assert sim.body.model.n_states == 8 and sim.robot is R3
    sim.on_limb_state(5, wall=sim.t0 + 1.0)
    img = sim.render(sim.pose(sim.t0 + 5.0), camera)
    assert img.shape == (camera.height, camera.width, 3)
    # The default [sim] section on the three-limb robot looks for its surfaces' models.
    if not model_mod.robot_surfaces(R3):
        with pytest.raises(ModelError, match="no motion model of robot 'terresoro3'"):
            _simulation(SimSection(), R3)
    assert math.isfinite(sim.min_clearance)


def test_the_models_se2_prediction_of_a_gait_matches_the_body(table_file):
    """``MotionModel.predict``: the composed edge means and the first-order covariance of a
    cycle, against 3000 cycles of the three-limb body; and on the four-limb default it
    reproduces the published library the default was made consistent with."""
    m = load_model(table_file)
    mu, cov = m.predict([1, 5, 7, 3])
    np.testing.assert_allclose(mu, cycle_motion(synthetic_table(), [1, 5, 7, 3]), atol=1e-12)
    ends = []
    body = Body(m, None, knobs=BodyKnobs(seed=4))
    body.run_states([1, 5, 7, 3])  # from state 3 on, every cycle runs all four edges
    for _ in range(3000):
        body.pose = np.zeros(3)
        body.run_states([1, 5, 7, 3])
        ends.append(body.pose.copy())
    ends = np.array(ends)
    assert np.all(np.abs(ends.mean(axis=0) - mu) < 4 * np.sqrt(np.diag(cov) / 3000))
    # Each entry within about three standard errors of a 3000-sample estimate.
    sd = np.sqrt(np.diag(cov))
    assert np.all(np.abs(np.cov(ends.T) - cov) / np.outer(sd, sd) < 0.08)
    with pytest.raises(ModelError, match=r"1\.\.8"):
        m.predict([1, 12])
    from common.gaits import load_library

    published = load_library("published")
    default = load_model("default")
    for gait in published:
        np.testing.assert_allclose(default.predict(gait.states)[0], gait.mean, atol=1e-9)


@pytest.mark.slow
def test_the_robots_figure_draws_both_robots(tmp_path, capsys):
    from agents.sim.robots_figure import main

    out = tmp_path / "robots.png"
    assert main(["--robot", "terresoro4", "--robot", "terresoro3", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert main(["--robot", "terresoro5", "-o", str(out)]) == 2
    assert "terresoro5" in capsys.readouterr().err


def test_derive_model_takes_a_three_limb_table_and_library(table_file, tmp_path, capsys):
    """``python -m agents.sim.derive_model`` on a learned table of the three-limb robot:
    step 1 alone (``--library none``), or corrected to a library of that robot whose gaits
    share no edge; ``--out`` is required so the shipped table is never overwritten."""
    from support.three_limb import hand_library

    from agents.sim.derive_model import main

    assert main(["--primitives", str(table_file), "--library", "none"]) == 2
    assert "--out is needed" in capsys.readouterr().err
    out = tmp_path / "m3.json"
    assert main(["--primitives", str(table_file), "--library", "none", "--out", str(out)]) == 0
    plain = load_model(out)
    assert (plain.n_states, plain.transition_time, plain.name) == (8, 0.55, "m3")
    import dataclasses

    lib = hand_library(synthetic_table())
    lib.gaits.pop("T3")  # shares 1 -> 2 with R: one correction cannot serve both
    for name, g in lib.gaits.items():  # measured other than the table's composed means
        lib.gaits[name] = dataclasses.replace(g, mean=g.mean * 1.3 + [0.001, 0.0, 0.02])
    lib_file = tmp_path / "lib.toml"
    lib.save(lib_file)
    assert (
        main(["--primitives", str(table_file), "--library", str(lib_file), "--out", str(out)]) == 0
    )
    fixed = load_model(out)
    assert not np.allclose(plain.predict(lib["R"].states)[0], lib["R"].mean, atol=1e-4)
    for gait in lib:
        np.testing.assert_allclose(fixed.predict(gait.states)[0], gait.mean, atol=1e-9)
