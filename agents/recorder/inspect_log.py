"""``log info`` and ``log cat``: what a log holds, and its messages as JSON lines."""

from __future__ import annotations

import base64
import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

from agents.recorder.log_reader import metadata, open_summary, read_messages
from agents.recorder.log_writer import METADATA_NAME, SeqTracker, read_header
from agents.recorder.recorder import key_matches
from common.codec import decode_for_key
from common.keys import resolve_topic
from common.messages import MessageError

__all__ = ["LogInfo", "ChannelInfo", "log_info", "format_info", "cat_lines", "message_json"]


@dataclass
class ChannelInfo:
    key: str
    schema: str
    encoding: str
    messages: int
    rate: float  # messages per second over the log's duration
    seq_gaps: int = 0


@dataclass
class LogInfo:
    path: Path
    size: int
    messages: int
    start: float
    end: float
    chunks: int
    compression: str
    channels: list[ChannelInfo] = field(default_factory=list)
    recorder: dict[str, str] = field(default_factory=dict)
    seq_gaps: int = 0
    library: str = ""  # the MCAP header's writer ("terresoro-recorder/0.1", "foxglove-sdk-...")

    @property
    def foxglove_export(self) -> bool:
        """Written by ``terresoro log export --foxglove`` (the Foxglove SDK's writer)."""
        return self.library.startswith("foxglove-sdk")

    @property
    def duration(self) -> float:
        return max(0.0, self.end - self.start)

    def as_dict(self) -> dict:
        return {
            "path": str(self.path),
            "size": self.size,
            "messages": self.messages,
            "start": self.start,
            "end": self.end,
            "duration": self.duration,
            "chunks": self.chunks,
            "compression": self.compression,
            "seq_gaps": self.seq_gaps,
            "recorder": self.recorder,
            "library": self.library,
            "channels": [c.__dict__ for c in self.channels],
        }


def log_info(path: str | os.PathLike, *, count_gaps: bool = True) -> LogInfo:
    """Summarize a complete log. ``count_gaps`` reads every message to count sequence gaps
    per key (messages numbered by their publisher but absent from the log)."""
    summary = open_summary(path)
    stats = summary.statistics
    counts = dict(stats.channel_message_counts) if stats else {}
    start = stats.message_start_time / 1e9 if stats else 0.0
    end = stats.message_end_time / 1e9 if stats else 0.0
    duration = max(end - start, 1e-9)
    compressions = sorted({ci.compression or "none" for ci in summary.chunk_indexes})
    gaps: dict[str, int] = {}
    if count_gaps:
        tracker = SeqTracker()
        for m in read_messages(path):
            _stamp, seq, source = read_header(m.payload)
            tracker.see(m.key, seq, source)
        gaps = tracker.gaps
    channels = []
    for cid, ch in sorted(summary.channels.items()):
        sc = summary.schemas.get(ch.schema_id)
        n = counts.get(cid, 0)
        channels.append(
            ChannelInfo(
                key=ch.topic,
                schema=sc.name if sc else "",
                encoding=ch.message_encoding,
                messages=n,
                rate=n / duration if n > 1 else 0.0,
                seq_gaps=gaps.get(ch.topic, 0),
            )
        )
    return LogInfo(
        path=Path(path),
        size=Path(path).stat().st_size,
        messages=stats.message_count if stats else 0,
        start=start,
        end=end,
        chunks=len(summary.chunk_indexes),
        compression=",".join(compressions) or "none",
        channels=channels,
        recorder=metadata(path).get(METADATA_NAME, {}),
        seq_gaps=sum(gaps.values()),
        library=_library(path),
    )


def _library(path: str | os.PathLike) -> str:
    """The writer named in the MCAP header ("" when unreadable)."""
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            return make_reader(f).get_header().library
    except Exception:  # the summary was read: a header we cannot is only not named
        return ""


def _human(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def format_info(info: LogInfo) -> str:
    """The human-readable text of ``log info``."""
    import datetime

    def ts(t: float) -> str:
        return datetime.datetime.fromtimestamp(t, datetime.UTC).isoformat(timespec="milliseconds")

    rec = info.recorder
    if "queue_drops" in rec:
        drops = (
            f"{rec.get('queue_drops', '?')} queue overflow, {rec.get('seq_gaps', '?')} seq gaps "
            f"seen while recording"
        )
    elif info.foxglove_export:
        drops = (
            f"none to report: a Foxglove export (`terresoro log export --foxglove`, written "
            f"by {info.library}), not a recording; the recording it came from has the counts"
        )
    elif info.library and not info.library.startswith("terresoro-recorder"):
        drops = f"not reported (written by {info.library}, not by `terresoro record`)"
    else:
        drops = "not reported (no recorder metadata: not written by a cleanly stopped recorder)"
    lines = [
        f"file:      {info.path}",
        f"size:      {_human(info.size)} ({info.size} bytes), {info.chunks} chunks "
        f"({info.compression})",
        f"messages:  {info.messages}",
        f"start:     {ts(info.start)}" if info.messages else "start:     -",
        f"end:       {ts(info.end)}" if info.messages else "end:       -",
        f"duration:  {info.duration:.3f} s",
        f"drops:     {drops}",
        f"seq gaps:  {info.seq_gaps} (counted in the log)",
        f"channels:  {len(info.channels)}",
    ]
    width = max([len(c.key) for c in info.channels] + [3])
    lines.append(f"  {'key':<{width}}  {'messages':>9}  {'rate/s':>9}  {'gaps':>5}  schema")
    for c in info.channels:
        lines.append(
            f"  {c.key:<{width}}  {c.messages:>9}  {c.rate:>9.2f}  {c.seq_gaps:>5}  "
            f"{c.schema or '(none)'}"
        )
    return "\n".join(lines)


def _jsonable(value):
    if isinstance(value, (bytes, bytearray, memoryview)):  # a decoded frame's pixels: a view
        if len(value) <= 64:
            return {"base64": base64.b64encode(bytes(value)).decode()}
        return f"<{len(value)} bytes>"
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, float) and value != value:
        return None
    return value


def message_json(key: str, payload: bytes, log_time: float) -> str:
    """One JSON line: ``key``, ``log_time`` and the decoded fields (blobs summarized).

    A payload that does not decode is shown with its ``error`` and size, not skipped.
    """
    from common.messages import Message

    out: dict = {"key": key, "log_time": log_time}
    try:
        value = decode_for_key(key, payload)
    except MessageError as e:
        out["error"] = str(e)
        out["size"] = len(payload)
        return json.dumps(out)
    fields = value.to_dict() if isinstance(value, Message) else value
    if isinstance(fields, dict):
        out.update(_jsonable(fields))
    else:
        out["value"] = _jsonable(fields)
    return json.dumps(out, allow_nan=False, default=str)


def cat_lines(
    path: str | os.PathLike, topics: Iterable[str] | None = None, robot: str = "*"
) -> Iterator[str]:
    """Decoded JSON lines of a log in log-time order; ``topics`` are key expressions or
    short topic names of ``robot`` (:func:`common.keys.resolve_topic`; by default any
    robot: ``pose`` matches ``terresoro/*/pose``)."""
    patterns = [resolve_topic(t, robot) for t in topics or []]
    for m in read_messages(path):
        if patterns and not any(key_matches(p, m.key) for p in patterns):
            continue
        yield message_json(m.key, m.payload, m.log_time)
