"""The ``terresoro`` command: one subcommand per agent and tool.

Each agent contributes its subcommands through ``agents/<name>/cli.py``, a module that
imports nothing heavy at the top (argparse only), defining
``register(subparsers, parent_parser)``; heavy imports happen inside the command's function.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from agents.cli import bus_commands, topics_command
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


def version_text() -> str:
    """``terresoro 0.1.0 (commit 1a2b3c4, modified), zenoh 1.10.2, Python 3.11.2``: the
    commit when run from a git checkout, else the package version alone."""
    import importlib.metadata
    import platform
    import subprocess
    from pathlib import Path

    def dist(name: str) -> str:
        try:
            return importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            return "?"

    root = Path(__file__).resolve().parents[2]
    commit = ""
    if (root / ".git").exists():
        try:
            git = ["git", "-C", str(root)]
            run = {"capture_output": True, "text": True, "timeout": 5}
            commit = subprocess.run([*git, "rev-parse", "--short", "HEAD"], **run).stdout.strip()
            dirty = subprocess.run([*git, "status", "--porcelain", "-uno"], **run).stdout.strip()
            if commit and dirty:
                commit += ", modified"
        except (OSError, subprocess.SubprocessError):
            commit = ""
    where = f" (commit {commit})" if commit else ""
    return (
        f"terresoro {__version__}{where}, zenoh {dist('eclipse-zenoh')}, "
        f"Python {platform.python_version()}"
    )


class _VersionAction(argparse.Action):
    """``--version``, its text made only when asked (it runs git)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS, **kw):
        super().__init__(option_strings, dest=dest, default=default, nargs=0, **kw)

    def __call__(self, parser, namespace, values, option_string=None):
        print(version_text())
        parser.exit()


def build_parser() -> argparse.ArgumentParser:
    parent = shared_flags()
    parser = argparse.ArgumentParser(
        prog="terresoro",
        description="Distributed control stack for the TerreSoRo soft robot. "
        "Run `terresoro demo` for the whole closed loop on the simulator.",
    )
    parser.add_argument(
        "--version",
        action=_VersionAction,
        help="show the version, the zenoh version and the commit, and exit",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    bus_commands.register(sub, parent)
    topics_command.register(sub, parent)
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
