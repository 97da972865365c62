"""What ``terresoro topics`` measures of the live bus: per key the message type, the
publishers, the rate and the bandwidth (``ros2 topic list -v / hz / bw``), from the samples
a raw subscriber hands it. Plain counting, no Zenoh: the command feeds it.

Zenoh tells a subscriber nothing of who published a sample, so publishers are told apart by
what the payloads say: the ``source`` field where there is one (several agents publish
``events``), and each publisher's own ``seq`` numbering (a number that continues no known
numbering of the key starts another publisher's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import msgspec

from common.codec import type_for_key

__all__ = ["TopicStats", "KeyStats"]

# How far ahead of a publisher's last number the next may be (lost ones between) and still
# be taken as the same publisher's.
_SEQ_WINDOW = 1000


class _Header(msgspec.Struct):
    seq: Any = -1
    source: Any = ""


_HEADER = msgspec.msgpack.Decoder(_Header)


def _header(payload: bytes) -> tuple[int, str, bool]:
    """``(seq, source, is_msgpack_map)`` of a payload."""
    try:
        h = _HEADER.decode(payload)
    except Exception:  # not a msgpack map: a raw key
        return -1, "", False
    seq = h.seq if isinstance(h.seq, int) and not isinstance(h.seq, bool) else -1
    return seq, h.source if isinstance(h.source, str) else "", True


@dataclass
class KeyStats:
    """The samples seen on one key."""

    key: str
    messages: int = 0
    bytes: int = 0
    first: float = 0.0
    last: float = 0.0
    msgpack: bool = True
    intervals: list[float] = field(default_factory=list)
    # source -> the last number of each of that source's numberings (one per publisher)
    streams: dict[str, list[int]] = field(default_factory=dict)
    unnumbered: bool = False

    def add(self, payload: bytes, t: float) -> None:
        if self.messages:
            self.intervals.append(t - self.last)
            if len(self.intervals) > 10_000:  # bounded: hz over the newest
                del self.intervals[:5_000]
        else:
            self.first = t
        self.messages += 1
        self.bytes += len(payload)
        self.last = t
        seq, source, is_map = _header(payload)
        self.msgpack = self.msgpack and is_map
        if seq < 0:
            self.unnumbered = True
            return
        lasts = self.streams.setdefault(source, [])
        ahead = [(seq - last, i) for i, last in enumerate(lasts) if 0 < seq - last <= _SEQ_WINDOW]
        if ahead:
            lasts[min(ahead)[1]] = seq
        else:
            lasts.append(seq)

    @property
    def publishers(self) -> int:
        n = sum(len(v) for v in self.streams.values())
        return n if n else int(self.unnumbered)

    @property
    def span(self) -> float:
        return self.last - self.first

    def rate(self) -> float:
        """Messages a second over the span seen (0 before two messages)."""
        return (self.messages - 1) / self.span if self.messages > 1 and self.span > 0 else 0.0

    def bandwidth(self) -> float:
        """Bytes a second over the span seen (0 before two messages)."""
        return self.bytes / self.span if self.messages > 1 and self.span > 0 else 0.0

    def type_name(self) -> str:
        cls = type_for_key(self.key)
        if cls is not None:
            return cls.__name__
        return "msgpack" if self.msgpack else "raw"


class TopicStats:
    """Per-key statistics of the samples handed to :meth:`add`."""

    def __init__(self) -> None:
        self.keys: dict[str, KeyStats] = {}

    def add(self, key: str, payload: bytes, t: float) -> None:
        """Count one sample of ``key`` (``payload`` its bytes) received at ``t`` (s)."""
        ks = self.keys.get(key)
        if ks is None:
            ks = self.keys[key] = KeyStats(key)
        ks.add(bytes(payload), t)

    def rows(self) -> list[dict[str, Any]]:
        """One row per key, sorted by key: type, publishers, messages, rate (/s), bandwidth
        (B/s)."""
        return [
            {
                "key": k,
                "type": s.type_name(),
                "publishers": s.publishers,
                "messages": s.messages,
                "rate": s.rate(),
                "bandwidth": s.bandwidth(),
            }
            for k, s in sorted(self.keys.items())
        ]

    def hz(self, key: str) -> dict[str, float] | None:
        """``ros2 topic hz`` of ``key``: rate and the min, max and standard deviation of the
        intervals (s); None before two messages."""
        s = self.keys.get(key)
        if s is None or not s.intervals:
            return None
        iv = s.intervals
        mean = sum(iv) / len(iv)
        std = math.sqrt(sum((x - mean) ** 2 for x in iv) / len(iv))
        return {
            "rate": 1.0 / mean if mean > 0 else 0.0,
            "min": min(iv),
            "max": max(iv),
            "std": std,
            "messages": s.messages,
        }


def human_bytes(n: float) -> str:
    """``1.2 KB/s``-style bandwidth."""
    for unit in ("B", "KB", "MB"):
        if n < 1000 or unit == "MB":
            return f"{n:.0f} {unit}/s" if unit == "B" else f"{n:.1f} {unit}/s"
        n /= 1000
    return f"{n:.1f} MB/s"
