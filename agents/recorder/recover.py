"""Recovering a log cut short (kill -9, power loss, full disk).

The recorder flushes a complete chunk at least once a second, so a killed recording is a
valid MCAP stream up to its last flush followed by a partial record. :func:`recover` reads
the stream sequentially (the seeking reader needs the footer that is missing), keeps every
complete record and every chunk whose CRC checks, and writes a complete, indexed copy.
"""

from __future__ import annotations

import os
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from agents.recorder.log_reader import LogError
from agents.recorder.log_writer import LIBRARY, MCAP_MAGIC

__all__ = ["RecoveryReport", "recover"]


@dataclass
class RecoveryReport:
    """What :func:`recover` kept and what it had to give up."""

    source: Path
    output: Path
    messages: int = 0
    channels: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    complete: bool = False  # the source already had its footer
    stopped_by: str = ""  # why reading ended early (the truncated or corrupt record)
    bytes_read: int = 0
    source_bytes: int = 0
    per_key: dict[str, int] = field(default_factory=dict)

    def summary(self) -> str:
        lost = "" if self.complete else f" (the rest lost: {self.stopped_by})"
        bad = f", {self.bad_chunks} corrupt chunks dropped" if self.bad_chunks else ""
        return (
            f"recovered {self.messages} messages on {self.channels} channels from "
            f"{self.chunks} complete chunks of {self.source} into {self.output}{bad}{lost}"
        )


class _Counting:
    """A file wrapper counting the bytes consumed (to say where reading stopped)."""

    def __init__(self, f):
        self.f = f
        self.count = 0

    def read(self, n=-1):
        b = self.f.read(n)
        self.count += len(b)
        return b

    def readinto(self, buf):
        n = self.f.readinto(buf)
        self.count += n or 0
        return n


def recover(source: str | os.PathLike, output: str | os.PathLike | None = None) -> RecoveryReport:
    """Write a complete indexed copy of ``source`` holding all its complete messages.

    ``output`` defaults to ``<source stem>.recovered.mcap`` beside it. Raises LogError for
    files that are not MCAP at all (empty, wrong magic).
    """
    src = Path(source)
    size = _mcap_size(src)
    out = Path(output) if output else src.with_name(f"{src.stem}.recovered.mcap")
    if out.resolve() == src.resolve():
        raise LogError("the recovered copy must not overwrite its source; give another -o path")
    report = RecoveryReport(source=src, output=out, source_bytes=size)
    tmp = out.with_name(out.name + ".part")
    with open(src, "rb") as fin, open(tmp, "wb") as fout:
        counting = _Counting(fin)
        writer = Writer(fout, compression=CompressionType.ZSTD)
        writer.start(library=LIBRARY + " (recovered)")
        copy = _Copy(writer, report)
        _read_records(counting, copy, size)
        report.bytes_read = counting.count
        report.channels = len(copy.written_channel)
        writer.add_metadata(
            "terresoro.recovery",
            {
                "source": str(src),
                "messages": str(report.messages),
                "complete_chunks": str(report.chunks),
                "bad_chunks": str(report.bad_chunks),
                "stopped_by": report.stopped_by,
            },
        )
        writer.finish()
    os.replace(tmp, out)
    return report


def _mcap_size(src: Path) -> int:
    """The size of ``src``; LogError unless it exists, is not empty and starts as MCAP."""
    if not src.exists():
        raise LogError(f"{src}: no such file")
    size = src.stat().st_size
    if size == 0:
        raise LogError(f"{src}: the file is empty (0 bytes): nothing to recover")
    with open(src, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise LogError(f"{src}: not an MCAP file (it starts with {head[:8]!r}): nothing to recover")
    return size


class _Copy:
    """The records kept so far and the copy they go into: schemas and channels are written
    when a message first needs them, under the copy's own ids."""

    def __init__(self, writer: Writer, report: RecoveryReport):
        self.writer = writer
        self.report = report
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.written_schema: dict[int, int] = {}
        self.written_channel: dict[int, int] = {}

    def channel_id(self, cid: int) -> int | None:
        if cid in self.written_channel:
            return self.written_channel[cid]
        ch = self.channels.get(cid)
        if ch is None:
            return None
        sid = 0
        if ch.schema_id:
            sid = self.written_schema.get(ch.schema_id, 0)
            sc = self.schemas.get(ch.schema_id)
            if not sid and sc is not None:
                sid = self.writer.register_schema(sc.name, sc.encoding, sc.data)
                self.written_schema[ch.schema_id] = sid
        new = self.writer.register_channel(ch.topic, ch.message_encoding, sid, dict(ch.metadata))
        self.written_channel[cid] = new
        return new

    def keep(self, msg: Message) -> None:
        cid = self.channel_id(msg.channel_id)
        if cid is None:
            return  # a message whose channel record was lost: nothing says what it is
        self.writer.add_message(cid, msg.log_time, msg.data, msg.publish_time, msg.sequence)
        report = self.report
        report.messages += 1
        key = self.channels[msg.channel_id].topic
        report.per_key[key] = report.per_key.get(key, 0) + 1

    def take(self, rec) -> None:
        if isinstance(rec, Schema):
            self.schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            self.channels[rec.id] = rec
        elif isinstance(rec, Message):
            self.keep(rec)


def _read_records(counting: _Counting, copy: _Copy, size: int) -> None:
    """Read the stream record by record into ``copy`` until its end or the first record
    that does not parse; chunks that do not decode are counted and skipped."""
    report = copy.report
    reader = StreamReader(counting, emit_chunks=True, validate_crcs=False)
    records = reader.records
    while True:
        try:
            rec = next(records)
        except StopIteration:
            break
        except (McapError, EOFError, ValueError, struct.error, MemoryError) as e:
            report.stopped_by = (
                f"{type(e).__name__} {e} after byte {counting.count} of {size}".strip()
            )
            break
        if isinstance(rec, Chunk):
            try:
                if rec.uncompressed_crc:
                    inner = breakup_chunk(rec, validate_crc=True)
                else:
                    inner = breakup_chunk(rec)
            except (McapError, ValueError, EOFError, struct.error, zlib.error, Exception):
                report.bad_chunks += 1
                continue
            report.chunks += 1
            for r in inner:
                copy.take(r)
        elif isinstance(rec, Metadata):
            copy.writer.add_metadata(rec.name, dict(rec.metadata))
        elif isinstance(rec, (DataEnd, Footer)):
            if isinstance(rec, Footer):
                report.complete = True
            continue
        else:
            copy.take(rec)
