"""The simulator's motion-primitive model: one N(mu_e, Sigma_e) per ordered pair of states.

Paper, Sec. "Gait Synthesis": robot states are the N_s = 2^N vertices of a digraph (16 for
the paper's four limbs, 8 for the three-limb sibling), motion primitives its
m = N_s (N_s - 1) directed edges e_i = (i -> j) (240, or 56), and each edge weight is the
resulting motion ``w_i = N(mu_i, Sigma_i)`` with ``mu_i = (p_i, theta_i)`` measured in the
body frame of the edge's initial vertex. The model is exactly that table (metres, metres,
radians), of any N_s = 2^N.

The shipped four-limb model (``models/default.json``) is derived by
``agents/sim/derive_model.py`` from the reference Euler-tour trials and made consistent with
the published gait library; see ``docs/simulator.md`` for how. Another robot's model per
surface is ``models/<robot>_<surface>.json``: a motion-model file, or a primitives table
(``common/primitives.py``'s format, e.g. ``terresoro3_carpet.json`` learned from the real
tours), which :func:`model_from_primitives` turns into a model as the four-limb default is
made (each edge's mean and covariance plus a small ridge). :func:`robot_model` picks the
model of a robot and surface and refuses one whose state count is not the robot's.
Nothing here draws random numbers: :mod:`agents.sim.body` does.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import se2, shipped
from common.primitives import Primitives, PrimitivesError, edge_label, edge_of

__all__ = [
    "ModelError",
    "MotionModel",
    "primitive_label",
    "primitive_edge",
    "load_model",
    "model_from_primitives",
    "robot_model",
    "robot_surfaces",
    "default_surface",
    "MODELS_DIR",
    "N_STATES",
    "N_PRIMITIVES",
    "SURFACE_ORDER",
]

MODELS_DIR = Path(__file__).resolve().parent / "models"
N_STATES = 16
N_PRIMITIVES = N_STATES * (N_STATES - 1)  # 240
DEFAULT_ROBOT = "terresoro4"
# The surfaces of the three-limb reference data, in its README's order: the first one a
# robot has a model of is its default surface.
SURFACE_ORDER = ("black_mat", "whiteboard", "carpet")
# A model made from a primitives table moves the body during this fraction of a state, as
# the four-limb default does (0.40 s of each 0.45 s state).
MOTION_FRACTION = 0.40 / 0.45
RIDGE = np.diag([1e-8, 1e-8, 1e-6])  # (0.1 mm)^2, (0.1 mm)^2, (1 mrad)^2: positive definite


class ModelError(ValueError):
    """A motion model file that is not valid; the text names the file and what is wrong."""


def primitive_label(i: int, j: int, n_states: int = N_STATES) -> int:
    """1-based label of primitive ``i -> j`` (states 1..N_s, i != j): :func:`common.primitives.
    edge_label` (the reference READMEs' formula; ``3 -> 15`` is 44), raising ModelError."""
    try:
        return edge_label(i, j, n_states)
    except PrimitivesError as exc:
        raise ModelError(str(exc).replace("edge", "primitive", 1)) from None


def primitive_edge(label: int, n_states: int = N_STATES) -> tuple[int, int]:
    """States ``(i, j)`` of a 1-based primitive label (inverse of :func:`primitive_label`)."""
    try:
        return edge_of(label, n_states)
    except PrimitivesError as exc:
        raise ModelError(str(exc).replace("edge", "primitive", 1)) from None


@dataclass
class MotionModel:
    """Edge weights of the motion-primitive digraph.

    ``mean[i-1, j-1]`` is mu_e of ``i -> j`` (dx m, dy m, dtheta rad, body frame of state i),
    ``cov[i-1, j-1]`` its 3x3 Sigma_e; the diagonal (i == j) is unused and zero. The number
    of states N_s = 2^N follows from the shape ``(N_s, N_s, 3)``.
    ``body_radius`` is the radius (m) of the disc around the hub that touches obstacles;
    ``transition_time`` the seconds per limb state (the robot description's), of which the
    body moves during ``motion_time``; ``robot`` and ``surface`` say whose motion on which
    floor the table holds.
    """

    mean: np.ndarray  # (N_s, N_s, 3)
    cov: np.ndarray  # (N_s, N_s, 3, 3)
    name: str = "default"
    body_radius: float = 0.02
    motion_time: float = 0.40  # s of each 0.45 s state during which the body moves
    description: str = ""
    gait_corrections: dict[str, dict] = field(default_factory=dict)
    path: str = ""
    robot: str = DEFAULT_ROBOT
    surface: str = ""
    transition_time: float = 0.45

    def __post_init__(self) -> None:
        self.mean = np.asarray(self.mean, dtype=float)
        self.cov = np.asarray(self.cov, dtype=float)
        self.validate()

    @property
    def n_states(self) -> int:
        """N_s, the number of robot states (vertices of the digraph)."""
        return int(self.mean.shape[0])

    @property
    def limbs(self) -> int:
        """N, the number of limbs (N_s = 2^N)."""
        return int(self.n_states).bit_length() - 1

    @property
    def n_primitives(self) -> int:
        """m = N_s (N_s - 1)."""
        return self.n_states * (self.n_states - 1)

    def validate(self) -> None:
        where = f"motion model {self.name!r}"
        s = self.mean.shape[0] if self.mean.ndim == 3 else 0
        if self.mean.shape != (s, s, 3) or s < 2 or s & (s - 1):
            raise ModelError(
                f"{where}: mean must have shape (N_s, N_s, 3) with N_s = 2^N states, got "
                f"{self.mean.shape}"
            )
        if self.cov.shape != (s, s, 3, 3):
            raise ModelError(f"{where}: cov must have shape ({s}, {s}, 3, 3), got {self.cov.shape}")
        if not (np.all(np.isfinite(self.mean)) and np.all(np.isfinite(self.cov))):
            raise ModelError(f"{where}: means and covariances must be finite")
        for i in range(s):
            for j in range(s):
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
        if not 0.0 < self.transition_time < 60.0:
            raise ModelError(f"{where}: transition_time {self.transition_time} s is out of (0, 60)")

    def primitive(self, i: int, j: int) -> tuple[np.ndarray, np.ndarray]:
        """(mu_e, Sigma_e) of primitive ``i -> j``."""
        primitive_label(i, j, self.n_states)  # validates
        return self.mean[i - 1, j - 1], self.cov[i - 1, j - 1]

    def predict(self, states, cycles: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """SE(2) prediction of a gait: the mean and first-order covariance of the motion
        (dx m, dy m, dtheta rad, body frame of the start) after ``cycles`` cycles of
        ``states`` run as the firmware runs them (the edge into the first state, then each
        following one; paper, Sec. "Gait Synthesis": the composed edge weights).

        Composing ``g = a * b`` with independent a ~ N(mu_a, S_a), b ~ N(mu_b, S_b):
        ``mu = mu_a * mu_b``, ``S = J_a S_a J_a^T + J_b S_b J_b^T`` with the Jacobians of
        SE(2) composition in (x, y, theta) at the means.
        """
        s = [int(v) for v in states]
        if len(s) < 2:
            raise ModelError(f"a gait cycle needs two states or more, got {s}")
        for k in range(len(s)):
            primitive_label(s[k - 1], s[k], self.n_states)  # validates (raises ModelError)
        mu = np.zeros(3)
        cov = np.zeros((3, 3))
        for _ in range(int(cycles)):
            for k in range(len(s)):
                i, j = s[k - 1], s[k]
                b, sb = self.mean[i - 1, j - 1], self.cov[i - 1, j - 1]
                c, sn = math.cos(mu[2]), math.sin(mu[2])
                ja = np.array(
                    [[1.0, 0.0, -sn * b[0] - c * b[1]], [0.0, 1.0, c * b[0] - sn * b[1]], [0, 0, 1]]
                )
                jb = np.array([[c, -sn, 0.0], [sn, c, 0.0], [0.0, 0.0, 1.0]])
                cov = ja @ cov @ ja.T + jb @ sb @ jb.T
                mu = np.array(
                    [mu[0] + c * b[0] - sn * b[1], mu[1] + sn * b[0] + c * b[1], mu[2] + b[2]]
                )
        mu[2] = se2.wrap(mu[2])
        return mu, 0.5 * (cov + cov.T)

    def check_robot(self, robot) -> None:
        """Raise ModelError unless this model has the states of ``robot`` (a
        :class:`common.robot.Robot`): a 16-state table cannot move a three-limb body."""
        if self.n_states != robot.n_states:
            raise ModelError(
                f"motion model {self.path or self.name!r} has {self.n_states} states "
                f"({self.limbs} limbs) but robot {robot.name!r} has {robot.n_states} "
                f"({robot.limbs} limbs): pick a model of this robot ([sim] model, --model) or "
                f"the robot of this model ([robot] kind, --robot-kind)"
            )

    # -- files -------------------------------------------------------------------------------
    def to_json(self) -> str:
        prims = []
        for label in range(1, self.n_primitives + 1):
            i, j = primitive_edge(label, self.n_states)
            prims.append(
                {
                    "label": label,
                    "from": i,
                    "to": j,
                    "mean": [float(v) for v in self.mean[i - 1, j - 1]],
                    "cov": [[float(v) for v in row] for row in self.cov[i - 1, j - 1]],
                }
            )
        doc: dict = {"format": "terresoro-motion-model", "version": 1}
        # Only where they differ from the paper's robot, so its files stay as they were.
        if self.n_states != N_STATES:
            doc["states"] = self.n_states
        if self.robot != DEFAULT_ROBOT:
            doc["robot"] = self.robot
        if self.surface:
            doc["surface"] = self.surface
        if self.transition_time != 0.45:
            doc["transition_time"] = self.transition_time
        doc |= {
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


def load_model(name_or_path: str | Path = "default", *, robot=None) -> MotionModel:
    """Load a motion model from a JSON file (a motion model, or a primitives table of
    ``common/primitives.py``'s format), a shipped one by name (``default``,
    ``terresoro3_carpet``...), or a robot variant (``variant:SEED``, ``lopsided``...:
    :mod:`agents.sim.variants`; of ``robot``'s default model when ``robot`` is given).

    Raises ModelError naming the file and what is wrong.
    """
    from agents.sim import variants  # here: variants build on this module

    if variants.is_variant(str(name_or_path)):
        return variants.load_variant(str(name_or_path), robot=robot)
    p = shipped.resolve(name_or_path, MODELS_DIR, ".json", "motion model", ModelError)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise ModelError(f"motion model {p} cannot be read: {e}") from None
    where = f"motion model {p}"
    if isinstance(doc, dict) and doc.get("format") == "terresoro-primitives":
        try:
            prims = Primitives.from_dict(doc, str(p))
        except PrimitivesError as e:
            raise ModelError(f"{where}: {e}") from None
        return model_from_primitives(prims, name=p.stem, path=str(p), robot=robot)
    if not isinstance(doc, dict) or doc.get("format") != "terresoro-motion-model":
        raise ModelError(
            f"{where}: not a terresoro motion model or primitives table (missing 'format')"
        )
    return _model_from_doc(doc, p)


def _model_from_doc(doc: dict, p: Path) -> MotionModel:
    where = f"motion model {p}"
    s = doc.get("states", N_STATES)
    if isinstance(s, bool) or not isinstance(s, int) or s < 2 or s & (s - 1):
        raise ModelError(f"{where}: 'states' must be 2^N (N limbs), got {s!r}")
    m = s * (s - 1)
    prims = doc.get("primitives")
    if not isinstance(prims, list) or len(prims) != m:
        raise ModelError(f"{where}: needs {m} primitives ({s} states)")
    mean = np.zeros((s, s, 3))
    cov = np.zeros((s, s, 3, 3))
    seen = set()
    for k, e in enumerate(prims):
        try:
            i, j = int(e["from"]), int(e["to"])
            primitive_label(i, j, s)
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
            robot=str(doc.get("robot", DEFAULT_ROBOT)),
            surface=str(doc.get("surface", "")),
            transition_time=float(doc.get("transition_time", 0.45)),
        )
    except ModelError as e:
        raise ModelError(f"{where}: {e}") from None


def model_from_primitives(
    prims: Primitives,
    *,
    name: str = "",
    path: str = "",
    robot=None,
    body_radius: float = 0.02,
) -> MotionModel:
    """A motion model from a learned primitives table, made as the four-limb default's edges
    are (``derive_model.py`` step 1): each edge's mean, its covariance plus a small ridge.

    An edge never measured is an error naming it; an edge with one sample (no covariance)
    takes the median covariance of the measured edges, said in the description.
    ``robot`` (a :class:`common.robot.Robot`, default the robot the table names) gives the
    transition time; the body moves during 0.40/0.45 of it, as in the default model.
    """
    from common.robot import RobotError, load_robot

    where = path or name or "primitives"
    s = prims.n_states
    missing = [prims.edge(e + 1) for e in np.flatnonzero(prims.n == 0)]
    if missing:
        listed = ", ".join(f"{i} -> {j}" for i, j in missing[:5])
        more = f" and {len(missing) - 5} more" if len(missing) > 5 else ""
        raise ModelError(f"motion model {where}: edges never measured: {listed}{more}")
    if robot is None:
        try:
            robot = load_robot(prims.robot)
        except RobotError as exc:
            raise ModelError(f"motion model {where}: {exc}") from None
    ok = np.isfinite(prims.cov).all(axis=(1, 2))
    if not ok.any():
        raise ModelError(f"motion model {where}: no edge has a covariance (two samples or more)")
    fill = np.median(prims.cov[ok], axis=0)
    mean = np.zeros((s, s, 3))
    cov = np.zeros((s, s, 3, 3))
    for e in range(prims.n_edges):
        i, j = prims.edge(e + 1)
        mean[i - 1, j - 1] = prims.mean[e]
        c = prims.cov[e] if ok[e] else fill
        cov[i - 1, j - 1] = 0.5 * (c + c.T) + RIDGE
    filled = (
        f"; {int((~ok).sum())} one-sample edges take the median covariance" if not ok.all() else ""
    )
    model = MotionModel(
        mean=mean,
        cov=cov,
        name=name or prims.surface or "primitives",
        body_radius=body_radius,
        motion_time=round(MOTION_FRACTION * robot.transition_time, 6),
        description=(
            f"edge means and covariances (+ ridge) of the primitives table {where} "
            f"(robot {prims.robot}, surface {prims.surface or 'unnamed'}){filled}"
        ),
        path=path,
        robot=prims.robot,
        surface=prims.surface,
        transition_time=robot.transition_time,
    )
    model.check_robot(robot)
    return model


def robot_surfaces(robot) -> list[str]:
    """The surfaces the simulator has a shipped model of for ``robot`` (files
    ``models/<robot>_<surface>.json``), in :data:`SURFACE_ORDER` first, then by name."""
    prefix = f"{robot.name}_"
    found = [p.stem[len(prefix) :] for p in MODELS_DIR.glob(f"{prefix}*.json")]
    rank = {name: k for k, name in enumerate(SURFACE_ORDER)}
    return sorted(found, key=lambda x: (rank.get(x, len(rank)), x))


def default_surface(robot) -> str:
    """The surface a robot runs on unless ``[sim] surface`` names one: the first of the
    robot description's surfaces when it lists any, else the first shipped model's
    (:func:`robot_surfaces`); ``""`` for the paper's robot (its one unnamed surface)."""
    listed = list(getattr(robot, "surfaces", ()) or ())
    if listed:
        return str(listed[0])
    if robot.name == DEFAULT_ROBOT:
        return ""
    found = robot_surfaces(robot)
    return found[0] if found else ""


def robot_model(model: str, robot, surface: str = "") -> MotionModel:
    """The motion model the simulator runs for ``robot`` (a :class:`common.robot.Robot`):

    - ``model`` other than ``default`` (a file, a shipped name, a variant) wins;
    - else the paper's robot with no surface named: the shipped ``default`` model;
    - else ``models/<robot>_<surface>.json``, ``surface`` defaulting to
      :func:`default_surface`.

    Raises ModelError when that file does not exist (naming the surfaces there are) or the
    model's state count is not the robot's.
    """
    if model and model != "default":
        m = load_model(model, robot=robot)
    elif robot.name == DEFAULT_ROBOT and not surface:
        m = load_model("default")
    else:
        surface = surface or default_surface(robot)
        have = robot_surfaces(robot)
        if not surface or surface not in have:
            asked = f"surface {surface!r}" if surface else "a surface"
            raise ModelError(
                f"no motion model of robot {robot.name!r} for {asked}: the simulator looks for "
                f"{MODELS_DIR / f'{robot.name}_<surface>.json'} (shipped surfaces: "
                f"{', '.join(have) or 'none'}); pass a model file with --model / [sim] model"
            )
        m = load_model(f"{robot.name}_{surface}", robot=robot)
    m.check_robot(robot)
    return m
