"""``terresoro topics``: the live keys with message type, publishers, rate and bandwidth
(``ros2 topic list -v``); ``--hz KEY`` and ``--bw KEY`` follow one key (``ros2 topic hz``,
``ros2 topic bw``). Only argparse at the top."""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time

from agents.cli.flags import config_from_args, guarded

__all__ = ["register", "cmd_topics"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``terresoro topics``."""
    p = sub.add_parser(
        "topics",
        parents=[parent],
        help="list the live keys: message type, publishers, rate, bandwidth",
        description="Listen to the bus for --duration seconds and list every key heard, with "
        "its message type, its publishers (told apart by their source and sequence "
        "numbers), its rate and its bandwidth. --hz KEY or --bw KEY instead print one key's "
        "rate (with the spread of its intervals) or bandwidth every second until Ctrl-C. KEY "
        "is a topic (pose: --robot's) or a full key.",
    )
    p.add_argument(
        "keyexpr",
        nargs="?",
        default="terresoro/**",
        help="what to listen to: a topic or a key expression (default terresoro/**)",
    )
    p.add_argument("--duration", type=float, default=2.0, help="seconds to listen (2)")
    p.add_argument("--hz", metavar="KEY", help="print KEY's rate every second")
    p.add_argument("--bw", metavar="KEY", help="print KEY's bandwidth every second")
    p.add_argument("--json", action="store_true", help="one JSON line per key")
    p.set_defaults(func=guarded(cmd_topics))


def cmd_topics(args: argparse.Namespace) -> int:
    """List the live keys, or follow one (--hz, --bw)."""
    from agents.cli.topic_stats import TopicStats, human_bytes
    from common.bus import Bus, BusConfig
    from common.keys import resolve_topic
    from common.lifecycle import install_stop_handlers

    if args.hz and args.bw:
        raise ValueError("--hz and --bw: give one of them")
    if not args.duration > 0:
        raise ValueError(f"--duration {args.duration}: must be > 0")
    cfg = config_from_args(args)
    follow = args.hz or args.bw
    key = resolve_topic(follow or args.keyexpr, cfg.bus.robot)
    stats = TopicStats()
    lock = threading.Lock()

    def on_sample(r) -> None:
        with lock:
            stats.add(r.key, r.payload, r.received)

    stop = install_stop_handlers()
    bus = Bus(BusConfig.from_section(cfg.bus))
    try:
        bus.subscribe_raw(key, on_sample)
        if follow:
            return _follow(stats, lock, stop, key, bool(args.hz), human_bytes)
        stop.wait(args.duration)
    finally:
        bus.close()
    with lock:
        rows = stats.rows()
    if args.json:
        for row in rows:
            print(json.dumps(row))
        return 0
    if not rows:
        print(f"terresoro topics: nothing heard on {key} in {args.duration:g} s", file=sys.stderr)
        return 0
    width = max(len(r["key"]) for r in rows)
    print(f"{'key':<{width}}  {'type':<16} {'pubs':>4} {'rate/s':>9} {'bandwidth':>12}")
    for r in rows:
        print(
            f"{r['key']:<{width}}  {r['type']:<16} {r['publishers']:>4} {r['rate']:>9.2f} "
            f"{human_bytes(r['bandwidth']):>12}"
        )
    return 0


def _follow(stats, lock, stop, key: str, hz: bool, human_bytes) -> int:
    """Print one key's rate (hz) or bandwidth every second until stopped."""
    start = time.monotonic()
    while not stop.wait(1.0):
        with lock:
            h = stats.hz(key) if hz else None
            row = next((r for r in stats.rows() if r["key"] == key), None)
        if row is None:
            print(f"{key}: nothing yet ({time.monotonic() - start:.0f} s)", flush=True)
        elif hz and h is not None:
            print(
                f"{key}: average rate {h['rate']:.3f} Hz, min {h['min']:.4f} s, "
                f"max {h['max']:.4f} s, std dev {h['std']:.5f} s, {h['messages']} messages",
                flush=True,
            )
        elif hz:
            print(f"{key}: {row['messages']} message(s), no rate yet", flush=True)
        else:
            print(
                f"{key}: {human_bytes(row['bandwidth'])}, {row['messages']} messages, "
                f"{row['bandwidth'] / max(row['rate'], 1e-9):.0f} B a message"
                if row["rate"] > 0
                else f"{key}: {row['messages']} message(s), no bandwidth yet",
                flush=True,
            )
    return 0
