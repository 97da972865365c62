"""Pose ping-pong latency between two processes: terresoro bus vs plain zenoh vs raw TCP.

    python benchmarks/bus_latency.py [--n 2000] [--peer]

(a) this project's bus layer (typed publisher, msgpack encode, subscription worker thread,
    decode and validation), (b) plain zenoh-python with the same Zenoh configuration and a
    payload of the same size, callbacks on Zenoh's thread, (b') the same but handing samples
    through a ring channel to a thread of its own (the bus layer's threading, without its
    encode/decode/validation), (c) a raw TCP socket. By default both Zenoh cases go through a
    `terresoro router` on a free loopback port (what agents use); --peer measures peer to peer.
Prints median and p99 round trip of each and the ratios a/b and a/c (target a/b <= 1.25).
"""

from __future__ import annotations

import argparse
import socket
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from common.bus import Subscription, TypedPublisher  # noqa: E402
from common.messages import Pose  # noqa: E402
from common.processes import free_port  # noqa: E402
from common.zenoh_session import BusConfig, open_session  # noqa: E402

PING, PONG = "terresoro/ping/pose", "terresoro/pong/pose"


def pose_payload() -> bytes:
    return Pose(x=0.123456, y=0.654321, theta=1.2345, stamp=time.time(), seq=1).encode()


# -- children ----------------------------------------------------------------------------------
def child(mode: str, cfg: BusConfig, port: int) -> None:
    if mode == "tcp":
        srv = socket.create_server(("127.0.0.1", port))
        print("ready", flush=True)
        conn, _ = srv.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        n = len(pose_payload())
        while True:
            buf = b""
            while len(buf) < n:
                chunk = conn.recv(n - len(buf))
                if not chunk:
                    return
                buf += chunk
            conn.sendall(buf)
    import zenoh

    session = open_session(cfg)
    if mode == "ours":
        pub = TypedPublisher(session, PONG, droppable=False)
        Subscription(session, PING, kind="typed", expected=Pose, queue=1000, callback=pub.put)
    elif mode == "plain":
        zpub = session.declare_publisher(PONG, congestion_control=zenoh.CongestionControl.BLOCK)
        session.declare_subscriber(PING, lambda s: zpub.put(s.payload.to_bytes()))
    else:  # plain-thread: a ring channel drained by our own thread, as the bus layer does
        zpub = session.declare_publisher(PONG, congestion_control=zenoh.CongestionControl.BLOCK)
        sub = session.declare_subscriber(PING, zenoh.handlers.RingChannel(1000))
        handler = sub.handler

        def pong():
            try:
                while True:
                    zpub.put(handler.recv().payload.to_bytes())
            except zenoh.ZError:  # the channel closed with the session
                pass

        threading.Thread(target=pong, daemon=True).start()
    print("ready", flush=True)
    sys.stdin.read()  # until the parent closes our stdin


# -- parent ------------------------------------------------------------------------------------
def spawn(mode: str, args: list[str]) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, __file__, "--child", mode, *args],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert p.stdout.readline().strip() == "ready"
    return p


def measure_zenoh(mode: str, cfg: BusConfig, n: int, cfg_args: list[str]) -> list[float]:
    import zenoh

    child_p = spawn(mode, cfg_args)
    session = open_session(cfg)
    got = threading.Event()
    if mode == "ours":
        pub = TypedPublisher(session, PING, droppable=False)
        Subscription(
            session, PONG, kind="typed", expected=Pose, queue=1000, callback=lambda m: got.set()
        )

        def send():
            pub.put(Pose(x=0.123456, y=0.654321, theta=1.2345, stamp=time.time()))
    else:
        zpub = session.declare_publisher(PING, congestion_control=zenoh.CongestionControl.BLOCK)
        if mode == "plain":
            session.declare_subscriber(PONG, lambda s: got.set())
        else:
            sub = session.declare_subscriber(PONG, zenoh.handlers.RingChannel(1000))
            handler = sub.handler

            def drain():
                try:
                    while True:
                        handler.recv()
                        got.set()
                except zenoh.ZError:  # the channel closed with the session
                    pass

            threading.Thread(target=drain, daemon=True).start()
        payload = pose_payload()

        def send():
            zpub.put(payload)

    # Warm up until the route exists.
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        got.clear()
        send()
        if got.wait(0.1):
            break
    rtts = []
    for _ in range(n):
        got.clear()
        t0 = time.perf_counter()
        send()
        if not got.wait(2.0):
            continue
        rtts.append(time.perf_counter() - t0)
    session.close()
    child_p.stdin.close()
    child_p.wait(timeout=10)
    return rtts


