"""Follow the robot: print x, y, theta of every pose and the rate poses arrive at.

Needs nothing of terresoro, only ``pip install eclipse-zenoh msgpack``. With the stack
running (``terresoro demo``, or a ``terresoro router`` and the agents):

    python examples/follow_pose.py                       # robot r1, router on this machine
    python examples/follow_pose.py --connect tcp/192.168.1.20:7447 --robot r2 --count 100

Stop with Ctrl-C (or after ``--count`` poses). Fields: README, "The wire contract".
"""

import argparse
import collections
import json
import sys
import time

import msgpack
import zenoh


def session_config(connect: list[str]) -> zenoh.Config:
    """A client of the given routers; never Zenoh's default multicast scouting."""
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps(connect))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return conf


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="router endpoint, repeatable (default tcp/127.0.0.1:7447)",
    )
    parser.add_argument("--robot", default="r1", help="robot id (default r1)")
    parser.add_argument("--count", type=int, default=0, help="exit after N poses (0: run on)")
    args = parser.parse_args()
    connect = args.connect or ["tcp/127.0.0.1:7447"]
    key = f"terresoro/{args.robot}/pose"
    try:
        session = zenoh.open(session_config(connect))
    except zenoh.ZError as e:
        print(f"cannot reach a router at {', '.join(connect)}: {e}", file=sys.stderr)
        return 1
    arrivals = collections.deque(maxlen=30)  # the rate over the last 30 poses
    with session, session.declare_subscriber(key) as poses:
        print(f"following {key} (Ctrl-C to stop)", flush=True)
        try:
            for seen, sample in enumerate(poses, start=1):
                pose = msgpack.unpackb(sample.payload.to_bytes())
                arrivals.append(time.monotonic())
                span = arrivals[-1] - arrivals[0]
                rate = f"{(len(arrivals) - 1) / span:5.1f} Hz" if span > 0 else "    - Hz"
                degraded = "  (degraded: heading held)" if pose.get("markers_seen") == 1 else ""
                print(
                    f"x {pose['x']:7.3f} m   y {pose['y']:7.3f} m   "
                    f"theta {pose['theta']:+6.3f} rad   {rate}{degraded}",
                    flush=True,
                )
                if seen == args.count:
                    break
        except KeyboardInterrupt:  # Ctrl-C
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
