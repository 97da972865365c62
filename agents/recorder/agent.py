"""The recorder's and the replayer's bus shells.

:class:`BusRecorder` subscribes (raw, no decoding) to the recorded key expressions and feeds
a :class:`~agents.recorder.recorder.Recorder`; each subscription copies samples off Zenoh's
thread into its own bounded queue, whose overflow is counted and reported as drops. It
answers ``terresoro/<robot>/recorder/{start,stop,status}``. :class:`RecorderAgent` is the
``terresoro record`` process around one (agent ``recorder``).

:class:`BusReplayer` publishes a log through a :class:`~agents.recorder.replay.Replayer`
and answers ``terresoro/<robot>/replay/{pause,resume,seek,status}``. :class:`ReplayAgent`
is the ``terresoro replay`` process around one (agent ``replay``).
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import zenoh

from agents.recorder.recorder import Recorder, RecorderSettings, key_matches
from agents.recorder.replay import Replayer, ReplayReport, ReplaySettings
from common.agent_shell import AgentShell
from common.bus import Bus, TypedPublisher
from common.codec import type_for_key
from common.config import Config
from common.keys import EVENTS, Keys, base_topic, remap_robot
from common.realtime import prefer_threads

log = logging.getLogger("terresoro.recorder")

__all__ = [
    "BusRecorder",
    "BusReplayer",
    "RecordOptions",
    "RecorderAgent",
    "ReplayAgent",
    "ReplayOptions",
    "SUBSCRIPTION_QUEUE",
    "start_path",
]

# Samples held between Zenoh's thread and the writer: ~10 s of a busy bus at 10k msg/s.
SUBSCRIPTION_QUEUE = 200_000
# Samples taken off a subscription's ring in one go (one lock, one write call a batch);
# at most ~0.1 MB of 100-byte messages, so a batch never holds the writer for long.
BATCH = 1024
ZENOH_SENDERS = ("tx-",)  # Zenoh's threads that send what a put hands them


class RawIntake:
    """One raw subscription of the recorder, read in batches.

    Zenoh's receive thread pushes each sample into a Rust ring of ``queue`` slots (no GIL,
    no Python). The intake's worker blocks for one sample, takes whatever else is waiting
    (up to :data:`BATCH`) without blocking, and hands the batch of
    ``(key, payload, receive time)`` to ``sink``. Zenoh deletes a ring's samples when the
    subscriber is undeclared, so :meth:`close` lets the worker empty the ring first.
    """

    def __init__(self, session: zenoh.Session, keyexpr: str, sink, *, queue: int, timings):
        self.keyexpr = keyexpr
        self.dropped = 0  # ring overflow is not seen here: the writer counts seq gaps
        self.received = 0
        self.callback_errors = 0
        self._sink = sink
        self._timings = timings
        self._closing = threading.Event()
        self._idle = threading.Event()
        self._sub = session.declare_subscriber(keyexpr, zenoh.handlers.RingChannel(queue))
        self._handler = self._sub.handler
        self._worker = threading.Thread(target=self._run, name=f"rec:{keyexpr}", daemon=True)
        self._worker.start()

    def _run(self) -> None:
        recv, try_recv = self._handler.recv, self._handler.try_recv
        clock, ns = time.time, time.perf_counter_ns
        timings = self._timings
        while True:
            try:
                sample = try_recv()
                if sample is None:
                    self._idle.set()
                    if self._closing.is_set():
                        break
                    # Blocks in Rust; close() wakes it by undeclaring (the ring is empty).
                    sample = recv()
                    self._idle.clear()
            except zenoh.ZError:  # undeclared: nothing left in the ring
                break
            t0 = ns()
            batch = [(str(sample.key_expr), sample.payload.to_bytes(), clock())]
            append = batch.append
            try:
                while len(batch) < BATCH:
                    sample = try_recv()
                    if sample is None:
                        break
                    append((str(sample.key_expr), sample.payload.to_bytes(), clock()))
            except zenoh.ZError:
                pass  # undeclared mid-batch: write what was taken, then stop
            timings.add_batch(len(batch), ns() - t0)
            self.received += len(batch)
            try:
                self._sink(batch)
            except Exception:
                self.callback_errors += 1
                log.exception("recording a batch from %s failed", self.keyexpr)

    def close(self, timeout: float = 5.0) -> None:
        """Write what the ring holds, then undeclare and stop the worker."""
        self._closing.set()
        # A busy worker stops by itself when it next finds the ring empty; an idle one is
        # blocked in recv() on an empty ring (idle set), which undeclaring wakes. Bounded:
        # a bus that never goes quiet must not hold the stop.
        deadline = time.monotonic() + timeout
        while self._worker.is_alive() and time.monotonic() < deadline:
            if self._idle.wait(0.02):
                break
        try:
            self._sub.undeclare()
        except zenoh.ZError:
            pass
        if threading.current_thread() is not self._worker:
            self._worker.join(timeout=2.0)


def _covered(pattern: str, others: list[str]) -> bool:
    """Whether another pattern already matches everything ``pattern`` does (so we do not
    subscribe twice and record duplicates): exact duplicates and ``**`` prefixes."""
    for o in others:
        if o == pattern:
            continue
        if o.endswith("/**") and key_matches(o, pattern.replace("*", "x")):
            return True
        if o == "**":
            return True
    return False


def start_path(configured: str, request: dict) -> Path:
    """The file a ``recorder/start`` request may write: ``{"output": NAME}`` is a relative
    name inside the configured output's folder (no absolute path, no ``..``, no folder that
    does not exist yet); without it, the configured file. An existing file is refused
    unless the request says ``"overwrite": true``. Raises ValueError saying why."""
    folder = Path(configured).parent
    output = request.get("output") if isinstance(request, dict) else None
    overwrite = request.get("overwrite", False) if isinstance(request, dict) else False
    if not isinstance(overwrite, bool):
        raise ValueError("'overwrite' must be true or false")
    if output is None:
        path = Path(configured)
    else:
        if not isinstance(output, str) or not output:
            raise ValueError("'output' must be a file name (a string)")
        name = PurePosixPath(output.replace("\\", "/"))
        if name.is_absolute() or Path(output).is_absolute() or ".." in name.parts:
            raise ValueError(
                f"'output' {output!r} must be a name relative to the recorder's folder "
                f"{folder} (no absolute path, no '..')"
            )
        path = folder / name
        if path.is_dir():
            raise ValueError(f"'output' {path} is a directory")
        if not path.parent.is_dir():
            raise ValueError(f"'output' {output!r}: folder {path.parent} does not exist")
        if folder.resolve() not in path.resolve().parents:
            raise ValueError(f"'output' {output!r} leads outside {folder} (a symbolic link)")
    if path.is_dir():
        raise ValueError(f"'output' {path} is a directory")
    if path.exists() and not overwrite:
        raise ValueError(f'{path} exists; send "overwrite": true to replace it')
    return path


class BusRecorder:
    """Recording on a bus: subscriptions, flush timer and control queryables."""

    def __init__(self, bus: Bus, settings: RecorderSettings, *, start: bool = True):
        self.bus = bus
        self.settings = settings
        self.subs = []
        self.recorder = Recorder(settings, queue_drops=self.queue_drops)
        if start:
            # Before subscribing: an unwritable path fails here, with the reason.
            self.recorder.start()
        patterns = list(dict.fromkeys(settings.topics))
        for pattern in patterns:
            if _covered(pattern, patterns):
                continue
            self.subs.append(
                RawIntake(
                    bus.session,
                    pattern,
                    self.recorder.handle_batch,
                    queue=SUBSCRIPTION_QUEUE,
                    timings=self.recorder.timings,
                )
            )
        k = bus.keys
        bus.serve(k.service("recorder", "start"), self._on_start)
        bus.serve(k.service("recorder", "stop"), self._on_stop)
        bus.serve(k.service("recorder", "status"), self._on_status)
        self._stop = threading.Event()
        self._ticker = threading.Thread(target=self._tick, name="recorder-flush", daemon=True)
        self._ticker.start()

    def queue_drops(self) -> int:
        return sum(s.dropped for s in self.subs)

    def _tick(self) -> None:
        period = max(0.02, min(0.2, self.settings.flush_interval / 2))
        while not self._stop.wait(period):
            self.recorder.tick()

    # Queryables run on Zenoh's thread: each does one short thing.
    def _on_start(self, request: dict) -> dict:
        try:
            path = start_path(self.settings.output, request)
        except ValueError as e:
            return {"ok": False, "error": str(e), **self.recorder.status()}
        try:
            path = self.recorder.start(str(path))
        except OSError as e:  # an unwritable path: say why, keep running
            return {"ok": False, "error": str(e), **self.recorder.status()}
        return {"ok": True, **self.recorder.status(), "file": str(path)}

    def _on_stop(self, request: dict) -> dict:
        files = self.recorder.stop()
        return {"ok": True, "closed": [str(f) for f in files], **self.recorder.status()}

    def _on_status(self, request: dict) -> dict:
        return self.recorder.status()

    def close(self) -> dict[str, Any]:
        """Drain the queues into the log, close it, and return the final status."""
        self._stop.set()
        for s in self.subs:
            s.close()  # the worker writes what the ring holds before it is undeclared
        self.recorder.stop()
        self._ticker.join(timeout=2)
        return self.recorder.status()


@dataclass
class RecordOptions:
    """What ``terresoro record`` records, and how."""

    settings: RecorderSettings
    start: bool = True  # False: idle until asked over recorder/start
    duration: float = 0.0  # s before it stops by itself (0: until stopped)


class RecorderAgent(AgentShell[RecordOptions]):
    """``terresoro record``: a :class:`BusRecorder` until stopped; alive means recording."""

    name = "recorder"
    serves_status = False  # the BusRecorder answers recorder/status

    def __init__(self, cfg: Config, options: RecordOptions, *, bus: Bus | None = None):
        if options.start:
            from agents.recorder.log_writer import check_writable

            check_writable(options.settings.output)  # before opening any session
        self.recording: BusRecorder | None = None
        self._final: dict[str, Any] = {}
        super().__init__(cfg, options, bus=bus)

    def setup(self) -> None:
        self.recording = BusRecorder(self.bus, self.options.settings, start=self.options.start)

    def run(self, stop: threading.Event) -> int:
        stop.wait(self.options.duration or None)
        return 0

    def status(self) -> dict[str, Any]:
        """The recorder's status; after :meth:`close`, the final one (counters, files)."""
        if self._final or self.recording is None:
            return self._final
        return self.recording.recorder.status()

    def teardown(self) -> None:
        if self.recording is not None:
            self._final = self.recording.close()


