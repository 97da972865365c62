"""Small C libraries of the planner, compiled on first use with the system's compiler and
loaded with ctypes (issue 25): the grid Dijkstra (:mod:`agents.planner.grid_dijkstra`) and
the excess time across surfaces (:mod:`agents.planner.excess_time`).

One way for both: the source beside its module, built with :data:`FLAGS` (no fast-math, no
fused multiply-add: the results must be NumPy's and SciPy's doubles bit for bit) into the
user's cache (``$XDG_CACHE_HOME/terresoro``, else ``~/.cache/terresoro``, else the temporary
folder), named by the hash of the source and the flags, through a temporary file renamed
into place (two processes compiling at once never load half a file).
``TERRESORO_NO_CC=1`` asks for the NumPy/SciPy path. Every failure is an OSError that says
why; the callers then fall back.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from pathlib import Path

__all__ = ["FLAGS", "cache_dirs", "compiler", "load"]

FLAGS = ["-O2", "-shared", "-fPIC", "-fno-fast-math", "-ffp-contract=off"]


def cache_dirs() -> list[Path]:
    """The folders tried in turn for the built libraries."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return [Path(base) / "terresoro", Path(tempfile.gettempdir()) / f"terresoro-{os.getuid()}"]


def compiler() -> str:
    """``$CC`` when set (and only it), else Python's own compiler, else ``cc``."""
    if os.environ.get("CC"):
        names = [os.environ["CC"].split()[0]]
    else:
        names = [(sysconfig.get_config_var("CC") or "cc").split()[0], "cc"]
    for name in names:
        if shutil.which(name):
            return name
    raise OSError(f"no C compiler ({' or '.join(repr(n) for n in names)} not on PATH)")


def _compile(source: Path, target: Path) -> None:
    cc = compiler()
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so")
    os.close(fd)
    try:
        run = subprocess.run(
            [cc, *FLAGS, "-o", tmp, str(source), "-lm"],
            capture_output=True,
            text=True,
            timeout=60,
        )
        if run.returncode != 0:
            raise OSError(f"{cc} failed: {run.stderr.strip()[:300]}")
        os.replace(tmp, target)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def load(source: Path, folders: list[Path] | None = None) -> ctypes.CDLL:
    """The library built from ``source`` (compiled into the first of ``folders``, default
    :func:`cache_dirs`, where it can be); OSError naming every folder's failure."""
    if os.environ.get("TERRESORO_NO_CC"):
        raise OSError("TERRESORO_NO_CC is set")
    digest = hashlib.sha256(source.read_bytes() + " ".join(FLAGS).encode()).hexdigest()[:16]
    tag = f"{sys.implementation.cache_tag}-{sysconfig.get_platform()}"
    name = f"{source.stem}-{digest}-{tag}.so"
    errors = []
    for folder in cache_dirs() if folders is None else folders:
        path = folder / name
        try:
            if not path.exists():
                _compile(source, path)
            return ctypes.CDLL(str(path))
        except (OSError, subprocess.SubprocessError) as exc:
            errors.append(f"{folder}: {exc}")
    raise OSError("; ".join(errors))
