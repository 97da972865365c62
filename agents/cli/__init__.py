"""The ``terresoro`` command: one subcommand per agent and tool.

Each agent contributes its subcommands through ``agents/<name>/cli.py``, a module that
imports nothing heavy at the top (argparse only), defining
``register(subparsers, parent_parser)``; heavy imports happen inside the command's function.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from agents.cli import bus_commands
from agents.cli.flags import shared_flags
from common import __version__

# Each agent's command module (argparse only at import; heavy imports inside commands).
AGENT_COMMAND_MODULES = (
    "agents.camera.cli",
    "agents.planner.cli",
    "agents.actuator.cli",
    "agents.recorder.cli",
    "agents.sim.cli",
    "agents.demo.cli",
    "agents.evaluation.cli",
    "agents.gaits.cli",
    "agents.deployment.cli",
    "agents.view.cli",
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
    bus_commands.register(sub, parent)
    for name in AGENT_COMMAND_MODULES:
        importlib.import_module(name).register(sub, parent)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
