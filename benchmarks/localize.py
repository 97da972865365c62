"""Benchmark of the camera's localizer (issue 3).

1. Frames per second of the full per-frame pose step (segmentation to pose) on one thread
   (``cv2.setNumThreads(1)``) at 640x480 and 1920x1080, tracking with the window around the
   last pose (the agent's default) and on the whole image, beside the bare
   ``cvtColor + inRange`` on the same frames in the same run (the floor).
   Targets: >= 500 fps at 640x480, >= 120 fps at 1920x1080.
2. Capture-to-pose latency over the bus: a real router, a real ``terresoro camera`` process
   and this process receiving ``pose``; latency = time the pose arrives - its frame's
   capture stamp (same clock). Target p99 < 5 ms on loopback. Three cases:

   - the camera process captures its frames, as from a real camera: a folder of raw BMP
     frames played at 30 Hz (``--realtime``: each stamped when due, as a device's read
     returns; raw, so that decoding does not load the core the way a camera does not);
   - the simulator's path: this process publishes 1 MB ``bgr8`` frames on ``camera/frame``
     (stamped before encoding), one more hop through the router;
   - the same, peer to peer (no router).

   The rendered frames are played forth and back, so the robot moves without jumps.

3. Occlusion (issue 16): the pose step and its accuracy per class of frames (0, 1, 2
   markers covered) on the scenes of ``tests/support/camera_scenes.py``: 3 x 1500 frames along gait
   runs B/E with fingers, a hand and a cable over the markers, through mp4v and through
   JPEG at quality 75; the step's time beside the floor (cvtColor + inRange) on the same
   decoded frames.

Run: ``.venv/bin/python benchmarks/localize.py`` (about 4 minutes on a quiet machine;
``--only fps|occlusion|latency`` for one part).
"""

from __future__ import annotations

import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from agents.camera.calibration import Calibration, load_calibration  # noqa: E402
from agents.camera.localizer import Localizer  # noqa: E402
from agents.sim.render import CameraModel, render_frame  # noqa: E402
from common.config import CameraSection  # noqa: E402
from common.processes import free_port  # noqa: E402
from common.world import load_world  # noqa: E402


def frames_for(cam: CameraModel, n: int, seed: int = 0) -> list[np.ndarray]:
    world = load_world("world1")
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        pose = (0.5 + 0.003 * k, 0.4 + 0.001 * k, 0.02 * k)
        out.append(render_frame(world, pose, 1 + k % 16, cam, rng))
    return out


def bounce(k: int, n: int) -> int:
    """Index k of 0, 1, ..., n-1, n-2, ..., 1, 0, 1, ...: frames played forth and back, so
    that the robot moves continuously (a jump back to the first frame would make the
    localizer re-acquire, which a real robot never asks of it)."""
    k %= 2 * n - 2
    return k if k < n else 2 * n - 2 - k


def rate(fn, frames, repeat: int) -> float:
    fn(frames[0])
    t0 = time.perf_counter()
    for _ in range(repeat):
        for f in frames:
            fn(f)
    return repeat * len(frames) / (time.perf_counter() - t0)


def bench_fps() -> None:
    cv2.setNumThreads(1)
    cfg = CameraSection()
    low, high = np.array(cfg.marker_hsv_low, np.uint8), np.array(cfg.marker_hsv_high, np.uint8)
    base = load_calibration()
    for w, h, repeat in ((640, 480, 10), (1920, 1080, 3)):
        cam = CameraModel.default().scaled(w, h)
        S = np.diag([w / base.width, h / base.height, 1.0])
        cal = Calibration(w, h, S @ base.H, marker_layout=base.marker_layout)
        frames = frames_for(cam, 100)

        def floor(img):
            cv2.inRange(cv2.cvtColor(img, cv2.COLOR_BGR2HSV), low, high)

        results = {"floor (cvtColor+inRange, whole image)": rate(floor, frames, repeat)}
        for window in (True, False):
            cfg_w = CameraSection(window=window)
            loc = Localizer(cal, cfg_w)
            lost = [0]

            def step(img, loc=loc, lost=lost):
                if loc.step(img, 0.0) is None:
                    lost[0] += 1

            name = "pose step, window around last pose" if window else "pose step, whole image"
            results[name] = rate(step, frames, repeat)
            assert lost[0] == 0, f"{lost[0]} frames without a pose"
        floor_fps = results["floor (cvtColor+inRange, whole image)"]
        print(f"{w}x{h}, one thread, {len(frames)} frames x {repeat}:")
        for name, fps in results.items():
            print(
                f"  {name:<40} {fps:8.0f} fps  {1000 / fps:6.3f} ms  x{fps / floor_fps:5.2f} of floor"
            )
        target = 500 if w == 640 else 120
        best = results["pose step, window around last pose"]
        print(f"  target >= {target} fps: {'met' if best >= target else 'NOT met'} ({best:.0f})")


