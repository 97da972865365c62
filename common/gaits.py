"""Gait library: state cycles, per-cycle motion N(mu, Sigma), period Q and twist xi.

Paper, Sec. "Gait Library": a gait is a cycle of robot states (4 limb bits, state numbers
1..16 with limb 1 the most significant bit). Running it once moves the robot by a random
pose change in the body frame of its start, modelled as N(mu, Sigma) with mean
``mu = (dx, dy, dtheta)`` (m, m, rad) and 3x3 covariance Sigma. Its period Q is the number
of states times the time per state (0.45 s on the robot), and its twist is
``xi = log(mu) / Q`` so that the pose after ``n`` cycles is ``exp(xi * n * Q)``.

The library holds one rotation gait R and translation gaits T1..Td. Files are TOML (see
``gaits/published.toml``); :func:`load_library` takes a path or the name of a shipped library.
"""

from __future__ import annotations

import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common import se2, shipped, toml_file

__all__ = [
    "GaitError",
    "Gait",
    "GaitLibrary",
    "load_library",
    "state_bits",
    "state_number",
    "GAITS_DIR",
    "STATE_DURATION",
]

GAITS_DIR = Path(__file__).resolve().parent.parent / "gaits"
STATE_DURATION = 0.45  # s per limb state on the robot (50 ms of it unspooling)
ROLES = ("rotation", "translation")


class GaitError(ValueError):
    """A gait or library that is not valid; the text names the gait and what is wrong."""


def state_bits(state: int) -> tuple[int, int, int, int]:
    """Limb bits (limb 1 first) of state number ``state`` (1..16): state m is m-1 in binary."""
    if not 1 <= int(state) <= 16:
        raise GaitError(f"state {state} is not in 1..16")
    v = int(state) - 1
    return ((v >> 3) & 1, (v >> 2) & 1, (v >> 1) & 1, v & 1)


def state_number(bits) -> int:
    """State number (1..16) of limb bits (limb 1 first)."""
    b = [int(x) for x in bits]
    if len(b) != 4 or any(x not in (0, 1) for x in b):
        raise GaitError(f"limb bits {bits!r} must be four 0/1 values")
    return 1 + (b[0] << 3 | b[1] << 2 | b[2] << 1 | b[3])


@dataclass(frozen=True)
class Gait:
    """One gait of the library. ``mean`` and ``cov`` describe one full cycle."""

    name: str
    role: str
    states: tuple[int, ...]
    period: float
    mean: np.ndarray  # (3,) dx m, dy m, dtheta rad, body frame of the cycle's start
    cov: np.ndarray  # (3, 3)
    label: str = ""  # the paper's name: R, T1..T4
    cycles_measured: int = 0  # how many cycles the mean and covariance come from (0: published)
    note: str = ""

    @property
    def twist(self) -> np.ndarray:
        """xi = log(mu) / Q: body-frame velocity (m/s, m/s, rad/s)."""
        return se2.log(self.mean) / self.period

    @property
    def state_duration(self) -> float:
        return self.period / len(self.states)

    def displacement(self, cycles: float) -> np.ndarray:
        """Pose change after ``cycles`` (may be fractional) periods: exp(xi * cycles * Q)."""
        return se2.exp(self.twist * (cycles * self.period))

    def validate(self) -> None:
        """Raise GaitError naming this gait and what is wrong."""
        where = f"gait {self.name!r}"
        if not self.name:
            raise GaitError("a gait has an empty name")
        if self.role not in ROLES:
            raise GaitError(f"{where}: role {self.role!r} is not one of {ROLES}")
        if len(self.states) < 2:
            raise GaitError(f"{where}: a cycle needs at least 2 states, got {list(self.states)}")
        for s in self.states:
            if not isinstance(s, (int, np.integer)) or not 1 <= s <= 16:
                raise GaitError(f"{where}: state {s!r} is not a state number in 1..16")
        for i, s in enumerate(self.states):
            nxt = self.states[(i + 1) % len(self.states)]
            if s == nxt:
                raise GaitError(
                    f"{where}: states {list(self.states)} are not a cycle of transitions: "
                    f"state {s} follows itself"
                    + (" (last to first)" if i == len(self.states) - 1 else "")
                )
        if not (math.isfinite(self.period) and self.period > 0):
            raise GaitError(f"{where}: period {self.period} must be a positive number of seconds")
        if self.mean.shape != (3,) or not np.all(np.isfinite(self.mean)):
            raise GaitError(f"{where}: motion must be 3 finite numbers (dx m, dy m, dtheta rad)")
        if abs(self.mean[2]) >= math.pi:
            raise GaitError(f"{where}: per-cycle rotation {self.mean[2]} must be within (-pi, pi)")
        c = self.cov
        if c.shape != (3, 3) or not np.all(np.isfinite(c)):
            raise GaitError(f"{where}: covariance must be a finite 3x3 matrix")
        if not np.allclose(c, c.T, atol=1e-12, rtol=1e-9):
            raise GaitError(f"{where}: covariance is not symmetric")
        eig = np.linalg.eigvalsh(c)
        if eig.min() < -1e-12 * max(1.0, abs(eig.max())):
            raise GaitError(
                f"{where}: covariance is not positive semi-definite "
                f"(smallest eigenvalue {eig.min():.3g})"
            )


