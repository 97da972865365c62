"""``terresoro up deployment.toml --host NAME``: run one host's agents and keep them running.

Starts the host's router (if it has one) and then its agents, each ``terresoro ...`` in its
own process group with its output in ``LOG_DIR/<host>/<agent>.log``. A child that exits
is reported and started again after a back-off (1 s, doubling up to 30 s; back to 1 s once
it has run 30 s), unless its entry says ``restart = false``. Ctrl-C or SIGTERM stops them
all (SIGTERM to each group, SIGKILL after a grace period; the router last) and nothing is
left behind: children also get SIGTERM if ``up`` itself is killed.
``terresoro up deployment.toml --systemd DIR`` writes one systemd unit per host instead.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from agents.deployment.certs import write_revoked
from agents.deployment.deployment import Deployment
from common.processes import ProcessSet

__all__ = ["HostRunner", "write_systemd_units"]


@dataclass
class _Slot:
    name: str
    argv: list[str]
    restart: bool
    started: float = 0.0
    backoff: float = 0.0
    due: float = 0.0  # restart time while waiting out the back-off (0 = running)
    restarts: int = 0


class HostRunner:
    """The children of one host of a deployment; :meth:`run` until ``stop`` is set."""

    def __init__(
        self,
        deployment: Deployment,
        host: str,
        *,
        say: Callable[[str], None] | None = None,
        backoff: float = 1.0,
        backoff_max: float = 30.0,
        stable: float = 30.0,
        grace: float = 5.0,
    ):
        self.dep = deployment
        self.host = deployment.host(host)
        self.say = say or (lambda line: print(f"terresoro up [{host}]: {line}", flush=True))
        self.backoff0, self.backoff_max, self.stable, self.grace = (
            backoff,
            backoff_max,
            stable,
            grace,
        )
        self.log_dir = deployment.log_dir / host
        self.procs = ProcessSet(self.log_dir)
        self.slots: list[_Slot] = []
        restart = {a.name: a.restart for a in self.host.agents}
        acl = deployment.write_router_config(self.log_dir, host)
        write_revoked(deployment)  # revoked serials: each session checks its router's
        for name, argv in deployment.children(host, acl):
            self.slots.append(_Slot(name, argv, restart.get(name, True), backoff=backoff))
        self._certs = self._cert_stamps()
        self._acl = deployment.access_control_config()
        self._file_stamp = self._stamp(deployment.path)

    @staticmethod
    def _stamp(path: Path) -> float:
        try:
            return path.stat().st_mtime
        except OSError:
            return 0.0

    def _pick_up_policy(self) -> None:
        """When the deployment file changes and with it the routers' policy (a name added
        to ``[security] revoked``, an operator), rewrite this host's router config and
        restart the router: Zenoh reads access control only at start. Other changes need
        a restart of ``up``; a file that no longer loads is reported and ignored."""
        stamp = self._stamp(self.dep.path)
        if stamp == self._file_stamp:
            return
        self._file_stamp = stamp
        from agents.deployment.deployment import DeploymentError, load_deployment

        try:
            new = load_deployment(self.dep.path)
            write_revoked(new)  # sessions opened from now on refuse a router revoked by serial
        except DeploymentError as e:
            self.say(f"{self.dep.path} changed but does not load ({e}); keeping the old policy")
            return
        acl = new.access_control_config()
        if acl == self._acl:
            return
        self._acl = acl
        router = next((s for s in self.slots if s.name == "router"), None)
        if router is None or not new.host(self.host.name).router:
            return
        new.write_router_config(self.log_dir, self.host.name)  # the path the router reads
        self.say("the routers' policy changed (revoked, operators): restarting router")
        self.procs.stop(self._child(router), grace=self.grace)
        self._start(router, append=True)

    def _cert_of(self, slot: _Slot) -> str:
        """The certificate name a child presents (the router's own, else the host's)."""
        return self.dep.router_identity(self.host) if slot.name == "router" else self.host.name

    def _cert_stamps(self) -> dict[str, float]:
        if self.dep.certs is None:
            return {}
        out = {}
        for name in {self.host.name, self.dep.router_identity(self.host)}:
            try:
                out[name] = (self.dep.certs / f"{name}.pem").stat().st_mtime
            except OSError:
                out[name] = 0.0
        return out

    def _pick_up_renewed(self) -> None:
        """Restart the children whose certificate file changed (``certs renew`` or
        ``install``), once the new one checks out: Zenoh reads it only when a session
        opens. Agents first, the router last (its clients reconnect by themselves)."""
        stamps = self._cert_stamps()
        changed = {n for n, t in stamps.items() if t != self._certs.get(n)}
        if not changed:
            return
        from common.tls import CertError, check_certificate, host_files

        for name in sorted(changed):
            try:
                check_certificate(host_files(self.dep.certs, name), name)
            except CertError as e:
                self.say(f"certificate {name} changed but is not usable ({e}); keeping the old")
                changed.discard(name)
                continue
            self._certs[name] = stamps[name]
        order = sorted(self.slots, key=lambda s: s.name == "router")
        for slot in order:
            if self._cert_of(slot) not in changed or slot.due or not self._child(slot).alive():
                continue
            self.say(f"certificate {self._cert_of(slot)} renewed: restarting {slot.name}")
            self.procs.stop(self._child(slot), grace=self.grace)
            self._start(slot, append=True)

    def _start(self, slot: _Slot, append: bool) -> None:
        child = self.procs.start(slot.name, *slot.argv, append=append, cwd=self.dep.path.parent)
        slot.started = time.monotonic()
        slot.due = 0.0
        self.say(f"started {slot.name} (pid {child.proc.pid}), log {child.log_path}")

    def _child(self, slot: _Slot):
        return next(c for c in self.procs.children if c.name == slot.name)

    def check(self, now: float) -> None:
        """Restart what exited, after its back-off, and what has a renewed certificate
        (call it often)."""
        self._pick_up_policy()
        self._pick_up_renewed()
        for slot in self.slots:
            if slot.due:
                if now >= slot.due:
                    with open(self._child(slot).log_path, "a", encoding="utf-8") as log:
                        log.write(f"\n=== terresoro up: restart {slot.restarts} ===\n")
                    self._start(slot, append=True)
                continue
            child = self._child(slot)
            if child.alive():
                if now - slot.started >= self.stable:
                    slot.backoff = self.backoff0
                continue
            code = child.proc.returncode
            ran = now - slot.started
            if not slot.restart:
                if slot.started:
                    self.say(
                        f"{slot.name} exited with code {code} after {ran:.1f} s (restart = false)"
                    )
                    slot.started = 0.0
                continue
            slot.restarts += 1
            slot.due = now + slot.backoff
            self.say(
                f"{slot.name} exited with code {code} after {ran:.1f} s; restarting in "
                f"{slot.backoff:g} s (restart {slot.restarts}); its log: {child.log_path}\n"
                f"{child.tail(5)}"
            )
            slot.backoff = min(slot.backoff * 2, self.backoff_max)

    def expiry_warnings(self, days: float = 30.0) -> list[str]:
        """A sentence for each certificate this host uses (and the lab CA's) that expires
        within ``days``."""
        if self.dep.certs is None:
            return []
        import datetime as dt

        from common.tls import CertError, load_cert, utc_now

        soon = utc_now() + dt.timedelta(days=days)
        out = []
        for name in ["ca", *sorted(self._certs)]:
            path = self.dep.certs / f"{name}.pem"
            try:
                end = load_cert(path).not_valid_after_utc
            except CertError:
                continue  # a missing one is the agents' error to report, with the reason
            if end <= soon:
                left = max(0, (end - utc_now()).days)
                how = "make a new CA and re-issue" if name == "ca" else f"certs renew PKI {name}"
                out.append(f"warning: {path} expires in {left} days ({end:%Y-%m-%d}): {how}")
        return out

    def run(self, stop: threading.Event) -> int:
        """Start everything, supervise until ``stop``, stop everything; 0."""
        agents = ", ".join(s.name for s in self.slots) or "nothing"
        self.say(f"host {self.host.name}: {agents}")
        for line in self.expiry_warnings():
            self.say(line)
        try:
            for slot in self.slots:
                self._start(slot, append=False)
            while not stop.wait(0.2):
                self.check(time.monotonic())
        finally:
            self.say("stopping")
            codes = self.procs.stop_all(grace=self.grace)
            self.say("stopped " + ", ".join(f"{n} ({c})" for n, c in codes.items()))
        return 0


# Where `up --systemd` assumes terresoro is installed on every host, and as whom it runs.
DEFAULT_PREFIX = "/opt/terresoro"  # the checkout or wheel install, its .venv, the file, pki/
DEFAULT_USER = "terresoro"  # a system user: `useradd --system --home-dir PREFIX terresoro`

UNIT = """\
[Unit]
Description=terresoro host {host}: {agents}
After=network-online.target
Wants=network-online.target

[Service]
Type=simple
# Never root: the agents need the install folder (logs, runs) and, on the bridge's host,
# the serial port (group dialout), nothing else.
User={user}
Group={user}
{groups}WorkingDirectory={prefix}
ExecStart={python} -m agents.cli up {file} --host {host}
Environment=PYTHONUNBUFFERED=1
NoNewPrivileges=yes
ProtectSystem=strict
ProtectHome=yes
PrivateTmp=yes
ReadWritePaths={prefix}
# `up` stops its agents itself on SIGTERM (router last) and restarts crashed ones;
# systemd restarts `up`.
KillMode=mixed
TimeoutStopSec=30
Restart=on-failure
RestartSec=2

[Install]
WantedBy=multi-user.target
"""


def write_systemd_units(
    deployment: Deployment,
    folder: str | Path,
    *,
    prefix: str = DEFAULT_PREFIX,
    user: str = DEFAULT_USER,
    python: str = "",
) -> list[Path]:
    """One ``terresoro-<host>.service`` per host of ``deployment`` in ``folder``.

    The units name paths on the hosts, not on this machine: the deployment file is
    ``PREFIX/<its name>`` (its relative paths, ``certs`` and ``log_dir``, are then under
    PREFIX too), the interpreter ``PREFIX/.venv/bin/python`` unless ``python`` is given,
    and the service runs as ``user`` (never root; PREFIX is the only place it may write).
    """
    if user in ("root", "0", ""):
        raise ValueError(
            f"--user {user!r}: the units never run as root (default {DEFAULT_USER!r}; create "
            f"it with `useradd --system --home-dir {DEFAULT_PREFIX} {DEFAULT_USER}`)"
        )
    if not prefix.startswith("/"):
        raise ValueError(f"--prefix {prefix!r} must be an absolute path on the hosts")
    prefix = prefix.rstrip("/") or "/"
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    out = []
    for host in deployment.hosts.values():
        names = (["router"] if host.router else []) + [a.name for a in host.agents]
        serial = any(a.kind == "actuator" for a in host.agents)
        path = folder / f"terresoro-{host.name}.service"
        path.write_text(
            UNIT.format(
                host=host.name,
                agents=", ".join(names) or "nothing",
                user=user,
                groups="SupplementaryGroups=dialout\n" if serial else "",
                prefix=prefix,
                python=python or f"{prefix}/.venv/bin/python",
                file=f"{prefix}/{deployment.path.name}",
            ),
            encoding="utf-8",
        )
        out.append(path)
    return out
