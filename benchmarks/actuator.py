"""Actuator figures: v1 estop latency and command round trip over a real pty.

Prints, for the Python emulator at 1x over a pty:
- baseline: raw pty round trip (host writes a v1 line, the emulator's reply arrives);
- estop: Bridge.estop() until the emulated board has relaxed every limb (spec: < 50 ms);
- status latency: board's limb change until the bridge's `state` status callback.
Each with its ratio to the baseline. A few seconds. The emulator does not pace the
host's bytes at the baud rate: on a real 9600-baud wire the 11-byte stop line adds 11.5 ms.

    .venv/bin/python benchmarks/actuator.py
"""

from __future__ import annotations

import statistics
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import serial  # noqa: E402

from agents.actuator import protocol as P  # noqa: E402
from agents.actuator.bridge import Bridge, BridgeConfig  # noqa: E402
from agents.actuator.emulator import Board, PtyServer  # noqa: E402
from common.messages import GaitCommand  # noqa: E402


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))]


def baseline(n=200) -> list[float]:
    board = Board("v1", speed=1.0, baud=10**7)  # no output pacing: pure transport cost
    server = PtyServer(board)
    board.start()
    out = []
    with serial.serial_for_url(server.path, timeout=0.5) as s:
        time.sleep(0.1)
        s.reset_input_buffer()
        dec = P.V1Decoder()
        for i in range(1, n + 1):
            t0 = time.perf_counter()
            s.write(P.encode_v1_command(P.V1Command(i, "hb")))
            got = []
            while not any(isinstance(r, P.V1Reply) and r.id == i for r in got):
                got += dec.feed(s.read(max(1, s.in_waiting)))
            out.append(time.perf_counter() - t0)
    server.close()
    board.close()
    return out


def bridge_figures(n=20) -> tuple[list[float], list[float]]:
    board = Board("v1", speed=1.0)
    server = PtyServer(board)
    board.start()
    states = []
    cond = threading.Condition()

    def on_status(msg):
        if msg.kind == "state":
            with cond:
                states.append((time.monotonic(), msg.state))
                cond.notify_all()

    bridge = Bridge(BridgeConfig(port=server.path, dialect="v1"), on_status=on_status).start()
    deadline = time.monotonic() + 10
    while not bridge.ready and time.monotonic() < deadline:
        time.sleep(0.01)
    estop, status = [], []
    for i in range(n):
        bridge.estop("", active=False)
        with cond:
            before = len(states)
        bridge.submit(GaitCommand(gait="B", states=[16, 7], cycles=100, command_id=i))
        t_board = board.wait_for_limbs(16, timeout=3)
        with cond:
            cond.wait_for(lambda n=before: len(states) > n, timeout=3)
            status.append(states[before][0] - t_board)
        t0 = time.monotonic()
        bridge.estop("bench")
        t1 = board.wait_for_limbs(1, timeout=3)
        estop.append(t1 - t0)
        time.sleep(0.05)
    bridge.close()
    server.close()
    board.close()
    return estop, status


def main() -> int:
    base = baseline()
    estop, status = bridge_figures()
    b = statistics.median(base)
    print(
        f"baseline pty round trip (emulator, unpaced): median {b * 1e3:.3f} ms, "
        f"p95 {pct(base, 0.95) * 1e3:.3f} ms  (n={len(base)})"
    )
    for name, xs in (
        ("v1 estop -> all limbs relaxed", estop),
        ("board state -> bridge status", status),
    ):
        m = statistics.median(xs)
        print(
            f"{name}: median {m * 1e3:.2f} ms, max {max(xs) * 1e3:.2f} ms "
            f"(x{m / b:.1f} baseline, n={len(xs)})"
        )
    print(
        f"estop spec < 50 ms: {'met' if max(estop) < 0.05 else 'MISSED'} (worst {max(estop) * 1e3:.2f} ms)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
