"""Events carry their sender in the key (issue 23): ``events/<agent>``, read as ``events/**``,
the source taken from the key; old logs' plain ``events`` still read; the policy lets a host
put only its own agents' event keys."""

from __future__ import annotations

import pytest

from agents.deployment.deployment import load_deployment
from agents.deployment.policy import access_control, event_keys, host_rights
from agents.recorder.log_reader import read_messages
from agents.recorder.log_robot import robot_kinds_of_log
from agents.recorder.log_writer import LogWriter
from agents.recorder.recorder import key_matches
from common.codec import decode_for_key, type_for_key
from common.keys import Keys, base_topic, event_agent, widen_events
from common.messages import Event

T0 = 1_800_000_000.0


def test_an_agents_events_key_names_it_and_subscriptions_read_every_agents():
    k = Keys("r1")
    assert k.events_of("planner") == "terresoro/r1/events/planner"
    assert event_agent("terresoro/r1/events/planner") == "planner"
    assert event_agent("terresoro/r1/events") is None
    assert event_agent("terresoro/r1/estop") is None
    assert (
        base_topic("events/camera") == "events" and base_topic("estop/release") == "estop/release"
    )
    assert widen_events("terresoro/r1/events") == "terresoro/r1/events/**"
    assert widen_events("terresoro/*/events") == "terresoro/*/events/**"
    assert widen_events("terresoro/r1/pose") == "terresoro/r1/pose"
    assert type_for_key("terresoro/r1/events/sim") is Event
    for bad in ("", "a/b", "*"):
        with pytest.raises(ValueError, match="one key chunk"):
            k.events_of(bad)


def test_the_key_decides_the_source_and_a_disagreeing_payload_is_flagged():
    forged = Event(kind="stopped", message="m", source="planner", data={"n": 1}).encode()
    ev = decode_for_key("terresoro/r1/events/logger", forged)
    assert ev.source == "logger"
    assert ev.data == {"n": 1, "claimed_source": "planner"}
    honest = decode_for_key("terresoro/r1/events/camera", Event(kind="k", source="camera").encode())
    assert honest.source == "camera" and "claimed_source" not in honest.data
    unnamed = decode_for_key("terresoro/r1/events/camera", Event(kind="k").encode())
    assert unnamed.source == "camera" and unnamed.data == {}
    # The plain key (older senders, recorded logs) keeps what the payload says.
    assert decode_for_key("terresoro/r1/events", forged).source == "planner"


def test_recorder_patterns_of_events_take_every_agents():
    assert key_matches("terresoro/r1/events", "terresoro/r1/events/planner")
    assert key_matches("terresoro/r1/events", "terresoro/r1/events")
    assert not key_matches("terresoro/r1/pose", "terresoro/r1/pose/x")


def test_an_old_log_with_plain_events_and_a_new_one_both_read(tmp_path):
    started = Event(kind="sim_started", source="sim", data={"robot": "terresoro3"})
    for name, key in (("old", "terresoro/r1/events"), ("new", "terresoro/r1/events/sim")):
        path = tmp_path / f"{name}.mcap"
        log = LogWriter(path)
        log.write(key, started.encode(), T0)
        log.close()
        (rec,) = list(read_messages(path))
        assert decode_for_key(rec.key, rec.payload).source == "sim"
        assert robot_kinds_of_log(path) == {"r1": "terresoro3"}


DEPLOYMENT = """
[security]
certs = "pki"
operators = ["laptop"]
[hosts.desktop]
router = true
[hosts.desktop.agents.planner]
[hosts.robot]
[hosts.robot.agents.actuator]
[hosts.robot.agents.emulator]
command = ["actuator", "emulate"]
[hosts.camera]
[hosts.laptop]
"""


def test_a_host_puts_only_its_own_agents_and_its_own_event_keys(tmp_path):
    path = tmp_path / "d.toml"
    path.write_text(DEPLOYMENT)
    dep = load_deployment(path)
    assert event_keys(dep.host("desktop")) == {"events/planner", "events/desktop"}
    assert event_keys(dep.host("robot")) == {
        "events/actuator",
        "events/emulator",
        "events/robot",
    }
    # A host named like an agent it does not run cannot speak as that agent.
    assert event_keys(dep.host("camera")) == set()
    assert "events/laptop" in host_rights(dep, dep.host("laptop"))["put"]
    acl = access_control(dep)
    (anyone,) = [r for r in acl["rules"] if r["id"] == "anyone_publishes"]
    assert anyone["key_exprs"] == ["terresoro/*/estop"]  # no plain events for anyone
    puts = [k for r in acl["rules"] if "put" in r["messages"] for k in r["key_exprs"]]
    assert "terresoro/*/events" not in puts
    assert not any(k.endswith("/events/*") or k.endswith("/events/**") for k in puts)


REPLAY = """
[security]
certs = "pki"
{extra}
[hosts.desktop]
router = true
[hosts.desktop.agents.planner]
[hosts.player]
[hosts.player.agents.replay]
args = ["run.mcap"]
"""


def test_a_replay_host_puts_recorded_topics_but_no_command_or_release_unless_allowed(tmp_path):
    from agents.deployment.deployment import DeploymentError
    from agents.deployment.policy import REPLAY_NEVER

    path = tmp_path / "d.toml"
    path.write_text(REPLAY.format(extra=""))
    dep = load_deployment(path)
    put = host_rights(dep, dep.host("player"))["put"]
    assert {"pose", "world", "plan", "supervisor/status", "camera/frame", "gait/status"} <= put
    assert {"events/replay", "events/player"} <= put
    assert not put & set(REPLAY_NEVER) and "events" not in put and "events/planner" not in put
    path.write_text(REPLAY.format(extra='replay = ["gait/command"]'))
    put = host_rights(load_deployment(path), load_deployment(path).host("player"))["put"]
    assert "gait/command" in put and "estop/release" not in put
    path.write_text(REPLAY.format(extra='replay = ["gait/cmd"]'))
    with pytest.raises(DeploymentError, match="security.replay names 'gait/cmd'"):
        access_control(load_deployment(path))
