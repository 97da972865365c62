"""An MCAP log being written: one channel per key, a schema per message type, zstd chunks,
split by size or duration, flushed on demand. No Zenoh here: the recorder agent feeds it.

Each record is ``(key, payload, log_time)``: the payload is stored exactly as it arrived
(msgpack bytes), ``log_time`` is the receive time, ``publish_time`` the message's ``stamp``
and ``sequence`` its ``seq`` (both read from the payload; 0 when absent).
"""

from __future__ import annotations

import json
import os
import struct
import time
from pathlib import Path
from typing import Any

import msgspec
from mcap._chunk_builder import ChunkBuilder
from mcap.data_stream import RecordBuilder
from mcap.records import MessageIndex
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer

from agents.recorder.schemas import SCHEMA_ENCODING, schema_for_key
from agents.recorder.timings import PathTimings

__all__ = [
    "MCAP_MAGIC",
    "LogWriter",
    "SeqTracker",
    "check_writable",
    "read_headers",
    "read_stamp_seq",
    "split_path",
]

MESSAGE_ENCODING = "msgpack"
MCAP_MAGIC = MCAP0_MAGIC
PROFILE = ""  # no well-known MCAP profile fits msgpack; the library string names us
LIBRARY = "terresoro-recorder/0.1"
# Metadata record written on close: counters of the recording (read by `log info`).
METADATA_NAME = "terresoro.recorder"


_MESSAGE_HEAD = struct.Struct("<BQHIQQ")  # opcode, record length, channel, seq, times
_OP_MESSAGE = 0x05


class _FastChunkBuilder(ChunkBuilder):
    """The mcap Writer's chunk builder with one ``struct.pack`` per message record.

    Same bytes as mcap's own builder (message records, message indexes, channel and schema
    records); the stock one spends some 2 us per message in generic record writers, which
    is most of a 100-byte message's recording cost. Installed by :func:`_speed_up` only
    when the Writer has the builder this was written against (mcap 1.6).
    """

    def __init__(self) -> None:
        super().__init__()
        self._buf = bytearray()

    @property
    def count(self) -> int:
        return len(self._buf)

    def end(self) -> bytes:
        out = bytes(self._buf)
        self._buf.clear()
        return out

    def _record(self, rec) -> None:
        rb = RecordBuilder()
        rec.write(rb)
        self._buf += rb.end()

    def add_channel(self, channel) -> None:
        self._record(channel)

    def add_schema(self, schema) -> None:
        self._record(schema)

    def add_message(self, message) -> None:
        t = message.log_time
        if self.num_messages == 0:
            self.message_start_time = self.message_end_time = t
        elif t < self.message_start_time:
            self.message_start_time = t
        elif t > self.message_end_time:
            self.message_end_time = t
        cid = message.channel_id
        index = self.message_indices.get(cid)
        if index is None:
            index = self.message_indices[cid] = MessageIndex(channel_id=cid, records=[])
        buf = self._buf
        index.records.append((t, len(buf)))
        data = message.data
        buf += _MESSAGE_HEAD.pack(
            _OP_MESSAGE, 22 + len(data), cid, message.sequence, t, message.publish_time
        )
        buf += data
        self.num_messages += 1

    def reset(self) -> None:
        self.message_end_time = 0
        self.message_indices.clear()
        self.message_start_time = 0
        self._buf.clear()
        self.num_messages = 0


def _speed_up(writer: Writer) -> bool:
    """Give ``writer`` the fast chunk builder if it has the expected one (else leave it)."""
    attr = "_Writer__chunk_builder"
    if type(getattr(writer, attr, None)) is ChunkBuilder:
        setattr(writer, attr, _FastChunkBuilder())
        return True
    return False


def check_writable(path: str | os.PathLike) -> Path:
    """Return ``path`` as a Path if a log can be written there, else raise OSError saying why.

    Checked before subscribing, so that a bad path fails at once instead of after data
    has arrived and been lost.
    """
    p = Path(path)
    if p.exists() and p.is_dir():
        raise OSError(f"output {p} is a directory; give a file name such as {p}/run.mcap")
    parent = p.parent if str(p.parent) else Path(".")
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise OSError(f"cannot create folder {parent}: {probe} is not a directory")
    if not os.access(probe, os.W_OK | os.X_OK):
        raise OSError(f"cannot write to {parent}: permission denied on {probe}")
    if p.exists() and not os.access(p, os.W_OK):
        raise OSError(f"cannot overwrite {p}: permission denied")
    return p


