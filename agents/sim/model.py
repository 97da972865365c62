"""The simulator's motion-primitive model: one N(mu_e, Sigma_e) per ordered pair of states.

Paper, Sec. "Gait Synthesis": robot states are the 16 vertices of a digraph, motion
primitives its m = 240 directed edges e_i = (i -> j), and each edge weight is the resulting
motion ``w_i = N(mu_i, Sigma_i)`` with ``mu_i = (p_i, theta_i)`` measured in the body frame of
the edge's initial vertex. The model is exactly that table (metres, metres, radians).

The shipped model (``models/default.json``) is derived by ``agents/sim/derive_model.py`` from
the reference Euler-tour trials and made consistent with the published gait library; see
``docs/simulator.md`` for how. Nothing here draws random numbers: :mod:`agents.sim.body` does.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import shipped
from common.primitives import PrimitivesError, edge_label, edge_of

__all__ = [
    "ModelError",
    "MotionModel",
    "primitive_label",
    "primitive_edge",
    "load_model",
    "MODELS_DIR",
    "N_STATES",
    "N_PRIMITIVES",
]

MODELS_DIR = Path(__file__).resolve().parent / "models"
N_STATES = 16
N_PRIMITIVES = N_STATES * (N_STATES - 1)  # 240


class ModelError(ValueError):
    """A motion model file that is not valid; the text names the file and what is wrong."""


def primitive_label(i: int, j: int) -> int:
    """1-based label of primitive ``i -> j`` (states 1..16, i != j): :func:`common.primitives.
    edge_label` (the reference README's formula; ``3 -> 15`` is 44), raising ModelError."""
    try:
        return edge_label(i, j)
    except PrimitivesError as exc:
        raise ModelError(str(exc).replace("edge", "primitive", 1)) from None


def primitive_edge(label: int) -> tuple[int, int]:
    """States ``(i, j)`` of a 1-based primitive label (inverse of :func:`primitive_label`)."""
    try:
        return edge_of(label)
    except PrimitivesError as exc:
        raise ModelError(str(exc).replace("edge", "primitive", 1)) from None


@dataclass
class MotionModel:
    """Edge weights of the motion-primitive digraph.

    ``mean[i-1, j-1]`` is mu_e of ``i -> j`` (dx m, dy m, dtheta rad, body frame of state i),
    ``cov[i-1, j-1]`` its 3x3 Sigma_e; the diagonal (i == j) is unused and zero.
    ``body_radius`` is the radius (m) of the disc around the hub that touches obstacles.
    """

    mean: np.ndarray  # (16, 16, 3)
    cov: np.ndarray  # (16, 16, 3, 3)
    name: str = "default"
    body_radius: float = 0.02
    motion_time: float = 0.40  # s of each 0.45 s state during which the body moves
    description: str = ""
    gait_corrections: dict[str, dict] = field(default_factory=dict)
    path: str = ""

    def __post_init__(self) -> None:
        self.mean = np.asarray(self.mean, dtype=float)
        self.cov = np.asarray(self.cov, dtype=float)
        self.validate()

    def validate(self) -> None:
        where = f"motion model {self.name!r}"
        if self.mean.shape != (N_STATES, N_STATES, 3):
            raise ModelError(f"{where}: mean must have shape (16, 16, 3), got {self.mean.shape}")
        if self.cov.shape != (N_STATES, N_STATES, 3, 3):
            raise ModelError(f"{where}: cov must have shape (16, 16, 3, 3), got {self.cov.shape}")
        if not (np.all(np.isfinite(self.mean)) and np.all(np.isfinite(self.cov))):
            raise ModelError(f"{where}: means and covariances must be finite")
        for i in range(N_STATES):
            for j in range(N_STATES):
                if i == j:
                    continue
                c = self.cov[i, j]
                if not np.allclose(c, c.T, atol=1e-15, rtol=1e-9):
                    raise ModelError(f"{where}: covariance of {i + 1} -> {j + 1} is not symmetric")
                if np.linalg.eigvalsh(c).min() < -1e-15:
                    raise ModelError(
                        f"{where}: covariance of {i + 1} -> {j + 1} is not positive semi-definite"
                    )
        if not 0.0 <= self.body_radius < 0.5:
            raise ModelError(f"{where}: body_radius {self.body_radius} m is out of [0, 0.5)")
        if not 0.0 < self.motion_time <= 10.0:
            raise ModelError(f"{where}: motion_time {self.motion_time} s is out of (0, 10]")

    def primitive(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(mu_e, Sigma_e) of primitive ``i -> j``."""
        primitive_label(i, j)  # validates
        return self.mean[i - 1, j - 1], self.cov[i - 1, j - 1]

    # -- files -------------------------------------------------------------------------------
    def to_json(self) -> str:
        prims = []
        for label in range(1, N_PRIMITIVES + 1):
            i, j = primitive_edge(label)
            prims.append(
                {
                    "label": label,
                    "from": i,
                    "to": j,
                    "mean": [float(v) for v in self.mean[i - 1, j - 1]],
                    "cov": [[float(v) for v in row] for row in self.cov[i - 1, j - 1]],
                }
            )
        doc = {
            "format": "terresoro-motion-model",
            "version": 1,
            "name": self.name,
            "description": self.description,
            "units": "mean: dx m, dy m, dtheta rad in the body frame of the 'from' state",
            "body_radius": self.body_radius,
            "motion_time": self.motion_time,
            "gait_corrections": self.gait_corrections,
            "primitives": prims,
        }
        return json.dumps(doc, indent=1) + "\n"

    def save(self, path: str | Path) -> None:
        path = Path(path)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(self.to_json(), encoding="utf-8")
        tmp.replace(path)


def load_model(name_or_path: str | Path = "default") -> MotionModel:
    """Load a motion model from a JSON file, a shipped one by name (``default``), or a
    robot variant (``variant:SEED``, ``lopsided``...: :mod:`agents.sim.variants`).

    Raises ModelError naming the file and what is wrong.
    """
    from agents.sim import variants  # here: variants build on this module

    if variants.is_variant(str(name_or_path)):
        return variants.load_variant(str(name_or_path))
    p = shipped.resolve(name_or_path, MODELS_DIR, ".json", "motion model", ModelError)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise ModelError(f"motion model {p} cannot be read: {e}") from None
    where = f"motion model {p}"
    if not isinstance(doc, dict) or doc.get("format") != "terresoro-motion-model":
        raise ModelError(f"{where}: not a terresoro motion model (missing 'format')")
    prims = doc.get("primitives")
    if not isinstance(prims, list) or len(prims) != N_PRIMITIVES:
        raise ModelError(f"{where}: needs {N_PRIMITIVES} primitives")
    mean = np.zeros((N_STATES, N_STATES, 3))
    cov = np.zeros((N_STATES, N_STATES, 3, 3))
    seen = set()
    for k, e in enumerate(prims):
        try:
            i, j = int(e["from"]), int(e["to"])
            primitive_label(i, j)
            mean[i - 1, j - 1] = np.asarray(e["mean"], dtype=float).reshape(3)
            cov[i - 1, j - 1] = np.asarray(e["cov"], dtype=float).reshape(3, 3)
        except (KeyError, TypeError, ValueError) as err:
            raise ModelError(f"{where}: primitive #{k + 1} is malformed: {err}") from None
        if (i, j) in seen:
            raise ModelError(f"{where}: primitive {i} -> {j} appears twice")
        seen.add((i, j))
    try:
        return MotionModel(
            mean=mean,
            cov=cov,
            name=str(doc.get("name", p.stem)),
            body_radius=float(doc.get("body_radius", 0.02)),
            motion_time=float(doc.get("motion_time", 0.40)),
            description=str(doc.get("description", "")),
            gait_corrections=dict(doc.get("gait_corrections", {})),
            path=str(p),
        )
    except ModelError as e:
        raise ModelError(f"{where}: {e}") from None
