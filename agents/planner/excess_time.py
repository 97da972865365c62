"""The excess time of an expansion's candidates across surfaces, compiled when a C compiler is
at hand (issue 25).

Across surfaces a candidate is ranked by ``C_go`` plus the time its translation loses on
cells slower than the one it starts from (:func:`agents.planner.expansion._excess`): per
candidate ``(n_R, i, n_T)`` the sum over its samples of ``ds (s_cell - s_start)+``, summed in
sample order. NumPy's ``cumsum`` runs that sum at about 4 ns a sample (each addition waits
on the one before), ~6 us of the ~10 us an expansion near a slower surface spent on it, and
the slow-carpet re-plans of world2 and world4 pay it on most of their expansions.
:func:`excess_time` (``excess_time.c`` beside this file) sums four rows side by side in one
call, with every difference, product and sum rounded as NumPy rounds it: the same doubles
bit for bit (``tests/unit/test_excess_time.py`` checks it against the NumPy sum, and
``benchmarks/plan_fingerprint.py --check`` the plans).

The library is built as the compiled Dijkstra's is (:mod:`agents.planner.c_library`: the
system's ``cc``, the user's cache, named by the source's hash, ``TERRESORO_NO_CC=1`` asks
for NumPy); where it cannot be, :func:`available` is False and the expansion sums with
NumPy, which gives the same plans more slowly.
"""

from __future__ import annotations

import ctypes
import functools
import threading
from pathlib import Path

import numpy as np

from agents.planner import c_library

__all__ = ["available", "excess_time", "why_not"]

_SOURCE = Path(__file__).with_suffix(".c")
_lock = threading.Lock()
_state: dict = {}  # "fn": the loaded function, or "why": why there is none


def _load():
    lib = c_library.load(_SOURCE)
    fn, at = lib.excess_time, lib.excess_time_at
    fn.restype = at.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_void_p, ctypes.c_double]
    at.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
    return fn, at


def _function():
    with _lock:
        if not _state:
            try:
                _state["fn"] = _load()
            except OSError as exc:
                _state["why"] = str(exc)
        return _state.get("fn")


def available() -> bool:
    """Whether the compiled sum can be used (compiled and loaded on first call)."""
    return _function() is not None


def why_not() -> str:
    """Why the compiled sum is not used ("" when it is)."""
    _function()
    return _state.get("why", "")


class _Args(ctypes.Structure):
    """``struct excess_args`` of ``excess_time.c``."""

    _fields_ = [
        ("cells", ctypes.c_void_p),
        ("level_of", ctypes.c_void_p),
        ("levels", ctypes.c_void_p),
        ("nlevels", ctypes.c_int),
        ("ds", ctypes.c_void_p),
        ("out", ctypes.c_void_p),
        ("rows", ctypes.c_int),
        ("n", ctypes.c_int),
        ("step", ctypes.c_int),
        ("near", ctypes.c_void_p),
        ("ox", ctypes.c_double),
        ("oy", ctypes.c_double),
        ("res", ctypes.c_double),
        ("w", ctypes.c_int),
        ("h", ctypes.c_int),
    ]


MAX_LEVELS = 256  # a cell's level is one byte


