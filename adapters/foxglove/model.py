"""What a view keeps between bus messages, and the Foxglove channels it logs to.

:class:`ViewModel` takes the decoded bus messages of one robot, in the order they come,
with the time to log them at (now when live, the recorded log time when exporting), and
logs Foxglove messages to :class:`ViewChannels` in a ``foxglove.Context``. The same model
feeds the live WebSocket server (``terresoro view``) and the MCAP export (``terresoro log
export --foxglove``), so a log shows what the live view showed.

Thread safety: every method may be called from any thread (one lock); a frame's JPEG
encoding runs outside the lock, so a frame never holds up a pose.
"""

from __future__ import annotations

import dataclasses
import threading
from collections import Counter
from dataclasses import dataclass
from typing import Any

import foxglove
from foxglove.channels import (
    CompressedImageChannel,
    FrameTransformsChannel,
    GridChannel,
    ImageAnnotationsChannel,
    LogChannel,
    PoseInFrameChannel,
    SceneUpdateChannel,
)
from foxglove.messages import FrameTransforms

from adapters.foxglove import image as img
from adapters.foxglove import scene, status
from adapters.foxglove.geometry import PathTrail
from adapters.foxglove.projection import FloorProjection
from common import messages as m
from common.keys import ESTOP_RELEASE, base_topic

__all__ = ["ViewChannels", "ViewModel", "ViewSettings", "channel_topics"]

# Topic suffix (after /<robot>) -> schema name, for documentation and clients.
CHANNELS: dict[str, str] = {
    "camera/image": "foxglove.CompressedImage",
    "camera/annotations": "foxglove.ImageAnnotations",
    "tf": "foxglove.FrameTransforms",
    "pose": "foxglove.PoseInFrame",
    "sim/truth": "foxglove.PoseInFrame",
    "scene/world": "foxglove.SceneUpdate",
    "scene/grid": "foxglove.Grid",
    "scene/robot": "foxglove.SceneUpdate",
    "scene/plan": "foxglove.SceneUpdate",
    "scene/path": "foxglove.SceneUpdate",
    "supervisor/status": status.SUPERVISOR_SCHEMA["title"],
    "gait/status": status.GAIT_SCHEMA["title"],
    "plan": status.PLAN_SCHEMA["title"],
    "surface": status.SURFACE_SCHEMA["title"],
    "log": "foxglove.Log",
}
# Channels whose last message a newly subscribed client needs at once (the scene is built
# from few, rare messages): republished by :meth:`ViewModel.republish`.
LATCHED = ("scene/world", "scene/grid", "scene/robot", "scene/plan", "scene/path", "plan")
# Bus topics the view listens to.
TOPICS = (
    "camera/frame",
    "pose",
    "world",
    "goal",
    "plan",
    "gait/status",
    "supervisor/status",
    "surface",
    "events",  # events/** on the bus: every agent's, the source taken from the key
    "estop",
    ESTOP_RELEASE,
    "sim/truth",
    "sim/limbs",
)


def channel_topics(robot: str) -> dict[str, str]:
    """Foxglove topic -> schema name of every channel of ``robot``'s view."""
    return {f"/{robot}/{k}": v for k, v in CHANNELS.items()}


