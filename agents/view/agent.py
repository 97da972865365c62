"""The view agent: the bus -> :class:`adapters.foxglove.model.ViewModel` -> Foxglove's WebSocket
server (the official ``foxglove-sdk``), and goals from Foxglove back onto the bus.

Subscriptions never block the bus: each topic has its own bounded queue and worker thread
(frames keep only the newest, and are decoded only when a client watches the image and the
image rate allows one). Malformed bus messages are counted and dropped. A client's messages
reach the bus only as goals, only with ``allow_goals``, only on the goal topics, and only
when they parse as a point or pose in the ``world`` frame; anything else is refused with a
status message to the clients and counted. ``terresoro/<robot>/view/status`` answers
with the counters (messages shown per robot and topic, malformed, refused, goals).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

import foxglove
from foxglove import StatusLevel
from foxglove.websocket import Capability, ServerListener

from adapters.foxglove.model import TOPICS, ViewModel, ViewSettings
from adapters.foxglove.projection import FloorProjection
from adapters.foxglove.scene import WORLD_FRAME
from adapters.foxglove.status import GOAL_TOPICS, GoalError, goal_from_client
from common.agent_shell import AgentShell
from common.bus import TypedPublisher
from common.config import Config
from common.keys import Keys, split_key
from common.messages import Frame, Goal, MessageError

__all__ = ["ViewOptions", "ViewAgent"]

log = logging.getLogger("terresoro.view")
AGENT = "view"
TICK = 0.1  # s between flushes of rate-limited channels


@dataclass
class ViewOptions:
    """What ``terresoro view`` serves: robots (``["*"]``: every robot seen on the bus),
    where it listens, whether Foxglove may set goals, and the view's rates."""

    robots: list[str] = field(default_factory=lambda: ["r1"])
    host: str = "127.0.0.1"
    port: int = 8765
    allow_goals: bool = False
    settings: ViewSettings = field(default_factory=ViewSettings)
    projection: FloorProjection | None = None
    backlog: int = 256  # messages queued per client before its oldest are dropped


class _Listener(ServerListener):
    """Client events from the SDK's server thread: kept short, handed to the agent."""

    def __init__(self, agent: ViewAgent):
        self.agent = agent

    def on_subscribe(self, client, channel) -> None:
        self.agent._on_subscribe(channel.topic)

    def on_client_advertise(self, client, channel) -> None:
        self.agent._on_advertise(client.id, channel)

    def on_client_unadvertise(self, client, client_channel_id: int) -> None:
        self.agent._client_channels.pop((client.id, client_channel_id), None)

    def on_message_data(self, client, client_channel_id: int, data: bytes) -> None:
        self.agent._on_client_message(client.id, client_channel_id, data)


