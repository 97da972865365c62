"""Replaying a log: publish each recorded sample on its key at its recorded time.

:class:`Replayer` knows nothing of Zenoh: it calls ``publish(key, payload)`` for every
message, on the schedule ``due = t_wall0 + (log_time - t_log0) / rate``. Pause, resume and
seek may be called from any thread; the schedule is re-anchored after each. At ``rate`` 0
it publishes as fast as it can. The lateness of each publish (actual minus due time) is
measured so the timing claim ("within 2 ms of schedule at rate 1") is checked, not assumed.
"""

from __future__ import annotations

import gc
import os
import sys
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from agents.recorder.fast_reader import iter_raw
from agents.recorder.log_reader import LogError, open_summary
from agents.recorder.recorder import key_matches
from common.keys import remap_robot
from common.realtime import (
    census_delta,
    prefer_this_thread,
    restore,
    thread_census,
    voluntary_switches,
)

__all__ = ["ReplaySettings", "Replayer", "ReplayReport", "parse_remap", "Lateness"]

# Sleep until this close to the due time, then spin: time.sleep overshoots by 50-100 us
# when the machine is quiet and by milliseconds when it is not.
_SPIN = 0.0015
# With a real-time policy the wake-up comes within tens of microseconds even on a busy
# machine (benchmarks/replay_timing.py), so a short spin is enough and a long one would
# only keep a core from the rest.
_SPIN_REALTIME = 0.0003


class _SchedClock:
    """The calling thread's ``/proc/thread-self/schedstat``: (ns on a CPU, ns waiting
    runnable for one); (0, 0) where there is none. One pread a message (~5 us), after its
    put, only with ``timing_detail``."""

    def __init__(self):
        try:
            self._fd: int | None = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        except OSError:
            self._fd = None

    def read(self) -> tuple[int, int]:
        if self._fd is None:
            return (0, 0)
        on_cpu, waited, _slices = os.pread(self._fd, 96, 0).split()
        return (int(on_cpu), int(waited))

    def __del__(self):
        if self._fd is not None:
            os.close(self._fd)


def _thread_usage() -> dict[str, int] | None:
    """The calling thread's involuntary context switches and page faults so far (Linux)."""
    try:
        import resource

        r = resource.getrusage(resource.RUSAGE_THREAD)
    except (ImportError, AttributeError, OSError):
        return None
    return {"preempted": r.ru_nivcsw, "minor_faults": r.ru_minflt, "major_faults": r.ru_majflt}


def parse_remap(text: str) -> tuple[str, str]:
    """``"OLD=NEW"`` -> ``(old, new)``; ValueError naming the text when malformed."""
    old, sep, new = text.partition("=")
    if not sep or not old or not new:
        raise ValueError(f"--remap-robot {text!r}: expected OLD=NEW, e.g. r1=r2")
    from common.keys import check_robot_id

    return check_robot_id(old), check_robot_id(new)


@dataclass
class ReplaySettings:
    """How to replay (the command's flags)."""

    rate: float = 1.0
    loop: bool = False
    start_offset: float = 0.0  # s after the first message
    duration: float = 0.0  # s of log time (0 = to the end)
    include: list[str] = field(default_factory=list)  # key expressions (empty = all)
    exclude: list[str] = field(default_factory=list)
    remap: tuple[str, str] | None = None
    paused: bool = False
    timing_detail: bool = False  # keep each message's schedule times and the GC pauses
    # At rate > 0: run the schedule's thread with a real-time policy when the OS allows it
    # (common.realtime; `terresoro replay` asks for it unless --no-realtime).
    realtime: bool = False


@dataclass
class Lateness:
    """Publish lateness statistics (seconds) over ``count`` scheduled messages."""

    count: int = 0
    p50: float = 0.0
    p99: float = 0.0
    max: float = 0.0

    @classmethod
    def of(cls, values: Iterable[float]) -> Lateness:
        a = np.asarray(list(values), dtype=float)
        if a.size == 0:
            return cls()
        return cls(
            int(a.size),
            float(np.percentile(a, 50)),
            float(np.percentile(a, 99)),
            float(a.max()),
        )

    def as_dict(self) -> dict:
        return {"count": self.count, "p50": self.p50, "p99": self.p99, "max": self.max}


@dataclass
class ReplayReport:
    published: int = 0
    loops: int = 0
    errors: int = 0
    elapsed: float = 0.0
    lateness: Lateness = field(default_factory=Lateness)


