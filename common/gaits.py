"""Gait libraries: state cycles, per-cycle motion N(mu, Sigma), period Q and twist xi.

Paper, Sec. "Gait Library": a gait is a cycle of robot states (N limb bits, state numbers
1..2^N with limb 1 the most significant bit; 16 states for the paper's four limbs). Running
it once moves the robot by a random pose change in the body frame of its start, modelled as
N(mu, Sigma) with mean ``mu = (dx, dy, dtheta)`` (m, m, rad) and 3x3 covariance Sigma. Its
period Q is the number of states times the robot's time per state (0.45 s on the paper's
robot, 0.55 s on the three-limb one), and its twist is ``xi = log(mu) / Q`` so that the pose
after ``n`` cycles is ``exp(xi * n * Q)``.

A library holds one rotation gait R and translation gaits T1..Td, and knows its **robot**
(a :mod:`common.robot` description: the state count and the time per state) and its
**surface** (the floor whose motion primitives it was made from; ``""``: unnamed). One
robot has a library per surface.

File format (TOML, or JSON of the same shape; documented in ``docs/gaits.md``, "The library
file"). A file holds one robot's libraries, in one of two forms:

- one library (today's files, ``gaits/published.toml``)::

      name = "published"
      description = "..."          # optional
      robot = "terresoro3"         # optional: a shipped robot or a description file
                                   # (default terresoro4, the paper's robot)
      surface = "carpet"           # optional: the surface (default: unnamed)
      [[gait]]                     # one table per gait
      name = "B"                   # a name, unique in the library
      label = "R"                  # optional: R, T1..TN
      role = "rotation"            # rotation | translation | other (measured, not planned with)
      states = [16, 7, 5, 11, 14]  # a cycle of state numbers 1..2^N, no state twice in a row
      period = 2.25                # optional (s): default states x the robot's time per state
      motion = [dx, dy, dtheta]    # per cycle, m m rad, body frame of the cycle's start
      covariance = [[...], ...]    # optional 3x3 (default zeros), symmetric, PSD
      cycles_measured = 0          # optional: cycles behind motion and covariance
      note = "..."                 # optional
      [synthesis]                  # optional record of how it was made (not read)

- a section per surface::

      robot = "terresoro3"
      description = "..."          # optional
      [[library]]
      surface = "black_mat"        # required here, unique in the file
      name = "mat"                 # optional (default: the surface)
      description = "..."          # optional
      [[library.gait]]             # as [[gait]] above
      ...
      [library.synthesis]          # optional record (not read)

  Either form may state how its gaits' means drift within a run, for the surface filter
  (``agents/planner/surface_filter.py``; absent: the filter's defaults, measured on the real
  three-limb runs)::

      [identification]             # optional, for every library of the file
      drift_std = [0.00025, 0.00025, 0.004]  # m, m, rad: the mean's random walk per cycle
      model_std = [0.001, 0.001, 0.01]       # m, m, rad: the library mean's own error
      model_cycles = 10            # cycles of drift the library mean is taken to be off by

Today's four-limb files load unchanged: one library for one unnamed surface of
``terresoro4``; a library of the paper's robot with no surface writes exactly as before.
:func:`load_library` returns one library (``surface=`` picks one of several), and
:func:`load_libraries` a robot's libraries from one or more files, refusing two libraries
for one surface. Every refusal is a :class:`GaitError` naming the file, the key and the
reason (an unknown robot, a state outside 1..2^N, two libraries for one surface, ...).
"""

from __future__ import annotations

import functools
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
    "gait_table",
    "GaitLibraries",
    "load_library",
    "load_libraries",
    "state_bits",
    "state_number",
    "GAITS_DIR",
    "STATE_DURATION",
    "DEFAULT_ROBOT",
]

