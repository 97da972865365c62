"""The serial bridge: gait commands in, board bytes out, gait statuses back. No Zenoh.

:class:`Bridge` owns one serial port (anything ``serial.serial_for_url`` opens: a device,
a pty path, ``socket://host:port``) on one worker thread, speaks the ``legacy`` or ``v1``
dialect of :mod:`agents.actuator.protocol`, and reports through two callbacks:
``on_status(GaitStatus)`` and ``on_event(Event)``.

For every command it reports ``accepted``, one ``state`` per limb-state change, one
``cycle`` per completed cycle, and a final ``done``, ``error`` or ``stopped`` (``done`` is
true on that final one). Gaits are defined on the board once and again after a reset or a
reconnect. Faults never end the worker: a missing port is retried with back-off, a lost
port is reported and reopened (the interrupted command is not resumed), a board reset
(legacy banner, v1 ``hello``) fails the running command, garbage is counted, and no reply
within ``reply_timeout`` fails the command.

Stopping: v1 sends ``stop`` at once from the caller's thread (the board relaxes all limbs
mid-cycle); the legacy firmware cannot interrupt a ``start``, so the bridge sends each
command in chunks of ``chunk_cycles`` cycles and sends the next chunk only when the board
reports the running one complete (never more than one chunk on the board), so a stop takes
effect after the running chunk (the status and a ``stop_deferred`` event say so).

Watchdog: the agent calls :meth:`Bridge.heartbeat` on every supervisor status (published at
a steady rate). Once a heartbeat has been seen, ``watchdog`` s without one stop the robot as
above (a ``watchdog`` event says so): a supervisor cut off by the network cannot leave the
robot running out the cycles it handed over, whatever the bus's liveliness lease.
"""

from __future__ import annotations

import collections
import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import serial

from agents.actuator import protocol as P
from agents.actuator.sequence import chunk_sequence, legacy_fits, v1_fits
from common.messages import Event, GaitCommand, GaitStatus

log = logging.getLogger("terresoro.actuator")

__all__ = ["BridgeConfig", "Bridge"]


@dataclass
class BridgeConfig:
    """Settings of a bridge (the ``[actuator]`` section plus the command line)."""

    port: str
    dialect: str = "legacy"
    baud: int = 9600
    reply_timeout: float = 8.0  # s to wait for a reply (and between progress lines)
    reconnect_interval: float = 1.0  # s, first back-off when the port is missing
    reconnect_max: float = 10.0  # s, longest back-off
    heartbeat_interval: float = 0.5  # s between v1 heartbeats
    heartbeat_timeout: float = 2.0  # s without a heartbeat before the v1 board relaxes
    unspool_duration: float = 0.05  # s of reverse drive when a limb relaxes (v1)
    state_duration: float = 0.45  # s per state when a command does not say
    chunk_cycles: int = 1  # legacy: cycles per `start` (the stop granularity)
    banner_wait: float = 2.0  # legacy: s to wait for a boot banner after opening
    hello_retry: float = 0.5  # v1: s between hello attempts while connecting
    # s without a supervisor heartbeat (Bridge.heartbeat) before the robot is stopped;
    # armed by the first heartbeat, 0 = off
    watchdog: float = 1.0
    # accept commands whose ``source`` is one of these only (empty = from anyone)
    command_sources: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.dialect not in ("legacy", "v1"):
            raise ValueError(f"actuator dialect {self.dialect!r} is not 'legacy' or 'v1'")
        if not self.port:
            raise ValueError("actuator port is empty: pass --port (e.g. /dev/ttyACM0)")
        if self.baud <= 0:
            raise ValueError(f"actuator baud {self.baud} must be > 0")
        if self.chunk_cycles < 1:
            raise ValueError(f"actuator chunk_cycles {self.chunk_cycles} must be >= 1")
        if self.reply_timeout <= 0:
            raise ValueError("actuator reply_timeout must be > 0 s")
        if self.watchdog < 0:
            raise ValueError(f"actuator watchdog {self.watchdog} must be >= 0 s (0 = off)")


