"""The :class:`Bridge`: its public calls, its worker thread (read, decode, timers), and
a command's way from the queue through define and start to its final status. The dialects'
own halves are :mod:`.v1_dialect` and :mod:`.legacy_dialect`."""

from __future__ import annotations

import collections
import functools
import logging
import threading
import time
from collections.abc import Callable

import serial

from agents.actuator import protocol as P
from agents.actuator.bridge.config import BridgeConfig
from agents.actuator.bridge.job import Job
from agents.actuator.bridge.legacy_dialect import LegacyDialect
from agents.actuator.bridge.port import PortOpener
from agents.actuator.bridge.reporting import Reporter
from agents.actuator.bridge.v1_dialect import V1Dialect
from agents.actuator.bridge.watchdog import Watchdog
from agents.actuator.sequence import legacy_fits, v1_fits
from common.messages import Event, GaitCommand, GaitStatus

log = logging.getLogger("terresoro.actuator")

__all__ = ["Bridge"]


class Bridge(V1Dialect, LegacyDialect):
    """A serial bridge to one board; see the package doc. Thread-safe public methods."""

    def __init__(
        self,
        cfg: BridgeConfig,
        on_status: Callable[[GaitStatus], None] | None = None,
        on_event: Callable[[Event], None] | None = None,
    ):
        self.cfg = cfg
        self._report = Reporter(on_status, on_event)
        self._lock = threading.RLock()  # job state and writes
        self._queue: collections.deque[Job] = collections.deque()
        self._job: Job | None = None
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
        self._port = PortOpener(cfg, self._closed, self._fault)
        self._watchdog = Watchdog(cfg.watchdog)
        # Counters.
        self.garbage = 0
        self.connects = 0
        self.resets = 0
        self.faults = 0
        self.commands = 0
        self.board_version = 0
        self.refused = 0
        # v1: the limb count the board said in its hello reply (0: not yet), and why the
        # bridge will not drive it when that is not the robot's ("" = it is)
        self.board_limbs = 0
        self._mismatch = ""

    @property
    def on_status(self) -> Callable[[GaitStatus], None] | None:
        return self._report.on_status

    @on_status.setter
    def on_status(self, fn: Callable[[GaitStatus], None] | None) -> None:
        self._report.on_status = fn

    @property
    def on_event(self) -> Callable[[Event], None] | None:
        return self._report.on_event

    @on_event.setter
    def on_event(self, fn: Callable[[Event], None] | None) -> None:
        self._report.on_event = fn

    @property
    def watchdog_trips(self) -> int:
        return self._watchdog.trips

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
        self._watchdog.beat()

    def disarm_watchdog(self) -> None:
        """Forget the supervisor (it left): commands from others are not watched."""
        self._watchdog.disarm()

    def submit(self, cmd: GaitCommand) -> None:
        """Queue ``cmd``; its statuses follow through ``on_status``."""
        job = Job.of_command(cmd)
        self.commands += 1
        if self.cfg.command_sources and cmd.source not in self.cfg.command_sources:
            self.refused += 1
            who = repr(cmd.source) if cmd.source else "no source"
            self._report.event(
                "command_refused",
                f"refused gait command {cmd.gait!r} from {who}: actuator.command_sources "
                f"accepts {', '.join(self.cfg.command_sources)} only",
                level="warning",
                source=cmd.source,
            )
            self._final(job, "error", f"command from {who} refused (not in command_sources)")
            return
        bad = self._bad_state(job)
        if bad:
            self._final(job, "error", bad)
            return
        if self._watchdog.armed:
            self.heartbeat()  # a command is the commander's word too
        with self._lock:
            if self._estop:
                self._final(job, "error", f"estop active ({self._estop}); release it first")
                return
            if self._ser is None:
                self._final(job, "error", f"board not connected on {self.cfg.port}")
                return
            if self._mismatch:
                self._final(job, "error", self._mismatch)
                return
            self._queue.append(job)

    def _bad_state(self, job: Job) -> str:
        """Why ``job`` cannot run on the robot's board (a state over 2^N), or ""."""
        top = P.max_state(self.cfg.limbs)
        for k, s in enumerate(job.sequence if job.sequence is not None else job.states):
            if not 1 <= s <= top:
                return (
                    f"gait {job.gait}: state {s} (position {k}) is not in 1..{top}: robot "
                    f"{self.cfg.robot} has {self.cfg.limbs} limbs"
                )
        return ""

    def estop(self, reason: str, active: bool = True) -> None:
        """Latch (``active``) or release an emergency stop. Active: stop now (v1) or after
        the running chunk (legacy); refuse new commands until released."""
        if not active:
            with self._lock:
                was, self._estop = self._estop, ""
            if was:
                self._report.event("estop_released", "estop released; commands accepted again")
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
                        self._report.event("serial_fault", f"could not send stop: {e}", "error")
                if job is not None and job.phase in ("queued", "define"):
                    self._final(job, "stopped", reason)
            elif job is not None:
                if job.phase == "running":
                    self._report.event(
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
            "watchdog_armed": self._watchdog.armed,
            "watchdog_trips": self.watchdog_trips,
            "refused": self.refused,
            "limbs": self.cfg.limbs,
            "board_limbs": self.board_limbs,
            "limb_mismatch": self._mismatch,
        }

    # -- reporting ---------------------------------------------------------------------------
    def _final(self, job: Job, kind: str, error: str = "", millis: int = -1) -> None:
        """The last status of ``job`` (``done``, ``error`` or ``stopped``): it is over."""
        self._report.status(job, kind, error=error, millis=millis)
        if self._job is job:
            self._job = None

    def _fault(self, kind: str, message: str, level: str = "error", **data) -> None:
        """A fault of the port or the board: counted, and reported as an event."""
        self.faults += 1
        self._report.event(kind, message, level, **data)

    # -- connection --------------------------------------------------------------------------
    def _new_decoder(self):
        return P.LegacyDecoder() if self.cfg.dialect == "legacy" else P.V1Decoder(self.cfg.limbs)

    def _connect(self) -> None:
        ser = self._port.open()
        if ser is None:
            return
        with self._lock:
            self._ser = ser
            self._decoder = self._new_decoder()
            self._slots.forget()
            self._ready = False
            self._in_banner = False
            self._mismatch = ""
            self.board_limbs = 0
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
        self._report.event(
            "connected", f"opened {self.cfg.port} ({self.cfg.dialect})", port=self.cfg.port
        )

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
            self._report.event(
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
        self._port.retry_later()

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
        silent = self._watchdog.check(now, busy=self._job is not None or bool(self._queue))
        if silent is None:
            return
        why = f"watchdog: no word from the supervisor for {silent:.1f} s"
        self._report.event(
            "watchdog",
            f"{why} (actuator.watchdog {self.cfg.watchdog:g} s); stopping the robot",
            level="error",
            silent_for=round(silent, 3),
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
            self._pump_v1(now)
        job = self._job
        if job is not None and job.phase != "queued" and now > job.deadline:
            what = {"define": "define", "start": "run", "running": "progress"}.get(job.phase)
            self._fault(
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

    def _deadline(self, job: Job, extra: float = 0.0) -> None:
        job.deadline = time.monotonic() + self.cfg.reply_timeout + extra

    def _begin(self, job: Job) -> None:
        self._job = job
        if job.cycles == 0:
            self._report.status(job, "accepted")
            self._final(job, "done")
            return
        if self.cfg.dialect == "legacy" and abs(job.state_duration - 0.45) > 1e-6:
            self._report.event(
                "legacy_timing",
                f"gait {job.gait}: the legacy firmware runs 0.45 s per state, not "
                f"{job.state_duration} s",
                level="warning",
            )
        if job.sequence is not None:
            try:
                fits = (
                    legacy_fits
                    if self.cfg.dialect == "legacy"
                    else functools.partial(v1_fits, limbs=self.cfg.limbs)
                )
                job.split_sequence(fits)
            except ValueError as e:
                self._final(job, "error", str(e))
                return
        self._define_or_start(job)

    def _define_or_start(self, job: Job) -> None:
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

    def _start_chunk(self, job: Job) -> None:
        if job.stop_reason:
            self._final(job, "stopped", job.stop_reason)
            return
        job.phase = "start" if self.cfg.dialect == "v1" else "running"
        if self.cfg.dialect == "legacy":
            job.start_legacy_chunk(self.cfg.chunk_cycles)
            self._deadline(job, job.state_duration)
            self._write(P.legacy_start(job.slot, job.chunk))
            if not job.accepted:
                job.accepted = True
                self._report.status(job, "accepted")
        else:
            ms = int(round(job.state_duration * 1000))
            self._deadline(job)
            job.wire_id = self._send_v1("run", (job.slot, job.cycles, ms))
            job.run_id = job.wire_id

    # -- replies ---------------------------------------------------------------------------
    def _board_reset(self, how: str) -> None:
        self.resets += 1
        self._slots.forget()
        self._report.event("board_reset", f"the board reset ({how}); gaits will be defined again")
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

    # -- sequences -----------------------------------------------------------------------------
    def _sequence_chunk_done(self, job: Job, millis: int = -1) -> None:
        """A sequence's chunk ran to its end: the limbs rest in its last state; define and
        run the next chunk (its first transition is the sequence's next edge), or finish."""
        if job.last_chunk:
            job.done_cycles = 1
            self._final(job, "done", millis=millis)
            return
        if job.stop_reason:
            later = "after the running chunk" if self.cfg.dialect == "legacy" else "between chunks"
            self._final(job, "stopped", f"{job.stop_reason} (stopped {later})", millis)
            return
        job.next_chunk()
        self._define_or_start(job)
