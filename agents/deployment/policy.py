"""The routers' access-control policy of a secure deployment, by certificate name.

Zenoh checks every message a router takes in (``ingress``) against the rules of the
subjects that match the link's certificate common name; what is not allowed is dropped
(``default_permission = "deny"``). What leaves a router (``egress``) is open to every
authenticated link: the ingress rules decide who may say what. The rules:

- **Reading** (subscribe, liveliness subscribe and query): every authenticated host.
- **Publishing** (``put``): a host publishes the topics of the agents it runs
  (:data:`agents.deployment.deployment.PUBLISHES`); anyone ``estop`` (press).
- **Events** carry their sender in the key (:mod:`common.keys`): a host puts only
  ``events/<agent>`` for the agents it runs, and ``events/<host>`` for its operator's and
  scripts' events (unless the host is named like an agent); nobody puts the plain
  ``events`` key, whose payload ``source`` nothing checks, so an event's source is the
  sender's identity.
  ``estop/release`` only the planner's host and the ``[security] operators``; the bridge
  of a secure deployment takes a release only from that key.
- **Liveliness** ``alive/<agent>``: only the host that runs the agent.
- **Services** (queryables): a host declares and answers only its own agents' services
  (``info/<agent>``, ``<agent>/status``, ``recorder/*``, ``replay/*``, ``camera/world``,
  ``view/status``). Anyone may ask the read-only ones (``info/*``, ``*/status``,
  ``camera/world``); the recorder's ``start``/``stop`` and the replayer's
  ``pause``/``resume``/``seek`` only the operators and the host that runs it.
- **Replay**: the host of a ``replay`` agent may put what a log holds
  (:func:`replay_topics`: every topic of the bus) but never ``gait/command`` or
  ``estop/release`` unless ``[security] replay`` lists them; its events go on
  ``events/replay`` (the replayer of a secure bus re-keys recorded events).
- **Routers** (certificate ``HOST-router``) forward router to router. Zenoh cannot tell a
  forwarded message from one the router's own identity originates, so a router gets the
  union of the rights of the hosts behind it (its own host and those whose ``connect``
  lists it), never more: a stolen router key of the vision site cannot command the robot.
- **Who is a host**: only the certificate names of the file (its hosts and routers) get any
  right, so a genuine lab certificate for a name the file does not know (a retired host,
  a test certificate) reaches nothing. **Revoked** names (``[security] revoked``) are taken
  out of every subject. (Zenoh's policy under ``default_permission = "deny"`` evaluates
  only allow rules, so a deny rule could not take a right back; and Zenoh's TLS reads no
  revocation list: names are what a router can refuse, serials are not.)
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from common.keys import ESTOP_RELEASE, EVENTS, PREFIX
from common.messages import TOPIC_TYPES

if TYPE_CHECKING:
    from agents.deployment.deployment import Deployment, HostSpec

__all__ = ["access_control", "AGENT_NAMES", "SERVICES", "CONTROL", "RELEASE_TOPIC"]

RELEASE_TOPIC = ESTOP_RELEASE

# The agent name (liveliness token, info and status keys) of each kind of entry.
AGENT_NAMES: dict[str, str] = {
    "planner": "planner",
    "camera": "camera",
    "actuator": "actuator",
    "actuator emulate": "emulator",
    "sim": "sim",
    "record": "recorder",
    "replay": "replay",
    "view": "view",
}
# Services an agent kind answers besides info/<agent> and <agent>/status.
SERVICES: dict[str, tuple[str, ...]] = {
    "camera": ("camera/world",),
    "record": ("recorder/start", "recorder/stop"),
    "replay": ("replay/pause", "replay/resume", "replay/seek"),
}
# Of those, the ones that change something: asked by operators and the agent's host only.
CONTROL: dict[str, tuple[str, ...]] = {
    "record": ("recorder/start", "recorder/stop"),
    "replay": ("replay/pause", "replay/resume", "replay/seek"),
}
ANYONE_ASKS = ("info/*", "*/status", "camera/world")
READ = ["declare_subscriber", "liveliness_query", "declare_liveliness_subscriber"]
EVERY_MESSAGE = [
    "put",
    "delete",
    "query",
    "reply",
    "declare_subscriber",
    "declare_queryable",
    "liveliness_token",
    "liveliness_query",
    "declare_liveliness_subscriber",
]


def _keys(topics) -> list[str]:
    return [f"{PREFIX}/*/{t}" for t in sorted(set(topics))]


def _rule(rid: str, messages: list[str], topics, flows=("ingress",)) -> dict[str, Any]:
    return {
        "id": rid,
        "messages": list(messages),
        "flows": list(flows),
        "permission": "allow",
        "key_exprs": _keys(topics),
    }


# What a replay host never puts unless the deployment's ``[security] replay`` lists it: the
# robot's commands and estop releases (a log's would move or release the live robot).
REPLAY_NEVER = ("gait/command", ESTOP_RELEASE)


def replay_topics(dep: Deployment) -> set[str]:
    """The topics the host of a ``replay`` agent may put: every topic of the bus but
    :data:`REPLAY_NEVER` and the plain ``events`` (the replayer re-keys events to its own),
    plus those ``[security] replay`` adds (refused naming the key if not a topic)."""
    from agents.deployment.deployment import DeploymentError

    known = set(TOPIC_TYPES) | {ESTOP_RELEASE}
    for topic in dep.replay:
        if topic not in known or topic == EVENTS:
            raise DeploymentError(
                f"{dep.path}: security.replay names {topic!r}, which is not a topic a replay "
                f"may be allowed (topics: {', '.join(sorted(known - {EVENTS}))})"
            )
    return (known - {EVENTS} - set(REPLAY_NEVER)) | set(dep.replay)


def event_keys(host: HostSpec) -> set[str]:
    """The event topics ``host`` may put: ``events/<agent>`` of each agent it runs, and
    ``events/<host>`` (what a script or an operator there says; :attr:`common.bus.Bus.source`
    defaults to the host's name on a secure bus), unless that name is an agent's."""
    names = {AGENT_NAMES.get(a.kind, a.kind.split()[0]) for a in host.agents}
    if host.name not in AGENT_NAMES.values():
        names.add(host.name)
    return {f"{EVENTS}/{n}" for n in names}


def host_rights(dep: Deployment, host: HostSpec) -> dict[str, set[str]]:
    """What ``host``'s certificate may do beyond every host's rights: message kind ->
    topics (``put``, ``liveliness_token``, ``serve`` (declare and reply), ``ask``)."""
    from agents.deployment.deployment import PUBLISHES

    kinds = {a.kind for a in host.agents}
    names = {AGENT_NAMES.get(k, k.split()[0]) for k in kinds}
    rights: dict[str, set[str]] = {
        "put": {t for k in kinds for t in PUBLISHES.get(k, ())} | event_keys(host),
        "liveliness_token": {f"alive/{n}" for n in names},
        "serve": {f"info/{n}" for n in names}
        | {f"{n}/status" for n in names}
        | {s for k in kinds for s in SERVICES.get(k, ())},
        "ask": set(),
    }
    if host.name in dep.release_hosts():
        rights["put"].add(RELEASE_TOPIC)
    if "replay" in kinds:
        rights["put"] |= replay_topics(dep)
    for kind, services in CONTROL.items():
        if host.name in dep.control_hosts(kind):
            rights["ask"].update(services)
    return rights


def _rights_rules(rid: str, rights: dict[str, set[str]]) -> list[dict[str, Any]]:
    out = []
    if rights["put"]:
        out.append(_rule(f"{rid}_put", ["put"], rights["put"]))
    if rights["liveliness_token"]:
        out.append(_rule(f"{rid}_alive", ["liveliness_token"], rights["liveliness_token"]))
    if rights["serve"]:
        out.append(_rule(f"{rid}_serve", ["declare_queryable", "reply"], rights["serve"]))
    if rights["ask"]:
        out.append(_rule(f"{rid}_ask", ["query"], rights["ask"]))
    return out


def access_control(dep: Deployment) -> dict[str, Any]:
    """Zenoh's ``access_control`` section for every router of ``dep`` (see the module doc)."""
    everything = [f"{PREFIX}/**"]
    rules: list[dict[str, Any]] = [
        {
            "id": "read",
            "messages": READ,
            "flows": ["ingress", "egress"],
            "permission": "allow",
            "key_exprs": everything,
        },
        {
            "id": "deliver",
            "messages": [m for m in EVERY_MESSAGE if m not in READ],
            "flows": ["egress"],
            "permission": "allow",
            "key_exprs": everything,
        },
        _rule("anyone_publishes", ["put"], ("estop",)),
        _rule("anyone_asks", ["query"], ANYONE_ASKS),
    ]
    from agents.deployment.certs import revoked_serials_of

    revoked_serials_of(dep)  # a bad serial is refused here, naming the file
    revoked = set(dep.revoked)  # names (serials, "serial:HEX", name no certificate)
    known = [n for n, _addr in dep.identities() if n not in revoked]
    subjects: list[dict[str, Any]] = [{"id": "any_host", "cert_common_names": known}]
    policies: list[dict[str, Any]] = [
        {
            "id": "every_host",
            "rules": ["read", "deliver", "anyone_publishes", "anyone_asks"],
            "subjects": ["any_host"],
        }
    ]

    def grant(rid: str, names: list[str], rights: dict[str, set[str]]) -> None:
        names = [n for n in names if n not in revoked]
        granted = _rights_rules(rid, rights)
        if not granted or not names:
            return
        rules.extend(granted)
        subjects.append({"id": rid, "cert_common_names": names})
        policies.append({"id": rid, "rules": [r["id"] for r in granted], "subjects": [rid]})

    for host in dep.hosts.values():
        grant(f"host_{host.name}", [host.name], host_rights(dep, host))
    for router in dep.routers:
        union: dict[str, set[str]] = {"put": set(), "liveliness_token": set()}
        union.update(serve=set(), ask=set())
        for h in dep.behind(router):
            for kind, topics in host_rights(dep, h).items():
                union[kind] |= topics
        grant(f"router_{router.name}", [dep.router_identity(router)], union)
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    }
