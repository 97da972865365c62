"""A limb that no longer curls in the simulator (``[sim] broken_limb``): the body ignores
its bit on both robots, a change of that limb alone moves nothing, and the config refuses a
limb the robot does not have."""

from __future__ import annotations

import numpy as np
import pytest
from support.three_limb import synthetic_table

from agents.gaits.discover import broken_primitives
from agents.sim.agent import _simulation
from agents.sim.body import Body, BodyKnobs, TimedBody
from agents.sim.model import load_model, model_from_primitives
from agents.sim.variants import model_primitives
from common.config import ConfigError, SimSection, load_config
from common.robot import load_robot, state_bits


def _models():
    return [load_model("default"), model_from_primitives(synthetic_table(), name="synthetic3")]


@pytest.mark.parametrize("model", _models(), ids=["terresoro4", "terresoro3"])
def test_a_broken_limb_is_always_relaxed_and_its_change_alone_moves_nothing(model):
    n = model.limbs
    for k in range(1, n + 1):
        body = Body(model, None, knobs=BodyKnobs(noise_scale=0.0, broken_limb=k))
        for s in range(1, model.n_states + 1):
            body.transition(s)
            assert state_bits(body.state, n)[k - 1] == 0  # never curled
        # Curl limb k alone from rest: the body does not move at all.
        body = Body(model, None, knobs=BodyKnobs(noise_scale=0.0, broken_limb=k))
        only_k = 1 + (1 << (n - k))
        assert body.transition(only_k) is None and np.allclose(body.pose, 0.0)


@pytest.mark.parametrize("model", _models(), ids=["terresoro4", "terresoro3"])
def test_with_a_broken_limb_an_edge_moves_as_the_edge_without_it(model):
    n, k = model.limbs, 2
    mask = 1 << (n - k)
    i, j = model.n_states, 2  # all limbs curled -> only the last limb curled
    body = Body(model, None, state=1, knobs=BodyKnobs(noise_scale=0.0, broken_limb=k))
    body.transition(i)
    start = body.pose.copy()
    step = body.transition(j)
    ei, ej = ((i - 1) & ~mask) + 1, ((j - 1) & ~mask) + 1
    assert (step.from_state, step.to_state) == (ei, ej)
    assert np.allclose(step.drawn, model.mean[ei - 1, ej - 1])
    assert not np.allclose(body.pose, start)
    # The figure's true table of such a body agrees with what it does.
    true = broken_primitives(model_primitives(model), n, k)
    from common.primitives import edge_label

    e = edge_label(i, j, model.n_states) - 1
    assert np.allclose(true.mean[e], model.mean[ei - 1, ej - 1])
    only_k = edge_label(1, 1 + mask, model.n_states) - 1
    assert true.n[only_k] == 0 and np.allclose(true.mean[only_k], 0.0)


def test_the_timed_body_draws_the_broken_limb_relaxed():
    model = load_model("default")
    timed = TimedBody(Body(model, None, knobs=BodyKnobs(broken_limb=1)))
    timed.set_state(16, 0.0)
    assert timed.curl_at(10.0) == (0.0, 1.0, 1.0, 1.0)


def test_sim_broken_limb_reaches_the_body_and_bad_values_are_refused(tmp_path):
    sim, _, _ = _simulation(SimSection(frames=False, broken_limb=3))
    assert sim.body.knobs.broken_limb == 3
    with pytest.raises(ValueError, match="broken_limb must be 0 .none. or a limb 1..3"):
        _simulation(SimSection(frames=False, broken_limb=4, model=_three_limb_file(tmp_path)),
                    load_robot("terresoro3"))  # fmt: skip
    cfg = tmp_path / "c.toml"
    cfg.write_text("[sim]\nbroken_limb = -1\n")
    with pytest.raises(ConfigError, match="sim.broken_limb"):
        load_config(str(cfg))


def _three_limb_file(tmp_path) -> str:
    p = tmp_path / "terresoro3_synthetic.json"
    synthetic_table().save(p)
    return str(p)
