"""Deployment files: which host runs which agents, where the routers are, how links are secured.

A deployment file is TOML (a worked example is in the README)::

    robot = "r1"
    log_dir = "logs"              # per-host agent logs: logs/<host>/<agent>.log

    [security]
    certs = "pki"                 # lab CA + host certificates (`terresoro certs`): mutual
                                  # TLS on every link and the router's access control

    [hosts.desktop]
    address = "192.168.1.20"
    router = true                 # a router listens on address:port (port 7447)
    [hosts.desktop.agents.planner]
    args = ["--world", "world1", "--world-goal"]

    [hosts.robot]
    address = "192.168.1.22"
    [hosts.robot.agents.actuator]
    args = ["--port", "/dev/ttyACM0"]
    set = ["actuator.watchdog=1.0"]

An agent entry runs ``terresoro COMMAND ARGS`` (``command`` defaults to the entry's name,
e.g. ``command = ["actuator", "emulate"]``), with the bus flags of its host added. Hosts
without a router connect to the routers in file order (``connect = ["desktop"]`` picks);
several routers mesh router to router. Paths (``certs``, ``log_dir``) are relative to the
file. Every unknown key is an error naming it.

Access control (with ``certs``): the routers' policy by certificate name, rule by rule in
:mod:`agents.deployment.policy` (a host publishes the topics of the agents it runs, declares
their liveliness and answers their services; anyone authenticated reads, presses ``estop``
and asks read-only services; ``[security] operators`` (and the planner's host) may release
an estop, the operators also start and stop the recorder; ``[security] revoked`` lists
certificate names refused outright).
"""

from __future__ import annotations

import json
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from common.keys import check_robot_id

__all__ = [
    "DeploymentError",
    "AgentSpec",
    "HostSpec",
    "Deployment",
    "load_deployment",
    "PUBLISHES",
]

DEFAULT_PORT = 7447

# What each kind of agent publishes (its first one or two command words).
PUBLISHES: dict[str, tuple[str, ...]] = {
    "planner": ("gait/command", "plan", "supervisor/status", "goal"),
    "camera": ("pose", "world", "camera/frame"),
    "actuator": ("gait/status",),
    "actuator emulate": ("sim/limbs",),
    "sim": ("camera/frame", "sim/truth", "world"),
    "record": (),
    "view": ("goal",),  # goals set from Foxglove (terresoro view --allow-goals)
}


class DeploymentError(ValueError):
    """A deployment file that is not valid; the text names the file and the key."""


@dataclass
class AgentSpec:
    """One agent process of a host."""

    name: str
    host: str
    command: list[str]
    args: list[str] = field(default_factory=list)
    set: list[str] = field(default_factory=list)
    restart: bool = True

    @property
    def kind(self) -> str:
        """``planner``, ``actuator emulate``, ...: what it publishes is looked up by it."""
        two = " ".join(self.command[:2])
        return two if two in PUBLISHES else self.command[0]


@dataclass
class HostSpec:
    """One machine: its address, maybe a router, its agents."""

    name: str
    address: str = "127.0.0.1"
    router: bool = False
    port: int = DEFAULT_PORT
    dns: list[str] = field(default_factory=list)  # other names it is reached by
    connect: list[str] = field(default_factory=list)  # host names of routers ([] = all)
    agents: list[AgentSpec] = field(default_factory=list)