class Replayer:
    """Replays the log at ``path`` through ``publish`` (see the module docstring)."""

    def __init__(
        self,
        path: str | os.PathLike,
        publish: Callable[[str, bytes], None],
        settings: ReplaySettings | None = None,
    ):
        self.path = path
        self.publish = publish
        self.s = settings or ReplaySettings()
        if self.s.rate < 0:
            raise ValueError(f"--rate {self.s.rate}: must be >= 0 (0 = as fast as possible)")
        summary = open_summary(path)  # raises LogError for bad files
        stats = summary.statistics
        if stats is None or stats.message_count == 0:
            raise LogError(f"{path}: the log holds no messages")
        self.t_first_ns = stats.message_start_time
        self.t_first = stats.message_start_time / 1e9
        self.t_last = stats.message_end_time / 1e9
        keys = sorted({c.topic for c in summary.channels.values()})
        self.keys = [
            k
            for k in keys
            if (not self.s.include or any(key_matches(p, k) for p in self.s.include))
            and not any(key_matches(p, k) for p in self.s.exclude)
        ]
        if not self.keys:
            raise ValueError(
                f"{path}: no recorded key passes the topic filters; recorded: {', '.join(keys)}"
            )
        self.t_begin = self.t_first + max(0.0, self.s.start_offset)
        if self.t_begin > self.t_last:
            raise ValueError(
                f"--start-offset {self.s.start_offset} s is past the end of the log "
                f"({self.t_last - self.t_first:.3f} s long)"
            )
        self.t_end = (
            self.t_last if not self.s.duration else min(self.t_last, self.t_begin + self.s.duration)
        )
        self._cond = threading.Condition()
        self._paused = bool(self.s.paused)
        # Set by every control call: the hot loop tests this one attribute per message.
        self._attention = self._paused
        self._seek_to: float | None = None
        self._position_ns = int(self.t_begin * 1e9)  # log time of the last message sent
        self._stop = threading.Event()
        self._late: list[float] = []
        # With timing_detail: (due, woke, put_start, put_end) of each scheduled message
        # (monotonic s; woke 0 when it did not sleep) and (start, end, generation) of each
        # garbage collection, so that a late message can be told apart: a GC pause, a
        # blocking put, a late wake-up from the sleep, or the spin preempted.
        self.detail: list[tuple[float, float, float, float]] = []
        # and, beside each, the thread's own clock after its put (Linux schedstat, ns): time
        # on a CPU and time waiting runnable for one. A late message whose lateness is
        # neither was asleep past its due time (the wake-up itself came late) or stopped by
        # the hypervisor; one that was on a CPU the whole time lost
        # it while running (interrupts; stolen time is left out of the task clock, so a
        # thread the hypervisor stopped looks like one asleep).
        self.sched: list[tuple[int, int]] = []
        # and the thread's voluntary switches just before and just after each put: a sleep
        # is one; more before the put means it blocked on another lock (the GIL), inside
        # the put that the put blocked.
        self.switches: list[tuple[int, int]] = []
        self.gc_pauses: list[tuple[float, float, int]] = []
        self.timing_setup: dict = {}  # what was done for the schedule (see run())
        self._spin = _SPIN
        #: Called once the schedule's thread is real time (the bus's replayer gives Zenoh's
        #: tx threads the policy too: a put would wait for them); returns what it did.
        self.on_realtime: Callable[[], str] | None = None
        self.report = ReplayReport()

    # -- control (any thread) ------------------------------------------------------------------
    def pause(self) -> None:
        with self._cond:
            self._paused = True
            self._attention = True
            self._cond.notify_all()

    def resume(self) -> None:
        with self._cond:
            self._paused = False
            self._attention = True
            self._cond.notify_all()

    def seek(self, offset: float) -> None:
        """Continue from ``offset`` seconds after the first message of the log."""
        t = self.t_first + float(offset)
        if not self.t_first <= t <= self.t_last:
            raise ValueError(
                f"seek to {offset} s is outside the log (0..{self.t_last - self.t_first:.3f} s)"
            )
        with self._cond:
            self._seek_to = t
            self._attention = True
            self._cond.notify_all()

    def stop(self) -> None:
        self._stop.set()
        with self._cond:
            self._attention = True
            self._cond.notify_all()

    @property
    def paused(self) -> bool:
        return self._paused

    def status(self) -> dict:
        """State and counters, as answered on ``replay/status``."""
        return {
            "file": str(self.path),
            "paused": self._paused,
            "position": self._position_ns / 1e9 - self.t_first,
            "length": self.t_last - self.t_first,
            "published": self.report.published,
            "loops": self.report.loops,
            "rate": self.s.rate,
            "lateness": Lateness.of(self._late[-10000:]).as_dict(),
        }

    # -- running ------------------------------------------------------------------------------
    def _wait_unpaused(self) -> bool:
        """Block while paused; return False when stopping."""
        with self._cond:
            while self._paused and not self._stop.is_set() and self._seek_to is None:
                self._cond.wait(0.5)
        return not self._stop.is_set()

    def run(self) -> ReplayReport:
        """Replay until the end (or forever with ``loop``) or :meth:`stop`; return counters."""
        prio = None
        self._spin = _SPIN
        if self.s.rate > 0:
            # What a late message was made of, measured (benchmarks/replay_timing.py): at
            # load 4-5 on 2 cores, the thread waiting for a core (a sleep returning ms late,
            # a put preempted), not GC (pauses under 2 ms, rare). So: a real-time policy
            # where allowed, a 1 us timer slack, and the log's objects frozen out of the
            # collector's way.
            prio = prefer_this_thread(self.s.realtime)
            if prio.realtime:
                self._spin = _SPIN_REALTIME
            gc.collect()
            gc.freeze()
            self.timing_setup = {"scheduling": prio.describe(), "spin_ms": self._spin * 1e3}
            if prio.realtime and self.on_realtime is not None:
                self.timing_setup["senders"] = self.on_realtime()
        if self.s.timing_detail:  # after the collection above: only the pass's pauses
            gc.callbacks.append(self._on_gc)
        usage = _thread_usage()
        census = thread_census() if self.s.timing_detail else None
        if census is not None:
            self.timing_setup["switch_interval_ms"] = sys.getswitchinterval() * 1e3
        try:
            return self._run()
        finally:
            if self.s.timing_detail and usage is not None:
                # preempted (involuntary switches) or faulting: what the thread met
                self.timing_setup["thread"] = {
                    k: v - usage[k] for k, v in (_thread_usage() or usage).items()
                }
            if census is not None:
                self.timing_setup["threads"] = census_delta(census, thread_census())
            if prio is not None:
                restore(prio)
                gc.unfreeze()
            if self._on_gc in gc.callbacks:
                gc.callbacks.remove(self._on_gc)

    def _on_gc(self, phase: str, info: dict) -> None:
        now = time.monotonic()
        if phase == "start":
            self._gc_start = now
        else:
            self.gc_pauses.append((self._gc_start, now, info.get("generation", -1)))

    def _run(self) -> ReplayReport:
        t0 = time.monotonic()
        start = self.t_begin
        while not self._stop.is_set():
            restart = self._pass(start)
            if restart is not None:
                start = restart
                continue
            if self._stop.is_set():
                break  # stopped part-way: not a complete pass
            self.report.loops += 1
            if not self.s.loop:
                break
            start = self.t_begin
        self.report.elapsed = time.monotonic() - t0
        self.report.lateness = Lateness.of(self._late)
        return self.report

    def _pass(self, start: float) -> float | None:
        """One pass from log time ``start``; return a seek target if interrupted by one."""
        rate = self.s.rate
        remap = self.s.remap
        publish = self.publish
        report = self.report
        if not self._wait_unpaused():
            return None
        late = self._late
        # Exact nanoseconds where it matters: the first message and the end of the log.
        start_ns = self.t_first_ns if start <= self.t_first else int(start * 1e9)
        end_ns = int(self.t_end * 1e9) + 1 if self.s.duration else None
        anchor_wall: float | None = None
        anchor_ns = 0
        monotonic = time.monotonic
        remapped: dict[str, str] = {}
        detail = self.detail.append if self.s.timing_detail else None
        sched = _SchedClock() if detail is not None else None
        switches = self.switches.append if detail is not None else None
        nvcsw = voluntary_switches
        before = 0
        spin = self._spin
        for log_ns, key, payload, _pub, _seq in iter_raw(self.path, self.keys, start_ns, end_ns):
            if self._attention:
                outcome = self._interrupt()
                if outcome is not True:
                    return outcome
                anchor_wall = None  # resume: this message goes out now, the rest follow it
            if rate > 0:
                if anchor_wall is None:
                    anchor_wall = monotonic()
                    anchor_ns = log_ns
                due = anchor_wall + (log_ns - anchor_ns) * 1e-9 / rate
                wait = due - monotonic()
                woke = 0.0
                if wait > spin:
                    # Sleep on the condition so control requests wake us, then spin.
                    with self._cond:
                        self._cond.wait(wait - spin)
                    woke = monotonic()
                    if self._seek_to is not None or self._paused or self._stop.is_set():
                        outcome = self._interrupt()
                        if outcome is not True:
                            return outcome
                        anchor_wall = monotonic()
                        anchor_ns = log_ns
                        due = anchor_wall
                while monotonic() < due:
                    pass
            if remap is not None:
                out_key = remapped.get(key)
                if out_key is None:
                    out_key = remapped[key] = remap_robot(key, *remap)
                key = out_key
            if switches is not None:
                before = nvcsw()
            put_start = monotonic()
            try:
                publish(key, payload)
            except Exception:
                report.errors += 1
            if rate > 0:
                put_end = monotonic()
                late.append(put_end - due)
                if detail is not None:
                    detail((due, woke, put_start, put_end))
                    switches((before, nvcsw()))
                    if sched is not None:
                        self.sched.append(sched.read())
            report.published += 1
            self._position_ns = log_ns
        return None

    def _interrupt(self) -> float | None | bool:
        """Handle a pause, seek or stop that came before the next message.

        Returns a seek target, None to stop, or True to go on with the next message now."""
        if self._stop.is_set():
            return None
        with self._cond:
            target, self._seek_to = self._seek_to, None
            self._attention = self._paused or self._stop.is_set()
        if target is not None:
            self._position_ns = int(target * 1e9)
            return target
        if not self._wait_unpaused():
            return None
        with self._cond:
            target, self._seek_to = self._seek_to, None
            self._attention = self._paused or self._stop.is_set() or target is not None
        if target is not None:
            self._position_ns = int(target * 1e9)
            return target
        return True
