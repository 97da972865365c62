"""What both dialects share: the state numbers' limb bits, the encoders' error, the
decoders' item for bytes they do not understand."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["ProtocolError", "bits_of", "state_of_bits", "check_states", "Garbage"]


class ProtocolError(ValueError):
    """A command that cannot be encoded (bad slot, state, count); the text says which."""


def bits_of(state: int) -> str:
    """The 4-character limb string of state number ``state`` (1..16), limb 1 first."""
    if not 1 <= int(state) <= 16:
        raise ProtocolError(f"state {state} is not in 1..16")
    return format(int(state) - 1, "04b")


def state_of_bits(bits: str) -> int:
    """The state number (1..16) of a 4-character limb string, limb 1 first."""
    return int(bits, 2) + 1


def check_states(states) -> list[int]:
    """``states`` as a list of state numbers; raises ProtocolError naming a bad one."""
    out = []
    for s in states:
        if isinstance(s, bool) or not isinstance(s, int) or not 1 <= s <= 16:
            raise ProtocolError(f"state {s!r} is not an integer in 1..16")
        out.append(s)
    if not out:
        raise ProtocolError("a gait needs at least one state")
    return out


@dataclass(frozen=True)
class Garbage:
    """Bytes that are no valid line of the dialect (counted and ignored by the bridge)."""

    data: bytes
