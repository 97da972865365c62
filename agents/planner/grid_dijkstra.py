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
named by the hash of the source, and loaded with ctypes (:mod:`agents.planner.c_library`). Where that fails (no compiler, a
read-only home) :func:`available` is False, :func:`why_not` says why, and the wavefront uses
SciPy, which gives the same plans more slowly. ``TERRESORO_NO_CC=1`` asks for SciPy.
"""

from __future__ import annotations

import ctypes
import threading
from pathlib import Path

import numpy as np

from agents.planner import c_library

__all__ = ["available", "grid_dijkstra", "why_not"]

_SOURCE = Path(__file__).with_suffix(".c")
_lock = threading.Lock()
_state: dict = {}  # "lib": the loaded library, or "why": why there is none
_cache_dirs = c_library.cache_dirs  # where the library is built (a test points it elsewhere)


def _load():
    lib = c_library.load(_SOURCE, _cache_dirs())
    fn = lib.grid_dijkstra
    fn.restype = ctypes.c_int
    ptr = ctypes.c_void_p
    fn.argtypes = [ptr, ptr, ctypes.c_int, ctypes.c_int, ctypes.c_int]
    fn.argtypes += [ctypes.c_double, ctypes.c_double, ptr, ptr, ptr]
    return fn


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