def measure_tcp(n: int) -> list[float]:
    port = free_port()
    child_p = spawn("tcp", ["--port", str(port)])
    c = socket.create_connection(("127.0.0.1", port))
    c.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
    payload = pose_payload()
    rtts = []
    for _ in range(n + 100):
        t0 = time.perf_counter()
        c.sendall(payload)
        buf = b""
        while len(buf) < len(payload):
            buf += c.recv(len(payload) - len(buf))
        rtts.append(time.perf_counter() - t0)
    c.close()
    child_p.stdin.close()
    child_p.wait(timeout=10)
    return rtts[100:]


def stats(rtts: list[float]) -> tuple[float, float]:
    s = sorted(rtts)
    return statistics.median(s) * 1e6, s[min(len(s) - 1, int(0.99 * len(s)))] * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--peer", action="store_true", help="peer to peer instead of via a router")
    ap.add_argument(
        "--rounds", type=int, default=4, help="alternate the cases this many times (drift)"
    )
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--endpoint", default="", help=argparse.SUPPRESS)
    ap.add_argument("--child-mode", default="client", help=argparse.SUPPRESS)
    args = ap.parse_args()

    if args.child:
        if args.child == "tcp":
            child("tcp", BusConfig(), args.port)
        elif args.child_mode == "peer":
            child(args.child, BusConfig(mode="peer", connect=[args.endpoint]), 0)
        else:
            child(args.child, BusConfig(connect=[args.endpoint]), 0)
        return 0

    ep = f"tcp/127.0.0.1:{free_port()}"
    router = None
    if args.peer:
        parent_cfg = BusConfig(mode="peer", connect=[], listen=[ep])
        child_args = ["--endpoint", ep, "--child-mode", "peer"]
        how = "peer to peer"
    else:
        router = subprocess.Popen(
            [sys.executable, "-m", "agents.cli", "router", "--listen", ep],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            text=True,
        )
        router.stdout.readline()
        parent_cfg = BusConfig(connect=[ep])
        child_args = ["--endpoint", ep]
        how = "through a terresoro router"
    try:
        payload_len = len(pose_payload())
        print(f"pose ping-pong, {payload_len}-byte payload, {args.n} round trips, {how}")
        results = {}
        # Interleave the runs so that machine noise hits both Zenoh cases alike.
        a_all, b_all, t_all = [], [], []
        rounds = args.rounds
        for _ in range(rounds):
            a_all += measure_zenoh("ours", parent_cfg, args.n // rounds, child_args)
            b_all += measure_zenoh("plain", parent_cfg, args.n // rounds, child_args)
            t_all += measure_zenoh("plain-thread", parent_cfg, args.n // rounds, child_args)
        results["a terresoro bus"] = stats(a_all)
        results["b plain zenoh"] = stats(b_all)
        results["b' plain+thread"] = stats(t_all)
        results["c raw TCP"] = stats(measure_tcp(args.n))
    finally:
        if router is not None:
            router.terminate()
            router.wait(timeout=10)
    for name, (med, p99) in results.items():
        print(f"  {name:<16} median {med:8.1f} us   p99 {p99:8.1f} us")
    a, b, c = (results[k][0] for k in ("a terresoro bus", "b plain zenoh", "c raw TCP"))
    bt = results["b' plain+thread"][0]
    print(f"  ratio a/b (median) {a / b:.2f}  (target <= 1.25)")
    print(
        f"  ratio a/b' (median) {a / bt:.2f}  (b': plain zenoh handing samples to its own "
        "thread, as the bus layer does so that no user code runs on Zenoh's thread)"
    )
    print(f"  ratio a/c (median) {a / c:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