@dataclass
class Deployment:
    """A parsed deployment file (see the module doc)."""

    path: Path
    robot: str = "r1"
    log_dir: Path = Path("logs")
    certs: Path | None = None
    access_control: bool = True
    operators: list[str] = field(default_factory=list)  # [security] operators
    revoked: list[str] = field(default_factory=list)  # [security] revoked
    replay: list[str] = field(default_factory=list)  # [security] replay: more topics replayed
    hosts: dict[str, HostSpec] = field(default_factory=dict)

    @property
    def secure(self) -> bool:
        return self.certs is not None

    @property
    def routers(self) -> list[HostSpec]:
        return [h for h in self.hosts.values() if h.router]

    def host(self, name: str) -> HostSpec:
        if name not in self.hosts:
            raise DeploymentError(
                f"{self.path}: no host {name!r}; hosts are {', '.join(self.hosts)}"
            )
        return self.hosts[name]

    def endpoint(self, router: HostSpec) -> str:
        """How clients reach ``router``: its first ``dns`` name if it has one (its
        certificate carries it), else its address."""
        scheme = "tls" if self.secure else "tcp"
        name = router.dns[0] if router.dns else router.address
        addr = f"[{name}]" if ":" in name else name
        return f"{scheme}/{addr}:{router.port}"

    def connect_for(self, host: HostSpec) -> list[str]:
        """The routers ``host``'s agents connect to: those of its ``connect``, else its own
        router (a host with one), else every router in file order. A router's certificate
        may carry what its hosts may say (:mod:`agents.deployment.policy`), so a router
        host's agents do not wander to other routers."""
        if host.connect:
            chosen = [self.hosts[n] for n in host.connect]
        elif host.router:
            chosen = [host]
        else:
            chosen = list(self.routers)
        return [self.endpoint(r) for r in chosen]

    def bus_flags(self, host: HostSpec) -> list[str]:
        """The shared flags every agent of ``host`` gets."""
        flags = []
        for ep in self.connect_for(host):
            flags += ["--connect", ep]
        flags += ["--robot", self.robot, "--wait", "--set", f"bus.host={host.name}"]
        if self.certs is not None:
            flags += ["--set", f"bus.certs={self.certs}"]
        return flags

    def router_argv(self, host: HostSpec, acl_file: Path | None) -> list[str]:
        """``terresoro router ...`` for ``host``; it connects to the routers listed before
        it (one link per pair of routers: the later one dials the earlier)."""
        argv = ["router", "--listen", self.endpoint(host), "--robot", self.robot]
        for other in self.routers:
            if other.name == host.name:
                break
            argv += ["--connect", self.endpoint(other)]
        argv += ["--set", f"bus.host={self.router_identity(host)}"]
        if self.certs is not None:
            argv += ["--set", f"bus.certs={self.certs}"]
        if acl_file is not None:
            argv += ["--set", f"bus.zenoh_config={acl_file}"]
        return argv

    @staticmethod
    def router_identity(host: HostSpec) -> str:
        """The certificate name of ``host``'s router: not the host's own, so that its
        agents do not get the routers' right to forward everything."""
        return f"{host.name}-router"

    def identities(self) -> list[tuple[str, str]]:
        """(certificate name, address) of every host and router: what to issue."""
        out = [(h.name, h.address) for h in self.hosts.values()]
        out += [(self.router_identity(h), h.address) for h in self.routers]
        return out

    def names_of(self, identity: str) -> list[str]:
        """The DNS names (``dns = [...]``) a certificate of ``identity`` must also carry."""
        for h in self.hosts.values():
            if identity in (h.name, self.router_identity(h)):
                return list(h.dns)
        return []

    def agent_argv(self, agent: AgentSpec) -> list[str]:
        argv = [*agent.command, *agent.args, *self.bus_flags(self.hosts[agent.host])]
        if (
            self.secure
            and agent.kind == "actuator"
            and any(a.kind == "planner" for h in self.hosts.values() for a in h.agents)
            and not any(s.startswith("actuator.command_sources") for s in agent.set)
        ):
            # Behind the router's policy, the bridge also takes commands from the planner only.
            argv += ["--set", 'actuator.command_sources=["planner"]']
        for s in agent.set:
            argv += ["--set", s]
        return argv

    def children(self, host_name: str, acl_file: Path | None = None) -> list[tuple[str, list]]:
        """(name, argv after ``terresoro``) of every process of a host, router first."""
        host = self.host(host_name)
        out = []
        if host.router:
            out.append(("router", self.router_argv(host, acl_file)))
        out += [(a.name, self.agent_argv(a)) for a in host.agents]
        return out

    def agent_hosts(self) -> dict[str, str]:
        """Agent entry name -> host name."""
        return {a.name: h.name for h in self.hosts.values() for a in h.agents}

    def release_hosts(self) -> list[str]:
        """Hosts whose certificates may release an estop: the planner's and the operators'."""
        planners = [
            h.name for h in self.hosts.values() if any(a.kind == "planner" for a in h.agents)
        ]
        return list(dict.fromkeys([*planners, *self.operators]))

    def control_hosts(self, kind: str) -> list[str]:
        """Hosts that may call the control services of agents of ``kind`` (``record``,
        ``replay``): the operators' and the host that runs it."""
        runs = [h.name for h in self.hosts.values() if any(a.kind == kind for a in h.agents)]
        return list(dict.fromkeys([*self.operators, *runs]))

    def behind(self, router: HostSpec) -> list[HostSpec]:
        """The hosts whose agents may reach the bus through ``router``: its own host and
        every host that lists it (explicitly or, with no ``connect``, as one of all)."""
        ep = self.endpoint(router)
        return [h for h in self.hosts.values() if ep in self.connect_for(h)]

    def access_control_config(self) -> dict[str, Any] | None:
        """Zenoh's ``access_control`` for the routers (None when off: no ``certs``); the
        rules are :mod:`agents.deployment.policy`'s."""
        if not self.secure or not self.access_control:
            return None
        from agents.deployment.policy import access_control

        return access_control(self)

    def write_router_config(self, folder: Path, host_name: str) -> Path | None:
        """Write the router's Zenoh config (access control) into ``folder``; its path."""
        acl = self.access_control_config()
        if acl is None or not self.host(host_name).router:
            return None
        folder.mkdir(parents=True, exist_ok=True)
        path = folder / f"zenoh-router-{host_name}.json5"
        path.write_text(json.dumps({"access_control": acl}, indent=2) + "\n", encoding="utf-8")
        return path


