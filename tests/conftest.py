"""Shared test fixtures: free ports, a real `terresoro router` process, reference data.

Tests wait by polling with a deadline (:func:`wait_until`), never by fixed sleeps.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
REFERENCE = Path(os.environ.get("TERRESORO_REFERENCE", ROOT.parent / "shared/data/reference"))
IN_CI = os.environ.get("CI", "").lower() == "true"


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def wait_until(pred: Callable[[], object], timeout: float = 10.0, interval: float = 0.01, what=""):
    """Poll ``pred`` until it returns something truthy; fail the test after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        value = pred()
        if value:
            return value
        if time.monotonic() > deadline:
            pytest.fail(f"timed out after {timeout}s waiting for {what or pred}")
        time.sleep(interval)


def limb_changes(path: Path) -> list[float]:
    """Wall times of the emulated board's limb changes: its ``--log-limbs`` lines
    (``limbs  7 0110 at 812 ms, wall 1765829412.250``) in ``path``, [] while there is none."""
    out = []
    try:
        text = path.read_text(errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        if line.startswith("limbs ") and ", wall " in line:
            out.append(float(line.rsplit("wall ", 1)[1]))
    return out


def port_open(port: int, host: str = "127.0.0.1") -> bool:
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


def stop_processes(procs, sig: int = signal.SIGTERM, timeout: float = 10.0) -> list[int]:
    """Signal every process still running, wait for each (killing any that will not go),
    and return their exit codes."""
    for p in procs:
        if p.poll() is None:
            p.send_signal(sig)
    for p in procs:
        try:
            p.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=timeout)
    return [p.returncode for p in procs]


def terresoro_cmd(*args: str) -> list[str]:
    """Command line running the `terresoro` CLI with this interpreter."""
    return [sys.executable, "-m", "agents.cli", *args]


class RouterProcess:
    """A real `terresoro router` in its own process, on its own port."""

    def __init__(self, port: int | None = None):
        self.port = port or free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.proc: subprocess.Popen | None = None

    def start(self) -> RouterProcess:
        self.proc = subprocess.Popen(
            terresoro_cmd("router", "--listen", self.endpoint),
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
        )
        wait_until(
            lambda: port_open(self.port) or self.proc.poll() is not None,
            timeout=15,
            what=f"router on {self.endpoint}",
        )
        if self.proc.poll() is not None:
            pytest.fail(f"router exited: {self.proc.stdout.read()}")
        return self

    def kill(self) -> None:
        if self.proc and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)

    def stop(self) -> None:
        if self.proc:
            stop_processes([self.proc])


@pytest.fixture
def router():
    """A fresh router process on a free loopback port; yields the RouterProcess."""
    r = RouterProcess().start()
    try:
        yield r
    finally:
        r.stop()


@pytest.fixture
def bus_config(router):
    """A client BusConfig connected to the test's router."""
    from common.bus import BusConfig

    return BusConfig(mode="client", connect=[router.endpoint])


@pytest.fixture
def reference() -> Path:
    """The reference measurements folder; skips (fails in CI) when it is absent."""
    if not REFERENCE.is_dir():
        if IN_CI:
            pytest.fail(f"reference data missing at {REFERENCE} (CI must have shared/)")
        pytest.skip(f"reference data not found at {REFERENCE} (set TERRESORO_REFERENCE)")
    return REFERENCE
