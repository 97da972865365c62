"""Send the robot a goal and wait for the supervisor to say what it does with it.

Needs only ``pip install eclipse-zenoh msgpack``. With the stack running (``terresoro demo``,
or a ``terresoro router``, the planner and the other agents):

    python examples/send_goal.py 1.2 0.6                  # goal (1.2 m, 0.6 m), radius 0.05 m
    python examples/send_goal.py 1.2 0.6 --radius 0.1 --connect tcp/192.168.1.20:7447

Prints the supervisor's mode (planning, executing, reached, ...) once it has left ``idle``;
exit status 1 when it failed or said nothing within ``--timeout``.
"""

import argparse
import json
import queue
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
    parser.add_argument("x", type=float, help="goal x, m (world frame)")
    parser.add_argument("y", type=float, help="goal y, m (world frame)")
    parser.add_argument("--radius", type=float, default=0.05, help="acceptance radius, m")
    parser.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="router endpoint, repeatable (default tcp/127.0.0.1:7447)",
    )
    parser.add_argument("--robot", default="r1", help="robot id (default r1)")
    parser.add_argument("--timeout", type=float, default=10.0, help="s to wait (10)")
    args = parser.parse_args()
    connect, prefix = args.connect or ["tcp/127.0.0.1:7447"], f"terresoro/{args.robot}"
    try:
        session = zenoh.open(session_config(connect))
    except zenoh.ZError as e:
        print(f"cannot reach a router at {', '.join(connect)}: {e}", file=sys.stderr)
        return 1
    statuses = queue.Queue()

    def on_status(sample: zenoh.Sample) -> None:  # runs on Zenoh's thread: hand it over
        statuses.put(msgpack.unpackb(sample.payload.to_bytes()))

    # Listen before sending, so that the answer cannot be missed. Control topics are sent
    # reliable with congestion control BLOCK: a full queue waits instead of dropping.
    with session, session.declare_subscriber(f"{prefix}/supervisor/status", on_status):
        goals = session.declare_publisher(
            f"{prefix}/goal",
            reliability=zenoh.Reliability.RELIABLE,
            congestion_control=zenoh.CongestionControl.BLOCK,
        )
        # A fresh session hears of the subscribers from the router in a moment.
        deadline = time.monotonic() + 2.0
        while not goals.matching_status.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        goal = {"x": args.x, "y": args.y, "radius": args.radius}  # stamp, seq: filled for us
        goals.put(msgpack.packb(goal))
        print(f"goal sent on {prefix}/goal: {goal}", flush=True)
        deadline = time.monotonic() + args.timeout
        while (left := deadline - time.monotonic()) > 0:
            try:
                status = statuses.get(timeout=left)
            except queue.Empty:
                break
            if status["mode"] != "idle":  # idle: a status from before the goal arrived
                d = status.get("distance_to_goal")
                away = "" if d is None else f", {d:.3f} m from the goal"
                print(f"supervisor: {status['mode']}{away} ({status.get('reason', '')})")
                return 1 if status["mode"] == "failed" else 0
    print(f"no supervisor status but idle within {args.timeout} s", file=sys.stderr)
    return 1


if __name__ == "__main__":
    sys.exit(main())
