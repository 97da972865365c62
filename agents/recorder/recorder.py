"""The recorder's core: decides what to keep, re-encodes frames, writes the log, counts.

:class:`Recorder` knows nothing of Zenoh. The agent hands it every raw sample with
:meth:`Recorder.handle` from a subscription's worker thread (never Zenoh's own thread: the
bus copies each sample into a bounded queue first, and counts overflow as drops), and calls
:meth:`Recorder.tick` periodically so the log is flushed at least every
``flush_interval`` seconds even when the bus is quiet.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from agents.recorder.log_writer import LogWriter, check_writable, read_header, read_headers
from agents.recorder.timings import PathTimings
from common.keys import PREFIX, widen_events

__all__ = ["RecorderSettings", "Recorder", "key_matches"]

FRAME_TOPIC = "camera/frame"


def key_matches(pattern: str, key: str) -> bool:
    """Zenoh-style key expression match (``*`` one chunk, ``**`` any number of chunks);
    a pattern of ``events`` matches every agent's ``events/<agent>`` too, as the bus's
    subscriptions do (:func:`common.keys.widen_events`)."""
    return _match(widen_events(pattern).split("/"), key.split("/"))


def _match(pat: list[str], key: list[str]) -> bool:
    if not pat:
        return not key
    head = pat[0]
    if head == "**":
        return any(_match(pat[1:], key[i:]) for i in range(len(key) + 1))
    if not key:
        return False
    if head == "*" or head == key[0]:
        return _match(pat[1:], key[1:])
    if "*" in head:  # a chunk with a wildcard part, e.g. "cam*"
        import fnmatch

        return fnmatch.fnmatchcase(key[0], head) and _match(pat[1:], key[1:])
    return False


def _is_frame_key(key: str) -> bool:
    parts = key.split("/", 2)
    return len(parts) == 3 and parts[0] == PREFIX and parts[2] == FRAME_TOPIC


@dataclass
class RecorderSettings:
    """What to record and how (the ``[recorder]`` section plus the command's flags)."""

    output: str = "runs/run.mcap"
    topics: list[str] = field(default_factory=lambda: [f"{PREFIX}/**"])
    exclude: list[str] = field(default_factory=list)
    frames: bool = False
    frame_rate: float = 0.0  # Hz kept per camera when > 0
    jpeg: bool = False  # re-encode raw frames to JPEG
    jpeg_quality: int = 80
    flush_interval: float = 0.5
    split_size: int = 0
    split_duration: float = 0.0


class Recorder:
    """Records samples into an MCAP log while started; thread-safe.

    ``queue_drops`` returns the samples lost before they reached :meth:`handle` (the bus
    subscription's queue overflowing); it is reported next to the recorder's own counts.
    """

    def __init__(
        self,
        settings: RecorderSettings,
        *,
        queue_drops: Callable[[], int] = lambda: 0,
        clock: Callable[[], float] = time.time,
    ):
        self.settings = settings
        self.queue_drops = queue_drops
        self.clock = clock
        self._lock = threading.Lock()
        self._log: LogWriter | None = None
        self._last_flush = 0.0
        self._last_frame: dict[str, float] = {}
        self.files: list[Path] = []
        self.started_at: float | None = None
        self.stopped_at: float | None = None
        self.received = 0
        self.excluded = 0
        self.frames_skipped = 0
        self.frames_reencoded = 0
        self.reencode_errors = 0
        self.write_errors = 0
        self.last_error = ""
        self._cache: dict[str, bool] = {}
        self.timings = PathTimings()

    # -- control -------------------------------------------------------------------------------
    @property
    def recording(self) -> bool:
        return self._log is not None

    def start(self, output: str | None = None) -> Path:
        """Open a new log (at ``output`` or the configured path); raise OSError if unwritable."""
        with self._lock:
            if self._log is not None:
                return self._log.current_file
            path = check_writable(output or self.settings.output)
            s = self.settings
            self._log = LogWriter(
                path,
                split_size=s.split_size,
                split_duration=s.split_duration,
                metadata={
                    "topics": " ".join(s.topics),
                    "exclude": " ".join(s.exclude),
                    "frames": str(s.frames).lower(),
                    "started": repr(self.clock()),
                },
                timings=self.timings,
            )
            self._drops_at_start = self.queue_drops()
            self.started_at = self.clock()
            self.stopped_at = None
            self._last_flush = time.monotonic()
            return path

    def stop(self) -> list[Path]:
        """Close the log (indexes, summary, counters); return its files. Idempotent."""
        with self._lock:
            if self._log is None:
                return []
            log = self._log
            self._log = None
            self.stopped_at = self.clock()
            files = log.close(
                {
                    "queue_drops": str(self.queue_drops() - self._drops_at_start),
                    "frames_skipped": str(self.frames_skipped),
                    "write_errors": str(self.write_errors),
                    "stopped": repr(self.stopped_at),
                }
            )
            self.files.extend(files)
            self._last_log = log
            return files

    # -- data ----------------------------------------------------------------------------------
    def _kind(self, key: str) -> int:
        """0: not recorded, 1: recorded, 2: a frame to record (cached per key)."""
        kind = self._cache.get(key)
        if kind is None:
            s = self.settings
            frame = _is_frame_key(key)
            wanted = (
                any(key_matches(p, key) for p in s.topics)
                and not any(key_matches(p, key) for p in s.exclude)
                and (s.frames or not frame)
            )
            kind = (2 if frame else 1) if wanted else 0
            if len(self._cache) < 10000:
                self._cache[key] = kind
        return kind

    def wanted(self, key: str) -> bool:
        """Whether ``key`` is recorded (topics, exclusions, frames only when asked)."""
        return self._kind(key) != 0

    def handle(self, key: str, payload: bytes, received: float) -> bool:
        """Record one sample received at ``received`` (epoch s); return whether it was kept.

        Flushing is left to :meth:`tick` (called by the agent's timer), off this hot path.
        """
        if self._log is None:
            return False
        kind = self._kind(key)
        if kind == 0:
            self.excluded += 1
            return False
        stamp, seq, source = read_header(payload)
        if kind == 2:
            payload = self._frame(key, payload, stamp)
            if payload is None:  # skipped by --frame-rate: on purpose, so no seq gap
                with self._lock:
                    if self._log is not None:
                        self._log.skipped(key, seq, source)
                return False
        with self._lock:
            log = self._log
            if log is None:
                return False
            self.received += 1
            try:
                log.write(key, payload, received, stamp, seq, source)
            except Exception as e:  # disk full, file removed: count and say, keep going
                self.write_errors += 1
                self.last_error = f"{type(e).__name__}: {e}"
                return False
        return True

    def handle_batch(self, batch: list[tuple[str, bytes, float]]) -> int:
        """Record ``(key, payload, received)`` samples, in order; return how many were kept.

        The bus path: one header read (:func:`read_headers`), one lock and one
        :meth:`LogWriter.write_many` for the run of samples, so that a message costs little
        more than its framing. Frames (re-encoding, ``--frame-rate``) go through
        :meth:`handle` one by one, in their place.
        """
        if self._log is None:
            return 0
        kind_of = self._cache.get
        run: list[tuple[str, bytes, float]] = []
        kept = 0
        for item in batch:
            kind = kind_of(item[0])
            if kind is None:
                kind = self._kind(item[0])
            if kind == 1:
                run.append(item)
            elif kind == 2:
                if run:  # what came before the frame is written first
                    kept += self._write_run(run)
                    run = []
                kept += bool(self.handle(*item))
            else:
                self.excluded += 1
        if run:
            kept += self._write_run(run)
        return kept

    def _write_run(self, run: list[tuple[str, bytes, float]]) -> int:
        timings = self.timings
        t0 = time.perf_counter_ns()
        heads = read_headers([item[1] for item in run])
        t1 = time.perf_counter_ns()
        chunk0 = timings.chunk_ns
        with self._lock:
            log = self._log
            if log is None:
                return 0
            self.received += len(run)
            try:
                log.write_many(run, heads)
            except Exception as e:  # disk full, file removed: count and say, keep going
                self.write_errors += 1
                self.last_error = f"{type(e).__name__}: {e}"
                return 0
        timings.header_ns += t1 - t0
        timings.write_ns += time.perf_counter_ns() - t1 - (timings.chunk_ns - chunk0)
        return len(run)

    def _frame(self, key: str, payload: bytes, stamp: float) -> bytes | None:
        s = self.settings
        if s.frame_rate > 0:
            last = self._last_frame.get(key)
            if last is not None and 0 <= stamp - last < 1.0 / s.frame_rate:
                self.frames_skipped += 1
                return None
            self._last_frame[key] = stamp
        if not s.jpeg:
            return payload
        try:
            from agents.recorder.frames import to_jpeg

            out = to_jpeg(payload, s.jpeg_quality)
        except Exception as e:
            # Keep the frame as it came rather than lose it.
            self.reencode_errors += 1
            self.last_error = f"frame re-encoding failed: {e}"
            return payload
        if out is not payload:
            self.frames_reencoded += 1
        return out

    def _flush_locked(self, now: float) -> None:
        try:
            self._log.flush()
        except Exception as e:
            self.write_errors += 1
            self.last_error = f"flush failed: {type(e).__name__}: {e}"
        self._last_flush = now

    def tick(self) -> None:
        """Flush if ``flush_interval`` has passed since the last flush (call often)."""
        with self._lock:
            if self._log is None:
                return
            now = time.monotonic()
            if now - self._last_flush >= self.settings.flush_interval:
                self._flush_locked(now)

    # -- reporting -----------------------------------------------------------------------------
    def status(self) -> dict[str, Any]:
        """Counters and state, as answered on ``recorder/status``."""
        log = self._log or getattr(self, "_last_log", None)
        seq = log.seq if log is not None else None
        return {
            "recording": self.recording,
            "file": str(log.current_file) if log is not None else "",
            "files": [str(p) for p in (log.files if log is not None else [])],
            "messages": log.messages if log is not None else 0,
            "bytes": log.bytes_in if log is not None else 0,
            "received": self.received,
            "excluded": self.excluded,
            "queue_drops": self.queue_drops(),
            "seq_gaps": seq.total if seq is not None else 0,
            "seq_gaps_by_key": dict(seq.gaps) if seq is not None else {},
            "missed": seq.missed() if seq is not None else {},
            "frames_skipped": self.frames_skipped,
            "frames_reencoded": self.frames_reencoded,
            "write_errors": self.write_errors,
            "last_error": self.last_error,
            "started": self.started_at,
            "stopped": self.stopped_at,
            "timing": self.timings.as_dict(),
        }
