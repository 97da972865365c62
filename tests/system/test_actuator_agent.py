"""The actuator agent on a real bus (router fixture): commands in, statuses out."""

from __future__ import annotations

import subprocess
import threading
import time

import pytest
from support import ROOT, free_port, port_open, stop_processes, terresoro_cmd, wait_until

from agents.actuator.agent import run_actuator
from agents.actuator.emulator import Board, TcpServer
from common.bus import Bus
from common.config import Config
from common.messages import Estop, GaitCommand, SupervisorStatus


def _status(bus: Bus) -> dict:
    replies = bus.query(bus.keys.service("actuator", "status"), timeout=1.0)
    return replies[0] if replies else {}


def _publish(bus: Bus, topic: str, msg) -> None:
    pub = bus.publisher(topic)
    wait_until(lambda: pub.matching, what=f"a subscriber of {topic}")
    pub.put(msg)


@pytest.fixture
def agent(bus_config):
    """The actuator agent in this process (v1, emulated board on TCP at 20x)."""
    board = Board("v1", speed=20.0)
    server = TcpServer(board)
    board.start()
    cfg = Config()
    cfg.bus.connect = list(bus_config.connect)
    cfg.actuator.port = server.url
    cfg.actuator.dialect = "v1"
    cfg.actuator.heartbeat_timeout = 40.0  # the board's clock runs 20x: 2 s of wall time
    cfg.actuator.reply_timeout = 2.0
    stop = threading.Event()
    bridges = []
    thread = threading.Thread(
        target=run_actuator,
        args=(cfg,),
        kwargs={"stop": stop, "ready": bridges.append},
        daemon=True,
    )
    thread.start()
    wait_until(lambda: bridges and bridges[0].ready, timeout=15, what="actuator ready")
    yield board, bridges[0]
    stop.set()
    thread.join(timeout=10)
    server.close()
    board.close()


def test_gait_command_in_gait_status_out(agent, bus_config):
    board, bridge = agent
    with Bus(bus_config) as bus:
        got = bus.subscribe("gait/status")
        wait_until(lambda: _status(bus).get("ready"), what="status service")
        _publish(
            bus, "gait/command", GaitCommand(gait="I", states=[2, 8, 1], cycles=2, command_id=21)
        )
        statuses = []
        wait_until(
            lambda: statuses.extend(got.drain()) or (statuses and statuses[-1].done), what="done"
        )
        assert [s.kind for s in statuses] == ["accepted"] + (["state"] * 3 + ["cycle"]) * 2 + [
            "done"
        ]
        assert all(s.command_id == 21 and s.gait == "I" for s in statuses)
        assert statuses[-1].cycle == 2 and statuses[-1].done
        # Malformed commands are counted and dropped; the agent keeps running.
        bus.publisher("gait/command").put_bytes(b"\xc1 not msgpack")
        wait_until(lambda: _status(bus).get("malformed") == 1, what="malformed counted")
        assert "msgpack" in _status(bus)["last_malformed"]


def test_estop_on_the_bus_stops_and_latches(agent, bus_config):
    board, bridge = agent
    with Bus(bus_config) as bus:
        got = bus.subscribe("gait/status")
        _publish(
            bus,
            "gait/command",
            GaitCommand(gait="B", states=[16, 7, 5, 11, 14], cycles=500, command_id=1),
        )
        wait_until(lambda: board.limbs != 1, what="running")
        _publish(bus, "estop", Estop(reason="operator"))
        wait_until(lambda: any(s.kind == "stopped" for s in got.drain()), what="stopped")
        assert board.limbs == 1
        _publish(bus, "gait/command", GaitCommand(gait="B", states=[16], cycles=1, command_id=2))
        wait_until(
            lambda: any(s.kind == "error" and "estop" in s.error for s in got.drain()),
            what="refused",
        )
        _publish(bus, "estop", Estop(reason="", active=False))
        wait_until(lambda: not bridge.stats()["estop"], what="released")
        _publish(bus, "gait/command", GaitCommand(gait="B", states=[16], cycles=1, command_id=3))
        wait_until(
            lambda: any(s.kind == "done" and s.command_id == 3 for s in got.drain()), what="done"
        )


def test_supervisor_disappearing_stops_the_robot(agent, bus_config):
    board, bridge = agent
    with Bus(bus_config) as bus:
        got = bus.subscribe("gait/status")
        planner = Bus(bus_config, agent="planner")
        _publish(
            bus,
            "gait/command",
            GaitCommand(gait="B", states=[16, 7, 5, 11, 14], cycles=500, command_id=9),
        )
        wait_until(lambda: board.limbs != 1, what="running")
        planner.close()
        final = []
        wait_until(lambda: final.extend(s for s in got.drain() if s.done) or final, what="stopped")
        assert final[0].kind == "stopped" and "supervisor" in final[0].error
        assert board.limbs == 1


def test_supervisor_status_falling_silent_trips_the_watchdog(agent, bus_config):
    board, bridge = agent
    with Bus(bus_config) as bus:
        got = bus.subscribe("gait/status")
        status = bus.publisher("supervisor/status")
        wait_until(lambda: status.matching, what="the bridge subscribing supervisor/status")
        last_word = time.monotonic()  # the supervisor's last status: none after this one
        status.put(SupervisorStatus(mode="executing"))
        wait_until(lambda: bridge.stats()["watchdog_armed"], what="watchdog armed")
        _publish(
            bus,
            "gait/command",
            GaitCommand(gait="B", states=[16, 7, 5, 11, 14], cycles=500, command_id=4),
        )
        wait_until(lambda: board.limbs != 1, what="running")
        final = []
        wait_until(lambda: final.extend(s for s in got.drain() if s.done) or final, what="stop")
        t_rest = board.wait_for_limbs(1, timeout=2)
        assert final[0].kind == "stopped" and "watchdog" in final[0].error
        assert t_rest is not None and 1.0 <= t_rest - last_word < 1.5, t_rest - last_word
        assert _status(bus)["watchdog_trips"] == 1


