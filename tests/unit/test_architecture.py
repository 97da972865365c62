"""The house's import rules (docs/architecture.md), checked on every module's imports.

Every ``.py`` file of the tree is parsed with :mod:`ast`; every ``import`` counts, at the
top of a module or inside a function (the agents' ``cli.py`` import their heavy modules
inside the command), and relative imports are resolved to the module they name. The rules:

- ``common/`` imports no ``agents`` and no ``adapters``: it is the shared language;
- ``adapters/`` imports no ``agents``: an adapter translates ``common``'s messages;
- no agent (camera, planner, actuator, recorder, sim, view) imports another agent or an
  application; ``agents/cli`` (plumbing) and ``common`` are theirs to use;
- nothing imports ``tests``, and only the tests (and the benchmarks listed below) import
  the tests' helpers, ``support``;
- under ``agents/`` and ``adapters/`` only the modules of :data:`ZENOH_ALLOWED` import
  ``zenoh``: algorithms know nothing of the middleware;
- ``examples/`` import nothing of the project: only the standard library, zenoh, msgpack,
  mcap and matplotlib, what a user's script has.

The checker runs on today's tree and on small synthetic trees that break each rule once.
"""

from __future__ import annotations

import ast
import sys
from dataclasses import dataclass
from pathlib import Path

from support import ROOT

AGENTS = ("camera", "planner", "actuator", "recorder", "sim", "view")
APPLICATIONS = ("demo", "evaluation", "deployment", "gaits")

# The modules under agents/ and adapters/ that import zenoh today, and why each may. Only an
# agent.py, a cli.py or a bus shell documented as one (a module whose job is wiring
# functions to the bus) may join this list, with its reason; an algorithm module never does:
# it gets decoded messages from its shell. Everything else on the bus goes through
# common.bus (the tours, characterization, discovery and the demo included).
ZENOH_ALLOWED = {
    # The recorder's bus shell subscribes with raw Zenoh sessions so that it writes every
    # sample as it came (key and payload bytes, undecoded) and tells a Zenoh error on a
    # closing session from a fault of its own.
    "agents/recorder/agent.py",
}

# Benchmarks that reuse the tests' helpers: they measure what those helpers set up.
SUPPORT_ALLOWED = {
    "benchmarks/localize.py",  # the occlusion scenes of tests/support/camera_scenes.py
    "benchmarks/network.py",  # the network hosts of tests/support/netlab.py (the fault test)
    "benchmarks/record.py",  # a real router process (support.RouterProcess)
    # the two-surface closed loop of tests/support/surface_loop.py (the supervisor's tests)
    "benchmarks/surface_tracking.py",
}

# What an example may import besides the standard library: what a user's script has.
EXAMPLE_IMPORTS = {"zenoh", "msgpack", "mcap", "matplotlib"}

SKIP_DIRS = {".git", ".venv", "node_modules", "build", "__pycache__", ".pytest_cache"}


@dataclass(frozen=True)
class Import:
    """One imported module name (``from a import b`` gives ``a`` and ``a.b``)."""

    path: str  # the importing file, relative to the tree's root, with /
    line: int
    module: str


@dataclass(frozen=True)
class Violation:
    imp: Import
    rule: str

    def __str__(self) -> str:
        return f"{self.imp.path}:{self.imp.line} imports {self.imp.module}: {self.rule}"


def python_files(root: Path) -> list[Path]:
    """Every .py file under ``root``, outside virtualenvs, caches and node_modules."""
    return sorted(
        p for p in root.rglob("*.py") if not SKIP_DIRS.intersection(p.relative_to(root).parts[:-1])
    )


def _package(rel: Path) -> list[str]:
    """The package a file's relative imports start from (``a/b/c.py`` and ``a/b/__init__.py``:
    ``a.b``)."""
    return list(rel.parts[:-1])


