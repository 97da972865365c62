"""The flags every command shares, and how they become a configuration.

``--connect``, ``--listen``, ``--mode``, ``--robot`` and ``--wait`` override the ``[bus]``
section; ``--config`` names the TOML file; ``--set section.key=value`` overrides any key.
"""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable
from pathlib import Path

from common.bus import BusConfig, BusError
from common.config import Config, ConfigError, load_config
from common.lifecycle import Interrupted

__all__ = [
    "shared_flags",
    "config_from_args",
    "bus_config_from_args",
    "guarded",
    "robot_flags",
    "robot_overrides",
]


def shared_flags() -> argparse.ArgumentParser:
    """A parent parser with the shared flags (pass as ``parents=[...]``)."""
    p = argparse.ArgumentParser(add_help=False)
    g = p.add_argument_group("bus and configuration (shared by every command)")
    g.add_argument(
        "--connect",
        action="append",
        metavar="ENDPOINT",
        help="Zenoh endpoint to connect to, repeatable (default tcp/127.0.0.1:7447)",
    )
    g.add_argument(
        "--listen", action="append", metavar="ENDPOINT", help="Zenoh endpoint to listen on"
    )
    g.add_argument("--mode", choices=["client", "peer", "router"], help="Zenoh mode (client)")
    g.add_argument("--robot", help="robot id in every key (default r1)")
    g.add_argument(
        "--robot-kind",
        metavar="NAME|FILE",
        help="robot description: terresoro4 (the paper's, default), terresoro3, or a file "
        "([robot] kind)",
    )
    g.add_argument(
        "--config",
        metavar="FILE",
        help="TOML configuration (default $TERRESORO_CONFIG, else ./terresoro.toml)",
    )
    g.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override one configuration key, repeatable",
    )
    g.add_argument(
        "--wait", action="store_true", help="wait for the router instead of failing at once"
    )
    return p


def config_from_args(args: argparse.Namespace) -> Config:
    """The effective configuration: file, then ``--set``, then the bus flags."""
    cfg = load_config(getattr(args, "config", None), getattr(args, "set", None) or [])
    if getattr(args, "connect", None):
        cfg.bus.connect = list(args.connect)
    if getattr(args, "listen", None):
        cfg.bus.listen = list(args.listen)
    if getattr(args, "mode", None):
        cfg.bus.mode = args.mode
    if getattr(args, "robot", None):
        cfg.bus.robot = args.robot
    if getattr(args, "robot_kind", None):
        cfg.robot.kind = args.robot_kind
        cfg.robot.check()
    if getattr(args, "wait", False):
        cfg.bus.wait = True
    return cfg


def bus_config_from_args(args: argparse.Namespace) -> BusConfig:
    return BusConfig.from_section(config_from_args(args).bus)


def guarded(func: Callable[[argparse.Namespace], int]) -> Callable[[argparse.Namespace], int]:
    """Turn configuration and bus errors into one clear line on stderr and exit code 2."""

    def run(args: argparse.Namespace) -> int:
        try:
            return func(args) or 0
        except (ConfigError, BusError, ValueError, OSError) as e:
            # Expected failures (bad file, bad value, no router) read as one line;
            # TERRESORO_DEBUG=1 shows where they came from.
            if os.environ.get("TERRESORO_DEBUG"):
                traceback.print_exc()
            name = getattr(args, "command", "") or ""
            print(f"terresoro {name}: error: {e}".replace("  ", " "), file=sys.stderr)
            return 2
        except Interrupted as e:
            # Stopped before it started (SIGTERM/SIGINT while waiting for the router).
            name = getattr(args, "command", "") or ""
            print(f"terresoro {name}: stopped while {e.what or 'starting'}", file=sys.stderr)
            return e.exit_code
        except KeyboardInterrupt:
            return 130

    run.__name__ = func.__name__
    run.__doc__ = func.__doc__
    return run


def robot_flags(p: argparse.ArgumentParser) -> None:
    """``--robot-model`` and ``--gaits``, shared by demo and eval (see robot_overrides)."""
    p.add_argument(
        "--robot-model",
        metavar="MODEL",
        help="simulated robot: default, a model file, or a variant (variant:SEED, lopsided, "
        "slippery) ([sim] model)",
    )
    p.add_argument("--gaits", metavar="LIB", help="gait library name or file ([planner] gaits)")


def robot_overrides(args: argparse.Namespace) -> list[str]:
    """``--robot-model`` and ``--gaits`` as ``--set`` overrides (the demo passes them on to
    every agent it starts)."""
    out = []
    for key, value in (("sim.model", args.robot_model), ("planner.gaits", args.gaits)):
        if value:
            # A relative file means the same file to agents started elsewhere.
            out.append(f"{key}={Path(value).resolve() if Path(value).is_file() else value}")
    return out
