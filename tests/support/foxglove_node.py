"""The Node side of the view's tests: independent Foxglove clients in ``tests/foxglove``
(``@foxglove/ws-protocol``, ``@foxglove/schemas``, ``@mcap/core``), installed from its lock
file by ``npm ci --prefix tests/foxglove`` (``.ci/run`` does it)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import pytest

from support import IN_CI

NODE_DIR = Path(__file__).resolve().parents[1] / "foxglove"
PACKAGES = ("@foxglove/ws-protocol", "@foxglove/schemas", "@mcap/core", "@mcap/support", "ws")


def require_node() -> str:
    """The node binary; skips (fails in CI) naming what is missing."""
    node = shutil.which("node")
    missing = [p for p in PACKAGES if not (NODE_DIR / "node_modules" / p).is_dir()]
    why = ""
    if node is None:
        why = "node (Node 20) is not installed"
    elif missing:
        why = (
            f"npm package(s) {', '.join(missing)} missing in {NODE_DIR}: "
            f"run `npm ci --prefix {NODE_DIR}`"
        )
    if why:
        if IN_CI:
            pytest.fail(why)
        pytest.skip(why)
    return node


def run_node(script: str, *args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """Run ``tests/foxglove/<script>`` with ``args``; its output as text."""
    node = require_node()
    return subprocess.run(
        [node, str(NODE_DIR / script), *args],
        cwd=NODE_DIR,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def validate_log(path: Path, *dumps: tuple[str, Path]) -> tuple[int, dict]:
    """Run the log validator on ``path``; (exit code, its JSON summary). ``dumps`` are
    (topic, file) pairs whose decoded messages it writes as JSON lines."""
    extra = [a for topic, out in dumps for a in ("--dump", topic, str(out))]
    res = run_node("validate_log.mjs", str(path), *extra, timeout=120)
    try:
        summary = json.loads(res.stdout.strip().splitlines()[-1])
    except (IndexError, json.JSONDecodeError):
        pytest.fail(f"validator printed no summary (exit {res.returncode}): {res.stderr[-2000:]}")
    return res.returncode, summary


def client_events(proc_stdout: str) -> list[dict]:
    """The JSON lines a ``view_client.mjs`` printed."""
    return [json.loads(line) for line in proc_stdout.splitlines() if line.startswith("{")]
