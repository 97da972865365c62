"""Child processes for the applications that compose agents (demo, gait discovery, ``up``).

Each agent runs as ``python -m agents.cli ...`` in its own process group (session), with its
output in a log file, so that stopping it stops everything it started: SIGTERM to the
group first, SIGKILL to the group after a grace period. :class:`ProcessSet` stops its
processes in the reverse order of starting them and leaves no orphans, also on Ctrl-C.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

__all__ = ["Child", "ProcessSet", "free_port", "port_open", "ROOT"]

ROOT = Path(__file__).resolve().parents[1]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that nothing listens on right now."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def port_open(port: int, host: str = "127.0.0.1") -> bool:
    """Whether something accepts TCP connections on ``host:port`` now."""
    try:
        with socket.create_connection((host, port), timeout=0.2):
            return True
    except OSError:
        return False


@dataclass
class Child:
    """One agent process."""

    name: str
    argv: list[str]
    proc: subprocess.Popen
    log_path: Path

    def alive(self) -> bool:
        return self.proc.poll() is None

    def tail(self, n: int = 15) -> str:
        """The last ``n`` lines of its output (for error messages)."""
        try:
            lines = self.log_path.read_text(encoding="utf-8", errors="replace").splitlines()
        except OSError:
            return ""
        return "\n".join(lines[-n:])


class ProcessSet:
    """Agents started by a tool; :meth:`stop_all` ends them all (also from ``finally``)."""

    def __init__(self, log_dir: Path, env: dict | None = None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.children: list[Child] = []
        self.env = dict(os.environ if env is None else env)
        # Children must find this checkout's packages whatever the caller's cwd is.
        self.env["PYTHONPATH"] = str(ROOT) + os.pathsep + self.env.get("PYTHONPATH", "")
        self.env.setdefault("PYTHONUNBUFFERED", "1")

    def start(self, name: str, *args: str, append: bool = False, cwd: Path | None = None) -> Child:
        """Start ``terresoro ARGS`` as agent ``name`` in its own process group.

        Its output goes to ``LOG_DIR/NAME.log`` (``append``: after what is there, as a
        restarted agent's does). The child gets SIGTERM if this process dies, even by
        SIGKILL, so nothing is orphaned.
        """
        argv = [sys.executable, "-m", "agents.cli", *args]
        log_path = self.log_dir / f"{name}.log"
        log = open(log_path, "a" if append else "w", encoding="utf-8")  # noqa: SIM115
        try:
            proc = subprocess.Popen(
                argv,
                cwd=cwd or ROOT,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        finally:
            log.close()
        child = Child(name, argv, proc, log_path)
        self.children = [c for c in self.children if c.name != name] + [child]
        return child

    def dead(self) -> list[Child]:
        """Children that have exited."""
        return [c for c in self.children if not c.alive()]

    def stop(self, child: Child, grace: float = 5.0, *, signalled: bool = False) -> int | None:
        """SIGTERM the child's group (unless ``signalled`` already: a second SIGTERM means
        "exit at once" to our agents), SIGKILL it after ``grace`` s; its exit code."""
        p = child.proc
        if p.poll() is None:
            if not signalled:
                _signal_group(p, signal.SIGTERM)
            try:
                p.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                pass
        # The group may hold grandchildren even when the leader has exited.
        _signal_group(p, signal.SIGKILL)
        try:
            p.wait(timeout=5.0)
        except subprocess.TimeoutExpired:
            pass
        return p.returncode

    def stop_all(self, grace: float = 5.0, last=("recorder", "router")) -> dict[str, int | None]:
        """Stop every child; their exit codes by name.

        The children named in ``last`` are stopped afterwards, in that order (the recorder
        keeps recording while the others wind down; the router goes last). The others get
        SIGTERM together so they wind down in parallel.
        """
        codes: dict[str, int | None] = {}
        first = [c for c in reversed(self.children) if c.name not in last]
        for c in first:
            if c.alive():
                _signal_group(c.proc, signal.SIGTERM)
        deadline = time.monotonic() + grace
        for c in first:
            codes[c.name] = self.stop(
                c, grace=max(deadline - time.monotonic(), 0.1), signalled=True
            )
        for name in last:
            for c in self.children:
                if c.name == name:
                    codes[c.name] = self.stop(c, grace=grace)
        return codes


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the parent dies (Linux prctl)."""
    try:
        import ctypes

        pr_set_pdeathsig = 1
        ctypes.CDLL("libc.so.6", use_errno=True).prctl(pr_set_pdeathsig, signal.SIGTERM)
    except (OSError, AttributeError):
        pass  # not Linux/glibc: the stop handlers still stop every child


def _signal_group(p: subprocess.Popen, sig: int) -> None:
    try:
        os.killpg(p.pid, sig)  # start_new_session: the group id is the child's pid
    except (ProcessLookupError, PermissionError):
        pass