def split_path(path: Path, index: int) -> Path:
    """The name of part ``index`` of a split log: ``run.mcap`` -> ``run_000.mcap``."""
    return path.with_name(f"{path.stem}_{index:03d}{path.suffix or '.mcap'}")


def read_stamp_seq(payload: bytes) -> tuple[float, int]:
    """``(stamp, seq)`` of a msgpack map payload, ``(0.0, -1)`` when absent or unreadable."""
    stamp, seq, _ = read_header(payload)
    return stamp, seq


class _Header(msgspec.Struct):
    # Any: a field of the wrong kind must not make the header unreadable, only be ignored.
    stamp: Any = None
    seq: Any = None
    source: Any = None


# msgspec reads these three keys and skips every other value without building it (a frame's
# megabyte of pixels is not copied, as a full unpack would).
_HEADER = msgspec.msgpack.Decoder(_Header)


def read_header(payload: bytes) -> tuple[float, int, str]:
    """``(stamp, seq, source)`` of a msgpack map payload; ``(0.0, -1, "")`` when absent.

    Malformed payloads are still recorded as they are (the log keeps what was on the bus).
    """
    try:
        head = _HEADER.decode(payload)
    except Exception:  # not msgpack, not a map, cut short: recorded all the same
        return 0.0, -1, ""
    stamp, seq, source = head.stamp, head.seq, head.source
    source = source if isinstance(source, str) else ""
    stamp = float(stamp) if isinstance(stamp, (int, float)) and not isinstance(stamp, bool) else 0.0
    seq = seq if isinstance(seq, int) and not isinstance(seq, bool) else -1
    if stamp != stamp or stamp in (float("inf"), float("-inf")):  # NaN or infinite
        stamp = 0.0
    return stamp, seq, source


_HEADERS = msgspec.msgpack.Decoder(list[_Header])
_ARRAY32 = struct.Struct(">BI")
# First bytes of a msgpack map: fixmap, map16, map32.
_MAP_MARKERS = frozenset([*range(0x80, 0x90), 0xDE, 0xDF])


def read_headers(payloads: list[bytes]) -> list[tuple[float, int, str]]:
    """:func:`read_header` of each payload, in one msgspec call for the whole list.

    The payloads, put after a msgpack array header, are one array of maps: decoding it
    costs a fraction of one call a payload. When a payload is not a map (or the array does
    not decode) every payload is read on its own, with the same results as
    :func:`read_header`.
    """
    markers = _MAP_MARKERS
    for p in payloads:
        if not p or p[0] not in markers:
            return [read_header(p) for p in payloads]
    try:
        heads = _HEADERS.decode(_ARRAY32.pack(0xDD, len(payloads)) + b"".join(payloads))
    except Exception:
        return [read_header(p) for p in payloads]
    out = []
    append = out.append
    for h in heads:
        stamp, seq, source = h.stamp, h.seq, h.source
        # type() and not isinstance(): a bool is an int, and is no stamp or seq.
        if type(stamp) is not float:
            stamp = float(stamp) if type(stamp) is int else 0.0
        elif stamp - stamp != 0.0:  # NaN or infinite
            stamp = 0.0
        if type(seq) is not int:
            seq = -1
        if type(source) is not str:
            source = ""
        append((stamp, seq, source))
    return out


