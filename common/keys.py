"""Zenoh key expressions of the terresoro bus.

Every key is ``terresoro/<robot>/<topic>``; the robot id defaults to ``r1``. Liveliness tokens
are ``terresoro/<robot>/alive/<agent>``; each agent also answers a query on
``terresoro/<robot>/info/<agent>`` with its host, pid and version.

Events carry their sender in the key: each agent publishes on
``terresoro/<robot>/events/<agent>`` (:meth:`Keys.events_of`), so that a secure deployment's
routers, which see keys and certificates but no payloads, let a host put only on its own
agents' event keys; subscribers read ``events/**`` (which also matches the plain ``events``
of older senders and recorded logs) and take the ``source`` from the key
(:func:`event_agent`; :func:`common.codec.decode` applies it).
"""

from __future__ import annotations

import re
from dataclasses import dataclass

PREFIX = "terresoro"
DEFAULT_ROBOT = "r1"
ALL = f"{PREFIX}/**"

# The topics and what each carries are the message types' (common.messages.TOPIC_TYPES).

_ROBOT_RE = re.compile(r"^[A-Za-z0-9_-]+$")


def check_robot_id(robot: str) -> str:
    """Return ``robot`` if it is a valid single key chunk, else raise ValueError."""
    if not isinstance(robot, str) or not _ROBOT_RE.match(robot):
        raise ValueError(
            f"robot id {robot!r} is not valid: use letters, digits, '_' or '-' (e.g. 'r1')"
        )
    return robot


# The topic of estop releases in a secure deployment (an Estop message, active=False).
ESTOP_RELEASE = "estop/release"


# The topic of events; an agent's own are ``events/<agent>`` (see the module doc).
EVENTS = "events"


def event_agent(key: str) -> str | None:
    """The agent a key of ``events/<agent>`` names (``terresoro/r1/events/planner`` ->
    ``planner``); None for the plain ``events`` key (older senders, old logs) and others."""
    parts = str(key).split("/")
    if len(parts) == 4 and parts[0] == PREFIX and parts[2] == EVENTS and parts[3]:
        return parts[3]
    return None


def base_topic(topic: str) -> str:
    """The topic whose message type ``topic`` carries: ``events/<agent>`` -> ``events``;
    any other topic is returned as it is."""
    if topic.startswith(EVENTS + "/") and topic.count("/") == 1:
        return EVENTS
    return topic


def widen_events(keyexpr: str) -> str:
    """A subscription key that means the events: ``.../events`` becomes ``.../events/**``
    (every agent's events and the plain key); other key expressions are kept."""
    text = str(keyexpr)
    if text.endswith("/" + EVENTS) and text.count("/") == 2:
        return text + "/**"
    return text


@dataclass(frozen=True)
class Keys:
    """The key expressions of one robot.

    >>> Keys("r1").pose
    'terresoro/r1/pose'
    """

    robot: str = DEFAULT_ROBOT

    def __post_init__(self) -> None:
        check_robot_id(self.robot)

    def topic(self, topic: str) -> str:
        """Key of ``topic`` (a message type's ``TOPIC``, or any sub-path) for this robot."""
        return f"{PREFIX}/{self.robot}/{topic}"

    @property
    def root(self) -> str:
        return f"{PREFIX}/{self.robot}"

    @property
    def all(self) -> str:
        return f"{PREFIX}/{self.robot}/**"

    frame = property(lambda self: self.topic("camera/frame"))
    pose = property(lambda self: self.topic("pose"))
    world = property(lambda self: self.topic("world"))
    goal = property(lambda self: self.topic("goal"))
    plan = property(lambda self: self.topic("plan"))
    gait_command = property(lambda self: self.topic("gait/command"))
    gait_status = property(lambda self: self.topic("gait/status"))
    supervisor_status = property(lambda self: self.topic("supervisor/status"))
    estop = property(lambda self: self.topic("estop"))
    # Releases of a secure deployment: an Estop(active=False) that only the planner's and
    # the operators' hosts may put (agents.deployment.policy); see ESTOP_RELEASE.
    estop_release = property(lambda self: self.topic(ESTOP_RELEASE))
    sim_truth = property(lambda self: self.topic("sim/truth"))
    sim_limbs = property(lambda self: self.topic("sim/limbs"))
    # The plain events key (older senders, old logs); agents publish on events_of(agent).
    events = property(lambda self: self.topic(EVENTS))
    events_all = property(lambda self: self.topic(EVENTS + "/**"))

    def events_of(self, agent: str) -> str:
        """The key of ``agent``'s own events, ``terresoro/<robot>/events/<agent>``."""
        if not agent or "/" in agent or "*" in agent:
            raise ValueError(f"agent name {agent!r} is not one key chunk")
        return self.topic(f"{EVENTS}/{agent}")

    def alive(self, agent: str) -> str:
        """Liveliness token key of ``agent`` (e.g. ``actuator``)."""
        return self.topic(f"alive/{agent}")

    @property
    def alive_all(self) -> str:
        return self.topic("alive/*")

    def info(self, agent: str) -> str:
        """Queryable answering who ``agent`` is (host, pid, version)."""
        return self.topic(f"info/{agent}")

    def service(self, agent: str, name: str) -> str:
        """Queryable key of a service of ``agent``, e.g. ``recorder/status``."""
        return self.topic(f"{agent}/{name}")


def resolve_topic(name: str, robot: str = DEFAULT_ROBOT) -> str:
    """The key expression a user means by ``name``: what every command taking a topic
    (``echo``, ``pub``, ``record``, ``replay --topics``, ``log cat --topics``, ``topics``)
    does with its argument, so that one name works everywhere.

    A full key expression (``terresoro/...``, or one starting with a wildcard ``*``) is kept
    as it is; a short name (``pose``, ``supervisor/status``, ``gait/*``, with or without a
    leading ``/``) is that topic of ``robot`` (``--robot``; ``"*"`` for any robot).

    >>> resolve_topic("supervisor/status", "r2")
    'terresoro/r2/supervisor/status'
    """
    text = str(name).strip()
    if not text.strip("/"):
        raise ValueError(f"topic {name!r} is empty: give a topic (pose) or a key expression")
    if text == PREFIX or text.startswith((f"{PREFIX}/", "*")):
        return text
    if robot != "*":
        check_robot_id(robot)
    return f"{PREFIX}/{robot}/{text.lstrip('/')}"


def split_key(key: str) -> tuple[str, str]:
    """Split ``terresoro/<robot>/<topic...>`` into (robot, topic).

    Raises ValueError naming the key when it is not a terresoro key.
    """
    parts = str(key).split("/", 2)
    if len(parts) < 3 or parts[0] != PREFIX or not parts[1] or not parts[2]:
        raise ValueError(f"key {key!r} is not of the form {PREFIX}/<robot>/<topic>")
    return parts[1], parts[2]


def topic_of(key: str) -> str:
    """The topic part of a terresoro key (``terresoro/r1/gait/status`` -> ``gait/status``)."""
    return split_key(key)[1]


def robot_of(key: str) -> str:
    """The robot id of a terresoro key."""
    return split_key(key)[0]


def remap_robot(key: str, old: str, new: str) -> str:
    """Replace the robot id ``old`` by ``new`` in ``key`` (other keys are returned unchanged)."""
    try:
        robot, topic = split_key(key)
    except ValueError:
        return key
    if robot != old:
        return key
    return f"{PREFIX}/{check_robot_id(new)}/{topic}"
