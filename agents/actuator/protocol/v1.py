"""The ``v1`` dialect: the project's own line protocol (``firmware/terresoro``).

``<id> <verb> [args...]*HH\\n`` where ``HH`` is the XOR of every byte before ``*`` in two
upper-case hex digits; replies ``ack``/``nack`` with reason, one ``st`` line per limb-state
change (command id, completed cycles, state, millis), ``cyc`` per completed cycle,
``done``, ``stopped`` and the ``hello`` banner.

Limb count. A board of N limbs takes states 1..2^N. Its ``hello`` reply says N as a fourth
number, ``ack <id> <protocol> <slots> <max states> <limbs>``, only when N is not four: a
four-limb board answers ``ack <id> 1 8 20`` as it always did, and a host reads a reply
without the field as four limbs (:func:`hello_limbs`). The encoders and decoders take
``limbs`` (default 4) for the state range they accept.
"""

from __future__ import annotations

from dataclasses import dataclass

from agents.actuator.protocol.shared import (
    DEFAULT_LIMBS,
    Garbage,
    ProtocolError,
    check_limbs,
    max_state,
)

__all__ = [
    "V1_VERSION",
    "V1_MAX_LINE",
    "V1_SLOTS",
    "V1_MAX_STATES",
    "V1_MAX_ID",
    "NACK_REASONS",
    "HOST_VERBS",
    "BOARD_VERBS",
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
    "hello_ack_args",
    "hello_limbs",
]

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
    - ``ack``: id of the command; ``args`` = extra numbers (hello: version, slots, max
      states and, on a board of other than four limbs, its limb count)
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


def hello_ack_args(limbs: int = DEFAULT_LIMBS) -> tuple[int, ...]:
    """The numbers of a board's ``ack`` to ``hello``: protocol, slots, max states, and the
    limb count when it is not four (a four-limb board's bytes are those of protocol 1)."""
    base = (V1_VERSION, V1_SLOTS, V1_MAX_STATES)
    return base if check_limbs(limbs) == DEFAULT_LIMBS else (*base, limbs)


def hello_limbs(ack: V1Reply) -> int:
    """The limb count a board's ``ack`` to ``hello`` says: its fourth number, four without
    one (every four-limb board, and boards older than the field)."""
    return ack.args[3] if len(ack.args) >= 4 else DEFAULT_LIMBS


def _check_cmd(cmd: V1Command, limbs: int = DEFAULT_LIMBS) -> None:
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
        top = max_state(limbs)
        for s in a[1:]:
            if not 1 <= s <= top:
                raise ProtocolError(f"state {s} is not in 1..{top} ({limbs} limbs)")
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


def encode_v1_command(cmd: V1Command, limbs: int = DEFAULT_LIMBS) -> bytes:
    """The framed line of ``cmd``; raises ProtocolError when it is out of range (states:
    1..2^``limbs``)."""
    _check_cmd(cmd, limbs)
    line = v1_frame(" ".join([str(cmd.id), cmd.verb, *(str(x) for x in cmd.args)]))
    if len(line) > V1_MAX_LINE:
        raise ProtocolError(f"v1 line of {len(line)} bytes is over {V1_MAX_LINE}")
    return line


def decode_v1_command(line: bytes, limbs: int = DEFAULT_LIMBS) -> V1Command | str:
    """A command from one line (without ``\\n``), or the nack reason as a string; a board of
    ``limbs`` limbs refuses states over 2^N as ``range``."""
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
        _check_cmd(cmd, limbs)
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


def decode_v1_reply(line: bytes, limbs: int = DEFAULT_LIMBS) -> V1Reply | Garbage:
    """A board line (without ``\\n``) as a :class:`V1Reply`, or :class:`Garbage` (an ``st``
    of a state over 2^``limbs`` too)."""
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
    if verb == "st" and not 1 <= nums[1] <= max_state(limbs):
        return Garbage(bytes(line))
    return V1Reply(verb, rid, tuple(nums), text)


class V1Decoder:
    """Splits a byte stream into lines and decodes each with :func:`decode_v1_reply`.

    Never raises; over-long lines and bad lines become :class:`Garbage` (counted). ``limbs``:
    the host's robot (``st`` lines of other states are garbage).
    """

    def __init__(self, limbs: int = DEFAULT_LIMBS) -> None:
        self._buf = b""
        self.garbage = 0
        self.limbs = limbs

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
            item = decode_v1_reply(line, self.limbs)
            if isinstance(item, Garbage):
                self.garbage += 1
            out.append(item)
        return out