class BusReplayer:
    """Publishes a log on the bus; pause/resume/seek/status queryables."""

    def __init__(self, bus: Bus, log: str | Replayer, settings: ReplaySettings | None = None):
        self.bus = bus
        self._pubs: dict[str, TypedPublisher] = {}
        # A secure deployment lets the replay's host put events on its own key only
        # (agents.deployment.policy): recorded events/<agent> go out on events/<source>,
        # their payload's source kept as the claim (common.codec). Without certificates
        # the log's keys are kept.
        self._speaker = bus.source if bus.cfg.certs else None
        self._rekeyed: dict[str, str] = {}
        if isinstance(log, Replayer):
            self.replayer = log
            self.replayer.publish = self._publish
        else:
            self.replayer = Replayer(log, self._publish, settings)
        self.replayer.on_realtime = _prefer_senders
        # Declared up front: a declaration costs milliseconds, which must not land on the
        # first message of each key (and subscribers see the publishers early).
        for key in self.replayer.keys[:1000]:
            self._declare(self._keyed(self._remapped(key)))
        k = bus.keys
        bus.serve(k.service("replay", "pause"), self._on_pause)
        bus.serve(k.service("replay", "resume"), self._on_resume)
        bus.serve(k.service("replay", "seek"), self._on_seek)
        bus.serve(k.service("replay", "status"), lambda req: self.replayer.status())

    def _remapped(self, key: str) -> str:
        remap = self.replayer.s.remap
        return key if remap is None else remap_robot(key, *remap)

    def _declare(self, key: str) -> TypedPublisher:
        cls = type_for_key(key)  # None for a key outside terresoro/<robot>/<typed topic>
        droppable = cls is not None and cls.SPEC.droppable
        pub = self._pubs[key] = TypedPublisher(self.bus.session, key, droppable)
        return pub

    def _keyed(self, key: str) -> str:
        """The key a recorded sample goes out on (events re-keyed on a secure bus)."""
        out = self._rekeyed.get(key)
        if out is None:
            out = key
            if self._speaker and key.count("/") >= 2:
                robot, _, topic = key.partition("/")[2].partition("/")
                if base_topic(topic) == EVENTS and not set("*$?#") & set(robot):
                    out = Keys(robot).events_of(self._speaker)
            self._rekeyed[key] = out
        return out

    def _publish(self, key: str, payload: bytes) -> None:
        key = self._keyed(key)
        pub = self._pubs.get(key) or self._declare(key)
        pub.put_bytes(payload)

    def _on_pause(self, request: dict) -> dict:
        self.replayer.pause()
        return {"ok": True, **self.replayer.status()}

    def _on_resume(self, request: dict) -> dict:
        self.replayer.resume()
        return {"ok": True, **self.replayer.status()}

    def _on_seek(self, request: dict) -> dict:
        offset = request.get("offset")
        if isinstance(offset, bool) or not isinstance(offset, (int, float)):
            return {"ok": False, "error": "seek needs {'offset': seconds from the log's start}"}
        try:
            self.replayer.seek(float(offset))
        except ValueError as e:
            return {"ok": False, "error": str(e)}
        return {"ok": True, **self.replayer.status()}

    def close(self) -> None:
        for p in self._pubs.values():
            p.close()


