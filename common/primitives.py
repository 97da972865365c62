"""Motion-primitive statistics: the learned edge weights of the state digraph.

Paper, Sec. "Gait Synthesis": the N_s = 2^N robot states (16 for the paper's four limbs, 8
for the three-limb sibling) are the vertices of a complete digraph whose m = N_s(N_s - 1)
directed edges e_i = (i -> j) (240, or 56) are the motion primitives; each edge weight is
the motion it causes, ``w_i = N(mu_i, Sigma_i)`` with ``mu_i = (p_i, theta_i)`` measured in
the body frame of the edge's initial state. This module holds that table as learned from
Euler tours (``terresoro gaits learn``) and read by the gait synthesizer.

Units and frame, everywhere in this module: SI (dx m, dy m, dtheta rad), world frame
conventions (x right, y up, theta counter-clockwise). The reference file
``motion_primitives.npz`` is in cm and image axes (y down); :func:`load_reference_npz`
converts it: cm -> m, and the mirror (dx, dy, dtheta) -> (dx, -dy, -dtheta).

File format (``.json``): the same document that ``terresoro gaits learn --json`` prints::

    {"format": "terresoro-primitives", "version": 1,
     "states": 8, "robot": "terresoro3", "surface": "carpet",
     "edges": [{"from": i, "to": j, "mean": [dx, dy, dtheta], "cov": 3x3, "n": k}, ...],
     "trials": [{"source": "...", "used": true, "reason": ""}, ...],
     "provenance": {...}}

``states`` (N_s), ``robot`` and ``surface`` are written only when they differ from the
paper's robot (16 states, ``terresoro4``, no surface named), so four-limb files read and write
exactly as before. An edge that was never measured is left out of ``edges`` (``n == 0`` in
memory, mean NaN).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = [
    "PrimitivesError",
    "n_edges",
    "states_of_edges",
    "Primitives",
    "N_STATES",
    "N_EDGES",
    "edge_label",
    "edge_of",
    "load_primitives",
    "load_reference_npz",
]

N_STATES = 16  # the paper's robot (4 limbs); a table of another robot carries its own
N_EDGES = N_STATES * (N_STATES - 1)  # 240
FORMAT = "terresoro-primitives"
DEFAULT_ROBOT = "terresoro4"


def n_edges(n_states: int = N_STATES) -> int:
    """m = N_s (N_s - 1), the edges of the complete digraph of ``n_states`` states."""
    return n_states * (n_states - 1)


def states_of_edges(m: int) -> int:
    """N_s from m = N_s (N_s - 1); raises for a count no digraph has."""
    n = int(round((1 + math.sqrt(1 + 4 * m)) / 2))
    if n < 2 or n * (n - 1) != m:
        raise PrimitivesError(f"{m} edges is no complete digraph's count (N_s (N_s - 1))")
    return n


class PrimitivesError(ValueError):
    """A primitives table or file that is not valid; the text names the file and the fault."""


def edge_label(i: int, j: int, n_states: int = N_STATES) -> int:
    """1-based label of edge ``i -> j`` (states 1..N_s, i != j), as in the reference READMEs:
    ``(N_s-1)*(i-1) + (j-1) - [j > i] + 1`` (16 states: ``3 -> 15`` is 44; 8 states: the
    three-limb README's ``7*(i-1) + ...``)."""
    if not (1 <= i <= n_states and 1 <= j <= n_states) or i == j:
        raise PrimitivesError(f"edge {i} -> {j}: states must be distinct numbers in 1..{n_states}")
    return (n_states - 1) * (i - 1) + (j - 1) - (1 if j > i else 0) + 1


def edge_of(label: int, n_states: int = N_STATES) -> tuple[int, int]:
    """States ``(i, j)`` of a 1-based edge label (inverse of :func:`edge_label`)."""
    m = n_edges(n_states)
    if not 1 <= label <= m:
        raise PrimitivesError(f"edge label {label} is not in 1..{m}")
    i, r = divmod(label - 1, n_states - 1)
    i += 1
    return i, (r + 1 if r + 1 < i else r + 2)


@dataclass
class Primitives:
    """Per-edge statistics, indexed by ``label - 1``.

    ``mean`` (m, 3) and ``cov`` (m, 3, 3, sample covariance over trials, ddof 1; NaN
    where fewer than two samples) in SI units and the world frame's conventions; ``n``
    (m,) the number of samples behind each edge (0: not measured). ``samples``, when the
    table came from whole trials, is (trials, m, 3) with NaN for a missing sample. The
    number of states N_s follows from m = N_s (N_s - 1) (240 edges: 16 states). ``robot``
    and ``surface`` say whose motion and on what floor the table holds.
    """

    mean: np.ndarray
    cov: np.ndarray
    n: np.ndarray
    trials: list[dict] = field(default_factory=list)
    provenance: dict = field(default_factory=dict)
    samples: np.ndarray | None = None
    # Every trial of ``trials`` (those left out too), (trials, m, 3), when learned here.
    all_samples: np.ndarray | None = None
    robot: str = DEFAULT_ROBOT
    surface: str = ""

    def __post_init__(self) -> None:
        self.mean = np.asarray(self.mean, dtype=float)
        self.cov = np.asarray(self.cov, dtype=float)
        self.n = np.asarray(self.n, dtype=int)
        if self.mean.ndim != 2 or self.mean.shape[1] != 3:
            raise PrimitivesError(f"mean must have shape (m, 3), got {self.mean.shape}")
        m = self.mean.shape[0]
        self.n_states = states_of_edges(m)
        if self.cov.shape != (m, 3, 3):
            raise PrimitivesError(f"cov must have shape ({m}, 3, 3), got {self.cov.shape}")
        if self.n.shape != (m,) or np.any(self.n < 0):
            raise PrimitivesError(f"n must be {m} sample counts >= 0")
        measured = self.n > 0
        if not np.all(np.isfinite(self.mean[measured])):
            e = int(np.flatnonzero(measured & ~np.isfinite(self.mean).all(1))[0])
            bad = edge_of(e + 1, self.n_states)
            raise PrimitivesError(f"edge {bad[0]} -> {bad[1]}: mean is not finite")

    @property
    def n_edges(self) -> int:
        """m, the number of edges (motion primitives) of this table."""
        return self.mean.shape[0]

    def label(self, i: int, j: int) -> int:
        """:func:`edge_label` for this table's number of states."""
        return edge_label(i, j, self.n_states)

    def edge(self, label: int) -> tuple[int, int]:
        """:func:`edge_of` for this table's number of states."""
        return edge_of(label, self.n_states)

    @classmethod
    def from_samples(
        cls,
        samples,
        trials: list[dict] | None = None,
        provenance: dict | None = None,
        *,
        robot: str = DEFAULT_ROBOT,
        surface: str = "",
    ) -> Primitives:
        """Statistics of ``samples`` (trials, m, 3), SI and world frame; NaN = missing."""
        s = np.asarray(samples, dtype=float)
        if s.ndim != 3 or s.shape[2] != 3:
            raise PrimitivesError(f"samples must have shape (trials, m, 3), got {s.shape}")
        m = s.shape[1]
        try:
            states_of_edges(m)
        except PrimitivesError as exc:
            raise PrimitivesError(f"samples must have shape (trials, m, 3): {exc}") from None
        ok = np.all(np.isfinite(s), axis=2)  # (T, m)
        n = ok.sum(axis=0)
        mean = np.full((m, 3), np.nan)
        cov = np.full((m, 3, 3), np.nan)
        for e in range(m):
            x = s[ok[:, e], e, :]
            if len(x):
                mean[e] = x.mean(axis=0)
            if len(x) >= 2:
                cov[e] = np.cov(x, rowvar=False, ddof=1)
        return cls(
            mean,
            cov,
            n,
            list(trials or []),
            dict(provenance or {}),
            s,
            robot=robot,
            surface=surface,
        )

    def to_dict(self) -> dict:
        """The JSON document of the file format (module docstring)."""
        edges = []
        for e in range(self.n_edges):
            if self.n[e] == 0:
                continue
            i, j = self.edge(e + 1)
            cov = self.cov[e]
            edges.append(
                {
                    "from": i,
                    "to": j,
                    "mean": [float(v) for v in self.mean[e]],
                    "cov": [[_num(v) for v in row] for row in cov],
                    "n": int(self.n[e]),
                }
            )
        doc: dict = {"format": FORMAT, "version": 1}
        # Only where they differ from the paper's robot, so its files stay as they were.
        if self.n_states != N_STATES:
            doc["states"] = self.n_states
        if self.robot != DEFAULT_ROBOT:
            doc["robot"] = self.robot
        if self.surface:
            doc["surface"] = self.surface
        return doc | {
            "units": "mean: dx m, dy m, dtheta rad, body frame of the 'from' state, y up",
            "edges": edges,
            "trials": self.trials,
            "provenance": self.provenance,
        }

    @classmethod
    def from_dict(cls, doc: dict, where: str = "primitives") -> Primitives:
        """Inverse of :meth:`to_dict`; errors name ``where`` and the faulty entry."""
        if not isinstance(doc, dict) or doc.get("format") != FORMAT:
            raise PrimitivesError(f"{where}: not a {FORMAT} document (no 'format': '{FORMAT}')")
        n_states = doc.get("states", N_STATES)
        if not isinstance(n_states, int) or isinstance(n_states, bool) or n_states < 2:
            raise PrimitivesError(
                f"{where}: 'states' must be a whole number >= 2, got {n_states!r}"
            )
        robot, surface = doc.get("robot", DEFAULT_ROBOT), doc.get("surface", "")
        for key, value in (("robot", robot), ("surface", surface)):
            if not isinstance(value, str):
                raise PrimitivesError(f"{where}: '{key}' must be a string, got {value!r}")
        count_edges = n_edges(n_states)
        mean = np.full((count_edges, 3), np.nan)
        cov = np.full((count_edges, 3, 3), np.nan)
        n = np.zeros(count_edges, dtype=int)
        for k, edge in enumerate(doc.get("edges", [])):
            try:
                e = edge_label(int(edge["from"]), int(edge["to"]), n_states) - 1
                m = np.asarray(edge["mean"], dtype=float)
                c = np.asarray(
                    [[math.nan if v is None else v for v in row] for row in edge["cov"]],
                    dtype=float,
                )
                count = int(edge["n"])
            except (KeyError, TypeError, ValueError) as exc:
                raise PrimitivesError(f"{where}: edges[{k}] is malformed: {exc}") from None
            if m.shape != (3,) or c.shape != (3, 3) or count < 1:
                raise PrimitivesError(f"{where}: edges[{k}] needs mean of 3, cov 3x3 and n >= 1")
            mean[e], cov[e], n[e] = m, c, count
        return cls(
            mean,
            cov,
            n,
            list(doc.get("trials", [])),
            dict(doc.get("provenance", {})),
            robot=robot,
            surface=surface,
        )

    def save(self, path: str | Path) -> Path:
        """Write the JSON file; returns its path."""
        p = Path(path)
        p.write_text(json.dumps(self.to_dict(), indent=1) + "\n")
        return p


def _num(v: float) -> float | None:
    return None if not math.isfinite(v) else float(v)


def load_reference_npz(path: str | Path, drop_trials=()) -> Primitives:
    """The reference ``motion_primitives.npz`` (trials x 240 x 3; cm, rad, image axes y down)
    converted to SI and the world frame's y-up conventions; ``drop_trials`` are 0-based
    trial indices left out (the reference README: trial index 2, "trial 3", is damaged)."""
    p = Path(path)
    try:
        with np.load(p) as data:
            raw = np.asarray(data["primitives"], dtype=float)
    except (OSError, ValueError, KeyError) as exc:
        raise PrimitivesError(f"{p}: not a reference primitives file ({exc})") from None
    if raw.ndim != 3 or raw.shape[1:] != (N_EDGES, 3):
        raise PrimitivesError(f"{p}: 'primitives' must be (trials, 240, 3), got {raw.shape}")
    if not np.all(np.isfinite(raw)):
        raise PrimitivesError(f"{p}: 'primitives' holds NaN or infinite values")
    si = raw * np.array([0.01, -0.01, -1.0])  # cm -> m, image axes (y down) -> y up
    keep = [t for t in range(raw.shape[0]) if t not in set(drop_trials)]
    trials = [
        {
            "source": f"{p.name}[{t}]",
            "used": t in keep,
            "reason": "" if t in keep else "dropped",
        }
        for t in range(raw.shape[0])
    ]
    prov = {"source": str(p), "converted": "cm->m; image axes (y down) -> y up"}
    return Primitives.from_samples(si[keep], trials, prov)


def load_primitives(path: str | Path, drop_trials=()) -> Primitives:
    """A learned ``.json`` primitives file or a reference-format ``.npz``, by extension."""
    p = Path(path)
    if p.suffix == ".npz":
        return load_reference_npz(p, drop_trials)
    try:
        doc = json.loads(p.read_text())
    except (OSError, ValueError) as exc:
        raise PrimitivesError(f"{p}: cannot read a primitives file ({exc})") from None
    return Primitives.from_dict(doc, str(p))