@dataclass
class _Job:
    gait: str
    states: list[int]
    cycles: int
    command_id: int
    state_duration: float
    phase: str = "queued"  # queued, define, start, running
    slot: object = None
    done_cycles: int = 0
    index: int = -1
    state: int = 0
    wire_id: int = 0  # v1: id of the outstanding def/run
    run_id: int = 0
    chunk: int = 0  # legacy: cycles of the running chunk
    chunk_base: int = 0  # legacy: cycles completed before the running chunk
    deadline: float = 0.0
    accepted: bool = False
    stop_reason: str = ""
    stop_cause: str = ""  # GaitStatus.stop_cause of its "stopped" status
    submitted: float = field(default_factory=time.monotonic)
    # A sequence (GaitCommand.sequence): the whole of it, its chunks (each run once, see
    # agents/actuator/sequence.py), the running chunk's number and its first position.
    sequence: list[int] | None = None
    chunks: list[list[int]] = field(default_factory=list)
    chunk_no: int = 0
    seq_base: int = 0

    @property
    def slot_name(self) -> str:
        """The name the slot map knows: every sequence alternates the same two slots."""
        return self.gait if self.sequence is None else f"~sequence{self.chunk_no % 2}"

    @property
    def position(self) -> int:
        """Position in the command's states of the running state (-1: none yet)."""
        return self.seq_base + self.index if self.index >= 0 else -1


