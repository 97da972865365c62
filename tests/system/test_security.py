"""Mutual TLS and the router's access control, as a secure deployment file sets them up:
real routers and agents on loopback, certificates made by `terresoro certs`."""

from __future__ import annotations

import datetime as dt
import json
import shutil
import signal
import subprocess
import sys
import threading

import pytest
import zenoh
from support import ROOT, free_port, port_open, stop_processes, terresoro_cmd, wait_until

from agents.actuator.agent import run_actuator
from agents.actuator.emulator import Board, TcpServer
from agents.deployment import certs
from agents.deployment.deployment import load_deployment
from agents.recorder.agent import BusRecorder
from agents.recorder.recorder import RecorderSettings
from common.bus import Bus, BusConfig, BusError
from common.config import Config
from common.keys import ESTOP_RELEASE, base_topic, topic_of
from common.messages import Estop, Event, GaitCommand, Pose
from common.zenoh_session import zenoh_config

# The README's lab with a router per site (desktop and vision), an operator's laptop that
# reaches the bus through the desktop's router, and the logger with the recorder.
DEPLOYMENT = """
[security]
certs = "pki"
operators = ["laptop"]
revoked = ["retired"]
[hosts.desktop]
address = "127.0.0.1"
port = {port}
dns = ["localhost"]
router = true
[hosts.desktop.agents.planner]
[hosts.vision]
address = "127.0.0.1"
port = {port2}
router = true
[hosts.vision.agents.camera]
[hosts.robot]
[hosts.robot.agents.actuator]
args = ["--port", "socket://127.0.0.1:1"]
[hosts.logger]
[hosts.logger.agents.record]
args = ["-o", "runs/today.mcap"]
[hosts.laptop]
connect = ["desktop"]
"""


