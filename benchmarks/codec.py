"""Message codec: encode and decode (with validation) of typical messages, beside plain msgpack.

    python benchmarks/codec.py [--repeat 7]

For a Pose, a GaitStatus, a 21-cycle Plan and a 640x480 BGR Frame: ``msg.encode()`` and
``Type.decode(payload)`` (msgspec's typed decode, then the type's range checks), each beside
``msgpack.packb`` / ``msgpack.unpackb`` of the same map in the same run (what any script does,
with no checks at all). Best of ``--repeat`` runs, in microseconds, and the ratio to plain
msgpack. Targets: a Pose decodes and encodes in less time than plain msgpack takes (ratio
< 1), and a frame's decode does not copy its pixels (a view of the payload, ratio << 1).
"""

from __future__ import annotations

import argparse
import sys
import timeit
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import msgpack  # noqa: E402

from common import messages as m  # noqa: E402


def samples() -> list[tuple[str, m.Message, int]]:
    """(name, message, calls per run)."""
    return [
        ("Pose", m.Pose(x=0.123, y=0.654, theta=1.23, stamp=1.7e9, seq=1, source="camera"), 20000),
        (
            "GaitStatus",
            m.GaitStatus(gait="G", cycle=2, state=15, done=False, cycles=4, stamp=1.7e9, seq=3),
            20000,
        ),
        (
            "Plan(21)",
            m.Plan(
                plan_id=1,
                steps=[m.PlanStep("B", 20)],
                predicted=[[0.0, 0.01 * i, 0.1] for i in range(21)],
                stamp=1.7e9,
            ),
            3000,
        ),
        (
            "Frame 640x480",
            m.Frame(width=640, height=480, encoding="bgr8", data=bytes(921600), stamp=1.7e9),
            300,
        ),
    ]


def best_us(fn, number: int, repeat: int) -> float:
    return min(timeit.repeat(fn, number=number, repeat=repeat)) / number * 1e6


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=7)
    args = ap.parse_args()
    print(f"best of {args.repeat} runs, us per call; x = ratio to plain msgpack of the same map")
    print(
        f"{'message':<14} {'encode':>8} {'packb':>8} {'x':>5}   {'decode':>8} {'unpackb':>8} {'x':>5}"
    )
    for name, msg, n in samples():
        payload = msg.encode()
        plain = msg.to_dict()
        cls = type(msg)
        enc = best_us(msg.encode, n, args.repeat)
        packb = best_us(lambda plain=plain: msgpack.packb(plain), n, args.repeat)
        dec = best_us(lambda cls=cls, p=payload: cls.decode(p), n, args.repeat)
        unpackb = best_us(lambda p=payload: msgpack.unpackb(p), n, args.repeat)
        print(
            f"{name:<14} {enc:8.2f} {packb:8.2f} {enc / packb:5.2f}   "
            f"{dec:8.2f} {unpackb:8.2f} {dec / unpackb:5.2f}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
