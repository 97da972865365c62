"""Serial protocol dialects of the robot's board: pure encoders and decoders, no I/O.

Two dialects (see ``docs/firmware-protocol.md``):

- ``legacy``: the published TerreSoRo firmware, byte for byte (9600 baud, words ended by a
  space, ``define <slot> <states...> end ``, ``start <slot> <cycles> ``; replies
  ``#Defined``, ``State N: bbbb`` at a state's begin and its ``\\r\\n`` at its end,
  ``#Completed Cycle <slot> <n> times``, and the boot banner of 16 ``State m = bbbb \\r\\n``
  lines). Slots are the letters ``A``..``J`` only.
- ``v1``: the project's own line protocol, ``<id> <verb> [args...]*HH\\n`` where ``HH`` is the
  XOR of every byte before ``*`` in two upper-case hex digits; replies ``ack``/``nack`` with
  reason, one ``st`` line per limb-state change (command id, completed cycles, state,
  millis), ``cyc`` per completed cycle, ``done``, ``stopped`` and the ``hello`` banner.

Robot states are the paper's numbers 1..16 (state m is m-1 in binary, limb 1 the most
significant bit), as in ``common.gaits``. Decoders never raise on input bytes: anything
they do not understand becomes a :class:`Garbage` item, which the bridge counts.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

__all__ = [
    "ProtocolError",
    "bits_of",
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
    "Garbage",
    "V1_VERSION",
    "V1_MAX_LINE",
    "V1_SLOTS",
    "V1_MAX_STATES",
    "NACK_REASONS",
    "checksum",
    "v1_frame",
    "v1_unframe",
    "V1Command",
    "V1Reply",
    "encode_v1_command",
    "decode_v1_command",
    "encode_v1_reply",
    "decode_v1_reply",
    "V1Decoder",
    "v1_line_id",
    "SlotMap",
]


class ProtocolError(ValueError):
    """A command that cannot be encoded (bad slot, state, count); the text says which."""


def bits_of(state: int) -> str:
    """The 4-character limb string of state number ``state`` (1..16), limb 1 first."""
    if not 1 <= int(state) <= 16:
        raise ProtocolError(f"state {state} is not in 1..16")
    return format(int(state) - 1, "04b")


def _state_of_bits(bits: str) -> int:
    return int(bits, 2) + 1


# ---------------------------------------------------------------------------------------------
# legacy: the published firmware.

LEGACY_SLOTS = "ABCDEFGHIJ"
# The published sketch reads a 64-byte ring buffer, of which 63 bytes hold data.
LEGACY_RX_BUFFER = 63


def _check_states(states) -> list[int]:
    out = []
    for s in states:
        if isinstance(s, bool) or not isinstance(s, int) or not 1 <= s <= 16:
            raise ProtocolError(f"state {s!r} is not an integer in 1..16")
        out.append(s)
    if not out:
        raise ProtocolError("a gait needs at least one state")
    return out


def _check_slot(slot: str) -> str:
    if not isinstance(slot, str) or len(slot) != 1 or slot not in LEGACY_SLOTS:
        raise ProtocolError(f"legacy slot {slot!r} is not one of the letters A..J")
    return slot


def legacy_define(slot: str, states) -> bytes:
    """``define <slot> <states...> end `` (every word ended by one space, no line end)."""
    _check_slot(slot)
    words = ["define", slot, *(str(s) for s in _check_states(states)), "end"]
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


@dataclass(frozen=True)
class Garbage:
    """Bytes that are no valid line of the dialect (counted and ignored by the bridge)."""

    data: bytes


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
                if 1 <= st <= 16 and _state_of_bits(m.group(2).decode()) == st:
                    return Banner(st)
                return Garbage(m.group(0))
            m = _L_BEGIN.match(buf)
            if m:
                self._buf = buf[m.end() :]
                st = int(m.group(1))
                bits = m.group(2).decode()
                if 1 <= st <= 16 and _state_of_bits(bits) == st:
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


# ---------------------------------------------------------------------------------------------
# v1: the project's own line protocol.

V1_VERSION = 1
V1_MAX_LINE = 80  # bytes, including the checksum and the line end
V1_SLOTS = 8
V1_MAX_STATES = 20
V1_MAX_ID = 2**31 - 1
NACK_REASONS = (
    "checksum",  # the checksum does not match (or is missing)
    "syntax",  # the line is not <id> <verb> [args]
    "verb",  # unknown verb
    "args",  # wrong number of arguments
    "range",  # an argument is out of range
    "slot",  # the slot is not defined
    "busy",  # a run is active (stop it first)
    "toolong",  # the line does not fit the board's buffer
)
HOST_VERBS = {
    # verb: (min args, max args)
    "hello": (0, 0),
    "hb": (0, 0),
    "stop": (0, 0),
    "def": (2, 1 + V1_MAX_STATES),
    "run": (2, 3),
    "cfg": (3, 3),
}
BOARD_VERBS = ("hello", "ack", "nack", "st", "cyc", "done", "stopped")


def checksum(body: bytes) -> int:
    """XOR of every byte of ``body`` (the part of a line before ``*``)."""
    c = 0
    for b in body:
        c ^= b
    return c


def v1_frame(body: str) -> bytes:
    """``body*HH\\n`` for an ASCII ``body``."""
    raw = body.encode("ascii")
    return raw + b"*%02X\n" % checksum(raw)


def v1_unframe(line: bytes) -> tuple[str | None, str]:
    """(body, "") for a well-framed line (line end already removed), else (None, reason)."""
    line = line.rstrip(b"\r")
    star = line.rfind(b"*")
    if star < 0 or len(line) - star != 3:
        return None, "checksum"
    body, hh = line[:star], line[star + 1 :]
    try:
        want = int(hh.decode("ascii"), 16)
    except (UnicodeDecodeError, ValueError):
        return None, "checksum"
    if want != checksum(body):
        return None, "checksum"
    try:
        text = body.decode("ascii")
    except UnicodeDecodeError:
        return None, "syntax"
    if not text.isprintable():
        return None, "syntax"
    return text, ""


@dataclass(frozen=True)
class V1Command:
    """A host-to-board command: ``<id> <verb> [args...]``."""

    id: int
    verb: str
    args: tuple[int, ...] = ()


@dataclass(frozen=True)
class V1Reply:
    """A board-to-host line.

    - ``hello``: ``args`` = (protocol version, millis); ``text`` = firmware name
    - ``ack``: id of the command; ``args`` = extra numbers (hello: version, slots)
    - ``nack``: id; ``text`` = reason (one of :data:`NACK_REASONS`)
    - ``st``: id of the run; ``args`` = (completed cycles, state, millis)
    - ``cyc``: id; ``args`` = (completed cycles, millis)
    - ``done``: id; ``args`` = (completed cycles, millis)
    - ``stopped``: id of the run (0 when none ran); ``text`` = ``stop`` or ``heartbeat``;
      ``args`` = (completed cycles, millis)
    """

    verb: str
    id: int = 0
    args: tuple[int, ...] = ()
    text: str = ""


def _int(word: str) -> int | None:
    if not word or len(word) > 10:
        return None
    if not (word.isdigit() or (word[0] == "-" and word[1:].isdigit())):
        return None
    return int(word)


def _uint(word: str) -> int | None:
    """A plain decimal number that fits 32 bits unsigned (as the firmware parses it)."""
    if not word or len(word) > 10 or not word.isdigit() or not word.isascii():
        return None
    v = int(word)
    return v if v <= 0xFFFFFFFF else None


def _check_cmd(cmd: V1Command) -> None:
    if cmd.verb not in HOST_VERBS:
        raise ProtocolError(f"v1 verb {cmd.verb!r} is not one of {sorted(HOST_VERBS)}")
    if not 0 <= cmd.id <= V1_MAX_ID:
        raise ProtocolError(f"v1 command id {cmd.id} is not in 0..{V1_MAX_ID}")
    lo, hi = HOST_VERBS[cmd.verb]
    if not lo <= len(cmd.args) <= hi:
        raise ProtocolError(f"v1 {cmd.verb} takes {lo}..{hi} arguments, got {len(cmd.args)}")
    a = cmd.args
    if cmd.verb == "def":
        if not 0 <= a[0] < V1_SLOTS:
            raise ProtocolError(f"v1 slot {a[0]} is not in 0..{V1_SLOTS - 1}")
        for s in a[1:]:
            if not 1 <= s <= 16:
                raise ProtocolError(f"state {s} is not in 1..16")
    elif cmd.verb == "run":
        if not 0 <= a[0] < V1_SLOTS:
            raise ProtocolError(f"v1 slot {a[0]} is not in 0..{V1_SLOTS - 1}")
        if not 0 <= a[1] <= 65535:
            raise ProtocolError(f"cycle count {a[1]} is not in 0..65535")
        if len(a) == 3 and not 10 <= a[2] <= 60000:
            raise ProtocolError(f"transition time {a[2]} ms is not in 10..60000")
    elif cmd.verb == "cfg":
        t, u, h = a
        if not 10 <= t <= 60000:
            raise ProtocolError(f"transition time {t} ms is not in 10..60000")
        if not 0 <= u <= t:
            raise ProtocolError(f"unspool time {u} ms is not in 0..transition ({t})")
        if not 100 <= h <= 60000:
            raise ProtocolError(f"heartbeat timeout {h} ms is not in 100..60000")


def encode_v1_command(cmd: V1Command) -> bytes:
    """The framed line of ``cmd``; raises ProtocolError when it is out of range."""
    _check_cmd(cmd)
    line = v1_frame(" ".join([str(cmd.id), cmd.verb, *(str(x) for x in cmd.args)]))
    if len(line) > V1_MAX_LINE:
        raise ProtocolError(f"v1 line of {len(line)} bytes is over {V1_MAX_LINE}")
    return line


def decode_v1_command(line: bytes) -> V1Command | str:
    """A command from one line (without ``\\n``), or the nack reason as a string."""
    if len(line) + 1 > V1_MAX_LINE:
        return "toolong"
    body, reason = v1_unframe(line)
    if body is None:
        return reason
    words = body.split(" ")
    if len(words) < 2:
        return "syntax"
    cid = _uint(words[0])
    if cid is None or not 0 <= cid <= V1_MAX_ID:
        return "syntax"
    verb = words[1]
    if verb not in HOST_VERBS:
        return "verb"
    args = []
    for w in words[2:]:
        v = _uint(w)
        if v is None:
            return "syntax"
        args.append(v)
    cmd = V1Command(cid, verb, tuple(args))
    lo, hi = HOST_VERBS[verb]
    if not lo <= len(args) <= hi:
        return "args"
    try:
        _check_cmd(cmd)
    except ProtocolError:
        return "range"
    return cmd


def v1_line_id(line: bytes) -> int:
    """The command id of a well-framed line whose first word is an id, else 0 (what a nack
    answers to a line it refuses)."""
    body, _ = v1_unframe(line)
    if body is None:
        return 0
    cid = _uint(body.split(" ", 1)[0])
    return cid if cid is not None and 0 <= cid <= V1_MAX_ID else 0


def encode_v1_reply(rep: V1Reply) -> bytes:
    """The framed line of a board reply."""
    if rep.verb not in BOARD_VERBS:
        raise ProtocolError(f"v1 board verb {rep.verb!r} is not one of {BOARD_VERBS}")
    if rep.verb == "hello":
        words = ["hello", rep.text or "terresoro", *(str(x) for x in rep.args)]
    elif rep.verb in ("nack", "stopped"):
        if not rep.text or " " in rep.text:
            raise ProtocolError(f"v1 {rep.verb} needs a one-word reason")
        words = [rep.verb, str(rep.id), rep.text, *(str(x) for x in rep.args)]
    else:
        words = [rep.verb, str(rep.id), *(str(x) for x in rep.args)]
    return v1_frame(" ".join(words))


_REPLY_ARGS = {"hello": 2, "st": 3, "cyc": 2, "done": 2, "stopped": 2}


def decode_v1_reply(line: bytes) -> V1Reply | Garbage:
    """A board line (without ``\\n``) as a :class:`V1Reply`, or :class:`Garbage`."""
    if len(line) + 1 > V1_MAX_LINE * 2:
        return Garbage(bytes(line))
    body, _ = v1_unframe(line)
    if body is None:
        return Garbage(bytes(line))
    words = body.split(" ")
    verb = words[0]
    if verb == "hello":
        if len(words) != 4:
            return Garbage(bytes(line))
        nums = [_int(w) for w in words[2:]]
        if any(n is None for n in nums) or not words[1]:
            return Garbage(bytes(line))
        return V1Reply("hello", 0, tuple(nums), words[1])
    if verb not in BOARD_VERBS or len(words) < 2:
        return Garbage(bytes(line))
    rid = _int(words[1])
    if rid is None or rid < 0:
        return Garbage(bytes(line))
    rest = words[2:]
    text = ""
    if verb in ("nack", "stopped"):
        if not rest or not rest[0] or _int(rest[0]) is not None:
            return Garbage(bytes(line))
        text, rest = rest[0], rest[1:]
    nums = [_int(w) for w in rest]
    if any(n is None for n in nums):
        return Garbage(bytes(line))
    want = _REPLY_ARGS.get(verb)
    if want is not None and len(nums) != want:
        return Garbage(bytes(line))
    if verb == "st" and not 1 <= nums[1] <= 16:
        return Garbage(bytes(line))
    return V1Reply(verb, rid, tuple(nums), text)


class V1Decoder:
    """Splits a byte stream into lines and decodes each with :func:`decode_v1_reply`.

    Never raises; over-long lines and bad lines become :class:`Garbage` (counted).
    """

    def __init__(self) -> None:
        self._buf = b""
        self.garbage = 0

    def feed(self, data: bytes) -> list:
        self._buf += bytes(data)
        out: list = []
        while True:
            idx = self._buf.find(b"\n")
            if idx < 0:
                if len(self._buf) > 4 * V1_MAX_LINE:
                    out.append(Garbage(self._buf))
                    self._buf = b""
                    self.garbage += 1
                break
            line, self._buf = self._buf[:idx], self._buf[idx + 1 :]
            if not line.strip(b"\r"):
                continue
            item = decode_v1_reply(line)
            if isinstance(item, Garbage):
                self.garbage += 1
            out.append(item)
        return out


# ---------------------------------------------------------------------------------------------
# Slots on the board.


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
