"""The robot description: how many limbs, how fast, which markers, which firmware.

Design note. Today four limbs, 16 states and 240 motion primitives are constants spread over
``common/primitives.py``, ``common/gaits.py``, ``agents/gaits/*``, the simulator, the board
emulator and the localizer. This module makes the robot a *description* (a small TOML file)
from which all of those numbers derive, so that the three-limb TerreSoRo (8 states, 56
primitives) runs through the same code. It is wired into nothing yet; later work will read
a :class:`Robot` (``--robot-kind NAME|FILE``) in the Euler-tour generator and learner, the
primitives table and gait library (their sizes), the BILP synthesis (graph size, symmetric
gaits), the simulator's body and renderer (limbs drawn, markers), the board emulator and
firmware (limb count, dialects), the localizer (marker layout) and the Foxglove view.

Derived from the description (all pure functions of the limb count N, also as methods):

- states ``1..2^N``: state ``m`` is the binary form of ``m-1``, limb 1 the most significant
  bit (:func:`state_bits`, :func:`state_of`), as in the reference data's READMEs;
- motion primitives: the ``N_s (N_s - 1)`` ordered pairs of distinct states, labelled
  ``(N_s - 1)(i - 1) + (j - 1) - [j > i] + 1`` (:func:`primitive_label`,
  :func:`primitive_of`), which for N = 4 is ``common.primitives.edge_label``;
- symmetric gaits: rotating a gait's limb bits right by one place (limb k's role goes to
  limb k+1) turns its direction of motion by ``+360/N`` degrees, counter-clockwise
  (:func:`rotate_limbs`, :func:`symmetric_gaits`, :func:`direction_turn_deg`): in the
  published four-limb library T1 = 3 15 1 moves along +x and T2 = 2 8 1, its rotation by
  one place, along +y. For three limbs the same sense assumes the limbs are numbered in
  the same rotational sense, to be checked on the gait runs.

File format (``common/robots/<name>.toml``; every key required unless marked optional)::

    format = "terresoro-robot"     # fixed
    version = 1                    # fixed
    name = "terresoro4"            # the name ``load_robot`` finds it by
    description = "..."            # optional, free text
    limbs = 4                      # N, 1..8; states 1..2^N
    transition_time = 0.45         # s per state (the board's fixed time per limb state)
    dialects = ["legacy", "v1"]    # serial dialects the robot's firmware speaks
                                   # (``legacy``: the published four-limb sketch, N = 4 only)

    [markers]
    count = 4                      # markers on the hub
    layout = [[0.038, 0.0], ...]   # count points (m), body frame: x forward, y left,
                                   # origin at the hub centre
    symmetry = 1                   # optional (1): the layout's rotational order k: it maps
                                   # onto itself turned by 360/k deg, so one frame gives the
                                   # heading only modulo 360/k deg (checked to 2 mm)
    measured = "..."               # optional, free text: where the layout comes from

:func:`load_robot` takes a shipped name (``terresoro4``, the default, or ``terresoro3``) or
a path; a bad file raises :class:`RobotError` naming the file, the key and the reason.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from common import shipped

__all__ = [
    "RobotError",
    "Robot",
    "load_robot",
    "robot_from_dict",
    "ROBOTS_DIR",
    "DEFAULT_ROBOT",
    "DIALECTS",
    "n_states",
    "n_primitives",
    "state_bits",
    "state_of",
    "primitive_label",
    "primitive_of",
    "rotate_limbs",
    "symmetric_gaits",
    "direction_turn_deg",
]

ROBOTS_DIR = Path(__file__).resolve().parent / "robots"
DEFAULT_ROBOT = "terresoro4"
FORMAT = "terresoro-robot"
DIALECTS = ("legacy", "v1")
MAX_LIMBS = 8
SYMMETRY_TOLERANCE = 0.002  # m: a layout turned by 360/k deg must land this close to itself
_TOP_KEYS = {"format", "version", "name", "description", "limbs", "transition_time", "dialects"}
_REQUIRED = _TOP_KEYS - {"description"}
_MARKER_KEYS = {"count", "layout", "symmetry", "measured"}


class RobotError(ValueError):
    """A robot description or a state, label or bit pattern that does not fit the robot."""


# -- helpers of the limb count ------------------------------------------------------------------


def _check_limbs(limbs: int) -> int:
    if isinstance(limbs, bool) or not isinstance(limbs, int | np.integer):
        raise RobotError(f"limb count {limbs!r} is not an integer")
    if not 1 <= limbs <= MAX_LIMBS:
        raise RobotError(f"limb count {limbs} is not in 1..{MAX_LIMBS}")
    return int(limbs)


def n_states(limbs: int) -> int:
    """Number of robot states, ``2^N``."""
    return 1 << _check_limbs(limbs)


def n_primitives(limbs: int) -> int:
    """Number of motion primitives (edges of the complete state digraph), ``N_s (N_s - 1)``."""
    s = n_states(limbs)
    return s * (s - 1)


def _check_state(state, limbs: int) -> int:
    s = n_states(limbs)
    if isinstance(state, bool) or int(state) != state or not 1 <= int(state) <= s:
        raise RobotError(f"state {state} is not in 1..{s} ({limbs} limbs)")
    return int(state)


def state_bits(state: int, limbs: int) -> tuple[int, ...]:
    """Limb bits (limb 1 first) of state number ``state`` (1..2^N): state m is m-1 in binary,
    limb 1 the most significant bit."""
    v = _check_state(state, limbs) - 1
    return tuple((v >> (limbs - 1 - k)) & 1 for k in range(limbs))


def state_of(bits, limbs: int | None = None) -> int:
    """State number (1..2^N) of limb bits (limb 1 first); ``limbs`` defaults to ``len(bits)``."""
    b = list(bits)
    n = _check_limbs(len(b) if limbs is None else limbs)
    if len(b) != n or any(isinstance(x, bool) or x not in (0, 1) for x in b):
        raise RobotError(f"limb bits {b!r} must be {n} values of 0 or 1")
    b = [int(x) for x in b]
    v = 0
    for x in b:
        v = (v << 1) | x
    return v + 1


def primitive_label(i: int, j: int, limbs: int) -> int:
    """1-based label of the primitive (edge) ``i -> j``: ``(N_s-1)(i-1) + (j-1) - [j > i] + 1``."""
    i, j = _check_state(i, limbs), _check_state(j, limbs)
    if i == j:
        raise RobotError(f"primitive {i} -> {j}: the states must differ")
    return (n_states(limbs) - 1) * (i - 1) + (j - 1) - (1 if j > i else 0) + 1


def primitive_of(label: int, limbs: int) -> tuple[int, int]:
    """States ``(i, j)`` of a 1-based primitive label (inverse of :func:`primitive_label`)."""
    m = n_primitives(limbs)
    if isinstance(label, bool) or int(label) != label or not 1 <= int(label) <= m:
        raise RobotError(f"primitive label {label} is not in 1..{m} ({limbs} limbs)")
    i, r = divmod(int(label) - 1, n_states(limbs) - 1)
    i += 1
    return i, (r + 1 if r + 1 < i else r + 2)


def rotate_limbs(states, places: int, limbs: int) -> list[int]:
    """States with their limb bits rotated right by ``places`` (limb 1 the leftmost bit): the
    gait limb k ran is run by limb k + places. The gait's direction turns by
    ``places * 360/N`` degrees counter-clockwise (:func:`direction_turn_deg`)."""
    k = int(places) % _check_limbs(limbs)
    out = []
    for s in states:
        b = state_bits(s, limbs)
        out.append(state_of(b[-k:] + b[:-k] if k else b, limbs))
    return out


def symmetric_gaits(states, limbs: int) -> list[list[int]]:
    """T1..TN: ``states`` (T1) and its limb rotations by 1..N-1 places, in order."""
    return [rotate_limbs(states, k, limbs) for k in range(_check_limbs(limbs))]


def direction_turn_deg(limbs: int) -> float:
    """Degrees (counter-clockwise) a gait's direction turns per limb rotation: ``360/N``."""
    return 360.0 / _check_limbs(limbs)