class ViewChannels:
    """The Foxglove channels of one robot's view, created in ``context``."""

    def __init__(self, robot: str, context: foxglove.Context):
        def t(suffix: str) -> str:
            return f"/{robot}/{suffix}"

        c = {"context": context}
        self.by_suffix: dict[str, Any] = {
            "camera/image": CompressedImageChannel(t("camera/image"), **c),
            "camera/annotations": ImageAnnotationsChannel(t("camera/annotations"), **c),
            "tf": FrameTransformsChannel(t("tf"), **c),
            "pose": PoseInFrameChannel(t("pose"), **c),
            "sim/truth": PoseInFrameChannel(t("sim/truth"), **c),
            "scene/world": SceneUpdateChannel(t("scene/world"), **c),
            "scene/grid": GridChannel(t("scene/grid"), **c),
            "scene/robot": SceneUpdateChannel(t("scene/robot"), **c),
            "scene/plan": SceneUpdateChannel(t("scene/plan"), **c),
            "scene/path": SceneUpdateChannel(t("scene/path"), **c),
            "supervisor/status": foxglove.Channel(
                t("supervisor/status"), schema=status.SUPERVISOR_SCHEMA, **c
            ),
            "gait/status": foxglove.Channel(t("gait/status"), schema=status.GAIT_SCHEMA, **c),
            "plan": foxglove.Channel(t("plan"), schema=status.PLAN_SCHEMA, **c),
            "surface": foxglove.Channel(t("surface"), schema=status.SURFACE_SCHEMA, **c),
            "log": LogChannel(t("log"), **c),
        }
        self._last: dict[tuple[str, str], Any] = {}

    def log(
        self, suffix: str, msg: Any, t_ns: int, *, part: str = "", replace: bool = False
    ) -> None:
        """Log ``msg`` on the channel ``/<robot>/<suffix>`` at ``t_ns`` (ns since the epoch).

        On a latched channel the message is kept for :meth:`relog` as its ``part`` (the goal
        and the world share one channel); ``replace`` forgets the channel's other parts.
        """
        if suffix in LATCHED:
            if replace:
                for k in [k for k in self._last if k[0] == suffix]:
                    del self._last[k]
            self._last[(suffix, part)] = msg
        self.by_suffix[suffix].log(msg, log_time=t_ns)

    def has_sinks(self, suffix: str) -> bool:
        """Whether anyone listens to ``/<robot>/<suffix>`` (a client subscribed, a file)."""
        return self.by_suffix[suffix].has_sinks()

    def relog(self, t_ns: int) -> int:
        """Log the kept messages of the latched channels again; how many were logged."""
        for (suffix, _part), msg in self._last.items():
            self.by_suffix[suffix].log(msg, log_time=t_ns)
        return len(self._last)

    def close(self) -> None:
        for ch in self.by_suffix.values():
            ch.close()


@dataclass
class ViewSettings:
    """How much the view sends: images per second (0: every frame), JPEG quality of raw
    frames, measured-path updates per second, and the abandoned plans kept on screen."""

    image_rate: float = 5.0
    jpeg_quality: int = 75
    path_rate: float = 2.0
    abandoned_kept: int = 20

    def __post_init__(self) -> None:
        if not self.image_rate >= 0:
            raise ValueError(f"image rate must be >= 0 frames/s, got {self.image_rate}")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"JPEG quality must be in 1..100, got {self.jpeg_quality}")
        if not self.path_rate > 0:
            raise ValueError(f"path rate must be > 0 updates/s, got {self.path_rate}")


NOTES_WAIT = 0.5  # s an image's annotations wait for the pose measured on it


def _period_ns(rate: float) -> int:
    return int(1e9 / rate) if rate > 0 else 0


