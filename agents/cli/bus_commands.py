"""The foundation's commands: ``router``, ``echo``, ``pub``, ``agents``, ``config show``."""

from __future__ import annotations

import argparse
import base64
import json
import os
import sys
import threading
import time

from agents.cli.flags import config_from_args, guarded

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add the foundation's subcommands to the top-level parser."""
    p = sub.add_parser(
        "router",
        parents=[parent],
        help="run a Zenoh router (in Python) that the agents connect to",
        description="Run a real Zenoh router inside this process. Agents on this and other "
        "machines connect to it as clients (--connect tcp/<host>:7447).",
    )
    p.add_argument(
        "--no-priority",
        action="store_true",
        help="leave the router's forwarding threads (Zenoh's rx-N, tx-N, acc-N, ...) to the plain "
        "scheduler; by default they run real time where the OS allows it (root, "
        "CAP_SYS_NICE or an rtprio limit), so that a busy machine does not delay a pose "
        "(also [bus] priority = false)",
    )
    p.set_defaults(func=guarded(cmd_router))

    p = sub.add_parser(
        "echo",
        parents=[parent],
        help="print every message as one JSON line",
        description="Decode every sample on KEYEXPR and print one JSON line per message "
        "(frames summarized). Malformed payloads are reported on stderr; echo keeps running.",
    )
    p.add_argument(
        "keyexpr",
        nargs="?",
        default="terresoro/**",
        help="a topic (pose, supervisor/status: --robot's) or a key expression "
        "(terresoro/*/pose); default terresoro/**",
    )
    p.add_argument("--count", type=int, default=0, help="exit after N messages")
    p.add_argument("--duration", type=float, default=0.0, help="exit after S seconds")
    p.add_argument(
        "--rate",
        action="store_true",
        help="also print each key's rate every second (on stderr: stdout stays JSON lines)",
    )
    p.set_defaults(func=guarded(cmd_echo))

    p = sub.add_parser(
        "pub",
        parents=[parent],
        help="validate a JSON message against its key's type and publish it",
        description="Publish one message. KEY is a topic (pose, goal, estop, ...) or a full "
        "key terresoro/<robot>/<topic>. stamp and seq may be left out.",
    )
    p.add_argument("key")
    p.add_argument("json", help='the message, e.g. \'{"x": 1.2, "y": 0.5, "radius": 0.05}\'')
    p.add_argument(
        "--no-check",
        action="store_true",
        help="do not check that the router passed the message on (by default a second "
        "session of this host subscribes to KEY and must hear it back within "
        f"{ECHO_TIMEOUT:g} s; exit 1 if not, e.g. when the router's access control does "
        "not let this host publish KEY)",
    )
    p.set_defaults(func=guarded(cmd_pub))

    p = sub.add_parser(
        "agents",
        parents=[parent],
        help="list the agents alive now (liveliness)",
        description="List the agents alive now, with robot id, host and pid.",
    )
    p.add_argument("--json", action="store_true", help="one JSON line per agent")
    p.add_argument("--timeout", type=float, default=1.0, help="seconds to wait for answers")
    p.set_defaults(func=guarded(cmd_agents))

    p = sub.add_parser("config", parents=[parent], help="show the effective configuration")
    csub = p.add_subparsers(dest="config_command", metavar="{show}")
    show = csub.add_parser("show", parents=[parent], help="print the effective configuration")
    show.set_defaults(func=guarded(cmd_config_show))
    p.set_defaults(func=guarded(cmd_config_show))


def _bus(args, agent: str | None):
    from common.bus import Bus, BusConfig

    cfg = config_from_args(args)
    return Bus(BusConfig.from_section(cfg.bus), agent=agent)


# Zenoh's threads: rx-N read and route, tx-N send, and acc-N was as busy as they while
# poses flowed (per-thread CPU time); app-N and net-N are the session's, mostly asleep
ROUTER_FORWARDERS = ("rx-", "tx-", "acc-", "app-", "net-")


def _prefer_forwarding(stop: threading.Event, say) -> None:
    """The router's forwarding threads real time where allowed (common/realtime.py), and
    those of links that come later too; says what it got, never fails."""
    from common.realtime import REALTIME_PRIORITY, keep_threads_preferred, realtime_permitted

    if not realtime_permitted():
        say(
            "terresoro router: forwarding threads on normal scheduling (real time not "
            "permitted: needs root, CAP_SYS_NICE or an rtprio limit, `ulimit -r`)"
        )
        return
    say(f"terresoro router: forwarding threads (Zenoh's) SCHED_FIFO {REALTIME_PRIORITY}")
    threading.Thread(
        target=keep_threads_preferred,
        args=(ROUTER_FORWARDERS, stop),
        name="realtime-keeper",
        daemon=True,
    ).start()


