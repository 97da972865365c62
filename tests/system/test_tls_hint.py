"""A client pointed with ``tcp/`` at a router that speaks TLS is told so, at once, with the
``tls/`` endpoint to use (issue 24), instead of "cannot reach" or a wait that never ends."""

import subprocess

from support import ROOT, terresoro_cmd, wait_until

from agents.deployment.certs import init_ca, issue
from common.processes import free_port, port_open


def test_tcp_to_a_tls_router_says_it_is_tls(tmp_path):
    init_ca(tmp_path)
    issue(tmp_path, "hub", ips=["127.0.0.1"])
    port = free_port()
    router = subprocess.Popen(
        terresoro_cmd(
            "router", "--listen", f"tls/127.0.0.1:{port}",
            "--set", f"bus.certs={tmp_path}", "--set", "bus.host=hub",
        ),
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        wait_until(lambda: port_open(port), timeout=20, what="the TLS router")
        for extra in ((), ("--wait",)):
            out = subprocess.run(
                terresoro_cmd("echo", "pose", "--connect", f"tcp/127.0.0.1:{port}", *extra),
                cwd=ROOT, capture_output=True, text=True, timeout=30,
            )  # fmt: skip
            assert out.returncode != 0
            assert f"tcp/127.0.0.1:{port} speaks TLS" in out.stderr, out.stderr
            assert f"tls/127.0.0.1:{port}" in out.stderr
    finally:
        router.terminate()
        router.wait(timeout=10)