# -- the description ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Robot:
    """A robot description (module docstring); the derived helpers are methods here too."""

    name: str
    limbs: int
    transition_time: float
    dialects: tuple[str, ...]
    marker_layout: tuple[tuple[float, float], ...]
    marker_symmetry: int = 1
    description: str = ""
    markers_measured: str = ""
    source: str = ""

    @property
    def n_states(self) -> int:
        """``2^N`` states, numbered 1..2^N."""
        return n_states(self.limbs)

    @property
    def n_primitives(self) -> int:
        """``N_s (N_s - 1)`` motion primitives."""
        return n_primitives(self.limbs)

    @property
    def states(self) -> range:
        """The state numbers, ``range(1, 2^N + 1)``."""
        return range(1, self.n_states + 1)

    @property
    def marker_count(self) -> int:
        """Markers on the hub."""
        return len(self.marker_layout)

    @property
    def direction_turn_deg(self) -> float:
        """``360/N``: the turn between symmetric gaits T_k and T_k+1."""
        return direction_turn_deg(self.limbs)

    def markers(self) -> np.ndarray:
        """The marker layout as a (count, 2) array (m, body frame)."""
        return np.array(self.marker_layout, dtype=float)

    def state_bits(self, state: int) -> tuple[int, ...]:
        """Limb bits (limb 1 first) of a state number."""
        return state_bits(state, self.limbs)

    def state_of(self, bits) -> int:
        """State number of limb bits (limb 1 first)."""
        return state_of(bits, self.limbs)

    def primitive_label(self, i: int, j: int) -> int:
        """1-based label of primitive ``i -> j``."""
        return primitive_label(i, j, self.limbs)

    def primitive_of(self, label: int) -> tuple[int, int]:
        """States ``(i, j)`` of a 1-based primitive label."""
        return primitive_of(label, self.limbs)

    def rotate_limbs(self, states, places: int) -> list[int]:
        """States with their limb bits rotated right by ``places``."""
        return rotate_limbs(states, places, self.limbs)

    def symmetric_gaits(self, states) -> list[list[int]]:
        """T1..TN from T1 = ``states``."""
        return symmetric_gaits(states, self.limbs)