def _start_router(dep, host: str, folder):
    acl = dep.write_router_config(folder, host)
    router = subprocess.Popen(
        terresoro_cmd(*dep.router_argv(dep.host(host), acl)),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    port = dep.host(host).port
    wait_until(lambda: port_open(port) or router.poll() is not None, timeout=15, what="router")
    assert router.poll() is None, router.stdout.read()
    return router


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """A secure deployment's two routers (access control on, meshed) and its certificates;
    (deployment, pki folder, the desktop router's endpoint)."""
    tmp = tmp_path_factory.mktemp("lab")
    port, port2 = free_port(), free_port()
    path = tmp / "deployment.toml"
    path.write_text(DEPLOYMENT.format(port=port, port2=port2))
    subprocess.run(terresoro_cmd("certs", "init", str(tmp / "pki")), cwd=ROOT, check=True)
    subprocess.run(
        terresoro_cmd("certs", "issue", str(tmp / "pki"), "--deployment", str(path)),
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    dep = load_deployment(path)
    routers = []
    try:
        routers.append(_start_router(dep, "desktop", tmp / "logs"))
        routers.append(_start_router(dep, "vision", tmp / "logs"))
        yield dep, tmp / "pki", f"tls/127.0.0.1:{port}"
    finally:
        stop_processes(routers)


def _vision_router(lab) -> str:
    dep = lab[0]
    return dep.endpoint(dep.host("vision"))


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
    # Plain TCP to the TLS port: refused, and told that the router speaks TLS.
    with pytest.raises(BusError, match="speaks TLS, not plain tcp"):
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


def test_a_rogue_router_is_refused_before_zenoh_connects(lab, tmp_path):
    """Zenoh's TLS client also trusts the public web CAs; terresoro checks the router
    against the lab CA itself, so a waiting agent does not wait for a rogue router."""
    dep, pki, _ep = lab
    other = tmp_path / "other"
    certs.init_ca(other)
    certs.issue(other, "rogue", ips=["127.0.0.1"])
    port = free_port()
    rogue = subprocess.Popen(
        terresoro_cmd(
            "router", "--listen", f"tls/127.0.0.1:{port}", "--set", f"bus.certs={other}",
            "--set", "bus.host=rogue",
        ),
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        wait_until(lambda: port_open(port), timeout=15, what="the rogue router")
        errors: list[Exception] = []

        def attempt() -> None:  # without the check, Zenoh waits for ever (--wait)
            try:
                _bus(lab, "robot", connect=[f"tls/127.0.0.1:{port}"], wait=True).close()
            except BusError as e:
                errors.append(e)

        t = threading.Thread(target=attempt, daemon=True)
        t.start()
        t.join(timeout=10)
        assert errors, "a waiting agent kept waiting for a rogue router"
        assert "is not the lab's; terresoro trusts only the lab CA" in str(errors[0])
    finally:
        stop_processes([rogue])


def test_expired_and_wrong_host_certificates_are_refused_saying_so(lab, tmp_path):
    dep, pki, endpoint = lab
    mine = tmp_path / "pki"
    shutil.copytree(pki, mine)
    past = dt.datetime.now(dt.UTC) - dt.timedelta(days=3)
    certs.issue(mine, "old", ips=["127.0.0.1"], days=1, not_before=past)
    cfg = BusConfig(connect=[endpoint], certs=str(mine), host="old")
    with pytest.raises(
        BusError, match=r"host 'old' \(\[bus\] host\): certificate .*old.pem expired on"
    ):
        Bus(cfg)
    # Zenoh's handshake refuses it too (without our check, it just cannot connect).
    with pytest.raises(zenoh.ZError):
        zenoh.open(zenoh_config(cfg)).close()
    # A certificate copied from another host.
    shutil.copy(mine / "robot.pem", mine / "vision.pem")
    shutil.copy(mine / "robot.key", mine / "vision.key")
    with pytest.raises(BusError, match="issued for host 'robot', not 'vision'"):
        Bus(BusConfig(connect=[endpoint], certs=str(mine), host="vision"))
    # The router reached by a name its certificate does not carry (the vision router's),
    # and by one it does (the desktop's `dns = ["localhost"]`; the vision router dials it so).
    port = _vision_router(lab).rpartition(":")[2]
    with pytest.raises(BusError, match="certificate is not valid for 'localhost'"):
        _bus(lab, "robot", connect=[f"tls/localhost:{port}"])
    assert dep.endpoint(dep.host("desktop")).startswith("tls/localhost:")
    assert f"--connect {dep.endpoint(dep.host('desktop'))}" in " ".join(
        dep.router_argv(dep.host("vision"), None)
    )
    with _bus(lab, "robot", connect=[dep.endpoint(dep.host("desktop"))]) as by_name:
        assert by_name.alive_agents(timeout=0.5) == []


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


def _seen(seen, suffix: str) -> list:
    """The messages of ``seen`` on keys ending in ``suffix``; ``/events`` takes every
    agent's ``events/<agent>`` too."""
    if suffix == "/events":
        return [m for k, m in seen if base_topic(topic_of(k)) == "events"]
    return [m for k, m in seen if k.endswith(suffix)]


def test_only_the_planners_host_moves_the_robot_and_only_named_hosts_release(lab, robot):
    board, bridge = robot
    seen = []
    with (
        _bus(lab, "robot") as watcher,
        _bus(lab, "logger") as intruder,
        _bus(lab, "vision-router", connect=[_vision_router(lab)]) as router_key,
        _bus(lab, "vision-router") as router_key_desktop,
        _bus(lab, "vision", connect=[_vision_router(lab)]) as vision,
    ):
        watcher.subscribe_any("terresoro/r1/**", seen.append)
        with _bus(lab, "desktop") as desktop:
            cmd = desktop.publisher("gait/command")
            wait_until(lambda: cmd.matching, what="the bridge's subscription")
            moves = len(board.changes)  # the board's boot relaxes the limbs
            # An authenticated host that is not the planner's, claiming to be the planner;
            # and the vision site's router key (it lives on the vision host), straight to
            # its own router and to the desktop's: routers forward, they do not originate.
            for bus in (intruder, router_key, router_key_desktop):
                pub = bus.publisher("gait/command")
                wait_until(lambda pub=pub: pub.matching, what="routes to the bridge")
                pub.put(
                    GaitCommand(
                        gait="B", states=[16, 7], cycles=50, command_id=66, source="planner"
                    )
                )
            intruder.publisher("pose").put(Pose(x=9.0, y=9.0, theta=0.0))
            # Then something they may publish: once that has arrived, the others would have.
            intruder.publish(Event(kind="probe", message="after the command", source="logger"))
            # A router's own name has no event key: it speaks for the hosts behind it.
            router_key.source = "vision"
            router_key.publish(Event(kind="probe", message="after", source="vision-router"))
            wait_until(lambda: len(_seen(seen, "/events")) >= 2, what="the probes")
            keys = [k for k, _ in seen]
            assert "terresoro/r1/gait/command" not in keys and "terresoro/r1/pose" not in keys
            assert len(board.changes) == moves and bridge.stats()["commands"] == 0
            # Any authenticated host may press estop, but not release it: on `estop` the
            # bridge of a secure deployment drops a release (saying so), on
            # `estop/release` the router does (only the planner's host and the operators).
            intruder.publish(Estop(reason="logger pressed it", source="logger"))
            wait_until(lambda: bridge.stats()["estop"], what="estop from another host")
            intruder.publish(Estop(reason="", active=False, source="logger"))
            intruder.publisher(ESTOP_RELEASE).put(Estop(reason="", active=False, source="x"))
            router_key.publisher(ESTOP_RELEASE).put(Estop(reason="", active=False, source="x"))
            intruder.publish(Event(kind="probe", message="after the release", source="logger"))
            wait_until(lambda: len(_seen(seen, "/events")) >= 3, what="the probe")
            wait_until(
                lambda: (
                    any(m.kind == "estop_release_refused" for m in _seen(seen, "/events"))
                    or not bridge.stats()["estop"]
                ),
                what="the bridge's word on the dropped release",
            )
            assert bridge.stats()["estop"], "released by a host that may not release"
            assert "terresoro/r1/estop/release" not in [k for k, _ in seen]
            # What the vision host's own certificate publishes, its router forwards.
            vision.publish(Pose(x=1.0, y=2.0, theta=0.0, source="camera"))
            wait_until(lambda: _seen(seen, "/pose"), what="the camera's pose via two routers")
            # The operator's laptop releases, as an operator would.
            dep, pki, ep = lab
            r = subprocess.run(
                terresoro_cmd(
                    "pub", ESTOP_RELEASE, '{"active": false, "reason": "checked"}', "--connect",
                    ep, "--set", f"bus.certs={pki}", "--set", "bus.host=laptop",
                ),
                cwd=ROOT, capture_output=True, text=True, timeout=60,
            )  # fmt: skip
            assert r.returncode == 0, r.stderr
            wait_until(lambda: not bridge.stats()["estop"], what="estop released")
            # The planner's host may command: once from the planner, once from a script.
            cmd.put(GaitCommand(gait="B", states=[16, 7], cycles=1, command_id=1, source="planner"))
            cmd.put(GaitCommand(gait="B", states=[16, 7], cycles=1, command_id=2, source="script"))
            wait_until(lambda: bridge.stats()["refused"] == 1, what="the script's refused")
            wait_until(
                lambda: any(
                    m.command_id == 1 and m.kind == "done" for m in _seen(seen, "gait/status")
                ),
                what="the planner's command done",
            )
    refused = [m for m in _seen(seen, "gait/status") if m.command_id == 2]
    assert refused and refused[-1].kind == "error" and "refused" in refused[-1].error
    assert [s for _, s in board.changes][moves : moves + 2] == [16, 7]


def test_services_liveliness_and_the_recorders_folder_under_the_policy(lab, tmp_path):
    dep, _pki, _ep = lab
    runs = tmp_path / "runs"
    runs.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (runs / "kept.mcap").write_text("an earlier run")
    with (
        _bus(lab, "logger") as logger,
        _bus(lab, "vision", connect=[_vision_router(lab)]) as vision,
        _bus(lab, "laptop") as laptop,
    ):
        rec = BusRecorder(logger, RecorderSettings(output=str(runs / "today.mcap")))
        logger.declare_alive("recorder")
        try:
            (st,) = wait_until(
                lambda: vision.query("terresoro/r1/recorder/status", timeout=1.0),
                what="status, asked by anyone",
            )
            assert st["recording"]
            # A host that is neither an operator nor the recorder's: its queries are dropped.
            assert vision.query("terresoro/r1/recorder/stop", timeout=1.0) == []
            start = {"output": str(victim)}
            assert vision.query("terresoro/r1/recorder/start", start, timeout=1.0) == []
            assert laptop.query("terresoro/r1/recorder/status")[0]["recording"]
            # Nor may it answer a service of another host's agent, or fake an agent.
            vision.serve("terresoro/r1/recorder/status", lambda req: {"recording": "fake"})
            vision.declare_alive("planner")
            assert [r["recording"] for r in laptop.query("terresoro/r1/recorder/status")] == [True]
            alive = {a["agent"]: a for a in laptop.alive_agents(timeout=1.0)}
            assert "planner" not in alive and alive["recorder"]["host"] == "logger"
            # The operator may, and the recorder writes in its folder only.
            (stopped,) = laptop.query("terresoro/r1/recorder/stop")
            assert stopped["closed"] == [str(runs / "today.mcap")]
            for bad, why in [
                (str(victim), "must be a name relative"),
                ("../victim.txt", "must be a name relative"),
                ("new/x.mcap", "does not exist"),
                ("kept.mcap", "exists"),
            ]:
                (r,) = laptop.query("terresoro/r1/recorder/start", {"output": bad})
                assert not r["ok"] and why in r["error"], (bad, r)
            (r,) = laptop.query(
                "terresoro/r1/recorder/start", {"output": "kept.mcap", "overwrite": True}
            )
            assert r["ok"] and r["file"] == str(runs / "kept.mcap")
        finally:
            rec.close()
    assert victim.read_text() == "precious" and not (runs / "new").exists()
    assert not (tmp_path / "victim.txt.mcap").exists()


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


def test_view_beyond_loopback_warns_and_refuses_goals():
    from agents.view.cli import exposure

    assert exposure("127.0.0.1", True) == exposure("localhost", True) == exposure("::1", True)
    assert exposure("127.0.0.1", True) == ""
    assert "beyond this machine" in exposure("0.0.0.0", False)
    assert "ssh -L" in exposure("lab-desktop.local", False)
    with pytest.raises(ValueError, match="checks no token or client certificate"):
        exposure("0.0.0.0", True)
    # The command refuses before it opens anything (no router is running here).
    r = subprocess.run(
        terresoro_cmd("view", "--host", "0.0.0.0", "--allow-goals", "--port", "0"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 2 and "--allow-goals with --host 0.0.0.0" in r.stderr


def test_a_revoked_certificate_is_refused_everything(lab):
    dep, pki, _ep = lab
    certs.issue(pki, "retired", ips=["127.0.0.1"])  # genuine, from the lab CA
    seen = []
    with _bus(lab, "laptop") as laptop, _bus(lab, "retired") as retired:
        laptop.subscribe_any("terresoro/r1/**", seen.append)
        probe = laptop.publisher("events")
        pub = retired.publisher("events")
        retired.publish(Estop(reason="revoked host presses", source="retired"))
        pub.put(Event(kind="forged", message="from a revoked host", source="planner"))
        probe.put(Event(kind="probe", message="after", source="laptop"))
        wait_until(lambda: _seen(seen, "/events"), what="the probe")
        assert [m.kind for m in _seen(seen, "/events")] == ["probe"]
        assert not _seen(seen, "/estop")
        assert retired.query("terresoro/r1/info/*", timeout=1.0) == []


def test_keys_never_leave_their_host_and_renewal_keeps_the_key(tmp_path):
    ca, host = tmp_path / "ca", tmp_path / "host"
    certs.init_ca(ca)

    def run(*args):
        return subprocess.run(
            terresoro_cmd("certs", *map(str, args)), cwd=ROOT, capture_output=True, text=True
        )

    r = run("request", host, "robot", "--ip", "10.0.0.3", "--dns", "robot.lab")
    assert r.returncode == 0, r.stderr
    key = (host / "robot.key").read_bytes()
    assert (host / "robot.key").stat().st_mode & 0o777 == 0o600
    assert run("request", host, "robot").returncode == 2  # the key exists: --force
    r = run("sign", ca, host / "robot.csr", "--days", "20")
    assert r.returncode == 0 and not (ca / "robot.key").exists(), r.stderr
    r = run("install", host, ca / "robot.pem", ca / "ca.pem")
    assert r.returncode == 0, r.stderr
    files = certs.host_files(host, "robot")
    cert = certs.check_certificate(files, "robot")
    assert "robot.lab" in certs.describe(files.cert) and "10.0.0.3" in certs.describe(files.cert)
    # Another host's certificate does not install over this key.
    certs.issue(ca, "vision")
    r = run("install", host, ca / "vision.pem", ca / "ca.pem")
    assert r.returncode == 2 and "vision.key does not exist" in r.stderr
    # issue refuses to replace a key (issue 24), as init refuses a CA.
    r = run("issue", ca, "vision")
    assert r.returncode == 2 and "--force" in r.stderr
    assert run("issue", ca, "vision", "--force").returncode == 0
    # 20 days left: show warns; renew signs the same key for longer.
    (tmp_path / "d.toml").write_text(
        '[security]\ncerts = "ca"\nrevoked = ["vision"]\n[hosts.robot]\nrouter = true\n'
    )
    r = run("show", host, "--deployment", tmp_path / "d.toml")
    assert "robot.pem expires in 19 days" in r.stderr, r.stderr
    r = run("show", ca, "--deployment", tmp_path / "d.toml")
    assert "'vision'" in r.stdout and "REVOKED" in r.stdout.split("'vision'")[1].split("\n")[0]
    shutil.copy(files.cert, ca / "robot.pem")
    shutil.copy(files.key, ca / "robot.key")
    assert run("renew", ca, "robot").returncode == 0
    renewed = certs.load_cert(ca / "robot.pem")
    assert renewed.public_key() == cert.public_key()
    assert renewed.not_valid_after_utc > cert.not_valid_after_utc + dt.timedelta(days=700)
    assert (host / "robot.key").read_bytes() == key


# A client on a namespace host: argv ENDPOINT PKI CERT_NAME ACTION; prints what it saw.
NS_CLIENT = """
import sys, time
from common.bus import Bus, BusConfig
from common.messages import Estop, Event, GaitCommand
ep, pki, name, action = sys.argv[1:5]
with Bus(BusConfig(connect=[ep], certs=pki, host=name, wait=True)) as bus:
    got = bus.subscribe("gait/status")
    deadline = time.monotonic() + 60
    while True:
        agents = {a["agent"]: a.get("host") for a in bus.alive_agents() if "host" in a}
        if {"actuator", "planner", "recorder"} <= set(agents):
            break
        assert time.monotonic() < deadline, f"agents: {agents}"
    print("agents", *sorted(f"{a}@{h}" for a, h in agents.items()), flush=True)
    pub = bus.publisher("gait/command")
    while not pub.matching:
        time.sleep(0.05)
    pub.put(GaitCommand(gait="B", states=[16, 7], cycles=1, command_id=9, source="planner"))
    end = time.monotonic() + 6
    while time.monotonic() < end:
        st = got.get(timeout=0.2)
        if st is not None and st.command_id == 9 and st.done:
            print("status", st.kind, flush=True)
            break
    else:
        print("status none", flush=True)
"""


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_the_readme_two_router_layout_across_hosts(tmp_path):
    """The README's router per site on network-namespace hosts under `terresoro up`: the
    vision site's router key (it lives on that host) cannot command the robot, even through
    its own router; the vision host's agent presents the host's certificate; the planner's
    host, one router further, moves the robot."""
    from support.netlab import NetLab, unavailable

    why = unavailable()
    if why:
        pytest.skip(f"no netns: {why}")
    with NetLab(["desktop", "vision", "robot"]) as net:
        a = net.addr
        path = tmp_path / "deployment.toml"
        path.write_text(
            f"""
[security]
certs = "pki"
[hosts.desktop]
address = "{a["desktop"]}"
router = true
[hosts.desktop.agents.planner]
args = ["--world", "world1"]
[hosts.vision]
address = "{a["vision"]}"
router = true
[hosts.vision.agents.record]
args = ["-o", "runs/vision.mcap"]
[hosts.robot]
address = "{a["robot"]}"
connect = ["desktop"]
[hosts.robot.agents.emulator]
command = ["actuator", "emulate"]
args = ["--dialect", "v1", "--speed", "20", "--listen", "127.0.0.1:7600"]
[hosts.robot.agents.actuator]
args = ["--port", "socket://127.0.0.1:7600", "--dialect", "v1"]
set = ["actuator.heartbeat_timeout=40"]
"""
        )
        (tmp_path / "runs").mkdir()
        pki = tmp_path / "pki"
        certs.init_ca(pki)
        dep = load_deployment(path)
        for name, addr in dep.identities():
            certs.issue(pki, name, ips=[addr, "127.0.0.1"])
        ups = [net.terresoro(h, f"up-{h}", "up", str(path), "--host", h) for h in dep.hosts]
        run = [sys.executable, "-c", NS_CLIENT]
        try:
            rogue = net.start(
                "vision", "router-key",
                [*run, f"tls/{a['vision']}:7447", str(pki), "vision-router", "command"],
            )  # fmt: skip
            wait_until(lambda: "status " in rogue.text() or not rogue.alive(), timeout=120)
            desk = net.start(
                "desktop", "planner-host",
                [*run, f"tls/{a['desktop']}:7447", str(pki), "desktop", "command"],
            )  # fmt: skip
            wait_until(lambda: "status " in desk.text() or not desk.alive(), timeout=120)
        finally:
            for p in ups:
                net.kill(p, signal.SIGTERM)
            for p in ups:
                p.popen.wait(timeout=30)
        print(rogue.text(), desk.text(), sep="\n")
        assert "recorder@vision" in rogue.text()  # the host's own certificate, not the router's
        assert "status none" in rogue.text()  # the router key's command never reached the bridge
        assert "status done" in desk.text()


def test_the_planner_of_a_secure_deployment_takes_releases_on_the_release_key(lab, caplog):
    from agents.planner.agent import PlannerAgent, PlannerOptions
    from common.agent_shell import run_agent

    dep, pki, endpoint = lab
    cfg = Config()
    cfg.bus.connect, cfg.bus.certs, cfg.bus.host = [endpoint], str(pki), "desktop"
    stop = threading.Event()
    ready = threading.Event()
    agent = PlannerAgent(cfg, PlannerOptions(world="world1"))
    t = threading.Thread(
        target=run_agent, args=(agent, stop), kwargs={"on_ready": lambda _a: ready.set()}
    )
    t.start()
    seen = []
    try:
        assert ready.wait(20)
        with _bus(lab, "logger") as logger, _bus(lab, "laptop") as laptop:
            logger.subscribe_any("terresoro/r1/events", seen.append)

            def planner_events(kind):
                return [
                    m for m in _seen(seen, "/events") if m.source == "planner" and m.kind == kind
                ]

            press = logger.publisher("estop")
            wait_until(lambda: press.matching, what="the planner's subscription")
            press.put(Estop(reason="logger pressed it", source="logger"))
            wait_until(lambda: planner_events("stopped"), what="the planner stopped")
            with caplog.at_level("WARNING", logger="terresoro"):
                press.put(Estop(reason="", active=False, source="logger"))
                wait_until(
                    lambda: "on 'estop' ignored (secure deployment)" in caplog.text,
                    what="the planner's word on the release it ignored",
                )
            assert not planner_events("stop_cleared")
            laptop.publisher(ESTOP_RELEASE).put(Estop(reason="", active=False, source="op"))
            wait_until(lambda: planner_events("stop_cleared"), what="the operator's release")
    finally:
        stop.set()
        t.join(timeout=20)


def test_events_cannot_be_faked_their_source_is_the_senders_key(lab):
    """The logger's certificate, claiming the planner's events: on the plain key and on the
    planner's key the routers drop them; on its own keys they arrive as the logger's (the
    source is taken from the key, the claim kept in ``claimed_source``). Before, a plain
    ``events`` put with ``source: planner`` arrived as the planner's."""
    from common.bus import TypedPublisher

    seen = []
    with _bus(lab, "laptop") as laptop, _bus(lab, "logger") as logger:
        laptop.subscribe_any("terresoro/r1/events", seen.append)  # as `echo events` does
        forged = Event(kind="stop_cleared", message="forged", source="planner")
        for key in ("terresoro/r1/events", "terresoro/r1/events/planner"):
            pub = TypedPublisher(logger.session, key, droppable=False)
            wait_until(lambda pub=pub: pub.matching, what="the laptop's subscription")
            pub.put(forged)
        logger.publisher("events").put(forged)  # its host's own key: events/logger
        recorder = TypedPublisher(logger.session, logger.keys.events_of("recorder"), False)
        recorder.put(Event(kind="probe", message="the recorder's", source="recorder"))
        wait_until(lambda: len(_seen(seen, "/events")) >= 2, what="the logger's events")
    keys = [k for k, _ in seen]
    assert keys == ["terresoro/r1/events/logger", "terresoro/r1/events/recorder"], keys
    own, rec = _seen(seen, "/events")
    assert own.source == "logger" and own.data["claimed_source"] == "planner"
    assert rec.source == "recorder" and "claimed_source" not in rec.data
    assert not any(m.source == "planner" for m in _seen(seen, "/events"))


def test_a_router_revoked_by_serial_is_refused_when_a_session_opens(lab, tmp_path, capsys):
    """``[security] revoked = ["serial:HEX"]``: ``up`` writes the serials into the certs
    folder, and a session refuses a router presenting one, before Zenoh connects (before,
    the vision router's revoked certificate was dialled and used). Prints how fast."""
    import time

    from agents.deployment.deployment import Deployment

    dep, pki, _ep = lab
    mine = tmp_path / "pki"
    shutil.copytree(pki, mine)
    serial = certs.load_cert(pki / "vision-router.pem").serial_number
    written = certs.write_revoked(
        Deployment(path=dep.path, certs=mine, revoked=[f"serial:{serial:X}"])
    )
    assert written is not None and f"{serial:x}" in written.read_text()
    t0 = time.monotonic()
    with pytest.raises(BusError, match=f"revoked certificate \\(serial {serial:x}"):
        _bus(lab, "laptop", certs=mine, connect=[_vision_router(lab)])
    refused = time.monotonic() - t0
    with _bus(lab, "laptop", certs=mine) as laptop:  # the desktop's router is not revoked
        assert laptop.session.info.routers_zid()
    with capsys.disabled():
        print(f"\nrevoked router refused {refused * 1000:.0f} ms after the session began to open")
    assert refused < 5.0


REPLAY_WATCH = """
import sys, time
from common.bus import Bus, BusConfig
ep, pki, name = sys.argv[1:4]
with Bus(BusConfig(connect=[ep], certs=pki, host=name, wait=True)) as bus:
    sub = bus.subscribe_any("terresoro/r1/**")
    seen, end = {}, time.monotonic() + 90
    while time.monotonic() < end:
        item = sub.get(timeout=0.2)
        if item is not None:
            seen.setdefault(*item)
            if end - time.monotonic() > 4 and {"pose", "events/replay"} <= {k[13:] for k in seen}:
                end = time.monotonic() + 4  # two more loops of the log: what else comes
    for key, msg in sorted(seen.items()):
        data = getattr(msg, "data", None) or {}
        src = getattr(msg, "source", "") or "-"
        print("seen", key, src, data.get("claimed_source", "-"), flush=True)
    print("done", flush=True)
"""


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_replay_as_a_host_of_a_secure_deployment_across_hosts(tmp_path):
    """`terresoro replay` under `terresoro up` on its own namespace host and certificate:
    the recorded pose reaches the desktop's host; the recorded gait command and estop
    release do not (the `replay` role never puts them unless `[security] replay` says
    so); the recorded planner's event arrives as the replay's (`events/replay`, its claim
    kept). Before, the replay host's certificate could put none of the log's topics."""
    from support.netlab import NetLab, unavailable

    from agents.recorder.log_writer import LogWriter

    why = unavailable()
    if why:
        pytest.skip(f"no netns: {why}")
    t0 = 1_800_000_000.0
    log = LogWriter(tmp_path / "run.mcap")
    log.write("terresoro/r1/pose", Pose(x=0.1, y=0.2, theta=0.0, stamp=t0).encode(), t0)
    cmd = GaitCommand(gait="B", states=[16, 7], cycles=1, source="planner", stamp=t0)
    log.write("terresoro/r1/gait/command", cmd.encode(), t0 + 0.2)
    release = Estop(reason="", active=False, source="planner", stamp=t0)
    log.write("terresoro/r1/estop/release", release.encode(), t0 + 0.4)
    ev = Event(kind="replan", message="", source="planner", stamp=t0)
    log.write("terresoro/r1/events/planner", ev.encode(), t0 + 0.6)
    log.close()
    with NetLab(["desktop", "player"]) as net:
        a = net.addr
        path = tmp_path / "deployment.toml"
        path.write_text(
            f"""
[security]
certs = "pki"
[hosts.desktop]
address = "{a["desktop"]}"
router = true
[hosts.player]
address = "{a["player"]}"
connect = ["desktop"]
[hosts.player.agents.replay]
args = ["run.mcap", "--loop"]
"""
        )
        pki = tmp_path / "pki"
        certs.init_ca(pki)
        dep = load_deployment(path)
        for name, addr in dep.identities():
            certs.issue(pki, name, ips=[addr, "127.0.0.1"])
        ups = [net.terresoro(h, f"up-{h}", "up", str(path), "--host", h) for h in dep.hosts]
        try:
            watch = net.start(
                "desktop", "watch",
                [sys.executable, "-c", REPLAY_WATCH, f"tls/{a['desktop']}:7447", str(pki), "desktop"],
            )  # fmt: skip
            wait_until(lambda: "done" in watch.text() or not watch.alive(), timeout=150)
        finally:
            for p in ups:
                net.kill(p, signal.SIGTERM)
            for p in ups:
                p.popen.wait(timeout=30)
        print(watch.text())
        seen = [line.split()[1:] for line in watch.text().splitlines() if line.startswith("seen")]
        keys = {k: (src, claim) for k, src, claim in seen}
        assert "terresoro/r1/pose" in keys, watch.text()
        assert keys["terresoro/r1/events/replay"] == ("replay", "planner")
        assert not {"gait/command", "estop/release", "events/planner"} & {k[13:] for k in keys}
