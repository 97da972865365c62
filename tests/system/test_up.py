"""`terresoro up`: a host of a deployment file as child processes (restart, logs, clean stop),
its systemd units, and the deployment file's checks."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import threading

import pytest
from support import ROOT, free_port, terresoro_cmd, wait_until

from agents.deployment.deployment import DeploymentError, load_deployment
from common.bus import Bus, BusConfig
from common.messages import Event


def _write(tmp_path, text: str):
    path = tmp_path / "deployment.toml"
    path.write_text(text)
    return path


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # A zombie is gone for our purpose (nobody reaped it yet).
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split(")")[-1].split()[0] != "Z"
    except OSError:
        return False


def _up_bench(tmp_path) -> tuple[int, subprocess.Popen]:
    """`terresoro up` of host bench (see _one_host): its router's port and the process."""
    port, board = free_port(), free_port()
    path = _write(tmp_path, _one_host(port, board))
    up = subprocess.Popen(
        terresoro_cmd("up", str(path), "--host", "bench"),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    return port, up


def _one_host(port: int, board: int) -> str:
    return f"""
robot = "r7"
log_dir = "logs"
[hosts.bench]
router = true
port = {port}
[hosts.bench.agents.emulator]
command = ["actuator", "emulate"]
args = ["--dialect", "v1", "--speed", "20", "--listen", "127.0.0.1:{board}"]
[hosts.bench.agents.actuator]
args = ["--port", "socket://127.0.0.1:{board}", "--dialect", "v1"]
set = ["actuator.heartbeat_timeout=40"]
[hosts.bench.agents.broken]
command = ["pub", "estop"]
args = ["{{not json"]
"""


@pytest.mark.slow
def test_up_runs_restarts_and_stops_a_host_with_no_orphans(tmp_path):
    port, up = _up_bench(tmp_path)
    lines: list[str] = []
    try:
        threading.Thread(target=lambda: lines.extend(up.stdout), daemon=True).start()
        # The agents come up on the host's router and say which host they run on.
        with Bus(BusConfig(connect=[f"tcp/127.0.0.1:{port}"], robot="r7", wait=True)) as bus:
            agents = wait_until(
                lambda: [a for a in bus.alive_agents("r7") if a["agent"] == "actuator"],
                timeout=30,
                what="actuator alive",
            )
        assert agents[0]["host"] == "bench"
        # The broken one is restarted with a growing back-off, reported, its log kept.
        wait_until(lambda: sum("restarting in" in x for x in lines) >= 2, timeout=20)
        text = "".join(lines)
        assert "broken exited with code 2" in text and "restarting in 1 s" in text
        assert "restarting in 2 s" in text
        log = (tmp_path / "logs/bench/broken.log").read_text()
        assert "=== terresoro up: restart 1 ===" in log and "not valid JSON" in log
        pids = [int(p) for p in re.findall(r"\(pid (\d+)\)", text)]
        assert len(pids) >= 4
    finally:
        up.send_signal(signal.SIGTERM)
        code = up.wait(timeout=30)
    assert code == 0
    wait_until(lambda: not any(_pid_alive(p) for p in pids), timeout=10, what="children gone")
    assert "stopped" in "".join(lines)


@pytest.mark.slow
def test_children_die_with_a_killed_up(tmp_path):
    _, up = _up_bench(tmp_path)
    seen = []
    try:
        for line in up.stdout:
            seen.append(line)
            if sum("started " in x for x in seen) == 4:
                break
        pids = [int(p) for p in re.findall(r"\(pid (\d+)\)", "".join(seen))]
    finally:
        up.kill()  # SIGKILL: no chance to stop anything itself
        up.wait(timeout=10)
    assert len(pids) == 4
    wait_until(lambda: not any(_pid_alive(p) for p in pids), timeout=15, what="orphans gone")


def test_print_and_systemd_units(tmp_path):
    path = _write(
        tmp_path,
        """
[security]
certs = "pki"
[hosts.desktop]
address = "10.0.0.1"
router = true
[hosts.desktop.agents.planner]
args = ["--world", "world1"]
[hosts.robot]
address = "10.0.0.3"
[hosts.robot.agents.actuator]
args = "--port /dev/ttyACM0"
""",
    )
    out = subprocess.run(
        terresoro_cmd("up", str(path), "--host", "robot", "--print"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "actuator: terresoro actuator --port /dev/ttyACM0 --connect tls/10.0.0.1:7447" in out
    assert f"bus.certs={tmp_path / 'pki'}" in out and "bus.host=robot" in out
    units = tmp_path / "units"
    subprocess.run(
        terresoro_cmd("up", str(path), "--systemd", str(units)),
        cwd=ROOT,
        check=True,
        capture_output=True,
    )
    desk = (units / "terresoro-desktop.service").read_text()
    # Paths on the hosts (the documented install location), never this machine's venv.
    assert "up /opt/terresoro/deployment.toml --host desktop" in desk and "router, planner" in desk
    assert "ExecStart=/opt/terresoro/.venv/bin/python -m agents.cli" in desk
    assert str(ROOT) not in desk and str(tmp_path) not in desk
    assert "Restart=on-failure" in desk and "KillMode=mixed" in desk
    # Not root: the documented system user, writing under the install folder only.
    assert "User=terresoro" in desk and "ReadWritePaths=/opt/terresoro" in desk
    assert (
        "SupplementaryGroups" not in desk
        and "SupplementaryGroups=dialout" in (units / "terresoro-robot.service").read_text()
    )
    subprocess.run(
        terresoro_cmd(
            "up", str(path), "--systemd", str(units), "--prefix", "/srv/lab", "--user", "lab",
            "--python", "/usr/bin/python3",
        ),
        cwd=ROOT, check=True, capture_output=True,
    )  # fmt: skip
    desk = (units / "terresoro-desktop.service").read_text()
    assert "ExecStart=/usr/bin/python3 -m agents.cli up /srv/lab/deployment.toml" in desk
    assert "User=lab" in desk and "WorkingDirectory=/srv/lab" in desk
    root = subprocess.run(
        terresoro_cmd("up", str(path), "--systemd", str(units), "--user", "root"),
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert root.returncode == 2 and "never run as root" in root.stderr


@pytest.mark.parametrize(
    "text, words",
    [
        ("[hosts.a]\nrouter = true\nflavour = 1\n", ["unknown key 'flavour'", "[hosts.a]"]),
        ("[hosts.a]\n[hosts.a.agents.planner]\n", ["no host has router = true"]),
        ("[hosts.a]\nrouter = true\nport = '7447'\n", ["[hosts.a] port must be a int"]),
        ("[hosts.a]\nrouter = true\nconnect = ['b']\n", ["connect names 'b'"]),
        (
            "[hosts.a]\nrouter = true\n[hosts.a.agents.x]\n[hosts.b.agents.x]\n",
            ["agent 'x' is on both a and b"],
        ),
        ("robot = 'r 1'\n[hosts.a]\nrouter = true\n", ["robot id 'r 1' is not valid"]),
        ("[hosts.a\n", ["not valid TOML"]),
    ],
)
def test_bad_deployment_files_are_refused_naming_the_key(tmp_path, text, words):
    path = _write(tmp_path, text)
    with pytest.raises(DeploymentError) as e:
        load_deployment(path)
    assert str(path) in str(e.value)
    for w in words:
        assert w in str(e.value)


def test_cli_refuses_an_unknown_host_clearly(tmp_path):
    path = _write(tmp_path, "[hosts.a]\nrouter = true\n")
    r = subprocess.run(
        terresoro_cmd("up", str(path), "--host", "nope"), cwd=ROOT, capture_output=True, text=True
    )
    assert r.returncode == 2 and "no host 'nope'; hosts are a" in r.stderr


def test_a_host_connects_to_its_own_router_first_and_routers_mesh(tmp_path):
    dep = load_deployment(
        _write(
            tmp_path,
            """
[hosts.lab1]
address = "10.0.0.1"
router = true
[hosts.lab2]
address = "10.0.1.1"
router = true
[hosts.lab2.agents.camera]
[hosts.far]
[hosts.far.agents.record]
""",
        )
    )
    # A router host's agents stay on their own router (its certificate carries only what
    # the hosts behind it may say, agents.deployment.policy).
    assert dep.connect_for(dep.host("lab2")) == ["tcp/10.0.1.1:7447"]
    assert dep.connect_for(dep.host("far")) == ["tcp/10.0.0.1:7447", "tcp/10.0.1.1:7447"]
    children = dict(dep.children("lab2"))
    # The later router dials the earlier one: one link per pair.
    assert children["router"][:5] == ["router", "--listen", "tcp/10.0.1.1:7447", "--robot", "r1"]
    assert "--connect" in children["router"] and "tcp/10.0.0.1:7447" in children["router"]
    assert "--connect" not in dict(dep.children("lab1"))["router"]
    assert dep.access_control_config() is None  # no certs: plain TCP, no policy


def test_the_readme_example_is_the_shipped_file_and_its_policy_is_the_issues():
    shipped = ROOT / "docs/lab-deployment.toml"
    readme = (ROOT / "README.md").read_text()
    body = "\n".join(line for line in shipped.read_text().splitlines() if not line.startswith("# "))
    assert body.strip() in readme
    dep = load_deployment(shipped)
    acl = dep.access_control_config()
    allowed = {
        p["subjects"][0]: [
            k for r in p["rules"] if r.endswith("_put") for k in _rule(acl, r)["key_exprs"]
        ]
        for p in acl["policies"]
    }
    assert sorted(allowed["host_desktop"]) == [
        "terresoro/*/estop/release",  # the planner's host releases estops
        "terresoro/*/events/desktop",  # events keyed by sender: its host's own
        "terresoro/*/events/planner",  # and its agents'
        "terresoro/*/gait/command",
        "terresoro/*/goal",
        "terresoro/*/plan",
        "terresoro/*/supervisor/status",
    ]
    assert sorted(allowed["host_vision"]) == [
        "terresoro/*/camera/frame",
        "terresoro/*/events/camera",
        "terresoro/*/events/vision",
        "terresoro/*/pose",
        "terresoro/*/world",
    ]
    assert sorted(allowed["host_robot"]) == [
        "terresoro/*/events/actuator",
        "terresoro/*/events/robot",
        "terresoro/*/gait/status",
    ]
    # The recorder publishes nothing restricted but its events.
    assert sorted(allowed["host_logger"]) == [
        "terresoro/*/events/logger",
        "terresoro/*/events/recorder",
    ]
    assert acl["default_permission"] == "deny"
    # The desktop's router carries what the hosts behind it (all of them) may say.
    (router,) = [s for s in acl["subjects"] if s["id"] == "router_desktop"]
    assert router["cert_common_names"] == ["desktop-router"]
    assert sorted(allowed["router_desktop"]) == sorted(
        {k for h in ("desktop", "vision", "robot", "logger") for k in allowed[f"host_{h}"]}
    )
    # Each host answers its own agents' services and declares their liveliness only.
    serve = _rule(acl, "host_logger_serve")["key_exprs"]
    assert sorted(serve) == [
        "terresoro/*/info/recorder",
        "terresoro/*/recorder/start",
        "terresoro/*/recorder/status",
        "terresoro/*/recorder/stop",
    ]
    assert _rule(acl, "host_robot_alive")["key_exprs"] == ["terresoro/*/alive/actuator"]
    assert _rule(acl, "host_logger_ask")["key_exprs"] == [
        "terresoro/*/recorder/start",
        "terresoro/*/recorder/stop",
    ]


def _rule(acl, rid):
    return next(r for r in acl["rules"] if r["id"] == rid)


def test_a_renewed_certificate_is_picked_up_and_the_gap_measured(tmp_path):
    """`certs renew` on a running host: `up` restarts the children that present it (the
    agents, then the router) once it checks out; the agent is gone for a measured while."""
    import time

    from agents.deployment import certs
    from agents.deployment.up import HostRunner

    port = free_port()
    path = _write(
        tmp_path,
        f"""
[security]
certs = "pki"
[hosts.desk]
router = true
port = {port}
[hosts.desk.agents.record]
args = ["-o", "runs/today.mcap"]
[hosts.laptop]
""",
    )
    subprocess.run(terresoro_cmd("certs", "init", str(tmp_path / "pki")), cwd=ROOT, check=True)
    subprocess.run(
        terresoro_cmd("certs", "issue", str(tmp_path / "pki"), "--deployment", str(path)),
        cwd=ROOT, check=True, capture_output=True,
    )  # fmt: skip
    (tmp_path / "runs").mkdir()
    lines: list[str] = []
    runner = HostRunner(load_deployment(path), "desk", say=lines.append, grace=5.0)
    assert runner.expiry_warnings() == []
    soon = runner.expiry_warnings(days=900)  # 825 days left: within 900; the CA's 3650 not
    assert [w.split("/pki/")[1].split(" ")[0] for w in soon] == ["desk.pem", "desk-router.pem"]
    assert "certs renew PKI desk" in soon[0]
    stop = threading.Event()
    thread = threading.Thread(target=runner.run, args=(stop,))
    thread.start()
    cfg = BusConfig(connect=[f"tls/127.0.0.1:{port}"], certs=str(tmp_path / "pki"), host="desk")
    try:
        cfg.wait = True
        with Bus(cfg) as bus:

            def recorder_pid():
                return next(
                    (a.get("pid") for a in bus.alive_agents() if a["agent"] == "recorder"), None
                )

            first = wait_until(recorder_pid, timeout=30, what="the recorder alive")
            before = certs.load_cert(tmp_path / "pki/desk.pem")
            t0 = time.monotonic()
            certs.renew(tmp_path / "pki", "desk")
            certs.renew(tmp_path / "pki", "desk-router")
            wait_until(
                lambda: recorder_pid() not in (None, first), timeout=60, what="a new recorder"
            )
            gap = time.monotonic() - t0
            revoked_after = _revoke_laptop_while_running(path, bus, cfg, lines, recorder_pid)
        print(f"renewed certificate picked up: recorder alive again after {gap:.2f} s")
        print(f"revoked name refused {revoked_after:.2f} s after the file was saved")
        text = "\n".join(lines)
        assert "certificate desk renewed: restarting record" in text
        assert "certificate desk-router renewed: restarting router" in text
        after = certs.load_cert(tmp_path / "pki/desk.pem")
        assert after.serial_number != before.serial_number
        assert text.index("restarting record") < text.index("restarting router")
    finally:
        stop.set()
        thread.join(timeout=60)


def _revoke_laptop_while_running(path, bus, cfg, lines, recorder_pid) -> float:
    """Revoke ``laptop`` in the running deployment's file: up restarts its router with the
    new policy and the name is refused from then on; the seconds that took."""
    import time

    seen = []
    bus.subscribe_any("terresoro/r1/events", seen.append)
    laptop = Bus(BusConfig(**{**cfg.__dict__, "host": "laptop"}))
    try:
        ev = laptop.publisher("events")
        wait_until(lambda: ev.matching, timeout=30, what="the laptop's route")
        ev.put(Event(kind="before", message="", source="laptop"))
        wait_until(lambda: seen, timeout=10, what="the laptop's event")
        routers = list(laptop.session.info.routers_zid())
        assert routers
        text = path.read_text().replace("[security]", '[security]\nrevoked = ["laptop"]')
        t1 = time.monotonic()
        path.write_text(text)
        wait_until(
            lambda: "started router" in "".join(lines).partition("policy changed")[2],
            timeout=20,
            what="the router restarted",
        )
        wait_until(lambda: recorder_pid() is not None, timeout=30, what="routes back")
        # The laptop's session is back on the new router (TLS still lets it in)...
        old = [str(z) for z in routers]
        wait_until(
            lambda: (z := [str(r) for r in laptop.session.info.routers_zid()]) and z != old,
            timeout=30,
            what="the laptop on the restarted router",
        )
        revoked_after = time.monotonic() - t1
        for _ in range(5):
            ev.put(Event(kind="after", message="", source="laptop"))
        bus.publisher("events").put(Event(kind="probe", message="", source="desk"))
        wait_until(
            lambda: any("/events" in k and m.kind == "probe" for k, m in seen),
            timeout=30, what="the probe",
        )  # fmt: skip
        assert not any(m.kind == "after" for _, m in seen)  # ...and refused
    finally:
        laptop.close()
    return revoked_after