@dataclass
class GaitLibrary:
    """A rotation gait and translation gaits, by name (``B``) or label (``R``, ``T1``)."""

    name: str
    gaits: dict[str, Gait] = field(default_factory=dict)
    description: str = ""
    path: str = ""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        for g in self.gaits.values():
            g.validate()
        if self.gaits:
            rot = [g for g in self.gaits.values() if g.role == "rotation"]
            if len(rot) != 1:
                raise GaitError(
                    f"library {self.name!r}: needs exactly one rotation gait, has {len(rot)}"
                )
            if not self.translations:
                raise GaitError(f"library {self.name!r}: has no translation gait")
        labels = [g.label for g in self.gaits.values() if g.label]
        if len(labels) != len(set(labels)):
            raise GaitError(f"library {self.name!r}: gait labels repeat: {labels}")

    @property
    def rotation(self) -> Gait:
        """The rotation gait R."""
        return next(g for g in self.gaits.values() if g.role == "rotation")

    @property
    def translations(self) -> list[Gait]:
        """Translation gaits T1..Td, in file order."""
        return [g for g in self.gaits.values() if g.role == "translation"]

    def __getitem__(self, name: str) -> Gait:
        g = self.gaits.get(name)
        if g is None:
            for cand in self.gaits.values():
                if cand.label == name:
                    return cand
            known = ", ".join(
                f"{g.name}" + (f" ({g.label})" if g.label else "") for g in self.gaits.values()
            )
            raise KeyError(f"no gait {name!r} in library {self.name!r}; it has {known}")
        return g

    def __contains__(self, name: str) -> bool:
        try:
            self[name]
            return True
        except KeyError:
            return False

    def __iter__(self):
        return iter(self.gaits.values())

    def __len__(self) -> int:
        return len(self.gaits)

    def with_gait(self, gait: Gait) -> GaitLibrary:
        """A copy with ``gait`` added or replaced (same name)."""
        gaits = dict(self.gaits)
        gaits[gait.name] = gait
        return GaitLibrary(self.name, gaits, self.description, self.path)

    # -- files -------------------------------------------------------------------------------
    def to_toml(self) -> str:
        """The library as TOML text, readable by :func:`load_library`."""
        return toml_file.dumps(self.to_toml_data(), LIBRARY_HEADER)

    def to_toml_data(self) -> dict:
        """The library as the table :func:`to_toml` writes (plain Python values)."""
        data: dict = {"name": self.name}
        if self.description:
            data["description"] = self.description
        gaits = []
        for g in self.gaits.values():
            t: dict = {"name": g.name}
            if g.label:
                t["label"] = g.label
            t["role"] = g.role
            t["states"] = [int(s) for s in g.states]
            t["period"] = g.period
            t["motion"] = [float(v) for v in g.mean]
            t["covariance"] = [[float(v) for v in row] for row in g.cov]
            t["cycles_measured"] = int(g.cycles_measured)
            if g.note:
                t["note"] = g.note
            gaits.append(t)
        if gaits:
            data["gait"] = gaits
        return data

    def save(self, path: str | Path) -> None:
        """Write the library to ``path`` (atomically: a crash leaves the old file)."""
        toml_file.write_text(path, self.to_toml())


