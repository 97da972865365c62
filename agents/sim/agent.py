"""The sim agent: the simulated robot body and overhead camera on the bus.

Subscribes ``sim/limbs`` (:class:`~common.messages.LimbState`, published by the firmware
emulator as its limbs change, so the bridge talks real bytes to a board that moves this
body); publishes ``sim/truth`` (:class:`~common.messages.SimTruth`) on every limb change and
at ``truth_rate`` Hz of sim time (bounded to 50 Hz wall), ``camera/frame`` (bgr8, rendered
by :mod:`agents.sim.render`, paced by :class:`~agents.sim.simulation.FramePacer`) and
``events``: ``sim_started`` (the frame rates), ``collision`` for every blocked primitive,
``sim_status`` every 5 s wall (achieved frame rate, collisions, sim time).
"""

from __future__ import annotations

import logging
import threading
import time

from agents.sim.body import BodyKnobs
from agents.sim.model import load_model
from agents.sim.simulation import FramePacer, Simulation
from common.bus import Bus, BusConfig
from common.config import Config
from common.lifecycle import install_stop_handlers, keep_large_buffers
from common.messages import Event, EventLevel, Frame, FrameEncoding, LimbState, SimTruth
from common.world import load_world

log = logging.getLogger("terresoro.sim")

__all__ = ["run_sim"]

STATUS_INTERVAL = 5.0  # s wall between sim_status events


def run_sim(
    cfg: Config, stop: threading.Event | None = None, *, publish_world: bool = False
) -> int:
    """Run the sim agent until ``stop`` is set (or SIGINT/SIGTERM)."""
    sc = cfg.sim
    world = load_world(sc.world)
    model = load_model(sc.model)
    knobs = BodyKnobs(
        noise_scale=sc.noise_scale,
        limb_asymmetry=tuple(sc.limb_asymmetry),
        drift=sc.drift,
        drift_time=sc.drift_time,
        seed=sc.seed,
    )
    sim = Simulation(model, world, speed=sc.speed, knobs=knobs)
    pacer = FramePacer(fps=sc.fps, speed=sc.speed, max_wall_fps=sc.max_wall_fps)
    camera = None
    if sc.frames:
        from agents.sim.render import CameraModel

        camera = CameraModel.default()
        if (camera.width, camera.height) != (sc.frame_width, sc.frame_height):
            camera = camera.scaled(sc.frame_width, sc.frame_height)

    stop = stop or install_stop_handlers()
    keep_large_buffers()  # it renders and sends ~1 MB frames: reuse their buffers
    bus = Bus(BusConfig.from_section(cfg.bus))  # alive once subscribed, below
    lock = threading.Lock()
    truth_pub = bus.publisher("sim/truth")
    frame_pub = bus.publisher("camera/frame")
    event_pub = bus.publisher("events")
    counters = {"limb_changes": 0, "frames": 0, "malformed": 0}

    def truth(now: float) -> SimTruth:
        p = sim.pose(now)
        return SimTruth(
            x=float(p[0]),
            y=float(p[1]),
            theta=float(p[2]),
            state=sim.body.state,
            collisions=sim.body.collisions,
            sim_time=sim.sim_time(now),
            stamp=now,
        )

    def on_limbs(msg: LimbState) -> None:
        now = time.time()
        with lock:
            step, hit = sim.on_limb_state(msg.state, now)
            counters["limb_changes"] += step is not None
            t = truth(now)
        truth_pub.put(t)
        if hit is not None:
            event_pub.put(
                Event(
                    kind="collision",
                    message=(
                        f"body stopped against an obstacle at ({hit.pose[0]:.3f}, "
                        f"{hit.pose[1]:.3f}) during {hit.from_state} -> {hit.to_state} "
                        f"({hit.fraction:.0%} of the primitive done)"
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
            )

    def on_bad(err) -> None:
        counters["malformed"] += 1
        if counters["malformed"] <= 5:
            log.warning("sim: dropped malformed limb state: %s", err)

    bus.subscribe("sim/limbs", on_limbs, on_error=on_bad)
    bus.declare_alive("sim")
    if publish_world:
        bus.publisher("world").put(world.to_message())
    event_pub.put(
        Event(
            kind="sim_started",
            message=(
                f"sim: world {world.name}, speed {sc.speed:g}x, frames "
                + (
                    f"{camera.width}x{camera.height} at {pacer.target_wall_fps:.1f} fps wall "
                    f"({pacer.sim_fps:.2f} fps of sim time; asked {sc.fps:g})"
                    if camera
                    else "off"
                )
            ),
            source="sim",
            data={
                "world": world.name,
                "speed": sc.speed,
                "seed": sc.seed,
                "target_wall_fps": pacer.target_wall_fps if camera else 0.0,
                "sim_fps": pacer.sim_fps if camera else 0.0,
            },
        )
    )
    print(
        f"terresoro sim: world {world.name}, speed {sc.speed:g}x, seed {sc.seed}, "
        f"frames {f'{pacer.target_wall_fps:.1f} fps wall' if camera else 'off'}",
        flush=True,
    )
    truth_interval = max(1.0 / (sc.truth_rate * sc.speed), 0.02)
    next_truth = 0.0
    next_status = time.time() + STATUS_INTERVAL
    try:
        while not stop.is_set():
            now = time.time()
            if camera is not None and pacer.due(now):
                with lock:
                    pose = sim.pose(now)
                    img = sim.render(pose, camera)
                    t = truth(now)
                frame_pub.put(
                    Frame(
                        width=camera.width,
                        height=camera.height,
                        encoding=FrameEncoding.BGR8,
                        data=img.tobytes(),
                        stamp=now,
                        camera="sim",
                    )
                )
                counters["frames"] += 1
                truth_pub.put(t)
                next_truth = now + truth_interval
            elif now >= next_truth:
                with lock:
                    t = truth(now)
                truth_pub.put(t)
                next_truth = now + truth_interval
            if now >= next_status:
                next_status = now + STATUS_INTERVAL
                event_pub.put(
                    Event(
                        kind="sim_status",
                        message=f"sim: {pacer.achieved_wall_fps():.1f} fps wall",
                        source="sim",
                        level=EventLevel.DEBUG,
                        data={
                            "achieved_wall_fps": pacer.achieved_wall_fps(),
                            "collisions": sim.body.collisions,
                            "sim_time": sim.sim_time(now),
                            **counters,
                        },
                    )
                )
            waits = [next_truth - time.time()]
            if camera is not None:
                waits.append(pacer.wait_time(time.time()))
            stop.wait(max(min(waits), 0.0005))
    finally:
        bus.close()
    print(
        f"terresoro sim: stopped after {sim.sim_time():.1f} s of sim time, "
        f"{counters['limb_changes']} limb changes, {counters['frames']} frames "
        f"({pacer.achieved_wall_fps():.1f} fps wall), {sim.body.collisions} collisions, "
        f"{counters['malformed']} malformed limb states dropped",
        flush=True,
    )
    return 0
