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
    if not src.exists():
        raise LogError(f"{src}: no such file")
    size = src.stat().st_size
    if size == 0:
        raise LogError(f"{src}: the file is empty (0 bytes): nothing to recover")
    with open(src, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        raise LogError(f"{src}: not an MCAP file (it starts with {head[:8]!r}): nothing to recover")
    out = Path(output) if output else src.with_name(f"{src.stem}.recovered.mcap")
    if out.resolve() == src.resolve():
        raise LogError("the recovered copy must not overwrite its source; give another -o path")
    report = RecoveryReport(source=src, output=out, source_bytes=size)

    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    written_schema: dict[int, int] = {}
    written_channel: dict[int, int] = {}
    tmp = out.with_name(out.name + ".part")
    with open(src, "rb") as fin, open(tmp, "wb") as fout:
        counting = _Counting(fin)
        writer = Writer(fout, compression=CompressionType.ZSTD)
        writer.start(library=LIBRARY + " (recovered)")

        def channel_id(cid: int) -> int | None:
            if cid in written_channel:
                return written_channel[cid]
            ch = channels.get(cid)
            if ch is None:
                return None
            sid = 0
            if ch.schema_id:
                sid = written_schema.get(ch.schema_id, 0)
                sc = schemas.get(ch.schema_id)
                if not sid and sc is not None:
                    sid = writer.register_schema(sc.name, sc.encoding, sc.data)
                    written_schema[ch.schema_id] = sid
            new = writer.register_channel(ch.topic, ch.message_encoding, sid, dict(ch.metadata))
            written_channel[cid] = new
            return new

        def keep(msg: Message) -> None:
            cid = channel_id(msg.channel_id)
            if cid is None:
                return  # a message whose channel record was lost: nothing says what it is
            writer.add_message(cid, msg.log_time, msg.data, msg.publish_time, msg.sequence)
            report.messages += 1
            key = channels[msg.channel_id].topic
            report.per_key[key] = report.per_key.get(key, 0) + 1

        def take(rec) -> None:
            if isinstance(rec, Schema):
                schemas[rec.id] = rec
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
            elif isinstance(rec, Message):
                keep(rec)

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
                    take(r)
            elif isinstance(rec, Metadata):
                writer.add_metadata(rec.name, dict(rec.metadata))
            elif isinstance(rec, (DataEnd, Footer)):
                if isinstance(rec, Footer):
                    report.complete = True
                continue
            else:
                take(rec)
        report.bytes_read = counting.count
        report.channels = len(written_channel)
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
