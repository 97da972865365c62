"""``terresoro log export RUN.mcap --foxglove -o OUT.mcap``: a log Foxglove opens.

Our logs hold msgpack payloads, which Foxglove cannot decode. The export reads every
message in log-time order, decodes it and feeds it to the view's model
(:class:`adapters.foxglove.model.ViewModel`, one per robot), whose Foxglove channels log into an
MCAP file written by the official ``foxglove-sdk`` writer: the same channels, schemas and
rate limits as the live ``terresoro view``. Malformed messages are counted and skipped.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from adapters.foxglove.model import ViewModel, ViewSettings
from adapters.foxglove.projection import FloorProjection
from agents.recorder.log_reader import check_log, open_summary, read_messages
from agents.recorder.log_robot import description_of, robot_kinds_of_log
from agents.recorder.log_writer import check_writable
from common.codec import decode_for_key
from common.keys import split_key
from common.messages import Frame, MessageError

__all__ = ["ExportReport", "export_foxglove"]


@dataclass
class ExportReport:
    """What an export did: messages read, shown and skipped, per robot, and the output."""

    output: str
    read: int = 0
    shown: int = 0
    malformed: int = 0
    images: int = 0
    robots: list[str] = field(default_factory=list)
    last_error: str = ""
    seconds: float = 0.0

    def summary(self) -> str:
        text = (
            f"wrote {self.output}: {self.shown} of {self.read} messages shown "
            f"({self.images} images) for robot(s) {', '.join(self.robots) or '-'} "
            f"in {self.seconds:.1f} s"
        )
        if self.malformed:
            text += f"; {self.malformed} malformed messages skipped (last: {self.last_error})"
        return text


def export_foxglove(
    src: str | os.PathLike,
    dst: str | os.PathLike,
    *,
    projection: FloorProjection | None = None,
    settings: ViewSettings | None = None,
    overwrite: bool = False,
    progress: Callable[[int, int], None] | None = None,
    robot_kind: str | None = None,
) -> ExportReport:
    """Write the Foxglove view of log ``src`` to ``dst``; ``progress(done, total)`` is
    called every few thousand messages. Each robot is drawn with its description's limbs:
    ``robot_kind`` (``--robot-kind``) when given, else the kind its ``sim_started`` event
    names (:mod:`agents.recorder.log_robot`), else the paper's four-limb robot. Raises LogError for an unreadable log and
    FileExistsError when ``dst`` exists (unless ``overwrite``) or is ``src`` itself."""
    import foxglove

    src_p, dst_p = check_log(src), Path(dst)
    if dst_p.exists() and dst_p.resolve() == src_p.resolve():
        raise FileExistsError(f"{dst_p}: the output would overwrite the log being exported")
    if dst_p.exists() and not overwrite:
        raise FileExistsError(f"{dst_p}: already exists (pass --force to overwrite it)")
    check_writable(dst_p)
    summary = open_summary(src_p)
    kinds = robot_kinds_of_log(src_p)
    stats = summary.statistics
    total = stats.message_count if stats is not None else 0
    report = ExportReport(output=str(dst_p))
    t0 = time.monotonic()
    ctx = foxglove.Context()
    models: dict[str, ViewModel] = {}
    dst_p.parent.mkdir(parents=True, exist_ok=True)
    try:
        writer = foxglove.open_mcap(dst_p, allow_overwrite=overwrite, context=ctx)
    except Exception as e:  # the SDK's error names no path
        raise OSError(f"cannot write {dst_p}: {e}") from None
    t_ns = time.time_ns()  # the last log time seen
    try:
        for rec in read_messages(src_p):
            report.read += 1
            if progress is not None and report.read % 5000 == 0:
                progress(report.read, total)
            try:
                robot, topic = split_key(rec.key)
            except ValueError:
                continue  # not a terresoro key: nothing the view shows
            model = models.get(robot)
            if model is None:
                kind = robot_kind or kinds.get(robot)
                desc = description_of(kind, f"{src_p}: robot {robot}") if kind else None
                model = models[robot] = ViewModel(
                    robot, ctx, projection=projection, settings=settings, description=desc
                )
            t_ns = int(round(rec.log_time * 1e9))
            if topic == "camera/frame" and not model.frame_wanted(t_ns):
                continue  # over the image rate: not even decoded
            try:
                msg = (
                    Frame.decode(rec.payload, key=rec.key)
                    if topic == "camera/frame"
                    else decode_for_key(rec.key, rec.payload)
                )
                if model.handle(topic, msg, t_ns):
                    report.shown += 1
            except (MessageError, ValueError) as e:
                report.malformed += 1
                report.last_error = str(e)
        for model in models.values():
            model.finish(t_ns)
    finally:
        writer.close()
        for model in models.values():
            report.images += model.counts["images"]
            model.close()
    report.robots = sorted(models)
    report.seconds = time.monotonic() - t0
    if progress is not None:
        progress(report.read, total)
    return report
