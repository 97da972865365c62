"""Where the recorder's time goes between the subscription and the file.

Counters and nanosecond timers, taken once per batch (never per message, so that measuring
costs nothing the figures would show): the recorder's bus shell adds what it spends taking
samples off Zenoh's ring, the core what it spends reading headers, framing messages into
the chunk, compressing and writing chunks and flushing. ``benchmarks/record.py`` prints
them; ``terresoro record``'s status answers them under ``timing``.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field, fields

__all__ = ["PathTimings"]


@dataclass
class PathTimings:
    """Cumulative counters of one recording path (all times in nanoseconds)."""

    batches: int = 0
    messages: int = 0
    max_batch: int = 0  # the deepest the subscription's ring was found at one drain
    drain_ns: int = 0  # taking samples off the ring: key, payload bytes, receive time
    header_ns: int = 0  # reading stamp, seq and source of each payload (msgspec)
    write_ns: int = 0  # seq bookkeeping and framing each message into the open chunk
    chunk_ns: int = 0  # finishing chunks: zstd compression and the write to the file
    chunks: int = 0
    flush_ns: int = 0  # the periodic flush (the open chunk finished and pushed to the OS)
    flushes: int = 0
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False, compare=False)

    def add_batch(self, n: int, drain_ns: int) -> None:
        """A batch of ``n`` samples taken off the ring in ``drain_ns``."""
        with self._lock:
            self.batches += 1
            self.messages += n
            self.drain_ns += drain_ns
            if n > self.max_batch:
                self.max_batch = n

    def reset(self) -> None:
        with self._lock:
            for f in fields(self):
                if not f.name.startswith("_"):
                    setattr(self, f.name, 0)

    def as_dict(self) -> dict:
        """The counters, plus microseconds per message for each stage."""
        with self._lock:
            out = {f.name: getattr(self, f.name) for f in fields(self) if not f.name[0] == "_"}
        n = max(1, out["messages"])
        for stage in ("drain", "header", "write", "chunk", "flush"):
            out[f"{stage}_us_per_msg"] = out[f"{stage}_ns"] / n / 1e3
        out["mean_batch"] = out["messages"] / max(1, out["batches"])
        return out
