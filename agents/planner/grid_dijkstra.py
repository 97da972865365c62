"""Dijkstra on the grid of free cells, compiled when a C compiler is at hand (issue 25).

The cost-to-go's wavefront (:mod:`agents.planner.wavefront`) is Dijkstra's algorithm on the
8-connected graph of free cells. SciPy's ``csgraph.dijkstra`` needs that graph stored as a
sparse matrix (building it costs about a quarter of the search) and settles ~66k cells of a
shipped world in ~12 ms. :func:`grid_dijkstra` walks the same graph in place, in C
(``grid_dijkstra.c`` beside this file), in about a third of that, with no graph to build.

The distances are SciPy's, bit for bit: with positive edge weights the floating-point fixed
point ``d[v] = min_u (d[u] + w(u, v))`` is unique and both end on it, and the C code forms
every weight with the operations and rounding of :func:`agents.planner.wavefront.free_graph`
(it is compiled without fast-math or fused multiply-add). ``tests/unit/test_grid_dijkstra.py``
checks the equality on every shipped world, with and without slowness.

The library is compiled once per machine with the system's ``cc`` into the user's cache
(``$XDG_CACHE_HOME/terresoro``, else ``~/.cache/terresoro``, else the temporary folder),
named by the hash of the source, and loaded with ctypes. Where that fails (no compiler, a
read-only home) :func:`available` is False, :func:`why_not` says why, and the wavefront uses
SciPy, which gives the same plans more slowly. ``TERRESORO_NO_CC=1`` asks for SciPy.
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
import threading
from pathlib import Path

import numpy as np

__all__ = ["available", "grid_dijkstra", "why_not"]

_SOURCE = Path(__file__).with_suffix(".c")
_FLAGS = ["-O2", "-shared", "-fPIC", "-fno-fast-math", "-ffp-contract=off"]
_lock = threading.Lock()
_state: dict = {}  # "lib": the loaded library, or "why": why there is none


def _cache_dirs() -> list[Path]:
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return [Path(base) / "terresoro", Path(tempfile.gettempdir()) / f"terresoro-{os.getuid()}"]


def _compiler() -> str:
    """``$CC`` when set (and only it), else Python's own compiler, else ``cc``."""
    if os.environ.get("CC"):
        names = [os.environ["CC"].split()[0]]
    else:
        names = [(sysconfig.get_config_var("CC") or "cc").split()[0], "cc"]
    for name in names:
        if shutil.which(name):
            return name
    raise OSError(f"no C compiler ({' or '.join(repr(n) for n in names)} not on PATH)")


def _compile(target: Path) -> None:
    """Build the library at ``target`` (through a temporary file renamed into place, so that
    two processes compiling at once never load half a file)."""
    cc = _compiler()
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, suffix=".so")
    os.close(fd)
    try:
        run = subprocess.run(
            [cc, *_FLAGS, "-o", tmp, str(_SOURCE), "-lm"],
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


def _load():
    if os.environ.get("TERRESORO_NO_CC"):
        raise OSError("TERRESORO_NO_CC is set")
    digest = hashlib.sha256(_SOURCE.read_bytes() + " ".join(_FLAGS).encode()).hexdigest()[:16]
    tag = f"{sys.implementation.cache_tag}-{sysconfig.get_platform()}"
    name = f"grid_dijkstra-{digest}-{tag}.so"
    errors = []
    for folder in _cache_dirs():
        path = folder / name
        try:
            if not path.exists():
                _compile(path)
            lib = ctypes.CDLL(str(path))
        except (OSError, subprocess.SubprocessError) as exc:
            errors.append(f"{folder}: {exc}")
            continue
        fn = lib.grid_dijkstra
        fn.restype = ctypes.c_int
        ptr = ctypes.c_void_p
        fn.argtypes = [ptr, ptr, ctypes.c_int, ctypes.c_int, ctypes.c_int]
        fn.argtypes += [ctypes.c_double, ctypes.c_double, ptr, ptr, ptr]
        return fn
    raise OSError("; ".join(errors))


def _function():
    with _lock:
        if not _state:
            try:
                _state["lib"] = _load()
            except OSError as exc:
                _state["why"] = str(exc)
        return _state.get("lib")


def available() -> bool:
    """Whether the compiled Dijkstra can be used (compiled and loaded on first call)."""
    return _function() is not None


def why_not() -> str:
    """Why the compiled Dijkstra is not used ("" when it is)."""
    _function()
    return _state.get("why", "")


def grid_dijkstra(
    free: np.ndarray,
    source: tuple[int, int],
    straight: float,
    diagonal: float,
    slowness: np.ndarray | None = None,
) -> np.ndarray:
    """Shortest distances (H, W) from cell ``source`` over the 8-connected ``free`` cells:
    an edge weighs ``straight`` (a side's neighbour) or ``diagonal`` (a corner's), times
    the mean ``slowness`` of its two cells when given; inf where unreached (and everywhere
    when the source is occupied or off the grid). Raises OSError when not :func:`available`.
    """
    fn = _function()
    if fn is None:
        raise OSError(f"the compiled Dijkstra is not available: {why_not()}")
    h, w = free.shape
    # A border of cells that are not free around the grid: no neighbour test in C.
    cells = np.zeros((h + 2, w + 2), dtype=np.uint8)
    cells[1:-1, 1:-1] = free
    slow = None
    if slowness is not None:
        if np.shape(slowness) != free.shape:
            raise ValueError(
                f"slowness has shape {np.shape(slowness)}, the free cells {free.shape}"
            )
        slow = np.zeros((h + 2, w + 2))
        slow[1:-1, 1:-1] = slowness
    dist = np.empty((h + 2, w + 2))
    scratch = np.empty((2, (h + 2) * (w + 2)), dtype=np.intc)
    r, c = source
    src = (r + 1) * (w + 2) + c + 1 if (0 <= r < h and 0 <= c < w) else -1
    fn(
        cells.ctypes.data,
        None if slow is None else slow.ctypes.data,
        h + 2,
        w + 2,
        src,
        float(straight),
        float(diagonal),
        dist.ctypes.data,
        scratch[0].ctypes.data,
        scratch[1].ctypes.data,
    )
    return dist[1:-1, 1:-1].copy()