def test_cli_emulator_publishes_limbs_and_cli_bridge_runs_commands(router, bus_config):
    port = free_port()
    procs = []
    try:
        procs.append(
            subprocess.Popen(
                terresoro_cmd(
                    "actuator",
                    "emulate",
                    "--dialect",
                    "legacy",
                    "--listen",
                    f"127.0.0.1:{port}",
                    "--speed",
                    "20",
                    "--publish-limbs",
                    "--connect",
                    router.endpoint,
                ),
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
        )
        wait_until(
            lambda: port_open(port) or procs[0].poll() is not None, timeout=20, what="emulator"
        )
        procs.append(
            subprocess.Popen(
                terresoro_cmd(
                    "actuator",
                    "--port",
                    f"socket://127.0.0.1:{port}",
                    "--dialect",
                    "legacy",
                    "--connect",
                    router.endpoint,
                    "--set",
                    "actuator.banner_wait=0.2",
                ),
                cwd=ROOT,
                stdout=subprocess.PIPE,
                stderr=subprocess.STDOUT,
                text=True,
            )
        )
        with Bus(bus_config) as bus:
            limbs = bus.subscribe("sim/limbs")
            got = bus.subscribe("gait/status")
            wait_until(lambda: _status(bus).get("ready"), timeout=20, what="CLI actuator ready")
            _publish(
                bus,
                "gait/command",
                GaitCommand(gait="K", states=[5, 14, 1], cycles=1, command_id=4),
            )
            statuses = []
            wait_until(
                lambda: statuses.extend(got.drain()) or (statuses and statuses[-1].done),
                timeout=15,
                what="done",
            )
            assert [s.kind for s in statuses] == [
                "accepted",
                "state",
                "state",
                "state",
                "cycle",
                "done",
            ]
            seen = []
            wait_until(
                lambda: seen.extend(m.state for m in limbs.drain()) or seen[-3:] == [5, 14, 1],
                what="limb states on sim/limbs",
            )
            agents = {a["agent"] for a in bus.alive_agents()}
            assert {"actuator", "emulator"} <= agents
    finally:
        stop_processes(procs)
    assert all(p.returncode == 0 for p in procs), [p.stdout.read() for p in procs]


def test_cli_refuses_a_missing_port_clearly():
    r = subprocess.run(
        terresoro_cmd("actuator"), cwd=ROOT, capture_output=True, text=True, timeout=60
    )
    assert r.returncode == 2 and "--port" in r.stderr
    r = subprocess.run(
        terresoro_cmd("actuator", "emulate", "--speed", "0"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "--speed" in r.stderr


def test_cli_emulator_on_a_pty_answers_hello():
    import re

    import serial

    from agents.actuator import protocol as P

    proc = subprocess.Popen(
        terresoro_cmd("actuator", "emulate", "--dialect", "v1", "--pty"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        m = re.search(r"on (/dev/\S+)", line)
        assert m, line
        with serial.serial_for_url(m.group(1), timeout=0.05) as port:
            port.write(P.encode_v1_command(P.V1Command(1, "hello")))
            got = bytearray()
            want = P.v1_frame("ack 1 1 8 20")
            wait_until(lambda: got.extend(port.read(100)) or want in got, what="ack")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert proc.returncode == 0


def test_cli_emulates_a_three_limb_v1_board_for_terresoro3():
    """``actuator emulate --robot-kind terresoro3`` serves a three-limb v1 board (its hello
    says 3, a state over 8 is refused); legacy is refused for it, and so is a bridge of the
    legacy dialect for a three-limb robot."""
    import re

    import serial

    from agents.actuator import protocol as P

    proc = subprocess.Popen(
        terresoro_cmd("actuator", "emulate", "--robot-kind", "terresoro3", "--pty"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        line = proc.stdout.readline()
        assert "v1 board with 3 limbs" in line, line
        m = re.search(r"on (/dev/\S+)", line)
        with serial.serial_for_url(m.group(1), timeout=0.05) as port:
            port.write(P.encode_v1_command(P.V1Command(1, "hello")))
            port.write(P.v1_frame("2 def 0 9"))
            got = bytearray()
            want = P.v1_frame("ack 1 1 8 20 3") + P.v1_frame("nack 2 range")
            wait_until(lambda: got.extend(port.read(100)) or want in got, what="ack, nack")
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    assert proc.returncode == 0
    for argv, words in (
        (("actuator", "emulate", "--dialect", "legacy"), "legacy is the published four-limb"),
        # [actuator] dialect unset is the robot's (v1); an explicit legacy is refused
        (
            ("actuator", "--dialect", "legacy", "--port", "loop://"),
            "actuator dialect legacy: legacy is the published",
        ),  # fmt: skip
    ):
        r = subprocess.run(
            terresoro_cmd(*argv, "--robot-kind", "terresoro3"),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
        )
        assert r.returncode == 2 and words in r.stderr and "--dialect v1" in r.stderr, r.stderr
