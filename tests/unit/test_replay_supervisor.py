"""Offline replay: the recorded inputs of a closed-loop run, fed into the planner's pure
supervisor in-process, reproduce the recorded plans and re-plan decisions.

``tests/data/supervisor_run.mcap`` is a real run of ``terresoro demo`` (world1, seed 0;
made by ``tests/data/make_supervisor_run.py``). The supervisor is fed in log order, with
``now`` = the recorder's receive time, from the planner's first recorded status on (before
it the planner was not yet up, so it saw nothing of the bus). Liveliness is not recorded:
the bridge counts as alive from its first event.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from support import ROOT

from agents.planner.supervisor import Supervisor
from agents.recorder.log_reader import metadata, read_messages
from common.codec import decode_for_key
from common.config import PlannerSection, SupervisorSection
from common.gaits import load_library
from common.messages import GaitCommand, Plan
from common.world import load_world

RUN = ROOT / "tests" / "data" / "supervisor_run.mcap"


def _sections():
    meta = metadata(RUN)["terresoro.recorder"]
    p, s = json.loads(meta["planner"]), json.loads(meta["supervisor"])
    known_p = {f for f in PlannerSection.__dataclass_fields__}
    known_s = {f for f in SupervisorSection.__dataclass_fields__}
    return (
        meta["world"],
        PlannerSection(**{k: v for k, v in p.items() if k in known_p}),
        SupervisorSection(**{k: v for k, v in s.items() if k in known_s}),
    )


def replay_into_supervisor(path):
    """Feed the recorded inputs to a fresh Supervisor; return (its outputs, recorded ones)."""
    world_name, psec, ssec = _sections()
    world = load_world(world_name)
    sup = Supervisor(world, load_library(psec.gaits), psec, ssec, source="planner")
    outputs, recorded = [], []
    started = False
    for m in read_messages(path):
        topic = m.key.split("/", 2)[2]
        msg = decode_for_key(m.key, m.payload)
        now = m.log_time
        if topic in ("plan", "gait/command"):
            recorded.append(msg)
            continue
        if topic == "supervisor/status":
            if not started:  # the planner is up: it pursues the world's goal (--world-goal)
                started = True
                outputs += sup.set_goal((*world.goal, world.goal_radius), now)
            continue
        if topic == "events":
            if msg.source == "actuator" and sup.bridge_alive is None:
                outputs += sup.on_bridge_alive(True, now)
            continue
        if not started:
            continue
        if topic == "pose":
            outputs += sup.on_pose(msg, now)
        elif topic == "gait/status":
            outputs += sup.on_gait_status(msg, now)
        elif topic == "estop":
            outputs += sup.on_estop(msg, now)
        elif topic == "world":
            outputs += sup.on_world(msg, now)
        elif topic == "goal":
            outputs += sup.set_goal(msg, now)
    return sup, outputs, recorded


@pytest.fixture(scope="module")
def replayed():
    return replay_into_supervisor(RUN)


def test_replayed_supervisor_makes_the_recorded_plans(replayed):
    sup, outputs, recorded = replayed
    plans = [o for o in outputs if isinstance(o, Plan)]
    rec_plans = [r for r in recorded if isinstance(r, Plan)]
    assert len(rec_plans) >= 3, "the shipped run has re-plans"
    assert len(plans) == len(rec_plans)
    for ours, theirs in zip(plans, rec_plans, strict=True):
        assert ours.plan_id == theirs.plan_id
        assert ours.reason == theirs.reason  # the re-plan decision and its cause
        assert ours.status == theirs.status
        assert [(s.gait, s.cycles) for s in ours.steps] == [
            (s.gait, s.cycles) for s in theirs.steps
        ]
        np.testing.assert_allclose(ours.start, theirs.start, atol=1e-12)
        np.testing.assert_allclose(ours.predicted, theirs.predicted, atol=1e-9)
    assert sup.mode == "reached"


def test_replayed_supervisor_sends_the_recorded_gait_commands(replayed):
    _sup, outputs, recorded = replayed
    ours = [
        (c.command_id, c.gait, c.cycles, c.plan_id) for c in outputs if isinstance(c, GaitCommand)
    ]
    theirs = [
        (c.command_id, c.gait, c.cycles, c.plan_id) for c in recorded if isinstance(c, GaitCommand)
    ]
    assert len(theirs) > 50 and ours == theirs