def cmd_router(args: argparse.Namespace) -> int:
    """Run a Zenoh router until SIGINT/SIGTERM."""
    from common.lifecycle import install_stop_handlers, keep_large_buffers
    from common.zenoh_session import BusConfig, open_session

    keep_large_buffers()  # it reassembles and forwards ~1 MB frames
    cfg = config_from_args(args)
    denials = None
    if cfg.bus.zenoh_config and "RUST_LOG" not in os.environ:
        # Access control (a deployment's policy): its denials in the router's log, one line
        # each (agents/cli/router_log.py). RUST_LOG, when set, wins as given
        # (zenoh.init_log_from_env_or reads it).
        from agents.cli.router_log import ROUTER_LOG_FILTER, filter_output

        os.environ["RUST_LOG"] = ROUTER_LOG_FILTER
        os.environ.setdefault("NO_COLOR", "1")  # zenoh's lines are parsed, not shown
        denials = filter_output()
    listen = list(args.listen or []) or ["tcp/127.0.0.1:7447"]
    bcfg = BusConfig(
        mode="router",
        connect=list(args.connect or []),
        listen=listen,
        robot=cfg.bus.robot,
        multicast_scouting=cfg.bus.multicast_scouting,
        zenoh_config=cfg.bus.zenoh_config,
        certs=cfg.bus.certs,
        host=cfg.bus.host,
    )
    for warning in exposure_warnings(listen):
        print(f"terresoro router: warning: {warning}", file=sys.stderr, flush=True)
    stop = install_stop_handlers()
    try:
        session = open_session(bcfg)
        line = f"terresoro router: listening on {', '.join(listen)}"
        if denials is not None:
            denials.say(line)
        else:
            print(line, flush=True)
        if not args.no_priority and cfg.bus.priority:
            _say = denials.say if denials is not None else (lambda m: print(m, flush=True))
            _prefer_forwarding(stop, _say)
        try:
            stop.wait()
        finally:
            session.close()
    finally:
        if denials is not None:
            denials.close()
    print("terresoro router: stopped", flush=True)
    return 0


def exposure_warnings(listen: list[str]) -> list[str]:
    """One sentence per endpoint that anyone on the network can reach without TLS."""
    import ipaddress

    out = []
    for ep in listen:
        proto, _, addr = ep.partition("/")
        if proto == "tls":
            continue
        host = addr.split("#")[0].rpartition(":")[0].strip("[]")
        try:
            loopback = host == "localhost" or ipaddress.ip_address(host).is_loopback
        except ValueError:
            loopback = False
        if not loopback:
            out.append(
                f"{ep} is reachable beyond this machine without TLS: anyone on that network "
                f"can publish gait/command and move the robot. Use a deployment file with "
                f"[security] certs (mutual TLS and access control; see the README)"
            )
    return out


def _jsonable(value):
    if isinstance(value, (bytes, bytearray, memoryview)):  # a decoded frame's pixels: a view
        if len(value) <= 64:
            return {"base64": base64.b64encode(value).decode()}
        return f"<{len(value)} bytes>"
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    return value


def message_to_json(key: str, value) -> str:
    """One JSON line for a decoded sample (frames and large blobs summarized)."""
    from common.messages import Frame, Message

    if isinstance(value, Frame):
        fields = value.summary()
    elif isinstance(value, Message):
        fields = value.to_dict()
    else:
        fields = value if isinstance(value, dict) else {"value": value}
    out = {"key": key}
    out.update(_jsonable(fields))
    return json.dumps(out, allow_nan=False, default=str)


def cmd_echo(args: argparse.Namespace) -> int:
    """Print decoded messages until interrupted (or --count / --duration)."""
    from common.lifecycle import install_stop_handlers

    stop = install_stop_handlers()
    count = [0]
    lock = threading.Lock()

    from agents.cli.topic_stats import TopicStats

    stats = TopicStats()
    shown: dict[str, int] = {}

    def on_item(item):
        key, value = item
        line = message_to_json(key, value)
        with lock:
            print(line, flush=True)
            if args.rate:
                stats.add(key, b"", time.time())
            count[0] += 1
            if args.count and count[0] >= args.count:
                stop.set()

    def on_error(err):
        print(f"terresoro echo: dropped malformed message: {err}", file=sys.stderr, flush=True)

    from common.keys import resolve_topic

    key = resolve_topic(args.keyexpr, config_from_args(args).bus.robot)
    bus = _bus(args, agent=None)
    try:
        bus.subscribe_any(key, on_item, on_error=on_error)
        deadline = time.monotonic() + args.duration if args.duration else None
        next_rate = time.monotonic() + 1.0
        while not stop.wait(0.1):
            if deadline and time.monotonic() > deadline:
                break
            if args.rate and time.monotonic() >= next_rate:
                next_rate += 1.0
                with lock:
                    _print_rates(stats, shown)
    finally:
        bus.close()
    return 0


