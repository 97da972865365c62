"""A fast sequential reader of complete logs, for replay.

The official reader's log-time-ordered path merges message indexes in Python and reaches
some 10k-50k msg/s here; replay needs more than 100k msg/s. This reader uses the official
reader for the summary (channels and chunk indexes) and then decodes each chunk's records
with ``struct`` directly. Messages come in log-time order: each chunk is sorted (stably),
and when chunks overlap in time (several writers) they are merged.
"""

from __future__ import annotations

import heapq
import os
import struct
from collections.abc import Iterable, Iterator

import zstandard

from agents.recorder.log_reader import LogError, open_summary

__all__ = ["iter_raw"]

_U64 = struct.Struct("<Q")
_MSG_HEAD = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_OP_MESSAGE = 0x05
_OP_CHUNK = 0x06


def _chunk_records(f, offset: int, length: int, dctx) -> bytes:
    f.seek(offset)
    raw = f.read(length)
    if len(raw) < 9 or raw[0] != _OP_CHUNK:
        raise LogError(f"chunk index points at offset {offset}, where there is no chunk")
    pos = 9
    _start, _end, usize = struct.unpack_from("<QQQ", raw, pos)
    pos += 24 + 4  # + uncompressed crc
    (clen,) = struct.unpack_from("<I", raw, pos)
    pos += 4
    compression = raw[pos : pos + clen].decode()
    pos += clen
    (rlen,) = _U64.unpack_from(raw, pos)
    pos += 8
    data = raw[pos : pos + rlen]
    if compression == "zstd":
        return dctx.decompress(data, max_output_size=usize)
    if compression == "":
        return bytes(data)
    if compression == "lz4":
        try:
            import lz4.frame  # type: ignore
        except ImportError:
            raise LogError("the log uses lz4 compression; install lz4 to read it") from None
        return lz4.frame.decompress(data)
    raise LogError(f"unsupported chunk compression {compression!r}")


def _messages(records: bytes, channels: dict[int, str], lo: int, hi: int) -> list[tuple]:
    out = []
    pos, n = 0, len(records)
    unpack_head = _MSG_HEAD.unpack_from
    unpack_u64 = _U64.unpack_from
    while pos + 9 <= n:
        op = records[pos]
        (length,) = unpack_u64(records, pos + 1)
        body = pos + 9
        pos = body + length
        if op != _OP_MESSAGE:
            continue
        cid, seq, log_time, pub_time = unpack_head(records, body)
        key = channels.get(cid)
        if key is None or log_time < lo or log_time >= hi:
            continue
        out.append((log_time, key, records[body + 22 : pos], pub_time, seq))
    out.sort(key=lambda m: m[0])
    return out


def iter_raw(
    path: str | os.PathLike,
    keys: Iterable[str] | None = None,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> Iterator[tuple[int, str, bytes, int, int]]:
    """``(log_time_ns, key, payload, publish_time_ns, sequence)`` in log-time order, for
    messages on ``keys`` (all when None) with ``start_ns <= log_time < end_ns``."""
    summary = open_summary(path)
    wanted = None if keys is None else set(keys)
    channels = {
        cid: ch.topic
        for cid, ch in summary.channels.items()
        if wanted is None or ch.topic in wanted
    }
    lo = 0 if start_ns is None else start_ns
    hi = (1 << 64) if end_ns is None else end_ns
    chunks = sorted(
        (
            ci
            for ci in summary.chunk_indexes
            if ci.message_end_time >= lo and ci.message_start_time < hi
        ),
        key=lambda ci: ci.message_start_time,
    )
    dctx = zstandard.ZstdDecompressor()
    with open(path, "rb") as f:
        # Chunks in start-time order; a chunk starting before the last one ended overlaps,
        # and such runs are merged (rare: several writers, or clocks stepping back).
        pending: list[list[tuple]] = []
        pending_end = -1
        for ci in chunks:
            msgs = _messages(
                _chunk_records(f, ci.chunk_start_offset, ci.chunk_length, dctx), channels, lo, hi
            )
            if pending and ci.message_start_time > pending_end:
                yield from _flush(pending)
                pending = []
            pending.append(msgs)
            pending_end = max(pending_end, ci.message_end_time)
        yield from _flush(pending)


def _flush(runs: list[list[tuple]]) -> Iterator[tuple]:
    if len(runs) == 1:
        yield from runs[0]
    elif runs:
        yield from heapq.merge(*runs, key=lambda m: m[0])
