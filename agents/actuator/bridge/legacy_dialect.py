"""The legacy half of the bridge: the published firmware's replies (boot banner, ``define``
echo, ``State N:`` lines, ``#Completed``) and the next chunk after each completed ``start``.

:class:`LegacyDialect` is a mixin of :class:`~agents.actuator.bridge.serial_bridge.Bridge`:
it works on the bridge's state and calls its ``_final``, ``_board_reset``,
``_start_chunk`` and ``_sequence_chunk_done``.
"""

from __future__ import annotations

from agents.actuator import protocol as P

__all__ = ["LegacyDialect"]


class LegacyDialect:
    """The legacy side of the bridge (a mixin: see the module doc)."""

    def _handle_legacy(self, item) -> None:
        job = self._job
        if isinstance(item, P.Banner):
            # One reset per banner: its first line, or the first one that got through.
            if item.state == 1 or not self._in_banner:
                self._board_reset("boot banner")
            self._in_banner = True
            # Bytes sent now wait in the receive buffer through the 5 s boot delay.
            self._ready = True
            return
        self._in_banner = False
        if job is None:
            return
        if job.phase == "define":
            if isinstance(item, P.Index):
                want = P.LEGACY_SLOTS.index(job.slot)
                if item.index != want:
                    self._final(job, "error", f"board stored slot index {item.index}, not {want}")
            elif isinstance(item, P.Defined):
                self._slots.mark_defined(job.slot)
                self._start_chunk(job)
            return
        if job.phase != "running":
            return
        if isinstance(item, P.StateBegin):
            job.index = (job.index + 1) % len(job.states)
            job.state = item.state
            self._deadline(job, job.state_duration)
            self._report.status(job, "state")
        elif isinstance(item, P.StateEnd):
            self._deadline(job, job.state_duration)
            if job.index == len(job.states) - 1 and job.sequence is None:
                job.done_cycles += 1
                job.index = -1
                self._report.status(job, "cycle")
        elif isinstance(item, P.Completed):
            if job.sequence is not None:
                self._sequence_chunk_done(job)
                return
            # The board's count is the truth even if a state line was lost on the way.
            job.done_cycles = max(job.done_cycles, job.chunk_base + max(0, item.count))
            job.index = -1
            if job.done_cycles >= job.cycles:
                self._final(job, "done")
            elif job.stop_reason:
                self._final(
                    job,
                    "stopped",
                    f"{job.stop_reason} (legacy firmware: stopped after the running chunk)",
                )
            else:
                self._start_chunk(job)
