"""An agent started with ``--wait`` while its router is absent says what it waits for and
stops at once on SIGTERM or SIGINT (issue 24): `up` always passes ``--wait``."""

import signal
import subprocess
import time

import pytest
from support import ROOT, free_port, terresoro_cmd, wait_until


def _stderr_lines(path):
    try:
        return path.read_text(errors="replace")
    except OSError:
        return ""


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_waiting_planner_says_what_it_waits_for_and_stops_on_a_signal(tmp_path, sig):
    ep = f"tcp/127.0.0.1:{free_port()}"
    err = tmp_path / "stderr.txt"
    with open(err, "w") as f:
        p = subprocess.Popen(
            terresoro_cmd("planner", "--world", "world1", "--connect", ep, "--wait"),
            cwd=ROOT,
            stdout=subprocess.DEVNULL,
            stderr=f,
        )
    try:
        wait_until(
            lambda: f"waiting for the router at {ep}" in _stderr_lines(err),
            timeout=30,
            what="the waiting message",
        )
        assert p.poll() is None, "the planner gave up instead of waiting"
        sent = time.monotonic()
        p.send_signal(sig)
        rc = p.wait(timeout=10)
        took = time.monotonic() - sent
    finally:
        if p.poll() is None:
            p.kill()
            p.wait()
    assert took < 3.0, f"took {took:.1f} s to stop"
    assert rc == 128 + sig, _stderr_lines(err)
    assert "Traceback" not in _stderr_lines(err)
