"""Reading terresoro MCAP logs, with clear errors for files that are not complete logs.

:func:`read_messages` yields :class:`LogMessage` in log-time order through the official
``mcap`` reader's indexed (seeking) path. Files that are not MCAP, empty, or cut short
(no footer, e.g. after a kill -9) raise :class:`LogError` with what is wrong and what to
do (``terresoro log recover FILE`` for a cut-short log).
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.summary import Summary

from agents.recorder.log_writer import MCAP_MAGIC

__all__ = ["LogError", "LogMessage", "check_log", "open_summary", "read_messages", "metadata"]


class LogError(ValueError):
    """A file that cannot be read as a terresoro log; the text says why and what to do."""


@dataclass
class LogMessage:
    """One recorded sample: key, payload bytes, times in seconds since the epoch, seq."""

    key: str
    payload: bytes
    log_time: float
    publish_time: float
    sequence: int
    schema: str = ""


def check_log(path: str | os.PathLike) -> Path:
    """Raise LogError unless ``path`` is a complete MCAP file (magic at both ends)."""
    p = Path(path)
    if not p.exists():
        raise LogError(f"{p}: no such file")
    if p.is_dir():
        raise LogError(f"{p}: is a directory, not an MCAP log")
    size = p.stat().st_size
    if size == 0:
        raise LogError(f"{p}: the file is empty (0 bytes), not an MCAP log")
    with open(p, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            raise LogError(
                f"{p}: not an MCAP file (it starts with {head[:8]!r}, not the MCAP magic)"
            )
        if size < 2 * len(MCAP_MAGIC) + 9:
            raise LogError(f"{p}: MCAP file cut short after {size} bytes; nothing to read")
        f.seek(-len(MCAP_MAGIC), os.SEEK_END)
        tail = f.read()
    if tail != MCAP_MAGIC:
        raise LogError(
            f"{p}: MCAP file is incomplete (no footer: the recorder was killed or the file "
            f"was cut short, {size} bytes); run `terresoro log recover {p}` to keep every "
            f"complete chunk"
        )
    return p


def open_summary(path: str | os.PathLike) -> Summary:
    """The summary section (schemas, channels, statistics, chunk indexes) of a complete log."""
    p = check_log(path)
    with open(p, "rb") as f:
        try:
            summary = make_reader(f).get_summary()
        except (McapError, ValueError, EOFError, OSError) as e:
            raise LogError(f"{p}: unreadable MCAP summary ({type(e).__name__}: {e})") from None
    if summary is None:
        raise LogError(
            f"{p}: MCAP file has no summary section (not indexed); run "
            f"`terresoro log recover {p}` to write an indexed copy"
        )
    return summary


def metadata(path: str | os.PathLike) -> dict[str, dict[str, str]]:
    """Metadata records of a complete log by name (``terresoro.recorder``: its counters)."""
    p = check_log(path)
    out: dict[str, dict[str, str]] = {}
    with open(p, "rb") as f:
        try:
            for rec in make_reader(f).iter_metadata():
                out.setdefault(rec.name, {}).update(rec.metadata)
        except (McapError, ValueError, EOFError) as e:
            raise LogError(f"{p}: unreadable metadata ({type(e).__name__}: {e})") from None
    return out


def read_messages(
    path: str | os.PathLike,
    topics: Iterable[str] | None = None,
    start: float | None = None,
    end: float | None = None,
    *,
    start_ns: int | None = None,
    end_ns: int | None = None,
) -> Iterator[LogMessage]:
    """Messages of a complete log in log-time order, optionally only the keys in ``topics``
    and log times in ``[start, end)`` (epoch seconds; ``start_ns``/``end_ns`` give them
    exactly, in nanoseconds, since a float second cannot hold an epoch nanosecond)."""
    p = check_log(path)
    if start_ns is None and start is not None:
        start_ns = int(start * 1e9)
    if end_ns is None and end is not None:
        end_ns = int(end * 1e9)
    with open(p, "rb") as f:
        reader = make_reader(f)
        try:
            for schema, channel, msg in reader.iter_messages(
                topics=list(topics) if topics is not None else None,
                start_time=start_ns,
                end_time=end_ns,
                log_time_order=True,
            ):
                yield LogMessage(
                    key=channel.topic,
                    payload=msg.data,
                    log_time=msg.log_time / 1e9,
                    publish_time=msg.publish_time / 1e9,
                    sequence=msg.sequence,
                    schema=schema.name if schema is not None else "",
                )
        except (McapError, ValueError, EOFError) as e:
            raise LogError(f"{p}: corrupt MCAP data ({type(e).__name__}: {e})") from None
