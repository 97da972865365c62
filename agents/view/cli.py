"""``terresoro view``: serve the bus to Foxglove, live. Only argparse at the top."""

from __future__ import annotations

import argparse

from agents.cli.flags import config_from_args, guarded
from agents.cli.view_flags import add_view_settings, view_settings_from_args

__all__ = ["register", "exposure"]


def _loopback(host: str) -> bool:
    import ipaddress

    if host.lower() in ("localhost", "localhost.localdomain"):
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False  # a name, or "" (every address): reachable from elsewhere


def exposure(host: str, allow_goals: bool) -> str:
    """The warning for serving Foxglove on ``host`` ("" on loopback); raises ValueError for
    ``allow_goals`` beyond loopback. foxglove-sdk 0.30 authenticates no client (no token,
    no client certificate; ``tls_cert`` only encrypts), so anyone who reaches the port
    would set the robot's goal: goals stay on loopback, reached through ``ssh -L``."""
    if _loopback(host):
        return ""
    if allow_goals:
        raise ValueError(
            f"--allow-goals with --host {host}: anyone who reaches ws://{host} could set the "
            f"robot's goal, and the Foxglove SDK checks no token or client certificate. Serve "
            f"on 127.0.0.1 and forward it to the viewer's machine, which authenticates it: "
            f"ssh -L 8765:127.0.0.1:8765 THIS_HOST (then ws://127.0.0.1:8765 there)"
        )
    return (
        f"warning: view listens on {host}, beyond this machine: anyone who reaches the port "
        f"sees the camera, the pose and the plans (read-only; the SDK checks no client). "
        f"Serve on 127.0.0.1 and use ssh -L 8765:127.0.0.1:8765 THIS_HOST to keep it private"
    )


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``terresoro view``."""
    p = sub.add_parser(
        "view",
        parents=[parent],
        help="serve the robot live to Foxglove (WebSocket)",
        description="Serve what the bus carries to Foxglove over its WebSocket protocol, with "
        "Foxglove's well-known schemas: the camera image with markers, pose and plan drawn "
        "on it; a 3D scene (floor, obstacles, goal, the robot with its limbs curled or "
        "relaxed, planned, abandoned and measured paths); pose, supervisor and gait status "
        "for plots; events for the log panel. Open Foxglove, 'Open connection', 'Foxglove "
        "WebSocket', ws://HOST:PORT, and import the layout docs/foxglove-layout.json. Works "
        "beside `terresoro replay` too.",
    )
    p.add_argument("--port", type=int, help="WebSocket port (view.port, 8765; 0 = any free)")
    p.add_argument(
        "--host",
        help="address to listen on (view.host, 127.0.0.1; 0.0.0.0 lets other machines connect)",
    )
    p.add_argument(
        "--robots",
        metavar="ID[,ID...]",
        help="robots to show (default: --robot, r1); '*' shows every robot on the bus",
    )
    p.add_argument(
        "--allow-goals",
        action="store_true",
        default=None,
        help="(view.allow_goals) let Foxglove set goals: a point or pose published from the 3D panel "
        "(/clicked_point, /move_base_simple/goal or /<robot>/goal) becomes a goal on the bus",
    )
    add_view_settings(p)
    p.set_defaults(func=guarded(cmd_view))


def cmd_view(args: argparse.Namespace) -> int:
    import sys

    from agents.view.agent import ViewAgent, ViewOptions
    from common.agent_shell import run_agent
    from common.bus import BusError
    from common.keys import check_robot_id
    from common.lifecycle import install_stop_handlers

    cfg = config_from_args(args)
    if args.robots:
        robots = [r.strip() for r in args.robots.split(",") if r.strip()]
        for r in robots:
            if r != "*":
                check_robot_id(r)
    else:
        robots = [cfg.bus.robot]
    v = cfg.view
    host = v.host if args.host is None else args.host
    port = v.port if args.port is None else args.port
    allow_goals = v.allow_goals if args.allow_goals is None else True
    if not 0 <= port <= 65535:
        raise ValueError(f"--port {port}: must be in 0..65535")
    warning = exposure(host, allow_goals)
    if warning:
        print(f"terresoro view: {warning}", file=sys.stderr, flush=True)
    settings, projection = view_settings_from_args(args)
    options = ViewOptions(
        robots=robots,
        host=host,
        port=port,
        allow_goals=allow_goals,
        settings=settings,
        projection=projection,
    )
    stop = install_stop_handlers()

    def ready(agent):
        goals = "goals from Foxglove on" if allow_goals else "goals from Foxglove off"
        print(
            f"terresoro view: serving ws://{host}:{agent.port} for robot(s) "
            f"{', '.join(robots)} ({goals}); in Foxglove: Open connection > Foxglove "
            f"WebSocket > ws://{host}:{agent.port}",
            flush=True,
        )

    agent = ViewAgent(cfg, options)
    try:
        run_agent(agent, stop, on_ready=ready)
    except BusError:
        raise  # a RuntimeError too, but about the router, not the port
    except RuntimeError as e:  # the SDK could not bind the port
        raise OSError(f"cannot serve on {host}:{port}: {e}") from None
    status = agent.status()
    shown = sum(sum(c.values()) for c in status["shown"].values())
    print(
        f"terresoro view: stopped; {shown} bus messages shown, {status['malformed']} malformed "
        f"dropped, {status['refused']} client messages refused, {status['goals']} goals "
        "published",
        flush=True,
    )
    if status["malformed"] or status["refused"]:
        print(f"terresoro view: last refusal: {status['last_refusal'] or '-'}", file=sys.stderr)
    return 0