def load_robot(name_or_path: str | Path = DEFAULT_ROBOT) -> Robot:
    """The robot described by a shipped name (``terresoro4``, ``terresoro3``) or a TOML path."""
    p = shipped.resolve(name_or_path, ROBOTS_DIR, ".toml", "robot description", RobotError)
    try:
        doc = tomllib.loads(p.read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotError(f"{p}: cannot read the robot description ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise RobotError(f"{p}: not valid TOML ({exc})") from None
    return robot_from_dict(doc, str(p))


def robot_from_dict(doc: dict, where: str = "robot") -> Robot:
    """A :class:`Robot` from the parsed TOML document; errors name ``where``, the key and why."""

    def fail(key: str, reason: str) -> RobotError:
        return RobotError(f"{where}: key {key!r}: {reason}")

    if not isinstance(doc, dict):
        raise RobotError(f"{where}: a robot description must be a table")
    for key in sorted(set(doc) - _TOP_KEYS - {"markers"}):
        raise fail(key, f"unknown key (known: {', '.join(sorted(_TOP_KEYS | {'markers'}))})")
    for key in sorted(_REQUIRED | {"markers"}):
        if key not in doc:
            raise fail(key, "missing")
    if doc["format"] != FORMAT:
        raise fail("format", f"must be {FORMAT!r}, got {doc['format']!r}")
    if doc["version"] != 1:
        raise fail("version", f"must be 1, got {doc['version']!r}")
    name = doc["name"]
    if not isinstance(name, str) or not name.strip():
        raise fail("name", "must be a non-empty string")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise fail("description", "must be a string")
    limbs = doc["limbs"]
    if isinstance(limbs, bool) or not isinstance(limbs, int) or not 1 <= limbs <= MAX_LIMBS:
        raise fail("limbs", f"must be an integer in 1..{MAX_LIMBS}, got {limbs!r}")
    tt = doc["transition_time"]
    if isinstance(tt, bool) or not isinstance(tt, int | float) or not 0 < tt < 60:
        raise fail("transition_time", f"must be seconds in (0, 60), got {tt!r}")
    dialects = _dialects(doc["dialects"], limbs, fail)
    layout, symmetry, measured = _markers(doc["markers"], fail)
    return Robot(
        name=name,
        limbs=limbs,
        transition_time=float(tt),
        dialects=dialects,
        marker_layout=layout,
        marker_symmetry=symmetry,
        description=description,
        markers_measured=measured,
        source=where,
    )


def _dialects(value, limbs: int, fail) -> tuple[str, ...]:
    if not isinstance(value, list) or not value or not all(isinstance(d, str) for d in value):
        raise fail("dialects", f"must be a non-empty list of names out of {list(DIALECTS)}")
    for d in value:
        if d not in DIALECTS:
            raise fail("dialects", f"{d!r} is not a known dialect ({', '.join(DIALECTS)})")
    if len(set(value)) != len(value):
        raise fail("dialects", "lists a dialect twice")
    if "legacy" in value and limbs != 4:
        raise fail(
            "dialects", f"'legacy' is the published four-limb sketch; this robot has {limbs}"
        )
    return tuple(value)


def _markers(m, fail) -> tuple[tuple[tuple[float, float], ...], int, str]:
    if not isinstance(m, dict):
        raise fail("markers", "must be a table ([markers])")
    for key in sorted(set(m) - _MARKER_KEYS):
        raise fail(f"markers.{key}", f"unknown key (known: {', '.join(sorted(_MARKER_KEYS))})")
    for key in ("count", "layout"):
        if key not in m:
            raise fail(f"markers.{key}", "missing")
    count = m["count"]
    if isinstance(count, bool) or not isinstance(count, int) or count < 2:
        raise fail("markers.count", f"must be an integer >= 2 (a heading needs two), got {count!r}")
    raw = m["layout"]
    ok = isinstance(raw, list) and all(
        isinstance(p, list)
        and len(p) == 2
        and all(isinstance(v, int | float) and not isinstance(v, bool) for v in p)
        for p in raw
    )
    if not ok:
        raise fail("markers.layout", "must be a list of [x, y] pairs of numbers (m)")
    if len(raw) != count:
        raise fail("markers.layout", f"has {len(raw)} points but markers.count is {count}")
    pts = np.array(raw, dtype=float)
    if not np.isfinite(pts).all() or np.abs(pts).max() > 1.0:
        raise fail("markers.layout", "points must be finite and within 1 m of the hub centre")
    gaps = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(count)
    if gaps.min() < 0.001:
        raise fail("markers.layout", "two markers are less than 1 mm apart")
    symmetry = m.get("symmetry", 1)
    if isinstance(symmetry, bool) or not isinstance(symmetry, int) or symmetry < 1:
        raise fail("markers.symmetry", f"must be an integer >= 1, got {symmetry!r}")
    if symmetry > 1 and _symmetry_error(pts, symmetry) > SYMMETRY_TOLERANCE:
        raise fail(
            "markers.symmetry",
            f"the layout turned by {360 / symmetry:g} deg is {_symmetry_error(pts, symmetry) * 1000:.1f} mm "
            f"from itself (more than {SYMMETRY_TOLERANCE * 1000:g} mm)",
        )
    measured = m.get("measured", "")
    if not isinstance(measured, str):
        raise fail("markers.measured", "must be a string")
    return tuple((float(x), float(y)) for x, y in pts), symmetry, measured


def _symmetry_error(pts: np.ndarray, k: int) -> float:
    """Largest distance from a marker turned by 360/k deg about the origin to its nearest
    marker: 0 when the layout has rotational order k."""
    a = 2.0 * math.pi / k
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    turned = pts @ rot.T
    return float(np.linalg.norm(turned[:, None] - pts[None], axis=2).min(axis=1).max())
