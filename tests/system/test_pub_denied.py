"""`pub` from a host the deployment's policy does not let publish a key says so (rc 1), and
the router's log names the denial (issue 24): a real router with access control and mutual
TLS on loopback, certificates made by `terresoro certs`."""

from __future__ import annotations

import subprocess

import pytest
from support import ROOT, free_port, port_open, stop_processes, terresoro_cmd, wait_until

from agents.deployment.deployment import load_deployment

DEPLOYMENT = """
[security]
certs = "pki"
[hosts.desktop]
address = "127.0.0.1"
port = {port}
router = true
[hosts.desktop.agents.planner]
[hosts.logger]
[hosts.logger.agents.record]
args = ["-o", "runs/today.mcap"]
"""


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """(deployment, pki, endpoint, the router's log file)."""
    tmp = tmp_path_factory.mktemp("denied")
    port = free_port()
    path = tmp / "deployment.toml"
    path.write_text(DEPLOYMENT.format(port=port))
    subprocess.run(terresoro_cmd("certs", "init", str(tmp / "pki")), cwd=ROOT, check=True)
    subprocess.run(
        terresoro_cmd("certs", "issue", str(tmp / "pki"), "--deployment", str(path)),
        cwd=ROOT, check=True, capture_output=True,
    )  # fmt: skip
    dep = load_deployment(path)
    acl = dep.write_router_config(tmp / "logs", "desktop")
    log = tmp / "router.log"
    with open(log, "w") as out:
        router = subprocess.Popen(
            terresoro_cmd(*dep.router_argv(dep.host("desktop"), acl)),
            cwd=ROOT, stdout=out, stderr=subprocess.STDOUT,
        )  # fmt: skip
    try:
        wait_until(lambda: port_open(port) or router.poll() is not None, timeout=15, what="router")
        assert router.poll() is None, log.read_text()
        yield dep, tmp / "pki", f"tls/127.0.0.1:{port}", log
    finally:
        stop_processes([router])


def _pub(lab, host: str, key: str, message: str):
    _, pki, ep, _ = lab
    return subprocess.run(
        terresoro_cmd("pub", key, message, "--connect", ep, "--set", f"bus.certs={pki}",
                      "--set", f"bus.host={host}"),
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip


def test_a_denied_pub_says_so_and_the_router_logs_the_denial(lab):
    log = lab[3]
    r = _pub(lab, "logger", "goal", '{"x": 1, "y": 0.6}')
    assert r.returncode == 1, r.stderr
    assert "published on" not in r.stdout
    assert "did not pass on the message on terresoro/r1/goal" in r.stderr
    assert "does not let host 'logger'" in r.stderr and "nothing was published" in r.stderr
    wait_until(
        lambda: (
            "access control denied logger: Put (ingress) on terresoro/r1/goal" in log.read_text()
        ),
        timeout=10,
        what="the denial in the router's log",
    )


def test_an_allowed_pub_is_published_and_the_log_holds_only_denials(lab):
    log = lab[3]
    # The planner's host publishes goals; anyone presses estop.
    r = _pub(lab, "desktop", "goal", '{"x": 1, "y": 0.6}')
    assert r.returncode == 0, r.stderr
    assert "published on terresoro/r1/goal" in r.stdout
    r = _pub(lab, "logger", "estop", '{"reason": "test"}')
    assert r.returncode == 0, r.stderr
    text = log.read_text()
    assert "is authorized" not in text and "TRACE" not in text  # no line per message
    assert "access control denied desktop" not in text
    assert "denied logger: Put (ingress) on terresoro/r1/estop" not in text