class ViewAgent(AgentShell[ViewOptions]):
    """Serves the view of ``options.robots`` on a Foxglove WebSocket server."""

    name = AGENT

    def __init__(self, cfg: Config, options: ViewOptions | None = None, *, bus=None):
        options = options or ViewOptions()
        self.opts = options
        self.counts: Counter[str] = Counter()
        self.last_refusal = ""
        self._lock = threading.Lock()
        self._models: dict[str, ViewModel] = {}
        self._goal_pubs: dict[str, TypedPublisher] = {}
        self._client_channels: dict[
            tuple[int, int], str
        ] = {}  # -> robot of an accepted goal channel
        self._refresh: set[str] = set()  # robots whose latched channels a new client needs
        self._stop = threading.Event()
        self._any_robot = "*" in options.robots
        self._subs = []
        self._ticker: threading.Thread | None = None
        self.server = None
        self._port = options.port
        self.context = foxglove.Context()
        self.description = cfg.robot.description()  # the limbs and markers drawn
        super().__init__(cfg, options, bus=bus)

    def setup(self) -> None:
        """Start the WebSocket server, advertise the robots' channels, subscribe."""
        options, bus = self.opts, self.bus
        self.server = foxglove.start_server(
            name="terresoro",
            host=options.host,
            port=options.port,
            context=self.context,
            capabilities=[Capability.ClientPublish] if options.allow_goals else [],
            supported_encodings=["json"] if options.allow_goals else None,
            server_listener=_Listener(self),
            message_backlog_size=options.backlog,
        )
        self._port = self.server.port
        for robot in options.robots:
            if robot != "*":
                self._model(robot)  # channels advertised before any data comes
        for sel in ["*"] if self._any_robot else options.robots:
            for topic in TOPICS:
                key = f"terresoro/{sel}/{topic}"
                if topic == "camera/frame":
                    self._subs.append(bus.subscribe_raw(key, self._on_frame, queue=1))
                else:
                    self._subs.append(
                        bus.subscribe_any(key, self._on_item, on_error=self._on_malformed)
                    )
        self._ticker = threading.Thread(target=self._tick, name="view-tick", daemon=True)
        self._ticker.start()

    @property
    def port(self) -> int:
        return self._port

    def _model(self, robot: str) -> ViewModel:
        with self._lock:
            model = self._models.get(robot)
            if model is None:
                model = self._models[robot] = ViewModel(
                    robot,
                    self.context,
                    projection=self.opts.projection,
                    settings=self.opts.settings,
                    description=self.description,
                )
            return model

    # -- the bus -----------------------------------------------------------------------------
    def _on_item(self, item: tuple[str, Any]) -> None:
        key, msg = item
        robot, topic = split_key(key)
        self._model(robot).handle(topic, msg, time.time_ns())

    def _on_frame(self, item) -> None:
        robot, _topic = split_key(item.key)
        model = self._model(robot)
        now = time.time_ns()
        if not model.frame_wanted(now):
            self._count("frames_skipped")
            return
        try:
            frame = Frame.decode(item.payload, key=item.key)
        except MessageError as e:
            self._on_malformed(e)
            return
        model.handle_frame(frame, now)

    def _count(self, name: str) -> int:
        with self._lock:  # callbacks come from several threads
            self.counts[name] += 1
            return self.counts[name]

    def _on_malformed(self, err: MessageError) -> None:
        n = self._count("malformed")
        if n <= 5 or n % 100 == 0:
            log.warning("dropped malformed bus message (%d so far): %s", n, err)

    def _tick(self) -> None:
        while not self._stop.wait(TICK):
            now = time.time_ns()
            with self._lock:
                refresh, self._refresh = self._refresh, set()
                models = list(self._models.items())
            for robot, model in models:
                model.flush(now)
                if robot in refresh:
                    model.republish(now)

    # -- clients -----------------------------------------------------------------------------
    def _on_subscribe(self, topic: str) -> None:
        robot = topic.split("/")[1] if topic.count("/") >= 2 else ""
        with self._lock:
            self._refresh.add(robot)

    def _refuse(self, text: str) -> None:
        n = self._count("refused")
        self.last_refusal = text
        if n <= 5 or n % 100 == 0:
            log.warning("refused a client message (%d so far): %s", n, text)
        try:
            self.server.publish_status(text, StatusLevel.Warning)
        except Exception:  # the server is stopping
            pass

    def _goal_robot(self, topic: str) -> str | None:
        """The robot a client channel's goals are for, or None when it is not a goal topic."""
        if topic in GOAL_TOPICS:
            return self.opts.robots[0] if not self._any_robot else self._first_robot()
        parts = topic.split("/")
        if len(parts) == 3 and parts[0] == "" and parts[2] == "goal":
            if self._any_robot or parts[1] in self.opts.robots:
                return parts[1]
        return None

    def _first_robot(self) -> str | None:
        with self._lock:
            return next(iter(sorted(self._models)), None)

    def _on_advertise(self, client_id: int, channel) -> None:
        topic, encoding = channel.topic, channel.encoding
        robot = self._goal_robot(topic)
        if not self.opts.allow_goals:
            self._refuse(f"channel {topic!r} refused: goals from Foxglove are off (start "
                         "terresoro view with --allow-goals)")  # fmt: skip
        elif robot is None:
            goals = ", ".join([*GOAL_TOPICS, "/<robot>/goal"])
            self._refuse(f"channel {topic!r} refused: the view takes goals only on {goals}")
        elif encoding != "json":
            self._refuse(f"channel {topic!r} refused: encoding {encoding!r}, expected json")
        else:
            self._client_channels[(client_id, channel.id)] = robot
            self._count("goal_channels")

    def _on_client_message(self, client_id: int, channel_id: int, data: bytes) -> None:
        robot = self._client_channels.get((client_id, channel_id))
        if robot is None:
            self._refuse(f"message on refused or unknown client channel {channel_id} dropped")
            return
        try:
            x, y, frame = goal_from_client(data)
        except GoalError as e:
            self._refuse(f"goal refused: {e}")
            return
        if frame not in ("", WORLD_FRAME):
            self._refuse(f"goal refused: frame {frame!r}; set the 3D panel's display frame "
                         f"to {WORLD_FRAME!r}")  # fmt: skip
            return
        radius = self._model(robot).goal_radius()
        pub = self._goal_pubs.get(robot)
        if pub is None:
            pub = self._goal_pubs[robot] = TypedPublisher(
                self.bus.session, Keys(robot).goal, droppable=False
            )
        pub.put(Goal(x=x, y=y, radius=radius, stamp=time.time()))
        self._count("goals")
        log.info("goal from Foxglove for %s: (%.3f, %.3f) m, radius %.3f m", robot, x, y, radius)

    # -- the end -----------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        with self._lock:
            models = dict(self._models)
        shown = {r: dict(m.counts) for r, m in models.items()}
        return {
            "port": self.port,
            "robots": sorted(models),
            "shown": shown,
            "malformed": self.counts["malformed"],
            "refused": self.counts["refused"],
            "goals": self.counts["goals"],
            "last_refusal": self.last_refusal,
        }

    def teardown(self) -> None:
        self._stop.set()
        if self._ticker is not None:
            self._ticker.join(timeout=2)
        for s in self._subs:
            s.close()
        if self.server is not None:
            self.server.stop()
        for p in self._goal_pubs.values():
            p.close()
        with self._lock:
            for m in self._models.values():
                m.close()
