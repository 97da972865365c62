"""Mutual TLS and the router's access control, as a secure deployment file sets them up:
real routers and agents on loopback, certificates made by `terresoro certs`."""

from __future__ import annotations

import datetime as dt
import json
import shutil
import subprocess
import threading

import pytest
import zenoh
from support import ROOT, free_port, port_open, stop_processes, terresoro_cmd, wait_until

from agents.actuator.agent import run_actuator
from agents.actuator.emulator import Board, TcpServer
from agents.deployment import certs
from agents.deployment.deployment import load_deployment
from common.bus import Bus, BusConfig, BusError
from common.config import Config
from common.messages import Estop, Event, GaitCommand, Pose
from common.zenoh_session import zenoh_config

DEPLOYMENT = """
[security]
certs = "pki"
[hosts.desktop]
address = "127.0.0.1"
port = {port}
router = true
[hosts.desktop.agents.planner]
[hosts.robot]
[hosts.robot.agents.actuator]
args = ["--port", "socket://127.0.0.1:1"]
[hosts.intruder]
[hosts.intruder.agents.record]
"""


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A secure deployment's router (access control on) and its certificates."""
    tmp = tmp_path_factory.mktemp("lab")
    port = free_port()
    path = tmp / "deployment.toml"
    path.write_text(DEPLOYMENT.format(port=port))
    subprocess.run(terresoro_cmd("certs", "init", str(tmp / "pki")), cwd=ROOT, check=True)
    subprocess.run(
        terresoro_cmd("certs", "issue", str(tmp / "pki"), "--deployment", str(path)),
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    dep = load_deployment(path)
    acl = dep.write_router_config(tmp / "logs", "desktop")
    router = subprocess.Popen(
        terresoro_cmd(*dep.router_argv(dep.host("desktop"), acl)),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    wait_until(lambda: port_open(port) or router.poll() is not None, timeout=15, what="router")
    assert router.poll() is None, router.stdout.read()
    try:
        yield dep, tmp / "pki", f"tls/127.0.0.1:{port}"
    finally:
        stop_processes([router])


def _bus(lab, host: str, **kw) -> Bus:
    dep, pki, endpoint = lab
    kw.setdefault("connect", [endpoint])
    return Bus(BusConfig(certs=str(kw.pop("certs", pki)), host=host, **kw))


def test_clients_without_a_lab_certificate_cannot_connect(lab, tmp_path):
    dep, pki, endpoint = lab
    # Trusts the router, offers no certificate of its own: the router refuses it.
    zc = zenoh.Config()
    zc.insert_json5("mode", '"client"')
    zc.insert_json5("connect/endpoints", json.dumps([endpoint]))
    zc.insert_json5("scouting/multicast/enabled", "false")
    zc.insert_json5("transport/link/tls", json.dumps({"root_ca_certificate": str(pki / "ca.pem")}))
    with pytest.raises(zenoh.ZError):
        zenoh.open(zc).close()
    # Plain TCP to the TLS port.
    with pytest.raises(BusError, match="cannot reach a Zenoh router"):
        Bus(BusConfig(connect=[endpoint.replace("tls/", "tcp/")]))
    # A certificate of another CA: refused, and the reason is found and told.
    other = tmp_path / "other"
    certs.init_ca(other)
    certs.issue(other, "rogue", ips=["127.0.0.1"])
    with pytest.raises(BusError) as e:
        Bus(BusConfig(connect=[endpoint], certs=str(other), host="rogue"))
    assert "the router's certificate was refused" in str(e.value)
    # And a TLS endpoint without certificates configured says what is missing.
    with pytest.raises(BusError, match="no certificates are configured"):
        Bus(BusConfig(connect=[endpoint]))


def test_expired_and_wrong_host_certificates_are_refused_saying_so(lab, tmp_path):
    dep, pki, endpoint = lab
    mine = tmp_path / "pki"
    shutil.copytree(pki, mine)
    past = dt.datetime.now(dt.UTC) - dt.timedelta(days=3)
    certs.issue(mine, "old", ips=["127.0.0.1"], days=1, not_before=past)
    cfg = BusConfig(connect=[endpoint], certs=str(mine), host="old")
    with pytest.raises(BusError, match=r"host 'old': certificate .*old.pem expired on"):
        Bus(cfg)
    # Zenoh's handshake refuses it too (without our check, it just cannot connect).
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh_config(cfg)).close()
    # A certificate copied from another host.
    shutil.copy(mine / "robot.pem", mine / "vision.pem")
    shutil.copy(mine / "robot.key", mine / "vision.key")
    with pytest.raises(BusError, match="issued for host 'robot', not 'vision'"):
        Bus(BusConfig(connect=[endpoint], certs=str(mine), host="vision"))
    # The router reached by a name its certificate does not carry.
    port = endpoint.rpartition(":")[2]
    with pytest.raises(BusError, match="certificate is not valid for 'localhost'"):
        _bus(lab, "robot", connect=[f"tls/localhost:{port}"])


@pytest.fixture
def robot(lab):
    """The actuator agent on host robot, through TLS, v1 board emulated at 20x."""
    dep, pki, endpoint = lab
    board = Board("v1", speed=20.0)
    server = TcpServer(board)
    board.start()
    cfg = Config()
    cfg.bus.connect = [endpoint]
    cfg.bus.certs, cfg.bus.host = str(pki), "robot"
    cfg.actuator.port, cfg.actuator.dialect = server.url, "v1"
    cfg.actuator.heartbeat_timeout = 40.0
    cfg.actuator.command_sources = ["planner"]  # what the deployment file sets
    stop = threading.Event()
    bridges = []
    t = threading.Thread(
        target=run_actuator, args=(cfg,), kwargs={"stop": stop, "ready": bridges.append}
    )
    t.start()
    try:
        wait_until(lambda: bridges and bridges[0].ready, timeout=15, what="bridge ready")
        yield board, bridges[0]
    finally:
        stop.set()
        t.join(timeout=10)
        server.close()
        board.close()


def test_only_the_planners_host_moves_the_robot(lab, robot):
    board, bridge = robot
    seen = []
    with _bus(lab, "robot") as watcher, _bus(lab, "intruder") as intruder:
        watcher.subscribe_any("terresoro/r1/**", seen.append)
        with _bus(lab, "desktop") as desktop:
            cmd = desktop.publisher("gait/command")
            wait_until(lambda: cmd.matching, what="the bridge's subscription")
            moves = len(board.changes)  # the board's boot relaxes the limbs
            # An authenticated host that is not the planner's, claiming to be the planner:
            pub = intruder.publisher("gait/command")
            wait_until(lambda: pub.matching, what="routes from the intruder")
            pub.put(
                GaitCommand(gait="B", states=[16, 7], cycles=50, command_id=66, source="planner")
            )
            intruder.publisher("pose").put(Pose(x=9.0, y=9.0, theta=0.0))
            # Then something it may publish: once that has arrived, the others would have.
            intruder.publish(Event(kind="probe", message="after the command", source="intruder"))
            wait_until(lambda: any(k.endswith("/events") for k, _ in seen), what="the probe")
            keys = [k for k, _ in seen]
            assert "terresoro/r1/gait/command" not in keys and "terresoro/r1/pose" not in keys
            assert len(board.changes) == moves and bridge.stats()["commands"] == 0
            # Any authenticated host may stop the robot.
            intruder.publish(Estop(reason="intruder pressed it"))
            wait_until(lambda: bridge.stats()["estop"], what="estop from another host")
            intruder.publish(Estop(reason="", active=False))
            wait_until(lambda: not bridge.stats()["estop"], what="estop released")
            # The planner's host may command: once from the planner, once from a script.
            cmd.put(GaitCommand(gait="B", states=[16, 7], cycles=1, command_id=1, source="planner"))
            cmd.put(GaitCommand(gait="B", states=[16, 7], cycles=1, command_id=2, source="script"))
            wait_until(lambda: bridge.stats()["refused"] == 1, what="the script's refused")
            statuses = [m for k, m in seen if k.endswith("gait/status")]
            wait_until(
                lambda: (
                    statuses.extend(m for k, m in seen[len(statuses) :] if False)
                    or any(
                        m.command_id == 1 and m.kind == "done"
                        for k, m in seen
                        if k.endswith("gait/status")
                    )
                ),
                what="the planner's command done",
            )
    refused = [m for k, m in seen if k.endswith("gait/status") and m.command_id == 2]
    assert refused and refused[-1].kind == "error" and "refused" in refused[-1].error
    assert [s for _, s in board.changes][moves : moves + 2] == [16, 7]


def test_a_router_beyond_loopback_without_tls_is_warned_about(tmp_path):
    from agents.cli.bus_commands import exposure_warnings

    assert exposure_warnings(["tcp/127.0.0.1:7447", "tls/0.0.0.0:7447", "tcp/[::1]:7447"]) == []
    (warning,) = exposure_warnings(["tcp/0.0.0.0:7447"])
    assert "without TLS" in warning and "gait/command" in warning
    # The loopback default stays plain TCP with no TLS settings.
    assert zenoh_config(BusConfig()).get_json("transport/link/tls/root_ca_certificate") == "null"
    port = free_port()
    r = subprocess.Popen(
        terresoro_cmd("router", "--listen", f"tcp/0.0.0.0:{port}"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        wait_until(lambda: port_open(port), timeout=15, what="router")
    finally:
        stop_processes([r])
    assert f"warning: tcp/0.0.0.0:{port} is reachable beyond this machine" in r.stderr.read()
