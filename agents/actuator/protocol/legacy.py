"""The ``legacy`` dialect: the published TerreSoRo firmware, byte for byte.

9600 baud, words ended by a space, ``define <slot> <states...> end ``, ``start <slot>
<cycles> ``; replies ``#Defined``, ``State N: bbbb`` at a state's begin and its ``\\r\\n`` at
its end, ``#Completed Cycle <slot> <n> times``, and the boot banner of 16 ``State m = bbbb
\\r\\n`` lines. Slots are the letters ``A``..``J`` only.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from agents.actuator.protocol.shared import (
    Garbage,
    ProtocolError,
    bits_of,
    check_states,
    state_of_bits,
)

__all__ = [
    "LEGACY_SLOTS",
    "LEGACY_RX_BUFFER",
    "legacy_define",
    "legacy_start",
    "legacy_banner",
    "legacy_define_reply",
    "legacy_state_begin",
    "legacy_completed",
    "LegacyDecoder",
    "Banner",
    "StateBegin",
    "StateEnd",
    "Index",
    "Value",
    "Defined",
    "Completed",
]

LEGACY_SLOTS = "ABCDEFGHIJ"
# The published sketch reads a 64-byte ring buffer, of which 63 bytes hold data.
LEGACY_RX_BUFFER = 63


def _check_slot(slot: str) -> str:
    if not isinstance(slot, str) or len(slot) != 1 or slot not in LEGACY_SLOTS:
        raise ProtocolError(f"legacy slot {slot!r} is not one of the letters A..J")
    return slot


def legacy_define(slot: str, states) -> bytes:
    """``define <slot> <states...> end `` (every word ended by one space, no line end)."""
    _check_slot(slot)
    words = ["define", slot, *(str(s) for s in check_states(states)), "end"]
    return ("".join(w + " " for w in words)).encode("ascii")


def legacy_start(slot: str, cycles: int) -> bytes:
    """``start <slot> <cycles> ``: run ``slot`` ``cycles`` times (it cannot be interrupted)."""
    _check_slot(slot)
    if isinstance(cycles, bool) or not isinstance(cycles, int) or not 0 <= cycles <= 32767:
        raise ProtocolError(f"cycle count {cycles!r} is not in 0..32767 (an Arduino int)")
    return f"start {slot} {cycles} ".encode("ascii")


def legacy_banner() -> bytes:
    """The 16 boot lines ``State m = bbbb \\r\\n`` the published sketch prints at reset."""
    return b"".join(f"State {m} = {bits_of(m)} \r\n".encode() for m in range(1, 17))


def legacy_define_reply(slot: str, states) -> bytes:
    """What the published sketch answers to ``define``: index, stored values, ``#Defined``.

    Values are stored as signed bytes and zeros are not printed.
    """
    index = LEGACY_SLOTS.index(slot) if slot in LEGACY_SLOTS else -1
    out = [f"The index is {index}\r\n"]
    for s in states:
        v = ((int(s) + 128) % 256) - 128
        if v != 0:
            out.append(f"{v}\r\n")
    out.append("#Defined\r\n")
    return "".join(out).encode("ascii")


def legacy_state_begin(state: int) -> bytes:
    """``State N: bbbb`` as sent when a state begins (its ``\\r\\n`` follows at its end)."""
    return f"State {state}: {bits_of(state)}".encode("ascii")


def legacy_completed(slot: str, count: int) -> bytes:
    return f"#Completed Cycle {slot} {count} times\r\n".encode("ascii")


@dataclass(frozen=True)
class Banner:
    """One boot-banner line ``State m = bbbb``: the board has just reset."""

    state: int


@dataclass(frozen=True)
class StateBegin:
    """``State N: bbbb``: state N (limb bits ``bits``) has begun."""

    state: int
    bits: str


@dataclass(frozen=True)
class StateEnd:
    """The ``\\r\\n`` that ends the running state's line."""


@dataclass(frozen=True)
class Index:
    """``The index is N`` (first reply line to ``define``)."""

    index: int


@dataclass(frozen=True)
class Value:
    """A stored value echoed after ``define``."""

    value: int


@dataclass(frozen=True)
class Defined:
    """``#Defined``: the define is complete."""


@dataclass(frozen=True)
class Completed:
    """``#Completed Cycle <slot> <n> times``: a ``start`` has finished."""

    slot: str
    count: int


_L_BANNER = re.compile(rb"State (\d{1,2}) = ([01]{4}) \r\n")
_L_BEGIN = re.compile(rb"State (\d{1,2}): ([01]{4})")
_L_INDEX = re.compile(rb"The index is (-?\d{1,3})")
_L_VALUE = re.compile(rb"-?\d{1,4}")
_L_DONE = re.compile(rb"#Completed Cycle (\S{1,8}) (-?\d{1,6}) times")
# A valid legacy line is at most ~40 bytes; anything longer without a line end is noise.
_L_MAX_PENDING = 96


class LegacyDecoder:
    """Incremental decoder of the legacy board's output.

    ``feed(data)`` returns the items completed by ``data``. ``State N: bbbb`` is reported as
    soon as its four bits arrive (not when its line ends), so a host learns of each state's
    begin at once. Never raises on any input.
    """

    def __init__(self) -> None:
        self._buf = b""
        self.garbage = 0

    def feed(self, data: bytes) -> list:
        self._buf += bytes(data)
        out: list = []
        while self._buf:
            item = self._next()
            if item is None:
                break
            if isinstance(item, Garbage):
                self.garbage += 1
            out.append(item)
        return out

    def _next(self):
        buf = self._buf
        if buf.startswith(b"State "):
            m = _L_BANNER.match(buf)
            if m:
                self._buf = buf[m.end() :]
                st = int(m.group(1))
                if 1 <= st <= 16 and state_of_bits(m.group(2).decode()) == st:
                    return Banner(st)
                return Garbage(m.group(0))
            m = _L_BEGIN.match(buf)
            if m:
                self._buf = buf[m.end() :]
                st = int(m.group(1))
                bits = m.group(2).decode()
                if 1 <= st <= 16 and state_of_bits(bits) == st:
                    return StateBegin(st, bits)
                return Garbage(m.group(0))
        idx = buf.find(b"\r\n")
        st = buf.find(b"State ", 1)
        if st >= 0 and (idx < 0 or st < idx):
            # Noise before a state line: drop the noise, keep the line (resynchronise).
            self._buf = buf[st:]
            return Garbage(buf[:st])
        if idx < 0:
            if len(buf) > _L_MAX_PENDING:
                self._buf = b""
                return Garbage(buf)
            return None
        line, self._buf = buf[:idx], buf[idx + 2 :]
        return self._line(line)

    @staticmethod
    def _line(line: bytes):
        if line == b"":
            return StateEnd()
        if line == b"#Defined":
            return Defined()
        m = _L_INDEX.fullmatch(line)
        if m:
            return Index(int(m.group(1)))
        if _L_VALUE.fullmatch(line):
            return Value(int(line))
        m = _L_DONE.fullmatch(line)
        if m:
            try:
                slot = m.group(1).decode("ascii")
            except UnicodeDecodeError:
                return Garbage(line)
            return Completed(slot, int(m.group(2)))
        return Garbage(line)

    def pending(self) -> bytes:
        return self._buf