def wait_port(port: int, timeout: float = 15.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=0.2):
                return
        except OSError:
            time.sleep(0.05)
    raise RuntimeError(f"router on port {port} did not start")


def stop(*procs: subprocess.Popen | None) -> None:
    """Terminate the processes still running (kill what does not end in 10 s)."""
    for proc in procs:
        if proc is not None and proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()


def bench_latency(n: int = 600, rate_hz: float = 30.0, via_router: bool = True) -> None:
    """Through a router (the default deployment), or peer to peer (the benchmark's session
    listens, the agent connects to it directly)."""
    from common.bus import Bus, BusConfig
    from common.lifecycle import keep_large_buffers
    from common.messages import Frame

    keep_large_buffers()  # this process stands in for the sim, which does the same
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    cli = [sys.executable, "-m", "agents.cli"]
    router = agent = bus = None
    quiet = {"cwd": ROOT, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    try:
        if via_router:
            router = subprocess.Popen([*cli, "router", "--listen", ep], **quiet)
            wait_port(port)
            bus = Bus(BusConfig(connect=[ep]))
            flags = ["--connect", ep]
        else:
            bus = Bus(BusConfig(mode="peer", connect=[], listen=[ep]))
            other = f"tcp/127.0.0.1:{free_port()}"
            flags = ["--mode", "peer", "--connect", ep, "--listen", other]
        agent = subprocess.Popen([*cli, "camera", *flags, "--source", "bus"], **quiet)
        lat: dict[float, float] = {}
        lock = threading.Lock()

        def on_pose(p):
            now = time.time()
            with lock:
                lat.setdefault(p.stamp, now - p.stamp)

        bus.subscribe("pose", on_pose, queue=1000)
        deadline = time.monotonic() + 30
        while not any(a["agent"] == "camera" for a in bus.alive_agents(timeout=0.3)):
            if time.monotonic() > deadline:
                raise RuntimeError("camera agent did not come up")
        pub = bus.publisher("camera/frame")
        frames = frames_for(CameraModel.default(), 60, seed=1)
        payloads = [f.tobytes() for f in frames]
        sent = 0
        t_next = time.monotonic()
        for k in range(n + 30):  # the first 30 warm up
            stamp = time.time()
            pub.put(
                Frame(
                    width=640,
                    height=480,
                    encoding="bgr8",
                    data=payloads[bounce(k, 60)],
                    stamp=stamp,
                )
            )
            if k >= 30:
                sent += 1
            t_next += 1.0 / rate_hz
            time.sleep(max(0.0, t_next - time.monotonic()))
        time.sleep(0.5)
        with lock:
            stamps = sorted(lat)
        vals = np.array([lat[s] for s in stamps[30:]]) * 1000
        if len(vals) == 0:
            print("latency: no poses received")
            return
        p50, p99 = np.percentile(vals, [50, 99])
        how = "router + camera process" if via_router else "peer to peer with the camera process"
        print(
            f"capture-to-pose latency over the bus ({how}, 640x480 bgr8, "
            f"{rate_hz:.0f} Hz): {len(vals)} of {sent} poses, p50 {p50:.2f} ms, p99 {p99:.2f} ms, "
            f"max {vals.max():.2f} ms; target p99 < 5 ms: {'met' if p99 < 5 else 'NOT met'}"
        )
    finally:
        if bus is not None:
            bus.close()
        stop(agent, router)


def bench_latency_capture(n: int = 600, rate_hz: float = 30.0) -> None:
    """A camera process that captures its own frames, as with a real camera: an image folder
    played at ``rate_hz`` (``--realtime``; each frame stamped when it is due, as a device's
    read returns), poses received by this process through a router."""
    import tempfile

    from common.bus import Bus, BusConfig

    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    cli = [sys.executable, "-m", "agents.cli"]
    router = agent = bus = None
    quiet = {"cwd": ROOT, "stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL}
    with tempfile.TemporaryDirectory() as tmp:
        unique, folder = Path(tmp) / "unique", Path(tmp) / "frames"
        unique.mkdir()
        folder.mkdir()
        for k, f in enumerate(frames_for(CameraModel.default(), 60, seed=1)):
            cv2.imwrite(str(unique / f"{k:02d}.bmp"), f)
        total = n + 60  # the first ones go by while this process subscribes
        for k in range(total):  # the 60 images forth and back: the robot never jumps
            (folder / f"{k:05d}.bmp").symlink_to(unique / f"{bounce(k, 60):02d}.bmp")
        try:
            router = subprocess.Popen([*cli, "router", "--listen", ep], **quiet)
            wait_port(port)
            bus = Bus(BusConfig(connect=[ep]))
            lat: list[float] = []
            bus.subscribe("pose", lambda p: lat.append(time.time() - p.stamp), queue=1000)
            agent = subprocess.Popen(
                [
                    *cli,
                    "camera",
                    "--connect",
                    ep,
                    "--source",
                    str(folder),
                    "--realtime",
                    "--set",
                    f"camera.fps={rate_hz}",
                ],
                **quiet,
            )
            agent.wait(timeout=total / rate_hz + 60)
            time.sleep(0.3)
        finally:
            if bus is not None:
                bus.close()
            stop(agent, router)
    vals = np.array(lat[30:]) * 1000
    if len(vals) == 0:
        print("latency (camera captures): no poses received")
        return
    p50, p99 = np.percentile(vals, [50, 99])
    print(
        f"capture-to-pose latency over the bus (camera process captures its frames, router, "
        f"640x480, {rate_hz:.0f} Hz): {len(vals)} poses, p50 {p50:.2f} ms, p99 {p99:.2f} ms, "
        f"max {vals.max():.2f} ms; target p99 < 5 ms: {'met' if p99 < 5 else 'NOT met'}"
    )


class _TimedStep:
    """A localizer whose ``step`` also times the floor (cvtColor + inRange) on each frame,
    just before the step itself, so that both see the same frames and the same load."""

    def __init__(self, loc: Localizer, low, high):
        self.loc, self.low, self.high = loc, low, high
        self.step_s: list[float] = []
        self.floor_s: list[float] = []

    def step(self, img, stamp):
        t0 = time.perf_counter()
        cv2.inRange(cv2.cvtColor(img, cv2.COLOR_BGR2HSV), self.low, self.high)
        t1 = time.perf_counter()
        est = self.loc.step(img, stamp)
        self.step_s.append(time.perf_counter() - t1)
        self.floor_s.append(t1 - t0)
        return est


def bench_occlusion(n: int = 1500, seeds=(1, 2, 3)) -> None:
    sys.path.insert(0, str(ROOT / "tests"))
    from support.camera_scenes import (
        REFERENCE_DEFAULT,
        Scene,
        format_summary,
        mixed_covers,
        real_trajectory,
        run,
        summary,
    )

    cv2.setNumThreads(1)
    cfg = CameraSection()
    low, high = np.array(cfg.marker_hsv_low, np.uint8), np.array(cfg.marker_hsv_high, np.uint8)
    traj = real_trajectory(REFERENCE_DEFAULT, 700 * (len(seeds) - 1) + n)
    world, cam = load_world("world1"), CameraModel.default()
    for how in ("mp4v", "jpeg"):
        results, step_s, floor_s = [], [], []
        for seed in seeds:
            t0 = 700 * (seed - 1)
            scene = Scene(world, traj[t0 : t0 + n], mixed_covers(n, seed), cam, seed=seed)
            timed = _TimedStep(Localizer(load_calibration(), cfg), low, high)
            results += run(scene, timed, how)
            step_s += timed.step_s
            floor_s += timed.floor_s
        step, floor = 1000 * float(np.median(step_s)), 1000 * float(np.median(floor_s))
        print(
            f"occlusion scenes through {how}, {len(results)} frames: pose step median "
            f"{step:.3f} ms, p99 {1000 * np.percentile(step_s, 99):.3f} ms; floor median "
            f"{floor:.3f} ms on the same frames (step x{step / floor:.2f} of floor)"
        )
        print(format_summary(summary(results)))


if __name__ == "__main__":
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", choices=("fps", "occlusion", "latency"))
    only = ap.parse_args().only
    if only in (None, "fps"):
        bench_fps()
    if only in (None, "occlusion"):
        bench_occlusion()
    if only in (None, "latency"):
        bench_latency_capture()
        bench_latency(via_router=True)
        bench_latency(via_router=False)