GAITS_DIR = Path(__file__).resolve().parent.parent / "gaits"
STATE_DURATION = 0.45  # s per limb state on the robot (50 ms of it unspooling)
# "other": a gait measured on this surface that the planner does not plan with (another
# surface's gait, kept so that the surface can be told from the motion it makes here).
ROLES = ("rotation", "translation", "other")
DEFAULT_ROBOT = "terresoro4"  # the paper's robot: a file that names none is its library
_GAIT_KEYS = {"name", "label", "role", "states", "period", "motion", "covariance"}
_GAIT_KEYS |= {"cycles_measured", "note"}
_SECTION_KEYS = {"surface", "name", "description", "gait", "synthesis"}
# [identification]: how the file's gait means drift within a run (module docstring)
IDENTIFICATION_KEYS = ("drift_std", "model_std", "model_cycles")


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


@functools.lru_cache(maxsize=32)
def _robot(kind: str):
    """The robot description ``kind`` names (cached: every library validation asks)."""
    from common.robot import RobotError, load_robot

    try:
        return load_robot(kind)
    except RobotError as exc:
        raise GaitError(f"key 'robot': unknown robot {kind!r} ({exc})") from None


@dataclass(frozen=True)
class Gait:
    """One gait of the library. ``mean`` and ``cov`` describe one full cycle."""

    name: str
    role: str
    states: tuple[int, ...]
    period: float
    mean: np.ndarray  # (3,) dx m, dy m, dtheta rad, body frame of the cycle's start
    cov: np.ndarray  # (3, 3)
    label: str = ""  # the paper's name: R, T1..TN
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

    def validate(self, n_states: int = 16, robot: str = DEFAULT_ROBOT) -> None:
        """Raise GaitError naming this gait and what is wrong; states are 1..``n_states``
        (the states of ``robot``)."""
        where = f"gait {self.name!r}"
        if not self.name:
            raise GaitError("a gait has an empty name")
        if self.role not in ROLES:
            raise GaitError(f"{where}: role {self.role!r} is not one of {ROLES}")
        if len(self.states) < 2:
            raise GaitError(f"{where}: a cycle needs at least 2 states, got {list(self.states)}")
        for s in self.states:
            if not isinstance(s, (int, np.integer)) or not 1 <= s <= n_states:
                why = f"state {s!r} is not a state number in 1..{n_states}"
                if robot != DEFAULT_ROBOT or n_states != 16:
                    why += f" (robot {robot!r} has {n_states} states)"
                if isinstance(s, (int, np.integer)) and s > n_states:
                    why += ": a gait of a robot with more limbs?"
                raise GaitError(f"{where}: {why}")
        _check_cycle(self.states, where)
        if not (math.isfinite(self.period) and self.period > 0):
            raise GaitError(f"{where}: period {self.period} must be a positive number of seconds")
        if self.mean.shape != (3,) or not np.all(np.isfinite(self.mean)):
            raise GaitError(f"{where}: motion must be 3 finite numbers (dx m, dy m, dtheta rad)")
        if abs(self.mean[2]) >= math.pi:
            raise GaitError(f"{where}: per-cycle rotation {self.mean[2]} must be within (-pi, pi)")
        _check_covariance(self.cov, where)


def _check_cycle(states, where: str) -> None:
    for i, s in enumerate(states):
        nxt = states[(i + 1) % len(states)]
        if s == nxt:
            raise GaitError(
                f"{where}: states {list(states)} are not a cycle of transitions: "
                f"state {s} follows itself" + (" (last to first)" if i == len(states) - 1 else "")
            )