class Bridge:
    """A serial bridge to one board; see the module doc. Thread-safe public methods."""

    def __init__(
        self,
        cfg: BridgeConfig,
        on_status: Callable[[GaitStatus], None] | None = None,
        on_event: Callable[[Event], None] | None = None,
    ):
        self.cfg = cfg
        self.on_status = on_status
        self.on_event = on_event
        self._lock = threading.RLock()  # job state and writes
        self._queue: collections.deque[_Job] = collections.deque()
        self._job: _Job | None = None
        self._ser: serial.SerialBase | None = None
        self._closed = threading.Event()
        self._thread: threading.Thread | None = None
        self._estop = ""  # latched estop reason ("" = released)
        self._slots = P.SlotMap(P.LEGACY_SLOTS if cfg.dialect == "legacy" else range(P.V1_SLOTS))
        self._decoder = self._new_decoder()
        self._next_id = 1
        self._ready = False
        self._ready_at = 0.0
        self._hello_id = 0
        self._hello_sent = 0.0
        self._hello_first = 0.0
        self._cfg_id = 0
        self._last_rx = 0.0
        self._last_hb = 0.0
        self._in_banner = False
        self._backoff = cfg.reconnect_interval
        self._retry_at = 0.0
        self._missing_reported = False
        self._beat_at: float | None = None  # last supervisor heartbeat; None = watchdog unarmed
        self._watchdog_tripped = False
        # Counters.
        self.garbage = 0
        self.connects = 0
        self.resets = 0
        self.faults = 0
        self.commands = 0
        self.board_version = 0
        self.watchdog_trips = 0
        self.refused = 0

    # -- public ------------------------------------------------------------------------------
    def start(self) -> Bridge:
        self._thread = threading.Thread(target=self._run, name="bridge", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._closed.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5)
        self._disconnect()

    @property
    def connected(self) -> bool:
        return self._ser is not None

    @property
    def ready(self) -> bool:
        """Connected and (v1) handshaken: commands go to the board now."""
        return self._ser is not None and self._ready

    def heartbeat(self) -> None:
        """The supervisor is alive (its steady status arrived): arm and feed the watchdog.

        Once armed, ``watchdog`` s without a heartbeat stop the robot as :meth:`stop` does
        (v1: the board's stop at once; legacy: no further chunk, so at rest within one
        chunk plus the watchdog). Commands submitted meanwhile count as heartbeats.
        """
        self._beat_at = time.monotonic()
        self._watchdog_tripped = False

    def disarm_watchdog(self) -> None:
        """Forget the supervisor (it left): commands from others are not watched."""
        self._beat_at = None
        self._watchdog_tripped = False

    def submit(self, cmd: GaitCommand) -> None:
        """Queue ``cmd``; its statuses follow through ``on_status``."""
        cid = cmd.command_id if cmd.command_id >= 0 else max(cmd.seq, 0)
        job = _Job(cmd.gait, list(cmd.states), cmd.cycles, cid, cmd.state_duration)
        if cmd.sequence:
            job.sequence = list(cmd.states)
        self.commands += 1
        if self.cfg.command_sources and cmd.source not in self.cfg.command_sources:
            self.refused += 1
            who = repr(cmd.source) if cmd.source else "no source"
            self._event(
                "command_refused",
                f"refused gait command {cmd.gait!r} from {who}: actuator.command_sources "
                f"accepts {', '.join(self.cfg.command_sources)} only",
                level="warning",
                source=cmd.source,
            )
            self._final(job, "error", f"command from {who} refused (not in command_sources)")
            return
        if self._beat_at is not None:
            self.heartbeat()  # a command is the commander's word too
        with self._lock:
            if self._estop:
                self._final(job, "error", f"estop active ({self._estop}); release it first")
                return
            if self._ser is None:
                self._final(job, "error", f"board not connected on {self.cfg.port}")
                return
            self._queue.append(job)

    def estop(self, reason: str, active: bool = True) -> None:
        """Latch (``active``) or release an emergency stop. Active: stop now (v1) or after
        the running chunk (legacy); refuse new commands until released."""
        if not active:
            with self._lock:
                was, self._estop = self._estop, ""
            if was:
                self._event("estop_released", "estop released; commands accepted again")
            return
        with self._lock:
            self._estop = reason or "estop"
        self.stop(f"estop: {reason}" if reason else "estop", cause="estop")

    def stop(self, reason: str, cause: str = "") -> None:
        """Stop the running command and drop the queued ones (not latched). ``cause``
        (one of :data:`common.messages.STOP_CAUSES`) goes into their ``stopped`` statuses."""
        with self._lock:
            queued = list(self._queue)
            self._queue.clear()
            for job in queued:
                job.stop_cause = cause
                self._final(job, "stopped", f"{reason} (not started)")
            job = self._job
            if job is not None and not job.stop_reason:
                job.stop_reason = reason
                job.stop_cause = cause
            if self.cfg.dialect == "v1":
                if self._ser is not None and self._ready:
                    try:
                        self._send_v1("stop", ())
                    except (serial.SerialException, OSError) as e:
                        # The worker notices the lost port and fails the command.
                        self._event("serial_fault", f"could not send stop: {e}", "error")
                if job is not None and job.phase in ("queued", "define"):
                    self._final(job, "stopped", reason)
            elif job is not None:
                if job.phase == "running":
                    self._event(
                        "stop_deferred",
                        f"{reason}: the legacy firmware cannot interrupt a start; the robot "
                        f"stops after the running chunk ({job.chunk} cycle(s))",
                        level="warning",
                    )
                else:
                    self._final(job, "stopped", reason)

    def stats(self) -> dict:
        return {
            "port": self.cfg.port,
            "dialect": self.cfg.dialect,
            "connected": self.connected,
            "ready": self.ready,
            "garbage": self.garbage,
            "connects": self.connects,
            "resets": self.resets,
            "faults": self.faults,
            "commands": self.commands,
            "queued": len(self._queue),
            "estop": self._estop,
            "watchdog": self.cfg.watchdog,
            "watchdog_armed": self._beat_at is not None,
            "watchdog_trips": self.watchdog_trips,
            "refused": self.refused,
        }

    # -- reporting ---------------------------------------------------------------------------
    def _status(self, job: _Job, kind: str, *, error: str = "", millis: int = -1) -> None:
        msg = GaitStatus(
            gait=job.gait,
            cycle=job.done_cycles,
            state=job.state,
            done=kind in ("done", "error", "stopped"),
            kind=kind,
            cycles=job.cycles,
            command_id=job.command_id,
            error=error,
            board_millis=millis,
            index=job.position,
            stop_cause=job.stop_cause if kind == "stopped" else "",
        )
        if self.on_status is not None:
            try:
                self.on_status(msg)
            except Exception:
                log.exception("status callback failed")

    def _event(self, kind: str, message: str, level: str = "info", **data) -> None:
        log.log(logging.WARNING if level in ("warning", "error") else logging.INFO, message)
        ev = Event(kind=kind, message=message, source="actuator", level=level, data=data)
        if self.on_event is not None:
            try:
                self.on_event(ev)
            except Exception:
                log.exception("event callback failed")

    def _final(self, job: _Job, kind: str, error: str = "", millis: int = -1) -> None:
        self._status(job, kind, error=error, millis=millis)
        if self._job is job:
            self._job = None

    # -- connection --------------------------------------------------------------------------
    def _new_decoder(self):
        return P.LegacyDecoder() if self.cfg.dialect == "legacy" else P.V1Decoder()

    def _connect(self) -> None:
        now = time.monotonic()
        if now < self._retry_at:
            self._closed.wait(min(0.05, self._retry_at - now))
            return
        try:
            ser = serial.serial_for_url(
                self.cfg.port, baudrate=self.cfg.baud, timeout=0.01, write_timeout=2.0
            )
        except (serial.SerialException, OSError, ValueError) as e:
            self.faults += 1
            self._event(
                "serial_fault",
                f"cannot open {self.cfg.port}: {e}; retrying in {self._backoff:.1f} s",
                level="warning" if self._missing_reported else "error",
                port=self.cfg.port,
                retry_in=self._backoff,
            )
            self._missing_reported = True
            self._retry_at = time.monotonic() + self._backoff
            self._backoff = min(self._backoff * 2, self.cfg.reconnect_max)
            return
        self._backoff = self.cfg.reconnect_interval
        self._missing_reported = False
        with self._lock:
            self._ser = ser
            self._decoder = self._new_decoder()
            self._slots.forget()
            self._ready = False
            self._in_banner = False
            self.connects += 1
            now = time.monotonic()
            self._last_rx = now
            if self.cfg.dialect == "legacy":
                # A real board resets when its port opens and eats bytes in its bootloader:
                # wait for the banner (or a while, for boards that do not reset).
                self._ready_at = now + self.cfg.banner_wait
            else:
                self._hello_first = now
                self._send_hello()
        self._event("connected", f"opened {self.cfg.port} ({self.cfg.dialect})", port=self.cfg.port)

    def _disconnect(self) -> None:
        with self._lock:
            ser, self._ser = self._ser, None
            self._ready = False
        if ser is not None:
            try:
                ser.close()
            except Exception:
                pass

    def _lost(self, err: Exception) -> None:
        self.faults += 1
        self._disconnect()
        with self._lock:
            self._event(
                "serial_fault",
                f"lost {self.cfg.port}: {err}; reconnecting (the interrupted command is not "
                f"resumed)",
                level="error",
                port=self.cfg.port,
            )
            if self._job is not None:
                self._final(self._job, "error", f"serial port lost: {err}")
            for job in list(self._queue):
                self._final(job, "error", f"serial port lost before it started: {err}")
            self._queue.clear()
        self._retry_at = time.monotonic() + self._backoff

    def _write(self, data: bytes) -> None:
        ser = self._ser
        if ser is None:
            raise serial.SerialException("port not open")
        ser.write(data)

    # -- worker ------------------------------------------------------------------------------
    def _run(self) -> None:
        while not self._closed.is_set():
            try:
                if self._ser is None:
                    self._connect()
                    self._reject_while_disconnected()
                    continue
                try:
                    ser = self._ser
                    data = ser.read(max(1, ser.in_waiting)) if ser is not None else b""
                except (serial.SerialException, OSError, TypeError, AttributeError) as e:
                    self._lost(e)
                    continue
                with self._lock:
                    if data:
                        self._last_rx = time.monotonic()
                        for item in self._decoder.feed(data):
                            self._handle(item)
                    self._pump()
            except (serial.SerialException, OSError) as e:
                self._lost(e)
            except Exception:  # a bug must not end the bridge: log it and carry on
                log.exception("bridge worker error")
                self._closed.wait(0.1)

    def _reject_while_disconnected(self) -> None:
        with self._lock:
            for job in list(self._queue):
                self._final(job, "error", f"board not connected on {self.cfg.port}")
            self._queue.clear()

    def _check_watchdog(self, now: float) -> None:
        beat = self._beat_at
        if (
            beat is None
            or self._watchdog_tripped
            or not self.cfg.watchdog
            or now - beat <= self.cfg.watchdog
            or (self._job is None and not self._queue)
        ):
            return
        self._watchdog_tripped = True
        self.watchdog_trips += 1
        why = f"watchdog: no word from the supervisor for {now - beat:.1f} s"
        self._event(
            "watchdog",
            f"{why} (actuator.watchdog {self.cfg.watchdog:g} s); stopping the robot",
            level="error",
            silent_for=round(now - beat, 3),
        )
        self.stop(why, cause="supervisor_lost")

    def _pump(self) -> None:
        """Timers: readiness, heartbeat, watchdog, deadlines, the next job."""
        now = time.monotonic()
        self._check_watchdog(now)
        if self.cfg.dialect == "legacy":
            if not self._ready and now >= self._ready_at:
                self._ready = True
        else:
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
        job = self._job
        if job is not None and job.phase != "queued" and now > job.deadline:
            self.faults += 1
            what = {"define": "define", "start": "run", "running": "progress"}.get(job.phase)
            self._event(
                "board_timeout",
                f"no {what} reply from the board within {self.cfg.reply_timeout:.1f} s",
                level="error",
            )
            self._slots.forget()
            self._final(job, "error", f"no reply from the board within {self.cfg.reply_timeout} s")
            if self.cfg.dialect == "v1":
                self._ready = False
                self._hello_first = now
                self._send_hello()
        if self._job is None and self._queue and self._ready:
            self._begin(self._queue.popleft())

    def _board_silent(self, now: float) -> None:
        self.faults += 1
        self._event(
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

    def _deadline(self, job: _Job, extra: float = 0.0) -> None:
        job.deadline = time.monotonic() + self.cfg.reply_timeout + extra

    def _begin(self, job: _Job) -> None:
        self._job = job
        if job.cycles == 0:
            self._status(job, "accepted")
            self._final(job, "done")
            return
        if self.cfg.dialect == "legacy" and abs(job.state_duration - 0.45) > 1e-6:
            self._event(
                "legacy_timing",
                f"gait {job.gait}: the legacy firmware runs 0.45 s per state, not "
                f"{job.state_duration} s",
                level="warning",
            )
        if job.sequence is not None:
            fits = legacy_fits if self.cfg.dialect == "legacy" else v1_fits
            try:
                job.chunks = chunk_sequence(job.sequence, fits)
            except ValueError as e:
                self._final(job, "error", str(e))
                return
            job.states = job.chunks[0]
        self._define_or_start(job)

    def _define_or_start(self, job: _Job) -> None:
        """Define the job's gait (a sequence: its running chunk) unless the board holds it,
        then start it."""
        try:
            job.slot, defined = self._slots.lookup(job.slot_name, job.states)
            if self.cfg.dialect == "legacy":
                define = P.legacy_define(job.slot, job.states)
                if len(define) > P.LEGACY_RX_BUFFER:
                    raise P.ProtocolError(
                        f"gait {job.gait}: its define is {len(define)} bytes, over the legacy "
                        f"board's {P.LEGACY_RX_BUFFER}-byte receive buffer"
                    )
            elif len(job.states) > P.V1_MAX_STATES:
                raise P.ProtocolError(
                    f"gait {job.gait} has {len(job.states)} states; the v1 board holds "
                    f"{P.V1_MAX_STATES}"
                )
        except P.ProtocolError as e:
            self._final(job, "error", str(e))
            return
        if defined:
            self._start_chunk(job)
            return
        job.phase = "define"
        self._deadline(job)
        if self.cfg.dialect == "legacy":
            self._write(define)
        else:
            job.wire_id = self._send_v1("def", (job.slot, *job.states))

    def _start_chunk(self, job: _Job) -> None:
        if job.stop_reason:
            self._final(job, "stopped", job.stop_reason)
            return
        job.phase = "start" if self.cfg.dialect == "v1" else "running"
        if self.cfg.dialect == "legacy":
            job.chunk = min(self.cfg.chunk_cycles, job.cycles - job.done_cycles)
            job.chunk_base = job.done_cycles
            self._deadline(job, job.state_duration)
            self._write(P.legacy_start(job.slot, job.chunk))
            if not job.accepted:
                job.accepted = True
                self._status(job, "accepted")
        else:
            ms = int(round(job.state_duration * 1000))
            self._deadline(job)
            job.wire_id = self._send_v1("run", (job.slot, job.cycles, ms))
            job.run_id = job.wire_id

    # -- v1 ----------------------------------------------------------------------------------
    def _send_v1(self, verb: str, args: tuple) -> int:
        with self._lock:
            wid = self._next_id
            self._next_id = self._next_id + 1 if self._next_id < P.V1_MAX_ID else 1
            self._write(P.encode_v1_command(P.V1Command(wid, verb, tuple(int(a) for a in args))))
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

    def _board_reset(self, how: str) -> None:
        self.resets += 1
        self._slots.forget()
        self._event("board_reset", f"the board reset ({how}); gaits will be defined again")
        if self._job is not None:
            self._final(self._job, "error", f"board reset ({how})")

    def _handle(self, item) -> None:
        if isinstance(item, P.Garbage):
            self.garbage += 1
            if self.garbage <= 5 or self.garbage % 100 == 0:
                log.warning("ignored %d garbage line(s), last %r", self.garbage, item.data[:40])
            return
        try:
            if self.cfg.dialect == "legacy":
                self._handle_legacy(item)
            else:
                self._handle_v1(item)
        except P.ProtocolError as e:
            if self._job is not None:
                self._final(self._job, "error", str(e))

    def _handle_v1(self, r: P.V1Reply) -> None:
        job = self._job
        if r.verb == "hello":
            # Unsolicited: the board has just booted.
            self._board_reset("hello banner")
            self._ready = False
            self._hello_first = time.monotonic()
            self._send_hello()
            return
        if r.verb == "ack":
            if r.id == self._hello_id and not self._ready:
                self.board_version = r.args[0] if r.args else 0
                self._hello_id = 0
                self._send_cfg()
            elif r.id == self._cfg_id and self._cfg_id and not self._ready:
                self._cfg_id = 0
                self._ready = True
                self._last_hb = time.monotonic()
                self._event("ready", f"v1 board ready (protocol {self.board_version})")
            elif job is not None and r.id == job.wire_id:
                if job.phase == "define":
                    self._slots.mark_defined(job.slot)
                    self._start_chunk(job)
                elif job.phase == "start":
                    job.phase = "running"
                    self._deadline(job, job.state_duration)
                    if not job.accepted:  # a sequence's later chunks are the same command
                        job.accepted = True
                        self._status(job, "accepted")
            return
        if r.verb == "nack":
            if job is not None and r.id == job.wire_id:
                self._final(job, "error", f"board refused {job.phase}: {r.text}")
            elif r.id in (self._hello_id, self._cfg_id) and r.id:
                self._event("board_nack", f"board refused the handshake: {r.text}", "error")
            else:
                self.garbage += 1  # a nack for a line we did not send whole (corruption)
            return
        if job is None or r.id != job.run_id:
            if r.verb == "stopped" and r.text == "heartbeat":
                self._event("heartbeat_lost", "the board relaxed after a heartbeat loss", "error")
            return
        if r.verb == "st":
            job.state = r.args[1]
            job.index = (job.index + 1) % len(job.states)
            if job.sequence is None:
                job.done_cycles = r.args[0]
            self._deadline(job, job.state_duration)
            self._status(job, "state", millis=r.args[2])
        elif r.verb == "cyc":
            self._deadline(job, job.state_duration)
            if job.sequence is None:
                job.done_cycles = r.args[0]
                job.index = -1
                self._status(job, "cycle", millis=r.args[1])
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

    # -- sequences -----------------------------------------------------------------------------
    def _sequence_chunk_done(self, job: _Job, millis: int = -1) -> None:
        """A sequence's chunk ran to its end: the limbs rest in its last state; define and
        run the next chunk (its first transition is the sequence's next edge), or finish."""
        if job.chunk_no + 1 >= len(job.chunks):
            job.done_cycles = 1
            self._final(job, "done", millis=millis)
            return
        if job.stop_reason:
            later = "after the running chunk" if self.cfg.dialect == "legacy" else "between chunks"
            self._final(job, "stopped", f"{job.stop_reason} (stopped {later})", millis)
            return
        job.seq_base += len(job.states)
        job.chunk_no += 1
        job.states = job.chunks[job.chunk_no]
        job.index = -1
        self._define_or_start(job)

    # -- legacy --------------------------------------------------------------------------------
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
            self._status(job, "state")
        elif isinstance(item, P.StateEnd):
            self._deadline(job, job.state_duration)
            if job.index == len(job.states) - 1 and job.sequence is None:
                job.done_cycles += 1
                job.index = -1
                self._status(job, "cycle")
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
