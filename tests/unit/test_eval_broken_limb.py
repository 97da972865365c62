"""``terresoro eval`` honours ``[sim] broken_limb`` as the simulator does (issue 21): the
evaluator's body is built with the same knobs as the sim agent's, so an eval with a broken
limb walks the robot the sim would walk."""

from __future__ import annotations

import dataclasses

import pytest

import agents.evaluation.closed_loop as closed_loop
from agents.evaluation.evaluate import run_once
from agents.sim.agent import _simulation
from agents.sim.model import load_model
from common.config import Config
from common.gaits import load_library
from common.robot import state_bits
from common.world import load_world


@pytest.fixture
def bodies(monkeypatch):
    """Every Body the evaluator builds, and the states it took."""
    made = []

    class Recording(closed_loop.Body):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            self.taken = [self.state]
            made.append(self)

        def transition(self, *a, **kw):
            out = super().transition(*a, **kw)
            self.taken.append(self.state)
            return out

    monkeypatch.setattr(closed_loop, "Body", Recording)
    return made


def _cfg(broken: int) -> Config:
    cfg = Config()
    cfg.sim.broken_limb = broken
    cfg.sim.eval_max_cycles = 25  # enough to tell the runs apart, short for the fast lane
    return cfg


def _run(broken: int):
    return run_once(load_world("world3"), load_library(), load_model(), _cfg(broken), seed=4)


def test_an_eval_with_a_broken_limb_differs_from_one_without(bodies):
    whole, broken = _run(0), _run(2)
    assert len(bodies) == 2
    assert bodies[1].knobs.broken_limb == 2
    # The broken body never curls limb 2; the whole one does (the published gaits use it).
    assert all(not state_bits(s, 4)[1] for s in bodies[1].taken)
    assert any(state_bits(s, 4)[1] for s in bodies[0].taken)
    assert (whole.final_distance, whole.time) != (broken.final_distance, broken.time)


def test_the_evals_body_has_the_sims_knobs(bodies):
    cfg = _cfg(3)
    cfg.sim.noise_scale, cfg.sim.drift = 0.7, 0.01
    run_once(load_world("world3"), load_library(), load_model(), cfg, seed=9)
    sim, _, _ = _simulation(dataclasses.replace(cfg.sim, seed=9))
    # Every knob as the sim agent's body has it (the seed is the eval run's).
    assert dataclasses.asdict(bodies[0].knobs) == dataclasses.asdict(sim.body.knobs)
    assert bodies[0].knobs.broken_limb == 3
