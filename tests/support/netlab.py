"""Hosts as Linux network namespaces on one bridge, for fault tests (no tests here).

:class:`NetLab` makes one namespace per host, each with an ``eth0`` (a veth pair whose other
end is on a private Linux bridge in the root namespace) on a private /24 of 10.x.y.0, and
runs processes inside them with ``ip netns exec``. Faults are real link events: :meth:`cut`
sets the host's veth down (its packets go nowhere, no FIN, no RST: a cable pulled),
:meth:`limit` puts a ``tbf`` qdisc on both directions (``sch_netem`` is not available on
these machines, so there is no delay or loss emulation). Names carry the pid and a random
tag so parallel runs never collide; :meth:`close` removes everything it made and kills every
process it started, also after a failure (use it as a context manager).
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check)


def unavailable() -> str:
    """Why network namespaces cannot be made here ("" when they can)."""
    if not shutil.which("ip"):
        return "the `ip` tool (iproute2) is not installed"
    if not sys.platform.startswith("linux"):
        return "network namespaces need Linux"
    if os.geteuid() != 0:
        return "making network namespaces needs root"
    name = f"tsprobe{os.getpid()}"
    r = _ip("netns", "add", name, check=False)
    if r.returncode != 0:
        return f"`ip netns add` fails here: {r.stderr.strip()}"
    _ip("netns", "del", name, check=False)
    if not shutil.which("tc"):
        return "the `tc` tool (iproute2) is not installed"
    return ""


@dataclass
class Proc:
    """A process in a host, its output lines stamped with ``time.time()`` as they came."""

    name: str
    host: str
    popen: subprocess.Popen
    lines: list[tuple[float, str]] = field(default_factory=list)

    def text(self) -> str:
        return "".join(line for _, line in self.lines)

    def alive(self) -> bool:
        return self.popen.poll() is None


class NetLab:
    """Hosts (network namespaces) on one bridge; see the module doc."""

    def __init__(self, hosts: list[str]):
        tag = f"{os.getpid() % 10000:04d}{random.randrange(36**2):02x}"[:6]
        self.tag = tag
        self.bridge = f"tsb{tag}"
        self.hosts = list(hosts)
        self.ns = {h: f"ts{tag}-{h}" for h in hosts}
        self.veth = {h: f"tsv{tag}{i}" for i, h in enumerate(hosts)}
        self.subnet = self._free_subnet()
        self.addr = {h: f"{self.subnet}.{i + 1}" for i, h in enumerate(hosts)}
        self.procs: list[Proc] = []
        self._made_ns: list[str] = []
        self._made_bridge = False

    @staticmethod
    def _free_subnet() -> str:
        used = _ip("-4", "-o", "addr").stdout
        while True:
            net = f"10.{random.randrange(100, 250)}.{random.randrange(1, 250)}"
            if f" {net}." not in used:
                return net

    # -- topology ----------------------------------------------------------------------------
    def __enter__(self) -> NetLab:
        try:
            self.build()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def build(self) -> None:
        _ip("link", "add", self.bridge, "type", "bridge")
        self._made_bridge = True
        _ip("link", "set", self.bridge, "up")
        for h in self.hosts:
            ns, veth = self.ns[h], self.veth[h]
            _ip("netns", "add", ns)
            self._made_ns.append(ns)
            _ip("link", "add", veth, "type", "veth", "peer", "name", f"{veth}p")
            _ip("link", "set", veth, "master", self.bridge, "up")
            _ip("link", "set", f"{veth}p", "netns", ns)
            _ip("-n", ns, "link", "set", f"{veth}p", "name", "eth0")
            _ip("-n", ns, "addr", "add", f"{self.addr[h]}/24", "dev", "eth0")
            _ip("-n", ns, "link", "set", "eth0", "up")
            _ip("-n", ns, "link", "set", "lo", "up")

    def close(self) -> None:
        """Kill every process started here, remove the namespaces and the bridge."""
        for p in self.procs:
            if p.alive():
                try:
                    os.killpg(p.popen.pid, signal.SIGKILL)
                except (ProcessLookupError, PermissionError):
                    pass
        for p in self.procs:
            try:
                p.popen.wait(timeout=10)
            except subprocess.TimeoutExpired:
                pass
        for ns in self._made_ns:
            _ip("netns", "del", ns, check=False)  # takes its veth end, and so the pair
        self._made_ns.clear()
        if self._made_bridge:
            _ip("link", "del", self.bridge, check=False)
            self._made_bridge = False

    # -- faults ------------------------------------------------------------------------------
    def cut(self, host: str) -> float:
        """Pull ``host``'s cable; the time it happened."""
        _ip("link", "set", self.veth[host], "down")
        return time.time()

    def restore(self, host: str) -> float:
        _ip("link", "set", self.veth[host], "up")
        return time.time()

    def limit(self, host: str, rate: str = "2mbit") -> None:
        """Limit ``host``'s link to ``rate`` both ways (token bucket, 50 ms of queue)."""
        tbf = ["tbf", "rate", rate, "burst", "32kbit", "latency", "50ms"]
        subprocess.run(["tc", "qdisc", "add", "dev", self.veth[host], "root", *tbf], check=True)
        subprocess.run(
            ["ip", "netns", "exec", self.ns[host], "tc", "qdisc", "add", "dev", "eth0", "root",
             *tbf], check=True,
        )  # fmt: skip

    def unlimit(self, host: str) -> None:
        subprocess.run(["tc", "qdisc", "del", "dev", self.veth[host], "root"], check=False)
        subprocess.run(
            ["ip", "netns", "exec", self.ns[host], "tc", "qdisc", "del", "dev", "eth0", "root"],
            check=False,
        )

    # -- processes ---------------------------------------------------------------------------
    def start(self, host: str, name: str, argv: list[str], env: dict | None = None) -> Proc:
        """Run ``argv`` in ``host`` (its own process group), collecting its output."""
        e = dict(os.environ)
        e["PYTHONPATH"] = str(ROOT) + os.pathsep + e.get("PYTHONPATH", "")
        e["PYTHONUNBUFFERED"] = "1"
        e.update(env or {})
        popen = subprocess.Popen(
            ["ip", "netns", "exec", self.ns[host], *argv],
            cwd=ROOT,
            stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=e,
            start_new_session=True,
        )
        proc = Proc(name, host, popen)

        def read() -> None:
            for line in popen.stdout:
                proc.lines.append((time.time(), line))

        threading.Thread(target=read, daemon=True, name=f"out:{name}").start()
        self.procs.append(proc)
        return proc

    def terresoro(self, host: str, name: str, *args: str, env: dict | None = None) -> Proc:
        return self.start(host, name, [sys.executable, "-m", "agents.cli", *args], env)

    def kill(self, proc: Proc, sig: int = signal.SIGKILL) -> float:
        try:
            os.killpg(proc.popen.pid, sig)
        except ProcessLookupError:
            pass
        return time.time()
