"""The camera agent: frames (device, video, folder or the bus) -> ``pose`` and ``world``.

Thin shell around :class:`agents.camera.localizer.Localizer`. Publishes on every frame a
``pose`` whose ``stamp`` is the frame's capture stamp; ``events`` for tracking lost /
re-acquired, a camera lost / reopened, and bad frames (counted, the agent keeps running);
``few_poses`` when most of the last 100 frames gave no pose; ``world`` on start (from
``camera.world_file``, or detected in the first frame when
``camera.publish_world``) and on request through the queryable
``terresoro/<robot>/camera/world`` (which detects in the newest frame unless a world file
was given). ``terresoro/<robot>/camera/status`` answers the counters.
"""

from __future__ import annotations

import logging
import threading
import time

import cv2
import numpy as np

from agents.camera.calibration import load_calibration
from agents.camera.localizer import LocalizeError, Localizer
from agents.camera.pose_rate import PoseRate
from agents.camera.sources import DeviceSource, SourceError, decode_frame, open_source
from agents.camera.world_detect import detect_world
from common.agent_shell import AgentShell
from common.messages import Event, Frame, MessageError
from common.realtime import (
    census_delta,
    prefer_this_thread,
    prefer_threads,
    thread_census,
    voluntary_switches,
)

log = logging.getLogger("terresoro.camera")

__all__ = ["CameraAgent"]

# The threads of this process's Zenoh runtime that send: given the pose thread's policy.
ZENOH_SENDERS = ("tx-",)


