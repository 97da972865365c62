"""Symmetric gaits are an assumption to check: T2..TN against the best cycle for their
direction.

The synthesis derives T_k+1 from T1 by rotating the limb bits by k places
(:mod:`agents.gaits.synthesis`): on a symmetric robot it moves as T1 turned by ``k 360/N``
degrees. On a robot whose limbs differ (``variant:7919``: T3 = states 2 1 truly moves
2.1 mm a cycle) it can fall far short of what the robot can do in that direction, and the
planner then pays for it in time. :func:`check_rotated` solves the BILP for each derived
gait's direction from the data and, where the derived gait's speed (predicted, or measured
when given) is below ``SHORTFALL`` times the solved gait's predicted speed, replaces it.

Speeds are compared per second (progress along the direction divided by the gait's period),
not per cycle: the planner minimises time to the goal (sum of cycles x period), and a gait of
more states takes longer per cycle.
"""

from __future__ import annotations

import dataclasses
import math

from agents.gaits.synthesis import Synthesis, SynthesizedGait, synthesize
from common.primitives import Primitives

__all__ = [
    "SHORTFALL",
    "speed_along",
    "solve_direction",
    "check_rotated",
    "replaced_labels",
    "Replacement",
]

SHORTFALL = 0.6  # a derived gait slower than this fraction of the solved one is replaced


@dataclasses.dataclass
class Replacement:
    """What :func:`check_rotated` decided for one derived gait."""

    label: str
    rotated: SynthesizedGait
    solved: SynthesizedGait
    rotated_speed: float  # m/s along the direction (measured when ``measured`` said so)
    solved_speed: float  # m/s, predicted
    measured: bool
    replace: bool

    def to_json(self) -> dict:
        """The entry of ``gaits synthesize --check-symmetry --json`` (SI: m/s)."""
        return {
            "label": self.label,
            "rotated_states": list(self.rotated.states),
            "direction_deg": self.rotated.expected_direction_deg,
            "rotated_speed": self.rotated_speed,
            "solved_states": list(self.solved.states),
            "solved_speed": self.solved_speed,
            "measured": self.measured,
            "replaced": self.replace,
        }

    def line(self) -> str:
        what = "measured" if self.measured else "predicted"
        verdict = (
            f"replaced: {self.label} = states {' '.join(map(str, self.solved.states))}, "
            "solved from the data for its direction"
            if self.replace
            else "kept (symmetry holds)"
        )
        return (
            f"{self.label} {' '.join(map(str, self.rotated.states))} (T1 with limbs rotated): "
            f"{self.rotated_speed * 1000:.2f} mm/s {what} along "
            f"{self.rotated.expected_direction_deg:g} deg against "
            f"{self.solved_speed * 1000:.2f} mm/s for the best cycle there: {verdict}"
        )


def speed_along(mean, period: float, direction_deg: float) -> float:
    """Progress along ``direction_deg`` per second (m/s) of a motion per cycle ``mean``."""
    phi = math.radians(direction_deg)
    return float(mean[0] * math.cos(phi) + mean[1] * math.sin(phi)) / period


def solve_direction(prims: Primitives, result: Synthesis, label: str, phi: float):
    """The BILP's translation gait for direction ``phi`` with ``result``'s weights, robot,
    surface and broken limb, labelled ``label``."""
    w = dataclasses.replace(result.weights, directions_deg=[float(phi)])
    r = synthesize(prims, w, robot=result.robot, surface=result.surface,
                   broken_limb=result.broken_limb)  # fmt: skip
    g = next(g for g in r.gaits if g.kind == "translation" and g.name.startswith("trans"))
    g.label, g.name = label, label
    g.expected_direction_deg = float(phi)
    g.prediction = "the primitives' means (solved for this direction: the rotated T1 fell short)"
    return g


def check_rotated(
    prims: Primitives,
    result: Synthesis,
    measured: dict | None = None,
    shortfall: float = SHORTFALL,
    force: tuple[str, ...] = (),
) -> list[Replacement]:
    """Every gait derived by symmetry against the best cycle for its direction; replaces,
    in ``result``, those that fall short (module doc). ``measured``: label -> motion per
    cycle as characterized (else the predictions are compared); ``force``: labels replaced
    whatever the comparison (a decision made earlier on measurements, when resuming)."""
    out = []
    for g in list(result.gaits):
        if g.source == "BILP" or g.expected_direction_deg is None or not g.label:
            continue
        phi = g.expected_direction_deg
        solved = solve_direction(prims, result, g.label, phi)
        m = (measured or {}).get(g.label)
        rot = speed_along(g.mean if m is None else m, g.period, phi)
        best = speed_along(solved.mean, solved.period, phi)
        short = rot < shortfall * best or g.label in force
        rep = Replacement(g.label, g, solved, rot, best, m is not None, short)
        if rep.replace:
            g.label = ""  # the rotated one stays among the solved problems, unlabelled
            result.gaits.append(solved)
        out.append(rep)
    return out


def replaced_labels(result: Synthesis) -> list[str]:
    """The labels whose gait was solved for its direction instead of derived by symmetry."""
    return [
        lb for lb in result.labels[2:] if "rotated T1 fell short" in result.by_label(lb).prediction
    ]