def levels_of(slow: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """(levels, level_of): the distinct values of ``slow`` in increasing order and, per
    element, the index of its own (``uint8``), so that ``levels[level_of]`` is ``slow``
    exactly; None with more than :data:`MAX_LEVELS` values (or a NaN)."""
    slow = np.asarray(slow, dtype=float)
    levels = np.unique(slow)
    if len(levels) > MAX_LEVELS or np.isnan(levels).any():
        return None
    level_of = np.zeros(slow.shape, dtype=np.uint8)
    for v in levels[:-1]:  # the number of levels below each value: its own index
        level_of += slow > v
    return levels, level_of


class ExcessTime:
    """The compiled sum for one slowness table, as :func:`levels_of` (``levels``, and
    ``level_of`` per padded cell), and one lattice table's sample distances ``ds`` (rows of
    samples, every ``step``-th the end of a cycle), reading cell indices from and writing
    sums to memory given once (:meth:`bind`): a call passes only ``s0``, since each
    ``ctypes.data`` costs about a microsecond and each argument ctypes converts ~0.05 us,
    against ~1.5 us for the sums of a whole expansion."""

    def __init__(self, levels: np.ndarray, level_of: np.ndarray, ds: np.ndarray, step: int):
        fn = _function()
        if fn is None:
            raise OSError(f"the compiled excess time is not available: {why_not()}")
        self._fn = fn
        # kept alive with their addresses
        self._levels = np.ascontiguousarray(levels, dtype=float)
        self._level_of = np.ascontiguousarray(level_of, dtype=np.uint8).ravel()
        if not 1 <= len(self._levels) <= MAX_LEVELS:
            raise ValueError(f"{len(self._levels)} slowness levels (1 to {MAX_LEVELS})")
        self._ds = np.ascontiguousarray(ds, dtype=float)
        self.rows = int(np.prod(ds.shape[:-1]))
        self.n = int(ds.shape[-1])
        self.step = int(step)
        if self.step < 1 or self.n % self.step:
            raise ValueError(
                f"{self.n} samples a row is not a whole number of {step}-sample cycles"
            )
        self.shape = ds.shape[:-1] + (self.n // self.step,)  # of the sums
        self.cells = self._level_of.size  # a cell index must be below this

    def bind(self, cells: np.ndarray, offset: int, out: np.ndarray, grid=None):
        """A function that sums the rows whose flat cell indices are ``cells[offset:]``
        (``intp``, C order, ``ds``'s size, each below :attr:`cells`) into ``out``
        (:attr:`shape`); ``cells`` is read at each call. Without ``grid`` it takes ``s0``
        and returns whether some term is not 0 (else the sums are zeros). With ``grid`` = (near, ox, oy, res, w, h), the padded grid's table
        of whether a slower cell is within the samples' reach and the grid's origin, cell
        size and shape, it takes the expansion's position ``(gx, gy)``, reads ``s0`` at
        its cell and returns the number of rows with a term that is not 0, or -1, summing
        nothing, where no slower cell is near (the cell as
        :func:`agents.planner.expansion._excess` finds it), or -2 for a position that is
        not a number. The function keeps the arrays alive."""
        if cells.dtype != np.intp or not cells.flags.c_contiguous:
            raise ValueError("cells must be a C-contiguous intp array")
        if cells.size - offset != self.rows * self.n:
            raise ValueError(f"{cells.size - offset} cells for {self.rows * self.n} samples")
        if out.shape != self.shape or out.dtype != float or not out.flags.c_contiguous:
            raise ValueError(f"out must be C-contiguous doubles of shape {self.shape}")
        near, geometry = None, (0.0, 0.0, 1.0, 0, 0)
        if grid is not None:
            near, *geometry = grid
            near = np.ascontiguousarray(near, dtype=np.bool_).ravel()
            w, h = int(geometry[3]), int(geometry[4])
            if near.size != self.cells or near.size != (w + 2) * (h + 2):
                raise ValueError(f"near has {near.size} cells for a padded {h} x {w} grid")
        args = _Args(
            cells.ctypes.data + offset * cells.itemsize,
            self._level_of.ctypes.data,
            self._levels.ctypes.data,
            len(self._levels),
            self._ds.ctypes.data,
            out.ctypes.data,
            self.rows,
            self.n,
            self.step,
            None if near is None else near.ctypes.data,
            *geometry,
        )
        at = ctypes.addressof(args)
        keep = (self, cells, out, args, near)
        fn, fn_at = self._fn
        if grid is None:

            def call(s0: float, _keep=keep) -> bool:
                return fn(at, s0) > 0

            return call

        call_at = functools.partial(fn_at, at)  # no Python frame: ~0.1 us less a call
        call_at.keep = keep  # the struct and the arrays it points to live as long as it
        return call_at


def excess_time(cells: np.ndarray, slow: np.ndarray, s0: float, ds: np.ndarray, step: int):
    """Per row of ``cells`` (flat indices into ``slow``, shape ``ds.shape``) the running sum
    of ``max(slow[cells] - s0, 0) * ds`` at every ``step``-th sample: the same doubles as
    ``np.cumsum(np.maximum(slow[cells] - s0, 0) * ds, axis=-1)[..., step-1::step]``
    (checks its arguments; the planner binds :class:`ExcessTime` itself)."""
    lv = levels_of(slow)
    if lv is None:
        raise ValueError(f"slowness has more than {MAX_LEVELS} distinct values (or a NaN)")
    kernel = ExcessTime(*lv, ds, step)
    cells = np.ascontiguousarray(cells, dtype=np.intp)
    if cells.shape != np.shape(ds):
        raise ValueError(f"cells have shape {cells.shape}, the distances {np.shape(ds)}")
    if cells.size and (cells.min() < 0 or cells.max() >= kernel.cells):
        raise ValueError(f"a cell index is outside the slowness table of {kernel.cells}")
    out = np.empty(kernel.shape)
    kernel.bind(cells.ravel(), 0, out)(float(s0))
    return out
