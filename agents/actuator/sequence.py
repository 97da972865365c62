"""Splitting a long state sequence (a GaitCommand with ``sequence``) into stored gaits.

A tour (241 states) does not fit one gait slot of either board: the legacy firmware's
``define <slot> <states...> end `` must fit its 63-byte receive buffer, and a v1 ``def``
holds at most 20 states in an 80-byte line. The bridge therefore runs the sequence as
consecutive chunks, each run once: chunk k+1 begins with the state after chunk k's last,
so the board's first transition of chunk k+1 is the sequence's edge from chunk k's last
state (the limbs rest in that state in between). Every edge is executed exactly once and
nothing else happens between chunks; the only transition outside the sequence is the one
into its first state, from wherever the board was.
"""

from __future__ import annotations

from collections.abc import Callable

from agents.actuator import protocol as P

__all__ = ["chunk_sequence", "legacy_fits", "v1_fits", "LEGACY_MAX_STATES"]

# The published sketch's per-slot array is not documented; the 63-byte buffer is the limit
# that bites (at most 25 one-digit states), this cap keeps well inside any plausible array.
LEGACY_MAX_STATES = 24


def legacy_fits(states: list[int]) -> bool:
    """Whether ``define J <states> end `` fits the legacy receive buffer (slot letters are
    all one byte, so the slot does not matter)."""
    return (
        len(states) <= LEGACY_MAX_STATES and len(P.legacy_define("J", states)) <= P.LEGACY_RX_BUFFER
    )


def v1_fits(states: list[int], limbs: int = P.DEFAULT_LIMBS) -> bool:
    """Whether a v1 ``def`` of ``states`` fits a board of ``limbs`` limbs, with the largest
    command id."""
    if len(states) > P.V1_MAX_STATES:
        return False
    try:
        P.encode_v1_command(P.V1Command(P.V1_MAX_ID, "def", (P.V1_SLOTS - 1, *states)), limbs)
    except P.ProtocolError:
        return False
    return True


def chunk_sequence(states, fits: Callable[[list[int]], bool]) -> list[list[int]]:
    """Greedy split of ``states`` into consecutive chunks, each as long as ``fits`` allows;
    their concatenation is ``states`` (no state repeated, none dropped)."""
    seq = list(states)
    if not seq:
        raise ValueError("an empty state sequence has no chunks")
    chunks: list[list[int]] = []
    k = 0
    while k < len(seq):
        n = 1
        if not fits(seq[k : k + 1]):
            raise ValueError(f"state {seq[k]} alone does not fit the board's gait slot")
        while k + n < len(seq) and fits(seq[k : k + n + 1]):
            n += 1
        chunks.append(seq[k : k + n])
        k += n
    return chunks