def imports_of(path: Path, root: Path) -> list[Import]:
    """Every module ``path`` imports, anywhere in it, relative imports resolved."""
    rel = path.relative_to(root)
    name = rel.as_posix()
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    out: list[Import] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.extend(Import(name, node.lineno, a.name) for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                pkg = _package(rel)
                base = pkg[: len(pkg) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            if module:
                out.append(Import(name, node.lineno, module))
            out.extend(
                Import(name, node.lineno, f"{module}.{a.name}" if module else a.name)
                for a in node.names
                if a.name != "*"
            )
    return out


def _room(path: str) -> str:
    """The room a file lives in: ``common``, ``adapters``, ``agents/<name>``, ``tests``, ..."""
    parts = path.split("/")
    if parts[0] == "agents" and len(parts) > 2:
        return f"agents/{parts[1]}"
    return parts[0]


def _target(module: str) -> str:
    """The room an imported module belongs to (``agents.camera.localizer``: ``agents/camera``)."""
    parts = module.split(".")
    if parts[0] == "agents" and len(parts) > 1:
        return f"agents/{parts[1]}"
    return parts[0]


def _rule(imp: Import) -> str | None:
    """The rule ``imp`` breaks, or None."""
    room, target, top = _room(imp.path), _target(imp.module), imp.module.split(".")[0]
    if top == "tests":
        return "nothing imports tests"
    if top == "support" and room != "tests" and imp.path not in SUPPORT_ALLOWED:
        return "only the tests import their helpers (support)"
    if room == "common" and top in ("agents", "adapters"):
        return "common imports no agent and no adapter"
    if room == "adapters" and top == "agents":
        return "adapters import no agent"
    if room.startswith("agents/") and room.split("/")[1] in AGENTS:
        others = {f"agents/{a}" for a in AGENTS + APPLICATIONS} - {room}
        if target in others:
            return "an agent imports no other agent and no application"
    if room in ("adapters", "agents") or room.startswith("agents/"):
        if top == "zenoh" and imp.path not in ZENOH_ALLOWED:
            return "algorithms know nothing of Zenoh (a bus shell may: ZENOH_ALLOWED)"
    if room == "examples" and top not in EXAMPLE_IMPORTS and top not in sys.stdlib_module_names:
        return f"examples import only the standard library and {sorted(EXAMPLE_IMPORTS)}"
    return None


def violations(root: Path) -> list[Violation]:
    """Every import under ``root`` that breaks a rule."""
    out = []
    for path in python_files(root):
        for imp in imports_of(path, root):
            rule = _rule(imp)
            if rule:
                out.append(Violation(imp, rule))
    return out


def test_the_tree_keeps_the_rules():
    found = violations(ROOT)
    assert not found, "\n".join(map(str, found))


def test_the_checker_sees_every_module_and_nested_imports():
    files = {p.relative_to(ROOT).as_posix() for p in python_files(ROOT)}
    assert {"common/bus.py", "agents/cli/__init__.py", "examples/send_goal.py"} <= files
    assert not any("node_modules" in f or f.startswith(".venv/") for f in files)
    # agents/gaits/tour.py imports the bus inside its command function, not at the top.
    tour = imports_of(ROOT / "agents/gaits/tour.py", ROOT)
    assert any(i.module == "common.bus" for i in tour)
    # The allowed set is exactly today's: no stale entry.
    zenoh_users = {
        i.path
        for p in python_files(ROOT)
        if p.relative_to(ROOT).parts[0] in ("agents", "adapters")
        for i in imports_of(p, ROOT)
        if i.module.split(".")[0] == "zenoh"
    }
    assert zenoh_users == ZENOH_ALLOWED


def _tree(root: Path, files: dict[str, str]) -> Path:
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
    return root


CLEAN = {
    "common/__init__.py": "",
    "common/se2.py": "import math\nimport numpy\n",
    "adapters/__init__.py": "",
    "adapters/foxglove/scene.py": "from common import se2\n",
    "agents/__init__.py": "",
    "agents/cli/flags.py": "import argparse\nfrom common.bus import BusConfig\n",
    "agents/camera/__init__.py": "",
    "agents/camera/localizer.py": "from . import rigid\nfrom common.se2 import compose\n",
    "agents/camera/agent.py": "from agents.camera.localizer import Localizer\n",
    "agents/camera/cli.py": "def run():\n    from agents.cli.flags import config\n",
    "agents/recorder/agent.py": "import zenoh\n",
    "agents/evaluation/evaluate.py": "from agents.camera import localizer\nimport agents.sim\n",
    "tests/support/__init__.py": "",
    "tests/unit/test_x.py": "from support import ROOT\nfrom agents.planner import lattice\n",
    "benchmarks/network.py": "from support.netlab import NetLab\n",
    "examples/follow.py": "import argparse\nimport msgpack\nimport zenoh\n",
}


def test_a_clean_tree_passes(tmp_path):
    assert violations(_tree(tmp_path, CLEAN)) == []


BROKEN = [
    ("common/world.py", "from agents.planner.costmap import CostMap\n", "common imports no agent"),
    ("common/figures.py", "def f():\n    import adapters.foxglove\n", "common imports no agent"),
    ("adapters/foxglove/status.py", "from agents.view import agent\n", "adapters import no agent"),
    ("agents/camera/agent.py", "from agents import planner\n", "no other agent"),
    ("agents/sim/body.py", "def f():\n    from agents.actuator.emulator import E\n", "no other"),
    ("agents/planner/plan.py", "import agents.recorder.log_reader as r\n", "no other agent"),
    ("agents/planner/draw.py", "from agents.demo.demo import run\n", "no application"),
    ("agents/actuator/bridge.py", "from ..sim import body\n", "no other agent"),
    ("agents/planner/lattice.py", "def f():\n    import zenoh\n", "know nothing of Zenoh"),
    ("agents/camera/localizer.py", "from zenoh import Config\n", "know nothing of Zenoh"),
    ("agents/gaits/tour.py", "import zenoh\n", "know nothing of Zenoh"),
    ("adapters/foxglove/image.py", "import zenoh.handlers\n", "know nothing of Zenoh"),
    ("agents/demo/demo.py", "from tests.support import wait_until\n", "nothing imports tests"),
    ("benchmarks/plan.py", "import tests.unit\n", "nothing imports tests"),
    ("agents/view/agent.py", "from support import ROOT\n", "only the tests import"),
    ("benchmarks/sim.py", "from support.netlab import NetLab\n", "only the tests import"),
    ("examples/plot.py", "import numpy\n", "examples import only"),
    ("examples/goal.py", "def main():\n    from common.messages import Goal\n", "examples"),
    ("examples/pose.py", "from agents.cli.flags import shared_flags\n", "examples import only"),
]


def test_the_checker_catches_each_broken_rule(tmp_path):
    for i, (name, text, rule) in enumerate(BROKEN):
        root = _tree(tmp_path / str(i), {**CLEAN, name: text})
        found = violations(root)
        assert {v.imp.path for v in found} == {name}, (name, [str(v) for v in found])
        assert all(rule in v.rule for v in found), (name, [v.rule for v in found])


def test_relative_imports_resolve_to_the_module_they_name(tmp_path):
    root = _tree(
        tmp_path,
        {
            "agents/camera/__init__.py": "from . import agent\n",
            "agents/camera/agent.py": "from .localizer import L\nfrom .. import planner\n",
        },
    )
    names = {i.module for i in imports_of(root / "agents/camera/agent.py", root)}
    assert names == {
        "agents.camera.localizer",
        "agents.camera.localizer.L",
        "agents",
        "agents.planner",
    }
    init = {i.module for i in imports_of(root / "agents/camera/__init__.py", root)}
    assert init == {"agents.camera", "agents.camera.agent"}