def _prefer_senders() -> str:
    """Zenoh's tx threads real time too (the schedule's thread is): a put hands each sample
    to them and would otherwise wait behind the machine's load for their lock."""
    got = prefer_threads(ZENOH_SENDERS)
    return ", ".join(got) or "no tx threads"


@dataclass
class ReplayOptions:
    """What ``terresoro replay`` publishes: a log file (or a prepared Replayer, whose log
    and filters were checked before any session opened) and how."""

    log: str | Replayer
    settings: ReplaySettings | None = None  # with a file
    wait_subscribers: float = 0.0  # s to wait for a subscriber before the first message


class ReplayAgent(AgentShell[ReplayOptions]):
    """``terresoro replay``: a :class:`BusReplayer` until the log is done or ``stop``."""

    name = "replay"
    serves_status = False  # the BusReplayer answers replay/status

    def __init__(self, cfg: Config, options: ReplayOptions, *, bus: Bus | None = None):
        self.replay: BusReplayer | None = None
        self.report: ReplayReport | None = None
        super().__init__(cfg, options, bus=bus)

    def setup(self) -> None:
        self.replay = BusReplayer(self.bus, self.options.log, self.options.settings)
        if self.options.wait_subscribers > 0:
            _wait_for_subscribers(self.bus, self.replay, self.options.wait_subscribers)

    def run(self, stop: threading.Event) -> int:
        """Replay to the end (or until ``stop``); the report is :attr:`report`."""
        replayer = self.replay.replayer
        threading.Thread(target=lambda: (stop.wait(), replayer.stop()), daemon=True).start()
        self.report = replayer.run()
        return 0 if not self.report.errors else 1

    def status(self) -> dict[str, Any]:
        return self.replay.replayer.status() if self.replay is not None else {}

    def teardown(self) -> None:
        if self.replay is not None:
            self.replay.close()


def _wait_for_subscribers(bus: Bus, agent: BusReplayer, timeout: float) -> None:
    """Let subscriber declarations reach us so the first messages are not routed nowhere."""
    import time

    deadline = time.monotonic() + timeout
    pubs = [bus.session.declare_publisher(k) for k in agent.replayer.keys[:50]]
    try:
        while time.monotonic() < deadline:
            if any(p.matching_status.matching for p in pubs):
                return
            time.sleep(0.01)
    finally:
        for p in pubs:
            try:
                p.undeclare()
            except zenoh.ZError:
                pass