class SeqTracker:
    """Counts sequence gaps per publisher: messages it numbered that we never received.

    A publisher is a key plus the payload's ``source`` field when there is one (several
    agents publish ``events``, each numbering its own). A number seen late (arriving after
    a higher one: the publisher's threads raced) fills its gap instead of counting as lost.
    A number far below the last one means the publisher restarted; it is not a gap.
    """

    REORDER_WINDOW = 10_000  # how far back a late number still fills a gap

    def __init__(self) -> None:
        self.last: dict[tuple[str, str], int] = {}
        self.missing: dict[tuple[str, str], set[int]] = {}
        self.gaps: dict[str, int] = {}
        # Numbers missed before a publisher restarted (numbering again from 0).
        self.missed_earlier: dict[tuple[str, str], list[int]] = {}

    def see(self, key: str, seq: int, source: str = "") -> int:
        """Record ``seq`` on ``key`` (from ``source``); return the change in the gap count."""
        if seq < 0:
            return 0
        pub = (key, source)
        prev = self.last.get(pub)
        if prev is None:
            self.last[pub] = seq
            return 0
        if seq > prev:
            self.last[pub] = seq
            if seq == prev + 1:
                return 0
            missing = self.missing.setdefault(pub, set())
            if seq - prev - 1 <= self.REORDER_WINDOW:
                missing.update(range(prev + 1, seq))
                if len(missing) > self.REORDER_WINDOW:  # forget the oldest: stay bounded
                    for old in sorted(missing)[: len(missing) - self.REORDER_WINDOW]:
                        missing.discard(old)
            n = seq - prev - 1
            self.gaps[key] = self.gaps.get(key, 0) + n
            return n
        missing = self.missing.get(pub)
        if missing and seq in missing:  # late, not lost
            missing.discard(seq)
            self.gaps[key] -= 1
            return -1
        if prev - seq > self.REORDER_WINDOW or seq == 0:
            self.last[pub] = seq  # a restart
            earlier = self.missing.pop(pub, set())
            if earlier:
                self.missed_earlier.setdefault(pub, []).extend(sorted(earlier))
        return 0

    @property
    def total(self) -> int:
        return sum(self.gaps.values())

    def missed(self) -> dict[str, str]:
        """Exactly which numbers each publisher sent that never arrived (the last
        ``REORDER_WINDOW`` of them): ``{"KEY (source)": "120-131, 140"}``."""
        out = {}
        for pub in sorted(set(self.missing) | set(self.missed_earlier)):
            parts = []
            if self.missed_earlier.get(pub):
                parts.append(f"{_ranges(self.missed_earlier[pub])} (before a restart)")
            if self.missing.get(pub):
                parts.append(_ranges(sorted(self.missing[pub])))
            if parts:
                key, source = pub
                out[f"{key} ({source})" if source else key] = "; ".join(parts)
        return out


def _ranges(numbers: list[int]) -> str:
    """``[1, 2, 3, 7]`` -> ``"1-3, 7"`` (numbers sorted)."""
    out, first, prev = [], None, None
    for n in [*numbers, None]:
        if first is not None and n == prev + 1:
            prev = n
            continue
        if first is not None:
            out.append(f"{first}-{prev}" if prev != first else f"{first}")
        first = prev = n
    return ", ".join(out)


