"""Which gait lives in which slot of the board (both dialects)."""

from __future__ import annotations

__all__ = ["SlotMap"]


class SlotMap:
    """Which gait lives in which board slot.

    Legacy slots are the letters ``A``..``J``: a gait whose name is a free letter of those
    keeps it (so ``G`` is stored as slot ``G`` like the original host did); any other name
    (``K``, ``T1``, ``rotate``) gets a free slot. When all are taken, the least recently used
    slot not in use is re-assigned. A slot holds one (name, states) pair; defining a gait
    anew with other states re-defines its slot.
    """

    def __init__(self, slots) -> None:
        self.slots = list(slots)
        self._owner: dict[object, tuple[str, tuple[int, ...]]] = {}
        self._defined: set[object] = set()
        self._clock = 0
        self._used: dict[object, int] = {}

    def lookup(self, name: str, states) -> tuple[object, bool]:
        """(slot, already defined on the board) for gait ``name`` with ``states``."""
        key = (name, tuple(states))
        self._clock += 1
        for slot, owner in self._owner.items():
            if owner[0] == name:
                self._used[slot] = self._clock
                if owner == key:
                    return slot, slot in self._defined
                self._owner[slot] = key
                self._defined.discard(slot)
                return slot, False
        if name in self.slots and name not in self._owner:
            slot = name
        else:
            free = [s for s in self.slots if s not in self._owner]
            # Prefer a slot whose own letter no gait is likely to claim later: from the end.
            if free:
                slot = free[-1]
            else:
                slot = min(self._owner, key=lambda s: self._used.get(s, 0))
        self._owner[slot] = key
        self._defined.discard(slot)
        self._used[slot] = self._clock
        return slot, False

    def mark_defined(self, slot) -> None:
        self._defined.add(slot)

    def forget(self) -> None:
        """The board lost its slots (reset, reconnect)."""
        self._defined.clear()

    def owner(self, slot) -> tuple[str, tuple[int, ...]] | None:
        return self._owner.get(slot)
