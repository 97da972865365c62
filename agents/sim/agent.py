"""The sim agent: the simulated robot body and overhead camera on the bus.

Subscribes ``sim/limbs`` (:class:`~common.messages.LimbState`, published by the firmware
emulator as its limbs change, so the bridge talks real bytes to a board that moves this
body); publishes ``sim/truth`` (:class:`~common.messages.SimTruth`) on every limb change and
at ``truth_rate`` Hz of sim time (bounded to 50 Hz wall), ``camera/frame`` (bgr8, rendered
by :mod:`agents.sim.render`, paced by :class:`~agents.sim.simulation.FramePacer`) and
``events``: ``sim_started`` (the frame rates), ``collision`` for every blocked primitive,
``sim_status`` every 5 s wall (achieved frame rate, collisions, sim time), and on a world
with surfaces ``surface_crossed`` each time the hub ends a primitive on another surface of
the floor (:mod:`agents.sim.floor`; the floor layer, which the map may get wrong).
``terresoro/<robot>/sim/status`` answers the same counters.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from typing import Any

from agents.sim.body import BodyKnobs
from agents.sim.model import ModelError, robot_model
from agents.sim.simulation import FramePacer, Simulation
from common.agent_shell import AgentShell
from common.config import Config
from common.messages import (
    Event,
    EventLevel,
    Frame,
    FrameEncoding,
    LimbState,
    MessageError,
    SimTruth,
)
from common.world import load_world

log = logging.getLogger("terresoro.sim")

__all__ = ["SimAgent", "SimOptions"]

STATUS_INTERVAL = 5.0  # s wall between sim_status events


@dataclass
class SimOptions:
    """What ``terresoro sim`` adds to the ``[sim]`` section."""

    publish_world: bool = False  # publish the world once on start


def _simulation(sc, robot=None) -> tuple[Simulation, FramePacer, Any]:
    """The body in its world, the frame pacer, and the camera (None: no frames) of the
    ``[sim]`` section ``sc`` for ``robot`` (a :class:`common.robot.Robot`; None: the paper's):
    its motion model is :func:`agents.sim.model.robot_model` of ``sc.model`` and
    ``sc.surface``."""
    from common.robot import load_robot

    robot = robot or load_robot()
    world = load_world(sc.world)
    knobs = BodyKnobs(
        noise_scale=sc.noise_scale,
        limb_asymmetry=tuple(sc.limb_asymmetry),
        drift=sc.drift,
        drift_time=sc.drift_time,
        seed=sc.seed,
        broken_limb=sc.broken_limb,
    )
    model = robot_model(sc.model, robot, sc.surface)
    sim = Simulation(model, world, speed=sc.speed, knobs=knobs, robot=robot)
    pacer = FramePacer(fps=sc.fps, speed=sc.speed, max_wall_fps=sc.max_wall_fps)
    camera = None
    if sc.frames:
        from agents.sim.render import CameraModel

        camera = CameraModel.default()
        if (camera.width, camera.height) != (sc.frame_width, sc.frame_height):
            camera = camera.scaled(sc.frame_width, sc.frame_height)
    return sim, pacer, camera


def _crossing(c) -> Event:
    return Event(
        kind="surface_crossed",
        message=(
            f"hub crossed from {c.from_surface} onto {c.to_surface} at "
            f"({c.pose[0]:.3f}, {c.pose[1]:.3f})"
        ),
        source="sim",
        data={
            "pose": c.pose,
            "from": c.from_surface,
            "to": c.to_surface,
            "crossings": c.count,
            "sim_time": c.sim_time,
        },
    )


def _collision(hit) -> Event:
    return Event(
        kind="collision",
        message=(
            f"body stopped against an obstacle at ({hit.pose[0]:.3f}, {hit.pose[1]:.3f}) "
            f"during {hit.from_state} -> {hit.to_state} ({hit.fraction:.0%} of the "
            f"primitive done)"
        ),
        source="sim",
        level=EventLevel.WARNING,
        data={
            "pose": hit.pose,
            "from_state": hit.from_state,
            "to_state": hit.to_state,
            "fraction": hit.fraction,
            "collisions": hit.count,
            "sim_time": hit.sim_time,
        },
    )


class SimAgent(AgentShell[SimOptions]):
    """The simulated body (moved by ``sim/limbs``) and its overhead camera on the bus. The
    body and the renderer share one lock: limb changes come on the subscription's thread,
    frames and truth on :meth:`run`'s."""

    name = "sim"

    def __init__(self, cfg: Config, options: SimOptions | None = None, *, bus=None):
        self.sc = cfg.sim
        self.robot = cfg.robot.description()
        self.sim, self.pacer, self.camera = _simulation(self.sc, self.robot)
        self.world = self.sim.world
        self.counters = {"limb_changes": 0, "frames": 0, "malformed": 0}
        self._lock = threading.Lock()
        super().__init__(cfg, options or SimOptions(), bus=bus)

    # -- the body --------------------------------------------------------------------------
    def setup(self) -> None:
        self.truth_pub = self.bus.publisher("sim/truth")
        self.frame_pub = self.bus.publisher("camera/frame")
        self.event_pub = self.bus.publisher("events")
        self.bus.subscribe("sim/limbs", self._on_limbs, on_error=self._on_bad)

    def _truth(self, now: float) -> SimTruth:
        p = self.sim.pose(now)
        return SimTruth(
            x=float(p[0]),
            y=float(p[1]),
            theta=float(p[2]),
            state=self.sim.body.state,
            collisions=self.sim.body.collisions,
            sim_time=self.sim.sim_time(now),
            stamp=now,
        )

    def _on_limbs(self, msg: LimbState) -> None:
        now = time.time()
        with self._lock:
            try:
                step, hit = self.sim.on_limb_state(msg.state, now)
            except ModelError as exc:  # a state this robot does not have (9..16 on three limbs)
                self.counters["malformed"] += 1
                if self.counters["malformed"] <= 5:
                    log.warning("sim: dropped limb state %s: %s", msg.state, exc)
                return
            self.counters["limb_changes"] += step is not None
            t = self._truth(now)
            crossings = self.sim.take_crossings()
        self.truth_pub.put(t)
        if hit is not None:
            self.event_pub.put(_collision(hit))
        for c in crossings:
            self.event_pub.put(_crossing(c))

    def _on_bad(self, err: MessageError) -> None:
        self.counters["malformed"] += 1
        if self.counters["malformed"] <= 5:
            log.warning("sim: dropped malformed limb state: %s", err)

    # -- the world -------------------------------------------------------------------------
    def started(self) -> None:
        """The world (with ``publish_world``) and the ``sim_started`` event."""
        sc, pacer, camera = self.sc, self.pacer, self.camera
        if self.options.publish_world:
            self.bus.publisher("world").put(self.world.to_message())
        frames = (
            f"{camera.width}x{camera.height} at {pacer.target_wall_fps:.1f} fps wall "
            f"({pacer.sim_fps:.2f} fps of sim time; asked {sc.fps:g})"
            if camera
            else "off"
        )
        self.event_pub.put(
            Event(
                kind="sim_started",
                message=(
                    f"sim: robot {self.robot.name}, model {self.sim.body.model.name}, world "
                    f"{self.world.name}, speed {sc.speed:g}x, frames {frames}"
                ),
                source="sim",
                data={
                    "world": self.world.name,
                    "robot": self.robot.name,
                    "model": self.sim.body.model.name,
                    "surface": self.sim.body.model.surface,
                    "surfaces": sorted(self.sim.floor.models) if self.sim.floor else [],
                    "speed": sc.speed,
                    "seed": sc.seed,
                    "target_wall_fps": pacer.target_wall_fps if camera else 0.0,
                    "sim_fps": pacer.sim_fps if camera else 0.0,
                },
            )
        )

    # -- frames, truth and status ----------------------------------------------------------
    def run(self, stop: threading.Event) -> int:
        """Render frames when due (each with its truth), truth at the truth rate between
        them, and a ``sim_status`` event every 5 s, until ``stop``."""
        truth_interval = max(1.0 / (self.sc.truth_rate * self.sc.speed), 0.02)
        next_truth = 0.0
        next_status = time.time() + STATUS_INTERVAL
        camera = self.camera
        while not stop.is_set():
            now = time.time()
            if camera is not None and self.pacer.due(now):
                self._publish_frame(now)
                next_truth = now + truth_interval
            elif now >= next_truth:
                with self._lock:
                    t = self._truth(now)
                self.truth_pub.put(t)
                next_truth = now + truth_interval
            if now >= next_status:
                next_status = now + STATUS_INTERVAL
                self._publish_status(now)
            waits = [next_truth - time.time()]
            if camera is not None:
                waits.append(self.pacer.wait_time(time.time()))
            stop.wait(max(min(waits), 0.0005))
        return 0

    def _publish_frame(self, now: float) -> None:
        """Render the body at ``now``; publish the frame and the truth it shows."""
        camera = self.camera
        with self._lock:
            img = self.sim.render(self.sim.pose(now), camera)
            t = self._truth(now)
        self.frame_pub.put(
            Frame(
                width=camera.width,
                height=camera.height,
                encoding=FrameEncoding.BGR8,
                data=img.tobytes(),
                stamp=now,
                camera="sim",
            )
        )
        self.counters["frames"] += 1
        self.truth_pub.put(t)

    def _publish_status(self, now: float) -> None:
        self.event_pub.put(
            Event(
                kind="sim_status",
                message=f"sim: {self.pacer.achieved_wall_fps():.1f} fps wall",
                source="sim",
                level=EventLevel.DEBUG,
                data={
                    "achieved_wall_fps": self.pacer.achieved_wall_fps(),
                    "collisions": self.sim.body.collisions,
                    "sim_time": self.sim.sim_time(now),
                    **self.counters,
                },
            )
        )

    def status(self) -> dict[str, Any]:
        return {
            "world": self.world.name,
            "achieved_wall_fps": self.pacer.achieved_wall_fps(),
            "collisions": self.sim.body.collisions,
            "sim_time": self.sim.sim_time(),
            **self.counters,
        }
