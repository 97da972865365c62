"""The published TerreSoRo sketch (the ``legacy`` dialect), as the emulated board runs it.

The 16-line boot banner, the 5 s start-up delay, words ended by a space or by 1 s of
silence, ``define``/``start`` replies, 450 ms per state of which 50 ms unspool, a 63-byte
receive buffer that nothing reads during the boot delay or while a ``start`` runs (further
bytes are lost), no interruption, no stop.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from agents.actuator import protocol as P

if TYPE_CHECKING:
    from agents.actuator.emulator.board import Board

__all__ = ["run_legacy"]

LEGACY_BOOT_DELAY_MS = 5000
LEGACY_WORD_TIMEOUT_MS = 1000
LEGACY_STATE_MS = 450
LEGACY_UNSPOOL_MS = 50
LEGACY_MAX_STATES = 32  # values kept per slot by the emulator (the sketch's array is small)


def _read_word(board: Board) -> str:
    """Serial.readStringUntil(' '): a byte at a time, 1 s timeout per byte."""
    chars = []
    while True:
        b = board.read_byte(LEGACY_WORD_TIMEOUT_MS)
        if b is None or b == 0x20:
            return bytes(chars).decode("latin-1")
        chars.append(b)


def _to_int(word: str) -> int:
    """Arduino String.toInt(): the leading integer, 0 when there is none."""
    s = word.lstrip()
    n, sign, i = 0, 1, 0
    if s[:1] in ("-", "+"):
        sign = -1 if s[0] == "-" else 1
        i = 1
    digits = ""
    while i < len(s) and s[i].isdigit():
        digits += s[i]
        i += 1
    if digits:
        n = int(digits)
    v = sign * n
    # toInt returns a long; the sketch keeps it in an int (16 bits)
    return ((v + 2**15) % 2**16) - 2**15


def run_legacy(board: Board) -> None:
    """The published sketch, from its reset until the next (``BoardReset`` ends it)."""
    slots: list[list[int]] = [[] for _ in P.LEGACY_SLOTS]
    board.set_limbs(1, board.millis())
    board.send(P.legacy_banner())
    board.set_busy(True)
    board.delay(LEGACY_BOOT_DELAY_MS)
    while True:
        board.set_busy(False)
        board.wait_available()  # if (Serial.available()) ...
        word = _read_word(board)
        if word == "define":
            slot = _read_word(board)
            index = P.LEGACY_SLOTS.index(slot) if len(slot) == 1 and slot in P.LEGACY_SLOTS else -1
            values = []
            while True:
                w = _read_word(board)
                if w == "end":
                    break
                values.append(((_to_int(w) + 128) % 256) - 128)
            board.send(f"The index is {index}\r\n".encode())
            stored = [v for v in values if v != 0][:LEGACY_MAX_STATES]
            if index >= 0:
                slots[index] = stored
            for v in stored:
                board.send(f"{v}\r\n".encode())
            board.send(b"#Defined\r\n")
        elif word == "start":
            slot = _read_word(board)
            count = _to_int(_read_word(board))
            index = P.LEGACY_SLOTS.index(slot) if len(slot) == 1 and slot in P.LEGACY_SLOTS else -1
            states = [s for s in (slots[index] if index >= 0 else []) if 1 <= s <= 16]
            board.set_busy(True)
            for _ in range(max(0, count)):
                for s in states:
                    t_begin = board.millis()
                    board.set_limbs(s, t_begin)
                    board.send(P.legacy_state_begin(s))
                    # the state's 450 ms (its last 50 ms unspooling) from its begin
                    left = LEGACY_STATE_MS - (board.millis() - t_begin)
                    board.delay(max(0.0, left))
                    board.send(b"\r\n")
            board.send(P.legacy_completed(slot, count))