class CameraAgent(AgentShell[None]):
    """Wires a frame source and the localizer to the bus. ``cfg`` is a full
    :class:`common.config.Config`; the frames come from ``cfg.camera.source``."""

    name = "camera"

    def __init__(
        self, cfg, options: None = None, *, bus=None, priority: bool = False, timing=False
    ):
        """``priority``: run the thread that localizes and publishes with a real-time
        policy where the OS allows it (``common.realtime``; the command asks for it), when
        the frames come at a pace (a device, the bus, a file with ``camera.realtime``): a
        file read as fast as it decodes would keep a core from everything else.
        ``timing``: keep ``(stamp, step start, step end, put end)`` of every frame (wall
        clock, s) in :attr:`timing`, for ``terresoro camera --timing-file``."""
        self.priority = priority
        self.priority_got = ""  # what the OS gave the pose thread (empty: not asked)
        self.timing: list[tuple[float, float, float, float]] | None = [] if timing else None
        # With timing, beside each row: the pose thread's voluntary switches (blocks) during
        # its step and put. OpenCV and Zenoh drop the GIL and take it back; a block there
        # means another thread held it, or a lock (issue 25: the GIL test). And the threads
        # of the process that ran from the first frame on (common.realtime.thread_census).
        self.blocks: list[int] = []
        self._census: dict | None = None
        self._prio_thread: int | None = None
        self.cam = cfg.camera
        self.source_spec = self.cam.source
        self.cal = load_calibration(self.cam.calibration or None)
        self.localizer = Localizer(self.cal, self.cam, robot=cfg.robot.description())
        self.pose_rate = PoseRate()
        self.warning = ""  # the last few-poses warning, while it holds
        self.frames = 0
        self.poses = 0
        self.bad_frames = 0
        self.malformed = 0
        self.last_error = ""
        self._bad_reasons: set[str] = set()
        self._last_image: np.ndarray | None = None
        self._world_sent = False
        self._lock = threading.Lock()
        self._source = None
        self._hd = None
        super().__init__(cfg, options, bus=bus)
        self.pose_pub = self.bus.publisher("pose")
        self.event_pub = self.bus.publisher("events")
        self.world_pub = self.bus.publisher("world")

    # -- events ----------------------------------------------------------------------------
    def event(self, kind: str, level: str, message: str, data=None) -> None:
        try:
            self.event_pub.put(
                Event(kind=kind, message=message, source="camera", level=level, data=data or {})
            )
        except Exception:  # never let a report stop the loop
            log.exception("cannot publish event %s", kind)

    def status(self) -> dict:
        st = self.localizer.stats
        return {
            "source": str(self.source_spec),
            "frames": self.frames,
            "poses": self.poses,
            "lost_frames": st.lost_frames,
            "reconstructed_frames": st.reconstructed_frames,
            "degraded_frames": st.degraded_frames,
            "recent_pose_share": self.pose_rate.share,
            "warning": self.warning if self.pose_rate.warned else "",
            "bad_frames": self.bad_frames,
            "malformed": self.malformed,
            "last_error": self.last_error,
            "pose_thread": self.priority_got,
        }

    # -- per frame -------------------------------------------------------------------------
    def _prefer(self) -> None:
        """Once per thread that localizes: the real-time policy, when asked and allowed."""
        ident = threading.get_ident()
        if self._prio_thread != ident:
            self._prio_thread = ident
            got = prefer_this_thread(True)
            # The step on this thread alone: OpenCV's pool threads would keep their normal
            # policy, and a step that waits for one waits behind the machine's load.
            cv2.setNumThreads(1)
            self.priority_got = got.describe() + "; OpenCV on this thread only"
            if got.realtime:
                # Zenoh's tx threads send what this thread puts: a pose put in time would
                # wait for them (benchmarks/capture.py: the tail was after the put).
                tx = prefer_threads(ZENOH_SENDERS)
                self.priority_got += f"; Zenoh's {', '.join(tx) or 'no tx threads'} too"
            log.info("pose thread: %s", self.priority_got)

    def process(self, image: np.ndarray, stamp: float) -> None:
        """Localize one frame and publish its pose (and any events)."""
        if self.priority:
            self._prefer()
        with self._lock:
            self.frames += 1
            if self.timing is not None:
                if self._census is None:
                    self._census = thread_census()
                sw0 = voluntary_switches()
            t0 = time.time()
            try:
                est = self.localizer.step(image, stamp)
            except LocalizeError as e:
                self._bad(str(e))
                return
            self._last_image = image
            if est is not None:
                t1 = time.time()
                self.pose_pub.put(est.to_message("camera"))
                self.poses += 1
                if self.timing is not None:
                    self.timing.append((stamp, t0, t1, time.time()))
                    self.blocks.append(voluntary_switches() - sw0)
            warning = self.pose_rate.add(est is not None)
            if warning:
                self.warning = warning
                log.warning("%s", warning)
                self.event("few_poses", "warning", warning)
            for ev in self.localizer.take_events():
                ev.stamp = 0.0  # publish time; the frame's stamp is in the data
                ev.data = dict(ev.data, frame_stamp=stamp)
                self.event_pub.put(ev)
            if not self._world_sent and self.cam.publish_world and not self.cam.world_file:
                self._publish_world(detect_world(image, self.cal, self.cam).to_message())
                self._world_sent = True

    def threads_ran(self) -> dict:
        """With timing: what each thread of this process did since the first frame."""
        return census_delta(self._census, thread_census()) if self._census else {}

    def _bad(self, reason: str) -> None:
        self.bad_frames += 1
        self.last_error = reason
        if reason not in self._bad_reasons and len(self._bad_reasons) < 20:
            self._bad_reasons.add(reason)
            self.event("bad_frame", "warning", f"frame dropped: {reason}")

    def on_frame(self, frame: Frame) -> None:
        try:
            image = decode_frame(frame)
        except (SourceError, ValueError) as e:
            self._bad(str(e))
            return
        self.process(image, frame.stamp)

    def on_malformed(self, err: MessageError) -> None:
        self.malformed += 1
        self.last_error = str(err)
        if self.malformed <= 3 or self.malformed % 100 == 0:
            self.event("bad_frame", "warning", f"malformed frame message dropped: {err}")

    # -- world -----------------------------------------------------------------------------
    def _publish_world(self, msg) -> None:
        msg.source = "camera"
        self.world_pub.put(msg)

    def _world_message(self):
        if self.cam.world_file:
            from common.world import load_world

            return load_world(self.cam.world_file).to_message()
        img = self._last_image
        if img is None:
            raise ValueError("no frame received yet: cannot detect the world")
        return detect_world(img, self.cal, self.cam).to_message()

    def _on_world_query(self, _request: dict) -> dict:
        msg = self._world_message()
        msg.stamp = time.time()
        # Publish from another thread: the query handler runs on Zenoh's thread.
        threading.Thread(target=self._publish_world, args=(msg,), daemon=True).start()
        return msg.to_dict()

    # -- run -------------------------------------------------------------------------------
    def setup(self) -> None:
        """The world file, the HD recorder, and the frames: subscribed or the source opened.
        Alive (the shell's token) then means "ready for frames"."""
        self.bus.serve(self.bus.keys.topic("camera/world"), self._on_world_query)
        if self.cam.world_file:
            self._publish_world(self._world_message())
            self._world_sent = True
        if self.cam.hd_source and self.cam.hd_record:
            from agents.camera.hd_record import start_hd_recorder

            self._hd = start_hd_recorder(self.cam.hd_source, self.cam.hd_record)
        if self.source_spec == "bus":
            # Frames off the bus (the simulator's) arrive on Zenoh's receive thread, which
            # carries everything else of this session too: no real-time policy for it (on a
            # 2-core machine run as root it took cores from the other hosts' beats).
            self.priority = False
            self.bus.subscribe("camera/frame", self.on_frame, on_error=self.on_malformed)
        else:
            self._source = open_source(
                self.source_spec, self.cam, self.event, realtime=bool(self.cam.realtime)
            )
            if not (self.cam.realtime or isinstance(self._source, DeviceSource)):
                self.priority = False  # not paced: see __init__

    def run(self, stop: threading.Event) -> int:
        """Run until ``stop`` is set (or a file source ends). Returns an exit code."""
        if self._source is None:
            stop.wait()
            return 0
        while not stop.is_set():
            cap = self._source.read()
            if cap is None:
                if getattr(self._source, "finished", False):
                    break
                continue
            self.process(cap.image, cap.stamp)
        return 0

    def teardown(self) -> None:
        if self._hd is not None:
            self._hd.stop()
        if self._source is not None:
            self._source.close()
