"""What the tests share: paths, waiting with a deadline, processes, a real router.

Tests wait by polling with a deadline (:func:`wait_until`), never by fixed sleeps. Import
as ``from support import ...`` (``tests/`` is on pytest's path; see ``pyproject.toml``).
"""

from __future__ import annotations

__all__ = [
    "ROOT",
    "REFERENCE",
    "IN_CI",
    "free_port",
    "port_open",
    "wait_until",
    "limb_changes",
    "stop_processes",
    "terresoro_cmd",
    "RouterProcess",
]

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from common.processes import free_port, port_open

ROOT = Path(__file__).resolve().parents[2]
REFERENCE = Path(os.environ.get("TERRESORO_REFERENCE", ROOT.parent / "shared/data/reference"))
IN_CI = os.environ.get("CI", "").lower() == "true"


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
