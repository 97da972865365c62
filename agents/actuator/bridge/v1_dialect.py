"""The v1 half of the bridge: the handshake (``hello``, then ``cfg``), heartbeats, a silent
board, and the board's replies to a command (``ack``/``nack``, ``st``, ``cyc``, ``done``,
``stopped``).

:class:`V1Dialect` is a mixin of :class:`~agents.actuator.bridge.serial_bridge.Bridge`: it
works on the bridge's state (the running job, the handshake's ids, the slot map) and calls
its ``_write``, ``_final``, ``_fault``, ``_board_reset`` and ``_start_chunk``.
"""

from __future__ import annotations

import time

import serial

from agents.actuator import protocol as P

__all__ = ["V1Dialect"]


class V1Dialect:
    """The v1 side of the bridge (a mixin: see the module doc)."""

    def _send_v1(self, verb: str, args: tuple) -> int:
        with self._lock:
            wid = self._next_id
            self._next_id = self._next_id + 1 if self._next_id < P.V1_MAX_ID else 1
            cmd = P.V1Command(wid, verb, tuple(int(a) for a in args))
            self._write(P.encode_v1_command(cmd, self.cfg.limbs))
            return wid

    def _send_hello(self) -> None:
        self._hello_sent = time.monotonic()
        self._cfg_id = 0
        self._hello_id = self._send_v1("hello", ())

    def _send_cfg(self) -> None:
        t = int(round(self.cfg.state_duration * 1000))
        u = int(round(self.cfg.unspool_duration * 1000))
        h = int(round(self.cfg.heartbeat_timeout * 1000))
        self._cfg_id = self._send_v1("cfg", (t, min(u, t), h))

    def _handle_v1(self, r: P.V1Reply) -> None:
        job = self._job
        if r.verb == "hello":
            # Unsolicited: the board has just booted.
            self._board_reset("hello banner")
            self._ready = False
            self._mismatch = ""  # it may be another board now: ask again
            self._hello_first = time.monotonic()
            self._send_hello()
            return
        if r.verb == "ack":
            if r.id == self._hello_id and not self._ready:
                self.board_version = r.args[0] if r.args else 0
                self._hello_id = 0
                self.board_limbs = P.hello_limbs(r)
                if self.board_limbs != self.cfg.limbs:
                    self._limb_mismatch()
                    return
                self._send_cfg()
            elif r.id == self._cfg_id and self._cfg_id and not self._ready:
                self._cfg_id = 0
                self._ready = True
                self._last_hb = time.monotonic()
                limbs = f", {self.board_limbs} limbs" if self.board_limbs != 4 else ""
                self._report.event(
                    "ready", f"v1 board ready (protocol {self.board_version}{limbs})"
                )
            elif job is not None and r.id == job.wire_id:
                if job.phase == "define":
                    self._slots.mark_defined(job.slot)
                    self._start_chunk(job)
                elif job.phase == "start":
                    job.phase = "running"
                    self._deadline(job, job.state_duration)
                    if not job.accepted:  # a sequence's later chunks are the same command
                        job.accepted = True
                        self._report.status(job, "accepted")
            return
        if r.verb == "nack":
            if job is not None and r.id == job.wire_id:
                self._final(job, "error", f"board refused {job.phase}: {r.text}")
            elif r.id in (self._hello_id, self._cfg_id) and r.id:
                self._report.event("board_nack", f"board refused the handshake: {r.text}", "error")
            else:
                self.garbage += 1  # a nack for a line we did not send whole (corruption)
            return
        if job is None or r.id != job.run_id:
            if r.verb == "stopped" and r.text == "heartbeat":
                self._report.event(
                    "heartbeat_lost", "the board relaxed after a heartbeat loss", "error"
                )
            return
        if r.verb == "st":
            job.state = r.args[1]
            job.index = (job.index + 1) % len(job.states)
            if job.sequence is None:
                job.done_cycles = r.args[0]
            self._deadline(job, job.state_duration)
            self._report.status(job, "state", millis=r.args[2])
        elif r.verb == "cyc":
            self._deadline(job, job.state_duration)
            if job.sequence is None:
                job.done_cycles = r.args[0]
                job.index = -1
                self._report.status(job, "cycle", millis=r.args[1])
        elif r.verb == "done":
            if job.sequence is not None:
                self._sequence_chunk_done(job, millis=r.args[1])
                return
            job.done_cycles = r.args[0]
            self._final(job, "done", millis=r.args[1])
        elif r.verb == "stopped":
            job.done_cycles = r.args[0]
            if r.text == "heartbeat":
                self._final(job, "error", "board heartbeat lost; all limbs relaxed", r.args[1])
            else:
                self._final(job, "stopped", job.stop_reason or "stopped", r.args[1])

    def _limb_mismatch(self) -> None:
        """The board's limb count is not the robot's: drive nothing (its states mean other
        limbs), say so once, fail what waits; a reset or a reconnect asks again."""
        self._mismatch = (
            f"the board on {self.cfg.port} has {self.board_limbs} limbs but robot "
            f"{self.cfg.robot} has {self.cfg.limbs} (flash the sketch built with "
            f"TERRESORO_LIMBS={self.cfg.limbs}, or pass the board's --robot-kind)"
        )
        self._fault(
            "limb_mismatch",
            self._mismatch,
            level="error",
            board_limbs=self.board_limbs,
            robot_limbs=self.cfg.limbs,
        )
        if self._job is not None:
            self._final(self._job, "error", self._mismatch)
        for job in list(self._queue):
            self._final(job, "error", self._mismatch)
        self._queue.clear()

    def _pump_v1(self, now: float) -> None:
        """The v1 timers: the handshake's retries and time-out, heartbeats, a silent board."""
        if not self._ready:
            if self._hello_id and now - self._hello_first > self.cfg.reply_timeout:
                raise serial.SerialException(
                    f"no answer to hello within {self.cfg.reply_timeout:.1f} s "
                    f"(is it the v1 firmware, at {self.cfg.baud} baud?)"
                )
            if self._hello_id and now - self._hello_sent > self.cfg.hello_retry:
                self._send_hello()
        else:
            if now - self._last_hb >= self.cfg.heartbeat_interval:
                self._last_hb = now
                self._send_v1("hb", ())
            if now - self._last_rx > self.cfg.reply_timeout:
                self._board_silent(now)

    def _board_silent(self, now: float) -> None:
        self._fault(
            "board_timeout",
            f"the board sent nothing for {self.cfg.reply_timeout:.1f} s; asking hello",
            level="error",
        )
        if self._job is not None:
            self._final(
                self._job,
                "error",
                f"no reply from the board within {self.cfg.reply_timeout} s (it went silent)",
            )
        self._ready = False
        self._hello_first = now
        self._send_hello()