class ViewModel:
    """One robot's view: feed it bus messages with :meth:`handle` and frames with
    :meth:`handle_frame`; it logs to its :class:`ViewChannels`."""

    def __init__(
        self,
        robot: str,
        context: foxglove.Context,
        *,
        projection: FloorProjection | None = None,
        settings: ViewSettings | None = None,
        description=None,
    ):
        self.robot = robot
        self.settings = settings or ViewSettings()
        self.projection = projection
        # The robot description (common.robot.Robot; None: the paper's four-limb robot):
        # the limbs drawn and the limb bits shown, and the markers when the camera's
        # calibration holds another robot's.
        self.description = description
        self.limbs = 4 if description is None else description.limbs
        p = projection
        if description is not None and p is not None and p.marker_layout:
            if len(p.marker_layout) != description.marker_count:
                self.projection = dataclasses.replace(
                    p, marker_layout=list(description.marker_layout)
                )
        self.ch = ViewChannels(robot, context)
        self.counts: Counter[str] = Counter()  # bus messages handled, by topic
        self._lock = threading.Lock()
        self._world: m.World | None = None
        self._goal: tuple[float, float, float] | None = None
        self._pose: m.Pose | None = None
        self._plan: m.Plan | None = None
        self._abandoned: list[m.Plan] = []
        self._state: int | None = None
        self._robot_drawn = False
        self._mode = ""
        self._status_line = ""
        self._supervisor_line = ""  # the supervisor's part of the status line
        self._estop_line = ""  # the estop's part: pressed, or just released
        self._surface: m.Surface | None = None  # the latest surface posterior
        self._trail = PathTrail()
        self._path_dirty = False
        self._next_path = 0
        self._next_image = 0
        self._pending_notes: tuple[float, tuple[int, int], int] | None = None
        self._handlers = {
            "pose": self._on_pose,
            "world": self._on_world,
            "goal": self._on_goal,
            "plan": self._on_plan,
            "gait/status": self._on_gait_status,
            "supervisor/status": self._on_supervisor,
            "surface": self._on_surface,
            "events": self._on_event,
            "estop": self._on_estop,
            ESTOP_RELEASE: self._on_release,
            "sim/truth": self._on_truth,
            "sim/limbs": self._on_limbs,
        }

    # -- entry points ------------------------------------------------------------------------
    def handle(self, topic: str, msg: m.Message, t_ns: int) -> bool:
        """Log what bus message ``msg`` on ``topic`` changes; False for topics not shown.
        ``events/<agent>`` is shown as ``events`` (the event's source is the agent)."""
        topic = base_topic(topic)
        if topic == "camera/frame":
            return self.handle_frame(msg, t_ns)
        fn = self._handlers.get(topic)
        if fn is None:
            return False
        with self._lock:
            self.counts[topic] += 1
            fn(msg, t_ns)
        return True

    def frame_wanted(self, t_ns: int) -> bool:
        """Whether a frame at ``t_ns`` would be shown: someone listens to the image and the
        image rate allows one now. Cheap: check it before decoding a frame."""
        return t_ns >= self._next_image and (
            self.ch.has_sinks("camera/image") or self.ch.has_sinks("camera/annotations")
        )

    def handle_frame(self, frame: m.Frame, t_ns: int) -> bool:
        """Log the frame as JPEG, at most ``image_rate`` a second; True when it was logged.

        Its annotations follow when the pose measured on this very frame arrives (a pose
        carries its frame's capture stamp), so that what is drawn matches what is seen;
        when none comes (tracking lost, no camera agent), with the latest pose at the next
        shown frame or after :data:`NOTES_WAIT` s.
        """
        with self._lock:
            self.counts["camera/frame"] += 1
            if t_ns < self._next_image:
                return False
            self._next_image = t_ns + _period_ns(self.settings.image_rate)
            self._log_pending_notes(t_ns)
        picture = img.compressed_image(frame, self.settings.jpeg_quality)  # outside the lock
        with self._lock:
            self.ch.log("camera/image", picture, t_ns)
            self.counts["images"] += 1
            if self.projection is not None:
                self._pending_notes = (frame.stamp, (frame.width, frame.height), t_ns)
        return True

    def _log_pending_notes(self, t_ns: int) -> None:
        if self._pending_notes is None:
            return
        stamp, size, _shown = self._pending_notes
        self._pending_notes = None
        notes = img.annotations(
            stamp, size, self.projection, self._pose, self._plan, self._trail.points[-2000:],
            self._goal, self._status_line,
        )  # fmt: skip
        self.ch.log("camera/annotations", notes, t_ns)

    def flush(self, t_ns: int) -> None:
        """Log what is waiting: the measured path's last points, and the annotations of an
        image whose pose has not come within :data:`NOTES_WAIT` s."""
        with self._lock:
            if self._path_dirty:
                self._log_path(t_ns)
            pending = self._pending_notes
            if pending is not None and t_ns - pending[2] >= NOTES_WAIT * 1e9:
                self._log_pending_notes(t_ns)

    def finish(self, t_ns: int) -> None:
        """Log everything still waiting (the end of an export)."""
        self.flush(t_ns)
        with self._lock:
            self._log_pending_notes(t_ns)

    def republish(self, t_ns: int) -> int:
        """Log the scene and the transform again (for a client that just subscribed);
        how many messages were logged."""
        with self._lock:
            n = self.ch.relog(t_ns)
            if self._pose is not None:
                self._log_tf(self._pose, t_ns)
                n += 1
            return n

    def goal_radius(self) -> float:
        """The acceptance radius (m) a goal from Foxglove gets: the current goal's, else the
        world's, else 5 cm."""
        with self._lock:
            if self._goal is not None:
                return self._goal[2]
            return self._world.goal_radius if self._world is not None else 0.05

    def close(self) -> None:
        self.ch.close()

    # -- handlers (under the lock) -------------------------------------------------------------
    def _on_pose(self, p: m.Pose, t: int) -> None:
        self._pose = p
        if self._pending_notes is not None and abs(self._pending_notes[0] - p.stamp) < 1e-4:
            self._log_pending_notes(t)  # the pose of the frame just shown
        # The frequent messages are built only for someone listening (a Foxglove client
        # subscribes to few channels); a new subscriber gets the transform by republish.
        if self.ch.has_sinks("tf"):
            self._log_tf(p, t)
        if self.ch.has_sinks("pose"):
            self.ch.log("pose", scene.pose_in_frame(p), t)
        if not self._robot_drawn:
            self._log_robot(p.stamp, t)
        if self._trail.add(p.x, p.y):
            self._path_dirty = True
        if self._path_dirty and t >= self._next_path:
            self._log_path(t)

    def _log_tf(self, p: m.Pose, t: int) -> None:
        self.ch.log("tf", FrameTransforms(transforms=[scene.transform(p, self.robot)]), t)

    def _log_path(self, t: int) -> None:
        stamp = self._pose.stamp if self._pose else t / 1e9
        update = scene.scene_update([scene.path_entity(self._trail.points, stamp)], stamp)
        self.ch.log("scene/path", update, t)
        self._path_dirty = False
        self._next_path = t + _period_ns(self.settings.path_rate)

    def _log_robot(self, stamp: float, t: int) -> None:
        layout = self.projection.marker_layout if self.projection else ()
        entity = scene.robot_entity(self.robot, self._state, stamp, layout, self.limbs)
        self.ch.log("scene/robot", scene.scene_update([entity], stamp), t)
        self._robot_drawn = True

    def _set_state(self, state: int, stamp: float, t: int) -> None:
        if 1 <= state <= 1 << self.limbs and state != self._state:
            self._state = state
            self._log_robot(stamp, t)

    def _log_goal(self, stamp: float, t: int) -> None:
        if self._goal is not None:
            entity = scene.goal_entity(*self._goal, stamp)
            self.ch.log("scene/world", scene.scene_update([entity], stamp), t, part="goal")

    def _on_world(self, w: m.World, t: int) -> None:
        self._world = w
        entities = scene.world_entities(w, w.stamp)
        if w.goal is not None:
            self._goal = (w.goal[0], w.goal[1], w.goal_radius)
        if self._goal is not None:
            entities.append(scene.goal_entity(*self._goal, w.stamp))
        update = scene.scene_update(entities, w.stamp, replace_all=True)
        self.ch.log("scene/world", update, t, replace=True)
        if w.grid is not None:
            self.ch.log("scene/grid", scene.grid_message(w.grid, w.stamp), t)

    def _set_goal(self, goal: tuple[float, float, float], stamp: float, t: int) -> bool:
        if goal == self._goal:
            return False
        self._goal = goal
        self._log_goal(stamp, t)
        return True

    def _on_goal(self, g: m.Goal, t: int) -> None:
        if self._set_goal((g.x, g.y, g.radius), g.stamp, t):
            text = f"goal ({g.x:.3f}, {g.y:.3f}) m, radius {g.radius * 100:.1f} cm"
            self.ch.log("log", status.text_log(g.stamp, "info", "goal", text), t)

    def _on_plan(self, p: m.Plan, t: int) -> None:
        self.ch.log("plan", status.plan_json(p), t)
        level = "info" if p.status == "ok" else "warning"
        self.ch.log("log", status.text_log(p.stamp, level, "planner", status.plan_summary(p)), t)
        if p.status != "ok":
            return
        if self._plan is not None and self._plan.plan_id != p.plan_id:
            self._abandoned.append(self._plan)
            del self._abandoned[: -self.settings.abandoned_kept]
        self._plan = p
        self._set_goal((p.goal[0], p.goal[1], p.goal_radius), p.stamp, t)
        entities = scene.plan_entities(p, self._abandoned, p.stamp)
        self.ch.log("scene/plan", scene.scene_update(entities, p.stamp), t)

    def _on_gait_status(self, g: m.GaitStatus, t: int) -> None:
        if self.ch.has_sinks("gait/status"):
            self.ch.log("gait/status", status.gait_json(g, self.limbs), t)
        self._set_state(g.state, g.stamp, t)
        if g.kind == "error":
            text = f"gait {g.gait} failed: {g.error or 'no reason given'}"
            self.ch.log("log", status.text_log(g.stamp, "error", "actuator", text), t)

    def _on_supervisor(self, s: m.SupervisorStatus, t: int) -> None:
        if self.ch.has_sinks("supervisor/status"):
            self.ch.log("supervisor/status", status.supervisor_json(s), t)
        if s.mode != self._mode:
            text = f"mode {self._mode or '-'} -> {s.mode}" + (f" ({s.reason})" if s.reason else "")
            level = "warning" if s.mode in ("failed", "stopped") else "info"
            self.ch.log("log", status.text_log(s.stamp, level, "supervisor", text), t)
            self._mode = s.mode
            if self._estop_line.startswith("estop released"):
                self._estop_line = ""  # the release was seen; the mode says what followed
        self._supervisor_line = status.status_line(s, self._surface)
        self._compose_status()

    def _compose_status(self) -> None:
        # The estop first: a pressed stop matters more than the mode it put the robot in.
        parts = [p for p in (self._estop_line, self._supervisor_line) if p]
        self._status_line = "  |  ".join(parts)

    @property
    def status_line(self) -> str:
        """The line drawn over the camera image: the estop (``ESTOP by SOURCE: reason``
        while pressed, ``estop released by SOURCE`` until the next mode change), then the
        supervisor's mode and distance to the goal."""
        with self._lock:
            return self._status_line

    def _on_surface(self, s: m.Surface, t: int) -> None:
        self._surface = s
        self.ch.log("surface", status.surface_json(s), t)

    def _on_event(self, e: m.Event, t: int) -> None:
        claimed = e.data.get("claimed_source")
        if claimed:  # its payload named another sender than its key (common.codec)
            text = f"{e.kind}: {e.message} (claims to be {claimed}'s; sent as {e.source})"
            self.ch.log("log", status.text_log(e.stamp, "warning", e.source, text), t)
            return
        self.ch.log("log", status.event_log(e), t)

    def _on_estop(self, e: m.Estop, t: int) -> None:
        if not e.active:
            # A release on estop itself: what a deployment without certificates uses (a
            # secure one's bridge drops it and says so in an estop_release_refused event).
            self._released(e, t, "estop")
            return
        who = e.source or "an unnamed source"
        self.ch.log("log", status.text_log(e.stamp, "warning", e.source or "estop",
                                           f"estop pressed by {who}: {e.reason}"), t)  # fmt: skip
        self._estop_line = f"ESTOP by {who}: {e.reason}" if e.reason else f"ESTOP by {who}"
        self._compose_status()

    def _on_release(self, e: m.Estop, t: int) -> None:
        if e.active:  # a press put on the release topic: still a press
            self._on_estop(e, t)
            return
        self._released(e, t, ESTOP_RELEASE)

    def _released(self, e: m.Estop, t: int, topic: str) -> None:
        who = e.source or "an unnamed source"
        text = f"estop released by {who} on {topic}" + (f": {e.reason}" if e.reason else "")
        self.ch.log("log", status.text_log(e.stamp, "info", e.source or "estop", text), t)
        self._estop_line = f"estop released by {who}"
        self._compose_status()

    def _on_truth(self, s: m.SimTruth, t: int) -> None:
        if self.ch.has_sinks("sim/truth"):
            self.ch.log("sim/truth", scene.pose_in_frame(s), t)

    def _on_limbs(self, s: m.LimbState, t: int) -> None:
        self._set_state(s.state, s.stamp, t)