def _check_covariance(c: np.ndarray, where: str) -> None:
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
    """A rotation gait and translation gaits, by name (``B``) or label (``R``, ``T1``), of
    one robot (``robot``: a shipped name or a description file) on one surface (``""``:
    unnamed)."""

    name: str
    gaits: dict[str, Gait] = field(default_factory=dict)
    description: str = ""
    path: str = ""
    robot: str = DEFAULT_ROBOT
    surface: str = ""
    # the file's [identification] table (module docstring): {} = the filter's defaults
    identification: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.validate()

    @property
    def n_states(self) -> int:
        """``2^N``: the state count of the library's robot."""
        return _robot(self.robot).n_states

    @property
    def transition_time(self) -> float:
        """The robot's time per state (s)."""
        return _robot(self.robot).transition_time

    def validate(self) -> None:
        if not isinstance(self.surface, str) or self.surface != self.surface.strip():
            raise GaitError(f"library {self.name!r}: key 'surface' {self.surface!r} is no name")
        n_states = self.n_states
        for g in self.gaits.values():
            g.validate(n_states, self.robot)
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
        return GaitLibrary(
            self.name,
            gaits,
            self.description,
            self.path,
            self.robot,
            self.surface,
            dict(self.identification),
        )

    # -- files -------------------------------------------------------------------------------
    def to_toml(self) -> str:
        """The library as TOML text, readable by :func:`load_library`."""
        return toml_file.dumps(self.to_toml_data(), LIBRARY_HEADER)

    def to_toml_data(self, section: bool = False) -> dict:
        """The library as the table :func:`to_toml` writes (plain Python values); with
        ``section`` as a ``[[library]]`` section (surface first, no robot, gaits in
        ``gait``). ``robot`` and ``surface`` are written only where they are not the
        paper's robot and the unnamed surface, so its files read and write as before."""
        data: dict = {"surface": self.surface} if section else {}
        data["name"] = self.name
        if self.description:
            data["description"] = self.description
        if not section:
            if self.robot != DEFAULT_ROBOT:
                data["robot"] = self.robot
            if self.surface:
                data["surface"] = self.surface
            if self.identification:
                data["identification"] = _identification_table(self.identification)
        gaits = [gait_table(g) for g in self.gaits.values()]
        if gaits:
            data["gait"] = gaits
        return data

    def save(self, path: str | Path) -> None:
        """Write the library to ``path`` (atomically: a crash leaves the old file)."""
        toml_file.write_text(path, self.to_toml())


def gait_table(g: Gait) -> dict:
    """One gait as the `[[gait]]` table a library file holds (plain Python values)."""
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
    return t


@dataclass
class GaitLibraries:
    """One robot's gait libraries, one per surface (``surface -> GaitLibrary``)."""

    robot: str = DEFAULT_ROBOT
    libraries: dict[str, GaitLibrary] = field(default_factory=dict)
    description: str = ""
    # where each surface's library was read from (for the refusal of a second one)
    sources: dict[str, str] = field(default_factory=dict)
    # the file's [identification] table, written with it (each library carries its own)
    identification: dict = field(default_factory=dict)

    def add(self, lib: GaitLibrary, where: str = "") -> None:
        """Add ``lib``; refuses another robot's library and a second one for a surface."""
        where = where or lib.path or lib.name
        if lib.robot != self.robot:
            raise GaitError(
                f"{where}: key 'robot': library {lib.name!r} is of robot {lib.robot!r}, the "
                f"others of {self.robot!r} (one robot's libraries only)"
            )
        if lib.surface in self.libraries:
            first = self.sources.get(lib.surface, "")
            raise GaitError(
                f"{where}: key 'surface': two libraries for surface {_surface(lib.surface)}"
                + (f" (the first in {first})" if first else "")
            )
        self.libraries[lib.surface] = lib
        self.sources[lib.surface] = where

    @property
    def surfaces(self) -> list[str]:
        """The surfaces that have a library, in file order (``""``: the unnamed one)."""
        return list(self.libraries)

    def __getitem__(self, surface: str) -> GaitLibrary:
        lib = self.libraries.get(surface)
        if lib is None:
            raise KeyError(
                f"no library for surface {_surface(surface)} of robot {self.robot!r}; it has "
                + ", ".join(_surface(s) for s in self.surfaces)
            )
        return lib

    def __iter__(self):
        return iter(self.libraries.values())

    def __len__(self) -> int:
        return len(self.libraries)

    def to_toml_data(self) -> dict:
        """One library: its flat form; several: a ``[[library]]`` section per surface."""
        libs = list(self.libraries.values())
        if len(libs) == 1 and not self.description:
            return libs[0].to_toml_data()
        if any(not lib.surface for lib in libs):
            raise GaitError("a file of several libraries needs every one's surface named")
        data: dict = {}
        if self.robot != DEFAULT_ROBOT:
            data["robot"] = self.robot
        if self.description:
            data["description"] = self.description
        if self.identification:
            data["identification"] = _identification_table(self.identification)
        data["library"] = [lib.to_toml_data(section=True) for lib in libs]
        return data

    def save(self, path: str | Path) -> Path:
        """Write every library to one file (atomically); returns the path."""
        return toml_file.write_text(path, toml_file.dumps(self.to_toml_data(), LIBRARY_HEADER))