_TOP = {"robot", "log_dir", "security", "hosts"}
_SECURITY = {"certs", "access_control", "operators", "revoked", "replay"}
_HOST = {"address", "dns", "router", "port", "connect", "agents"}
_AGENT = {"command", "args", "set", "restart"}


def _unknown(where: str, got: dict, known: set[str], path: Path) -> None:
    extra = sorted(set(got) - known)
    if extra:
        raise DeploymentError(
            f"{path}: unknown key {extra[0]!r} in {where}; known keys: {', '.join(sorted(known))}"
        )


def _typed(value: Any, tp: type | tuple, where: str, path: Path) -> Any:
    if isinstance(value, bool) and tp is not bool:
        ok = False
    else:
        ok = isinstance(value, tp)
    if not ok:
        name = tp.__name__ if isinstance(tp, type) else " or ".join(t.__name__ for t in tp)
        raise DeploymentError(f"{path}: {where} must be a {name}, got {value!r}")
    return value


def _strings(value: Any, where: str, path: Path) -> list[str]:
    if isinstance(value, str):
        return value.split()
    _typed(value, list, where, path)
    for i, v in enumerate(value):
        _typed(v, str, f"{where}[{i}]", path)
    return list(value)


def load_deployment(path: str | os.PathLike) -> Deployment:
    """Read and check a deployment file (raises DeploymentError naming file and key)."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except OSError as e:
        raise DeploymentError(f"cannot read deployment file {path}: {e.strerror or e}") from None
    except tomllib.TOMLDecodeError as e:
        raise DeploymentError(f"deployment file {path} is not valid TOML: {e}") from None
    _unknown("the top level", data, _TOP, path)
    base = path.resolve().parent
    dep = Deployment(path=path)
    dep.robot = _typed(data.get("robot", "r1"), str, "robot", path)
    try:
        check_robot_id(dep.robot)
    except ValueError as e:
        raise DeploymentError(f"{path}: {e}") from None
    dep.log_dir = base / _typed(data.get("log_dir", "logs"), str, "log_dir", path)
    sec = _typed(data.get("security", {}), dict, "[security]", path)
    _unknown("[security]", sec, _SECURITY, path)
    if "certs" in sec:
        dep.certs = base / _typed(sec["certs"], str, "security.certs", path)
    dep.access_control = _typed(
        sec.get("access_control", True), bool, "security.access_control", path
    )
    dep.operators = _strings(sec.get("operators", []), "security.operators", path)
    dep.revoked = _strings(sec.get("revoked", []), "security.revoked", path)
    dep.replay = _strings(sec.get("replay", []), "security.replay", path)
    hosts = _typed(data.get("hosts", {}), dict, "[hosts]", path)
    if not hosts:
        raise DeploymentError(f"{path}: no [hosts.NAME] tables: nothing to run")
    for name, h in hosts.items():
        where = f"[hosts.{name}]"
        _typed(h, dict, where, path)
        _unknown(where, h, _HOST, path)
        host = HostSpec(name=name)
        host.address = _typed(h.get("address", "127.0.0.1"), str, f"{where} address", path)
        host.router = _typed(h.get("router", False), bool, f"{where} router", path)
        host.port = _typed(h.get("port", DEFAULT_PORT), int, f"{where} port", path)
        host.connect = _strings(h.get("connect", []), f"{where} connect", path)
        host.dns = _strings(h.get("dns", []), f"{where} dns", path)
        for aname, a in _typed(h.get("agents", {}), dict, f"{where} agents", path).items():
            awhere = f"[hosts.{name}.agents.{aname}]"
            _typed(a, dict, awhere, path)
            _unknown(awhere, a, _AGENT, path)
            host.agents.append(
                AgentSpec(
                    name=aname,
                    host=name,
                    command=_strings(a.get("command", aname), f"{awhere} command", path),
                    args=_strings(a.get("args", []), f"{awhere} args", path),
                    set=_strings(a.get("set", []), f"{awhere} set", path),
                    restart=_typed(a.get("restart", True), bool, f"{awhere} restart", path),
                )
            )
        dep.hosts[name] = host
    if not dep.routers:
        raise DeploymentError(f"{path}: no host has router = true; agents need a router")
    seen: dict[str, str] = {}
    for host in dep.hosts.values():
        for target in host.connect:
            if target not in dep.hosts or not dep.hosts[target].router:
                raise DeploymentError(
                    f"{path}: [hosts.{host.name}] connect names {target!r}, which is not a "
                    f"host with router = true"
                )
        for a in host.agents:
            if a.name in seen:
                raise DeploymentError(
                    f"{path}: agent {a.name!r} is on both {seen[a.name]} and {host.name}; "
                    f"give one of them another name (and command = [...])"
                )
            seen[a.name] = host.name
    for name in dep.operators:
        if name not in dep.hosts:
            raise DeploymentError(
                f"{path}: security.operators names {name!r}, which is not a host of the file "
                f"(hosts are {', '.join(dep.hosts)})"
            )
    return dep
