"""The ``terresoro`` command: one subcommand per agent and tool.

Each agent contributes its subcommands through ``agents/<name>/cli.py``, a module that
imports nothing heavy at the top (argparse only), defining
``register(subparsers, parent_parser)``; heavy imports happen inside the command's function.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from common import __version__, commands
from common.cliflags import shared_flags

# Agents' command modules, registered when present.
AGENT_COMMAND_MODULES = (
    "agents.camera.cli",
    "agents.planner.cli",
    "agents.actuator.cli",
    "agents.recorder.cli",
    "agents.sim.cli",
    "agents.tools.cli",
)


def build_parser() -> argparse.ArgumentParser:
    parent = shared_flags()
    parser = argparse.ArgumentParser(
        prog="terresoro",
        description="Distributed control stack for the TerreSoRo soft robot. "
        "Run `terresoro demo` for the whole closed loop on the simulator.",
    )
    parser.add_argument("--version", action="version", version=f"terresoro {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    commands.register(sub, parent)
    for name in AGENT_COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name == name:  # that agent has no commands yet
                continue
            raise
        module.register(sub, parent)
    if "demo" not in sub.choices:
        p = sub.add_parser("demo", parents=[parent], help="(not available yet) closed-loop demo")
        p.set_defaults(func=_demo_missing)
    return parser


def _demo_missing(args: argparse.Namespace) -> int:
    """Stand-in until the simulator lands: start a router, say honestly what is missing."""
    import time

    from common.bus import BusConfig, open_session

    port_ep = "tcp/127.0.0.1:7447"
    try:
        session = open_session(BusConfig(mode="router", listen=[port_ep]))
    except Exception as e:
        print(f"terresoro demo: could not start the router on {port_ep}: {e}", file=sys.stderr)
        return 1
    print(f"terresoro demo: router running on {port_ep}")
    time.sleep(1.0)
    session.close()
    print(
        "terresoro demo: the simulator and the closed-loop demo are not built yet "
        "(issue 7: agents/sim). Present now: "
        + ", ".join(sorted(build_parser()._subparsers._group_actions[0].choices))
    )
    return 1


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