def _surface(s: str) -> str:
    return repr(s) if s else "(unnamed)"


def _identification_table(ident: dict) -> dict:
    """The ``[identification]`` table as written (plain floats, in the keys' order)."""
    out: dict = {}
    for k in IDENTIFICATION_KEYS:
        if k in ident:
            v = ident[k]
            out[k] = float(v) if k == "model_cycles" else [float(a) for a in v]
    return out


def _identification(data: dict, p: Path) -> dict:
    """The file's optional ``[identification]`` table, checked: ``drift_std`` and
    ``model_std`` 3 numbers >= 0 (m, m, rad), ``model_cycles`` a number >= 0; {} if absent."""
    t = data.get("identification")
    if t is None:
        return {}
    where = f"gait library {p}: [identification]"
    if not isinstance(t, dict):
        raise GaitError(f"{where}: must be a table")
    unknown = set(t) - set(IDENTIFICATION_KEYS)
    if unknown:
        raise GaitError(
            f"{where}: unknown keys {sorted(unknown)} (it has {', '.join(IDENTIFICATION_KEYS)})"
        )
    out: dict = {}
    for k in ("drift_std", "model_std"):
        if k not in t:
            continue
        v = t[k]
        ok = isinstance(v, list) and len(v) == 3
        ok = ok and all(isinstance(a, (int, float)) and not isinstance(a, bool) for a in v)
        if not ok or not all(math.isfinite(a) and a >= 0 for a in v):
            raise GaitError(f"{where}: key {k!r} must be 3 numbers >= 0 (m, m, rad), got {v!r}")
        out[k] = tuple(float(a) for a in v)
    if "model_cycles" in t:
        v = t["model_cycles"]
        ok = isinstance(v, (int, float)) and not isinstance(v, bool)
        if not ok or not (math.isfinite(v) and v >= 0):
            raise GaitError(f"{where}: key 'model_cycles' must be a number >= 0, got {v!r}")
        out["model_cycles"] = float(v)
    return out


LIBRARY_HEADER = (
    "terresoro gait library. Motion is per gait cycle, in the body frame of the\n"
    "cycle's start: dx, dy in metres, dtheta in radians; covariance in the same units."
)