LIBRARY_HEADER = (
    "terresoro gait library. Motion is per gait cycle, in the body frame of the\n"
    "cycle's start: dx, dy in metres, dtheta in radians; covariance in the same units."
)


def _gait_from_table(t: dict, where: str) -> Gait:
    if not isinstance(t, dict):
        raise GaitError(f"{where}: each [[gait]] must be a table")
    name = t.get("name")
    if not isinstance(name, str) or not name:
        raise GaitError(f"{where}: a gait needs a 'name'")
    where = f"{where}: gait {name!r}"
    known = {"name", "label", "role", "states", "period", "motion", "covariance"}
    known |= {"cycles_measured", "note"}
    unknown = set(t) - known
    if unknown:
        raise GaitError(f"{where}: unknown keys {sorted(unknown)}")
    for req in ("role", "states", "motion"):
        if req not in t:
            raise GaitError(f"{where}: missing '{req}'")
    states = t["states"]
    if not isinstance(states, list) or not all(
        isinstance(s, int) and not isinstance(s, bool) for s in states
    ):
        raise GaitError(f"{where}: 'states' must be a list of state numbers")
    try:
        mean = np.asarray(t["motion"], dtype=float)
        cov = np.asarray(t.get("covariance", np.zeros((3, 3))), dtype=float)
    except (TypeError, ValueError):
        raise GaitError(f"{where}: 'motion' and 'covariance' must be numbers") from None
    period = t.get("period", len(states) * STATE_DURATION)
    if isinstance(period, bool) or not isinstance(period, (int, float)):
        raise GaitError(f"{where}: 'period' must be a number of seconds")
    g = Gait(
        name=name,
        role=t["role"],
        states=tuple(states),
        period=float(period),
        mean=mean,
        cov=cov,
        label=str(t.get("label", "")),
        cycles_measured=int(t.get("cycles_measured", 0)),
        note=str(t.get("note", "")),
    )
    try:
        g.validate()
    except GaitError as e:
        raise GaitError(f"{where.rsplit(': gait', 1)[0]}: {e}") from None
    return g


def load_library(name_or_path: str | Path = "published") -> GaitLibrary:
    """Load a gait library from a TOML (or JSON) file, or a shipped one by name (``published``).

    Raises GaitError naming the file and what is wrong.
    """
    p = shipped.resolve(name_or_path, GAITS_DIR, ".toml", "gait library", GaitError)
    try:
        text = p.read_text(encoding="utf-8")
        # JSON libraries have the TOML file's shape: {"name": ..., "gait": [{...}, ...]}.
        data = json.loads(text) if p.suffix.lower() == ".json" else tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise GaitError(f"gait library {p} is not valid TOML: {e}") from None
    except json.JSONDecodeError as e:
        raise GaitError(f"gait library {p} is not valid JSON: {e}") from None
    except OSError as e:
        raise GaitError(f"cannot read gait library {p}: {e.strerror or e}") from None
    if not isinstance(data, dict):
        raise GaitError(f"gait library {p}: must be a table/object at the top level")
    tables = data.get("gait")
    if not isinstance(tables, list) or not tables:
        raise GaitError(f"gait library {p}: has no [[gait]] tables")
    gaits: dict[str, Gait] = {}
    for i, t in enumerate(tables):
        g = _gait_from_table(t, f"gait library {p}, gait #{i + 1}")
        if g.name in gaits:
            raise GaitError(f"gait library {p}: gait {g.name!r} is defined twice")
        gaits[g.name] = g
    try:
        return GaitLibrary(
            name=str(data.get("name", p.stem)),
            gaits=gaits,
            description=str(data.get("description", "")),
            path=str(p),
        )
    except GaitError as e:
        raise GaitError(f"gait library {p}: {e}") from None