def cmd_pub(args: argparse.Namespace) -> int:
    """Validate and publish one message."""
    from common.codec import type_for_key
    from common.keys import resolve_topic
    from common.messages import TOPIC_TYPES

    cfg = config_from_args(args)
    key = resolve_topic(args.key, cfg.bus.robot)
    cls = type_for_key(key)
    if cls is None:
        raise ValueError(f"key {key!r} has no message type; topics are: {', '.join(TOPIC_TYPES)}")
    try:
        data = json.loads(args.json)
    except json.JSONDecodeError as e:
        raise ValueError(f"the message is not valid JSON: {e}") from None
    msg = cls.from_dict(data, key=key, strict=True)  # a typo is refused, not dropped
    if not msg.stamp:
        msg.stamp = time.time()
    check = not args.no_check and cfg.bus.mode == "client"
    echo = _Echo(_bus(args, agent=None), key, msg) if check else None
    bus = _bus(args, agent=None)
    try:
        from common.bus import TypedPublisher

        pub = TypedPublisher(bus.session, key, droppable=cls.SPEC.droppable)
        # Give the router a moment to tell us about subscribers, so the one message is
        # routed to them rather than dropped before the declaration propagates.
        deadline = time.monotonic() + 1.0
        while not pub.matching and time.monotonic() < deadline:
            time.sleep(0.01)
        pub.put_bytes(msg.encode())  # as typed: a hand-written message keeps seq -1
        heard = echo.wait(ECHO_TIMEOUT) if echo else True
        pub.close()
    finally:
        bus.close()
        if echo:
            echo.close()
    if not heard:
        print(f"terresoro pub: error: {_not_passed_on(cfg, key)}", file=sys.stderr)
        return 1
    print(f"published on {key}: {message_to_json(key, msg)}")
    return 0


ECHO_TIMEOUT = 2.0  # s: how long pub waits to hear its own message back through the router


class _Echo:
    """A second session of this host subscribed to ``key``, through the same router: it
    hears the one message only if the router passed it on. The router's access control
    drops a denied put on arrival (ingress) without a word to the sender, while every
    authenticated host may read every key (:mod:`agents.deployment.policy`), so a message
    that does not come back was not forwarded: an observation, not a guess from the
    policy file (which this host may not even have)."""

    def __init__(self, bus, key: str, msg):
        self.bus, self.msg, self.heard = bus, msg, threading.Event()
        bus.subscribe_any(key, self._on)

    def _on(self, item) -> None:
        if item[1] == self.msg:
            self.heard.set()

    def wait(self, timeout: float) -> bool:
        return self.heard.wait(timeout)

    def close(self) -> None:
        self.bus.close()


def _not_passed_on(cfg, key: str) -> str:
    """Why a message did not come back, as far as this host can tell."""
    routers = ", ".join(cfg.bus.connect)
    if cfg.bus.certs:
        return (
            f"the router at {routers} did not pass on the message on {key} (no subscriber of "
            f"this host heard it within {ECHO_TIMEOUT:g} s): the deployment's access control "
            f"does not let host {cfg.bus.host or '?'!r} (its certificate's name) publish "
            f"{key}; a host publishes the topics of the agents it runs (docs/security.md). The "
            f"router's log names the denial ('is unauthorized to Put'); nothing was published"
        )
    return (
        f"the router at {routers} did not pass on the message on {key} (no subscriber of "
        f"this host heard it within {ECHO_TIMEOUT:g} s); nothing was published"
    )


def _print_rates(stats, shown: dict[str, int]) -> None:
    """One stderr line per key: its rate over the last second and since echo began."""
    for key, s in sorted(stats.keys.items()):
        last = s.messages - shown.get(key, 0)
        shown[key] = s.messages
        print(
            f"terresoro echo: {key}: {last} msg/s (last second), {s.rate():.2f} msg/s average",
            file=sys.stderr,
            flush=True,
        )


def cmd_agents(args: argparse.Namespace) -> int:
    """List alive agents."""
    bus = _bus(args, agent=None)
    try:
        agents = bus.alive_agents(timeout=args.timeout)
    finally:
        bus.close()
    if args.json:
        for a in agents:
            print(json.dumps(a, default=str))
        return 0
    if not agents:
        print("no agents alive")
        return 0
    now = time.time()
    print(f"{'robot':<8} {'agent':<12} {'host':<20} {'pid':>7}  up")
    for a in agents:
        up = now - a["started"] if "started" in a else float("nan")
        print(
            f"{a['robot']:<8} {a['agent']:<12} {str(a.get('host', '?')):<20} "
            f"{a.get('pid', '?')!s:>7}  {up:.0f}s"
        )
    return 0


def cmd_config_show(args: argparse.Namespace) -> int:
    """Print the effective configuration as TOML."""
    print(config_from_args(args).to_toml(), end="")
    return 0