def _gait_from_table(t: dict, where: str, transition_time: float = STATE_DURATION) -> Gait:
    if not isinstance(t, dict):
        raise GaitError(f"{where}: each [[gait]] must be a table")
    name = t.get("name")
    if not isinstance(name, str) or not name:
        raise GaitError(f"{where}: a gait needs a 'name'")
    where = f"{where}: gait {name!r}"
    unknown = set(t) - _GAIT_KEYS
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
    period = t.get("period", len(states) * transition_time)
    if isinstance(period, bool) or not isinstance(period, (int, float)):
        raise GaitError(f"{where}: 'period' must be a number of seconds")
    return Gait(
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


def _read(p: Path) -> dict:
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
    return data


def _robot_key(data: dict, p: Path) -> str:
    """The file's robot: a shipped name, or a description file (relative to the library's
    folder when it is not found as given)."""
    robot = data.get("robot", DEFAULT_ROBOT)
    if not isinstance(robot, str) or not robot.strip():
        raise GaitError(f"gait library {p}: key 'robot' must be a robot's name, got {robot!r}")
    beside = p.parent / robot
    if Path(robot).suffix and not Path(robot).exists() and beside.is_file():
        robot = str(beside)
    try:
        _robot(robot)
    except GaitError as e:
        raise GaitError(f"gait library {p}: {e}") from None
    return robot


def _library(t: dict, where: str, robot: str, name: str, surface: str, path: Path):
    """One library from its ``gait`` tables; errors name ``where``."""
    tables = t.get("gait")
    if not isinstance(tables, list) or not tables:
        raise GaitError(f"{where}: has no [[gait]] tables")
    desc = t.get("description", "")
    if not isinstance(desc, str):
        raise GaitError(f"{where}: key 'description' must be a string")
    tt, n_states = _robot(robot).transition_time, _robot(robot).n_states
    gaits: dict[str, Gait] = {}
    for i, g_table in enumerate(tables):
        g = _gait_from_table(g_table, f"{where}, gait #{i + 1}", tt)
        try:
            g.validate(n_states, robot)
        except GaitError as e:
            raise GaitError(f"{where}, gait #{i + 1}: {e}") from None
        if g.name in gaits:
            raise GaitError(f"{where}: gait {g.name!r} is defined twice")
        gaits[g.name] = g
    try:
        return GaitLibrary(name, gaits, desc, str(path), robot, surface)
    except GaitError as e:
        raise GaitError(f"{where}: {e}") from None


def _surface_key(t: dict, where: str, required: bool) -> str:
    if "surface" not in t and not required:
        return ""
    s = t.get("surface")
    if not isinstance(s, str) or not s.strip() or s != s.strip():
        raise GaitError(f"{where}: key 'surface' must be a surface's name, got {s!r}")
    return s


def _libraries_of(data: dict, p: Path) -> GaitLibraries:
    """Every library of one parsed file (module docstring's two forms)."""
    robot = _robot_key(data, p)
    ident = _identification(data, p)
    out = GaitLibraries(robot, description=str(data.get("description", "")), identification=ident)
    if "library" in data:
        if "gait" in data:
            raise GaitError(
                f"gait library {p}: keys 'gait' and 'library': a file holds either one "
                "library ([[gait]] tables) or a section per surface ([[library]]), not both"
            )
        sections = data["library"]
        if not isinstance(sections, list) or not sections:
            raise GaitError(f"gait library {p}: key 'library' must be [[library]] tables")
        for k, t in enumerate(sections):
            where = f"gait library {p}, library #{k + 1}"
            if not isinstance(t, dict):
                raise GaitError(f"{where}: must be a table")
            unknown = set(t) - _SECTION_KEYS
            if unknown:
                raise GaitError(f"{where}: unknown keys {sorted(unknown)}")
            surface = _surface_key(t, where, required=True)
            where += f" (surface {surface!r})"
            name = str(t.get("name", surface))
            lib = _library(t, where, robot, name, surface, p)
            lib.identification = dict(ident)
            out.add(lib, f"{p}, library #{k + 1}")
        return out
    surface = _surface_key(data, f"gait library {p}", required=False)
    name = str(data.get("name", p.stem))
    lib = _library(data, f"gait library {p}", robot, name, surface, p)
    lib.identification = dict(ident)
    out.add(lib, str(p))
    return out


def _resolve(name_or_path: str | Path) -> Path:
    return shipped.resolve(name_or_path, GAITS_DIR, ".toml", "gait library", GaitError)


def load_libraries(*names_or_paths: str | Path) -> GaitLibraries:
    """One robot's libraries from one or more files (or shipped names), by surface.

    Raises GaitError naming the file, the key and the reason: a bad file, libraries of two
    robots, two libraries for one surface (in one file or across files).
    """
    if not names_or_paths:
        raise GaitError("load_libraries: name at least one gait library file")
    out: GaitLibraries | None = None
    for item in names_or_paths:
        p = _resolve(item)
        libs = _libraries_of(_read(p), p)
        if out is None:
            out = libs
            continue
        for surface, lib in libs.libraries.items():
            out.add(lib, libs.sources[surface])
    return out


def load_library(name_or_path: str | Path = "published", surface: str | None = None) -> GaitLibrary:
    """Load one gait library from a TOML (or JSON) file, or a shipped one by name
    (``published``); ``surface`` picks one of a file's libraries (needed when it has several).

    Raises GaitError naming the file and what is wrong.
    """
    p = _resolve(name_or_path)
    libs = _libraries_of(_read(p), p)
    if surface is None:
        if len(libs) == 1:
            return next(iter(libs))
        raise GaitError(
            f"gait library {p}: holds libraries for surfaces "
            + ", ".join(_surface(s) for s in libs.surfaces)
            + ": name one (surface)"
        )
    try:
        return libs[surface]
    except KeyError as e:
        raise GaitError(f"gait library {p}: {e.args[0]}") from None
