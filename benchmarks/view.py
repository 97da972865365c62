"""The view's cost per pose and per frame, and the latency it adds from the bus to a
Foxglove client.

    python benchmarks/view.py [--n 2000] [--frames 200] [--latency 500]

(1) In process, with a real WebSocket server and a real Foxglove client (Node,
    tests/foxglove/view_client.mjs) subscribed to every channel: the time of
    ``ViewModel.handle`` per pose (transform, pose, measured path), against decoding the
    same pose from msgpack (what every subscriber pays); per 640x480 BGR frame (JPEG
    encoding and annotations, every frame shown), against the localizer's first step on
    it (BGR -> HSV).
(2) End to end through a router: poses published at 50 Hz on the bus reach a plain bus
    subscriber (the baseline) and, through ``terresoro view``, the Foxglove client; p50/p99
    of both latencies and the difference (what the view adds). Needs
    ``npm ci --prefix tests/foxglove``.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
NODE_DIR = ROOT / "tests" / "foxglove"

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from common.bus import Bus, BusConfig, TypedPublisher  # noqa: E402
from common.messages import Frame, Pose  # noqa: E402
from common.processes import free_port  # noqa: E402


def wait_port(port: int, timeout: float = 30) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=0.2).close()
            return
        except OSError:
            time.sleep(0.05)
    raise SystemExit(f"nothing listens on port {port} after {timeout} s")


def pct(values: list[float], q: float) -> float:
    v = sorted(values)
    return v[min(len(v) - 1, int(q * (len(v) - 1)))]


def client(url: str, seconds: float, topics: str) -> subprocess.Popen:
    return subprocess.Popen(
        ["node", str(NODE_DIR / "view_client.mjs"), url, "--seconds", str(seconds), "--subscribe", topics],
        cwd=NODE_DIR, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
    )  # fmt: skip


def in_process(n: int, frames: int) -> None:
    import foxglove

    from adapters.foxglove.model import ViewModel, ViewSettings
    from adapters.foxglove.projection import load_projection
    from agents.sim.render import render_frame
    from common.world import load_world

    ctx = foxglove.Context()
    server = foxglove.start_server(host="127.0.0.1", port=0, context=ctx)
    view = ViewModel("r1", ctx, projection=load_projection(), settings=ViewSettings(image_rate=0))
    watcher = client(f"ws://127.0.0.1:{server.port}", 60, "all")
    deadline = time.monotonic() + 20
    while not view.ch.has_sinks("pose") and time.monotonic() < deadline:
        time.sleep(0.05)
    if not view.ch.has_sinks("pose"):
        raise SystemExit("the Foxglove client did not subscribe")
    world = load_world("world1")
    view.handle("world", world.to_message(), time.time_ns())
    payloads = [Pose(x=0.2 + 1e-4 * i, y=0.3, theta=0.001 * i, stamp=time.time(), seq=i).encode() for i in range(n)]  # fmt: skip
    t0 = time.perf_counter()
    for p in payloads:
        Pose.decode(p)
    decode = (time.perf_counter() - t0) / n
    poses = [Pose.decode(p) for p in payloads]
    t0 = time.perf_counter()
    for p in poses:
        view.handle("pose", p, time.time_ns())
    per_pose = (time.perf_counter() - t0) / n
    img = render_frame(world, (0.4, 0.4, 0.3), 3)
    frame = Frame(width=640, height=480, encoding="bgr8", data=img.tobytes(), stamp=time.time())
    t0 = time.perf_counter()
    for _ in range(frames):
        cv2.cvtColor(np.frombuffer(frame.data, np.uint8).reshape(480, 640, 3), cv2.COLOR_BGR2HSV)
    hsv = (time.perf_counter() - t0) / frames
    t0 = time.perf_counter()
    for _ in range(frames):
        view.handle_frame(frame, time.time_ns())
        view.handle("pose", poses[-1], time.time_ns())  # its annotations follow its pose
    per_frame = (time.perf_counter() - t0) / frames
    watcher.kill()
    watcher.wait()
    server.stop()
    print(
        f"per pose:  {per_pose * 1e6:7.1f} us   (msgpack decode of the pose {decode * 1e6:.1f} us, ratio {per_pose / decode:.1f})"
    )
    print(f"per frame: {per_frame * 1e3:7.2f} ms   (BGR->HSV of the frame {hsv * 1e3:.2f} ms, ratio {per_frame / hsv:.1f})")  # fmt: skip


def end_to_end(n: int) -> None:
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    port, vport = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    cli = [sys.executable, "-m", "agents.cli"]
    router = subprocess.Popen([*cli, "router", "--listen", endpoint], cwd=ROOT, env=env, stdout=subprocess.DEVNULL)  # fmt: skip
    procs = [router]
    try:
        wait_port(port)
        view = subprocess.Popen([*cli, "view", "--connect", endpoint, "--port", str(vport), "--robots", "r9"],
                                cwd=ROOT, env=env, stdout=subprocess.DEVNULL)  # fmt: skip
        procs.append(view)
        wait_port(vport)
        seconds = n / 50 + 6
        watcher = client(f"ws://127.0.0.1:{vport}", seconds, "/r9/pose")
        procs.append(watcher)
        bus = Bus(BusConfig(mode="client", connect=[endpoint]), agent=None)
        base: dict[int, float] = {}
        sub = bus.subscribe_any(
            "terresoro/r9/pose",
            lambda item: base.__setitem__(item[1].seq, time.time() - item[1].stamp),
        )
        pub = TypedPublisher(bus.session, "terresoro/r9/pose", droppable=False)
        time.sleep(2.0)  # the client subscribes, the subscriptions reach the router
        stamps: dict[int, float] = {}
        t0 = time.monotonic()
        for i in range(n):
            msg = pub.put(Pose(x=0.5, y=0.5, theta=0.0, stamp=time.time(), seq=i))
            stamps[msg.seq] = msg.stamp
            time.sleep(max(0.0, t0 + (i + 1) / 50 - time.monotonic()))
        out, _ = watcher.communicate(timeout=seconds + 30)
        sub.close()
        pub.close()
        bus.close()
        viewed = []
        for line in out.splitlines():
            e = json.loads(line)
            if e.get("event") == "message" and e["topic"] == "/r9/pose":
                ts = e["message"]["timestamp"]
                viewed.append(e["t_recv_ms"] / 1e3 - (ts["sec"] + ts["nsec"] / 1e9))
        bus_lat = list(base.values())
        print(f"bus -> plain subscriber:        {len(bus_lat)}/{n} poses, p50 {pct(bus_lat, 0.5) * 1e3:.2f} ms, p99 {pct(bus_lat, 0.99) * 1e3:.2f} ms")  # fmt: skip
        print(f"bus -> view -> Foxglove client: {len(viewed)}/{n} poses, p50 {pct(viewed, 0.5) * 1e3:.2f} ms, p99 {pct(viewed, 0.99) * 1e3:.2f} ms")  # fmt: skip
        print(f"added by the view: p50 {(pct(viewed, 0.5) - pct(bus_lat, 0.5)) * 1e3:.2f} ms, p99 {(pct(viewed, 0.99) - pct(bus_lat, 0.99)) * 1e3:.2f} ms")  # fmt: skip
    finally:
        for p in reversed(procs):
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(10)
                except subprocess.TimeoutExpired:
                    p.kill()


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000, help="poses in process")
    ap.add_argument("--frames", type=int, default=200, help="frames in process")
    ap.add_argument("--latency", type=int, default=500, help="poses end to end, at 50 Hz")
    args = ap.parse_args()
    if (
        shutil.which("node") is None
        or not (NODE_DIR / "node_modules" / "@foxglove" / "ws-protocol").is_dir()
    ):
        print(f"benchmarks/view.py: needs node and `npm ci --prefix {NODE_DIR}`", file=sys.stderr)
        return 1
    print(f"load: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f}")
    in_process(args.n, args.frames)
    end_to_end(args.latency)
    return 0


if __name__ == "__main__":
    sys.exit(main())
