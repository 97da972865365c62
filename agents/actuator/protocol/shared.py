"""What both dialects share: the state numbers' limb bits, the encoders' error, the
decoders' item for bytes they do not understand.

States are numbered 1..2^N for a board of N limbs (state m is m-1 in binary, limb 1 the
most significant bit); N is 4 unless a function is told otherwise (the legacy dialect is
the published four-limb sketch; a v1 board says its limb count in its hello reply).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = [
    "ProtocolError",
    "DEFAULT_LIMBS",
    "MAX_LIMBS",
    "bits_of",
    "state_of_bits",
    "check_states",
    "check_limbs",
    "max_state",
    "Garbage",
]

DEFAULT_LIMBS = 4  # the paper's robot; a board that does not say otherwise has four
MAX_LIMBS = 6  # a v1 board's pin pairs (2..13 on an Uno); states stay within a byte


class ProtocolError(ValueError):
    """A command that cannot be encoded (bad slot, state, count); the text says which."""


def check_limbs(limbs: int) -> int:
    """``limbs`` as an int in 1..:data:`MAX_LIMBS`; raises ProtocolError otherwise."""
    if isinstance(limbs, bool) or not isinstance(limbs, int) or not 1 <= limbs <= MAX_LIMBS:
        raise ProtocolError(f"limb count {limbs!r} is not an integer in 1..{MAX_LIMBS}")
    return limbs


def max_state(limbs: int = DEFAULT_LIMBS) -> int:
    """The largest state number of a board of ``limbs`` limbs, ``2^N``."""
    return 1 << check_limbs(limbs)


def bits_of(state: int, limbs: int = DEFAULT_LIMBS) -> str:
    """The N-character limb string of state number ``state`` (1..2^N), limb 1 first."""
    top = max_state(limbs)
    if not 1 <= int(state) <= top:
        raise ProtocolError(f"state {state} is not in 1..{top} ({limbs} limbs)")
    return format(int(state) - 1, f"0{limbs}b")


def state_of_bits(bits: str) -> int:
    """The state number (1..2^N) of an N-character limb string, limb 1 first."""
    return int(bits, 2) + 1


def check_states(states, limbs: int = DEFAULT_LIMBS) -> list[int]:
    """``states`` as a list of state numbers in 1..2^N; raises ProtocolError naming a bad
    one."""
    top = max_state(limbs)
    out = []
    for s in states:
        if isinstance(s, bool) or not isinstance(s, int) or not 1 <= s <= top:
            raise ProtocolError(f"state {s!r} is not an integer in 1..{top} ({limbs} limbs)")
        out.append(s)
    if not out:
        raise ProtocolError("a gait needs at least one state")
    return out


@dataclass(frozen=True)
class Garbage:
    """Bytes that are no valid line of the dialect (counted and ignored by the bridge)."""

    data: bytes
