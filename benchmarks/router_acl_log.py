"""Throughput of a router with access control: Zenoh's own log (errors only, the baseline)
against `terresoro router`'s denial log (access-control decisions at trace level, read and
filtered in Python: agents/cli/router_log.py), in the same run.

    python benchmarks/router_acl_log.py [--messages 20000] [--repeats 3]

A real router with mutual TLS on loopback (certificates made here), a publisher host allowed
to put `events` and a subscriber host; the figure is `events` messages per second received,
best of the repeats. Prints both and the ratio filtered/baseline. The deployment's real rates
(poses, frames: tens to hundreds a second) are far below either.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.deployment import certs  # noqa: E402
from agents.deployment.deployment import load_deployment  # noqa: E402
from common.bus import Bus, BusConfig  # noqa: E402
from common.messages import Event  # noqa: E402
from common.processes import free_port  # noqa: E402

DEPLOYMENT = """
[security]
certs = "pki"
[hosts.desktop]
port = {port}
router = true
[hosts.desktop.agents.planner]
[hosts.logger]
[hosts.logger.agents.record]
"""


def _port_open(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


def _rate(folder: Path, env_extra: dict, n: int) -> float:
    port = free_port()
    path = folder / "deployment.toml"
    path.write_text(DEPLOYMENT.format(port=port))
    dep = load_deployment(path)
    acl = dep.write_router_config(folder / "logs", "desktop")
    argv = dep.router_argv(dep.host("desktop"), acl)
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env_extra}
    if "RUST_LOG" not in env_extra:
        env.pop("RUST_LOG", None)
    with open(folder / "router.log", "w") as log:
        router = subprocess.Popen(
            [sys.executable, "-m", "agents.cli", *argv], env=env, stdout=log,
            stderr=subprocess.STDOUT, cwd=ROOT,
        )  # fmt: skip
    try:
        deadline = time.monotonic() + 15
        while not _port_open(port) and time.monotonic() < deadline:
            time.sleep(0.1)
        cfg = {"connect": [f"tls/127.0.0.1:{port}"], "certs": str(folder / "pki")}
        done, count = threading.Event(), [0]

        def on(_item) -> None:
            count[0] += 1
            if count[0] >= n:
                done.set()

        with (
            Bus(BusConfig(host="logger", **cfg)) as sub,
            Bus(BusConfig(host="desktop", **cfg)) as pub,
        ):
            sub.subscribe_any(f"terresoro/{dep.robot}/events", on)
            put = pub.publisher("events")
            time.sleep(1.0)  # the subscription reaches the router
            t0 = time.perf_counter()
            for _ in range(n):
                put.put(Event(kind="bench", message="x"))
            done.wait(120)
            return count[0] / (time.perf_counter() - t0)
    finally:
        router.terminate()
        router.wait(10)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=20000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        certs.init_ca(folder / "pki")
        for name in ("desktop", "desktop-router", "logger"):
            certs.issue(folder / "pki", name, ips=["127.0.0.1"])
        base, filtered = [], []
        for _ in range(args.repeats):
            base.append(_rate(folder, {"RUST_LOG": "error"}, args.messages))
            filtered.append(_rate(folder, {}, args.messages))
    b, f = max(base), max(filtered)
    print(f"router with access control, {args.messages} events, best of {args.repeats}:")
    print(f"  zenoh's log, errors only (baseline): {b:9.0f} msg/s")
    print(f"  terresoro router's denial log:       {f:9.0f} msg/s")
    print(f"  ratio denial log / baseline: {f / b:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