class LogWriter:
    """Writes records to ``path`` (or to numbered parts of it when splitting).

    ``split_size`` (bytes) and ``split_duration`` (seconds of log time) start a new part when
    exceeded (0 = never). :meth:`flush` finishes the open chunk and pushes it to the OS, so a
    process killed afterwards loses nothing written before the flush.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        *,
        split_size: int = 0,
        split_duration: float = 0.0,
        chunk_size: int = 1024 * 1024,
        metadata: dict[str, str] | None = None,
        timings: PathTimings | None = None,
    ):
        self.path = check_writable(path)
        self.timings = timings if timings is not None else PathTimings()
        self.split_size = int(split_size)
        self.split_duration = float(split_duration)
        self._splitting = bool(self.split_size or self.split_duration)
        self.chunk_size = chunk_size
        self.metadata = dict(metadata or {})
        self.seq = SeqTracker()
        self.files: list[Path] = []
        self.messages = 0
        self.bytes_in = 0
        self.part_messages = 0
        self._part = 0
        self._writer: Writer | None = None
        self._stream = None
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._part_start: float | None = None
        self._dirty = False
        self._open_part()

    # -- parts ---------------------------------------------------------------------------------
    @property
    def splitting(self) -> bool:
        return self._splitting

    @property
    def current_file(self) -> Path:
        return self.files[-1]

    def _open_part(self) -> None:
        path = split_path(self.path, self._part) if self.splitting else self.path
        path.parent.mkdir(parents=True, exist_ok=True)
        self._stream = open(path, "wb")
        self._writer = Writer(
            self._stream, chunk_size=self.chunk_size, compression=CompressionType.ZSTD
        )
        self._fast = _speed_up(self._writer) and not self.splitting
        self._writer.start(profile=PROFILE, library=LIBRARY)
        self._channels.clear()
        self._schemas.clear()
        self._part_start = None
        self.part_messages = 0
        self.files.append(path)
        self._stream.flush()

    def _close_part(self, extra: dict[str, str] | None = None) -> None:
        if self._writer is None:
            return
        meta = dict(self.metadata)
        meta.update(extra or {})
        meta["part"] = str(self._part)
        meta["part_messages"] = str(self.part_messages)
        meta["closed"] = repr(time.time())
        self._writer.add_metadata(METADATA_NAME, meta)
        self._writer.finish()
        self._stream.close()
        self._writer = None
        self._stream = None

    def _maybe_split(self, log_time: float) -> None:
        if not self.splitting or self.part_messages == 0:
            return
        too_big = self.split_size and self._stream.tell() >= self.split_size
        too_long = (
            self.split_duration
            and self._part_start is not None
            and log_time - self._part_start >= self.split_duration
        )
        if too_big or too_long:
            self._close_part()
            self._part += 1
            self._open_part()

    # -- records -------------------------------------------------------------------------------
    def _channel(self, key: str) -> int:
        schema_id = 0
        found = schema_for_key(key)
        if found is not None:
            name, data = found
            schema_id = self._schemas.get(name, 0)
            if not schema_id:
                schema_id = self._writer.register_schema(name, SCHEMA_ENCODING, data)
                self._schemas[name] = schema_id
        cid = self._writer.register_channel(key, MESSAGE_ENCODING, schema_id)
        self._channels[key] = cid
        return cid

    def skipped(self, key: str, seq: int, source: str = "") -> None:
        """A message numbered ``seq`` that is left out on purpose (``--frame-rate``): seen,
        so that its number is no sequence gap, but not written."""
        self.seq.see(key, seq, source)

    def write(
        self,
        key: str,
        payload: bytes,
        log_time: float,
        stamp: float | None = None,
        seq: int | None = None,
        source: str = "",
    ) -> None:
        """Append one message (``log_time`` and ``stamp`` in seconds since the epoch).

        ``stamp``/``seq``/``source`` are read from the payload when not given.
        """
        if stamp is None or seq is None:
            s, q, source = read_header(payload)
            stamp = s if stamp is None else stamp
            seq = q if seq is None else seq
        # The common case inline (next number of a known publisher); the rest in see().
        pub = (key, source)
        last = self.seq.last
        if seq >= 0 and last.get(pub, -2) == seq - 1:
            last[pub] = seq
        else:
            self.seq.see(key, seq, source)
        if self.splitting:
            self._maybe_split(log_time)
        cid = self._channels.get(key) or self._channel(key)
        if self._part_start is None:
            self._part_start = log_time
        self._writer.add_message(
            cid,
            int(log_time * 1e9),
            payload,
            int(stamp * 1e9) if stamp > 0 else 0,
            seq & 0xFFFFFFFF if seq >= 0 else 0,
        )
        self.messages += 1
        self.part_messages += 1
        self.bytes_in += len(payload)
        self._dirty = True

    def write_many(
        self, items: list[tuple[str, bytes, float]], heads: list[tuple[float, int, str]]
    ) -> None:
        """Append ``(key, payload, log_time)`` items with their ``(stamp, seq, source)``
        headers (from :func:`read_headers`), in order.

        The same bytes as :meth:`write` for each, without its per-message calls: with the
        fast chunk builder and no splitting, each record is framed straight into the open
        chunk; what is per key (channel, message index) is looked up when the key changes
        and what is per chunk (message count, time range, the Writer's statistics) is
        handed over before the chunk is finished and at the end.
        """
        if not self._fast:
            for (key, payload, log_time), (stamp, seq, source) in zip(items, heads, strict=True):
                self.write(key, payload, log_time, stamp, seq, source)
            return
        if not items:
            return
        w = self._writer
        builder = w._Writer__chunk_builder
        counts = w._Writer__statistics.channel_message_counts
        buf = builder._buf
        pack = _MESSAGE_HEAD.pack
        last = self.seq.last
        chunk_size = self.chunk_size
        if self._part_start is None:
            self._part_start = items[0][2]
        self._dirty = True
        cur_key = append_index = None
        cid = n = n_bytes = 0  # n: framed since the last hand-over to the builder
        c_min = c_max = 0
        try:
            for (key, payload, log_time), (stamp, seq, source) in zip(items, heads, strict=True):
                pub = (key, source)
                if seq >= 0 and last.get(pub, -2) == seq - 1:
                    last[pub] = seq
                else:
                    self.seq.see(key, seq, source)
                if key != cur_key:
                    cid = self._channels.get(key)
                    if not cid:  # registering may finish a chunk: hand over first
                        self._hand_over(builder, n, c_min, c_max)
                        n = 0
                        cid = self._channel(key)
                    index = builder.message_indices.get(cid)
                    if index is None:
                        index = builder.message_indices[cid] = MessageIndex(
                            channel_id=cid, records=[]
                        )
                    append_index = index.records.append
                    cur_key = key
                t = int(log_time * 1e9)
                if n == 0:
                    c_min = c_max = t
                elif t > c_max:
                    c_max = t
                elif t < c_min:
                    c_min = t
                append_index((t, len(buf)))
                size = len(payload)
                buf += pack(
                    _OP_MESSAGE,
                    22 + size,
                    cid,
                    seq & 0xFFFFFFFF if seq >= 0 else 0,
                    t,
                    int(stamp * 1e9) if stamp > 0 else 0,
                )
                buf += payload
                counts[cid] += 1
                n += 1
                n_bytes += size
                if len(buf) > chunk_size:
                    self._hand_over(builder, n, c_min, c_max)
                    n = 0
                    t0 = time.perf_counter_ns()
                    w._Writer__finalize_chunk()
                    self.timings.chunk_ns += time.perf_counter_ns() - t0
                    self.timings.chunks += 1
                    cur_key = None  # the builder's message indexes were cleared
        finally:  # a failed chunk write (disk full) keeps the counts of what was framed
            self._hand_over(builder, n, c_min, c_max)
            self.bytes_in += n_bytes

    def _hand_over(self, builder, n: int, t_min: int, t_max: int) -> None:
        """Give the chunk builder and the Writer's statistics ``n`` messages framed by
        :meth:`write_many` with log times ``t_min..t_max`` (ns)."""
        if n == 0:
            return
        if builder.num_messages == 0:
            builder.message_start_time, builder.message_end_time = t_min, t_max
        else:
            builder.message_start_time = min(builder.message_start_time, t_min)
            builder.message_end_time = max(builder.message_end_time, t_max)
        builder.num_messages += n
        stats = self._writer._Writer__statistics
        if stats.message_count == 0:
            stats.message_start_time, stats.message_end_time = t_min, t_max
        else:
            stats.message_start_time = min(stats.message_start_time, t_min)
            stats.message_end_time = max(stats.message_end_time, t_max)
        stats.message_count += n
        self.messages += n
        self.part_messages += n

    def flush(self) -> bool:
        """Finish the open chunk and hand it to the OS; return whether anything was written."""
        if self._writer is None or not self._dirty:
            return False
        t0 = time.perf_counter_ns()
        self._writer.flush()
        self.timings.flush_ns += time.perf_counter_ns() - t0
        self.timings.flushes += 1
        self._dirty = False
        return True

    def close(self, extra: dict[str, str] | None = None) -> list[Path]:
        """Write indexes, summary and the recorder's counters; return the files written."""
        extra = dict(extra or {})
        extra.setdefault("seq_gaps", str(self.seq.total))
        extra.setdefault("seq_gaps_by_key", json.dumps(self.seq.gaps, sort_keys=True))
        self._close_part(extra)
        return list(self.files)

    @property
    def closed(self) -> bool:
        return self._writer is None
