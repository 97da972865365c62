"""Scheduling for the threads that keep time (the replay's schedule, the camera's pose step).

On a busy machine a thread that is runnable waits for a core behind every other runnable
thread: milliseconds at a load of 4 on 2 cores, which is what the replay's and the
camera's latency tails are made of (issue 25). :func:`prefer_this_thread` asks for what
the OS allows this process:

- a real-time policy (``SCHED_FIFO``, a low priority) for the calling thread, when the
  process may have one: root, ``CAP_SYS_NICE``, or an ``rtprio`` limit (``ulimit -r``,
  ``/etc/security/limits.conf``); the kernel still keeps 5 % of each core for the rest
  (``sched_rt_runtime_us``), and the thread sleeps between messages or frames;
- otherwise nothing can raise it above other processes without privilege, so it says so
  (the figure is then the plain scheduler's);
- in both cases a 1 us timer slack (``PR_SET_TIMERSLACK``, always allowed): sleeps return
  within microseconds of their deadline, not the default 50 us.

:func:`restore` puts the thread back as it was. :func:`prefer_threads` gives the same
policy to other threads of the process by name, such as Zenoh's ``tx-N`` threads, which
send what the preferred thread puts: a pose put in time waits for them otherwise, and
:func:`keep_threads_preferred` keeps doing so for threads that come later (a router's).

Whether a thread waited for Python's GIL is measured, not assumed (issue 25):
:func:`voluntary_switches` counts the times the calling thread blocked (a timed sleep is
one; a thread that wakes while another holds the GIL blocks once more, on a futex), and
:func:`thread_census` says which threads of the process ran at all, and which of them are
Python's, between two calls.

What a real-time thread cannot do is starve the machine: the project's real-time threads
block between messages (a Zenoh ring, a socket, a timed sleep), and one that does not (a
flood of poses, each handled at once) is held by the kernel to ``sched_rt_runtime_us`` of
each ``sched_rt_period_us`` (950 ms of 1 s here), and from Linux 6.12 the fair server
guarantees normal threads 50 ms of each second on every core. A flood then costs normal
threads on that core up to 95 % of their time, not all of it, and the other core is free.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import os
from dataclasses import dataclass

__all__ = [
    "Priority",
    "census_delta",
    "thread_census",
    "voluntary_switches",
    "keep_threads_preferred",
    "prefer_threads",
    "prefer_this_thread",
    "realtime_permitted",
    "restore",
]

_PR_SET_TIMERSLACK = 29
_PR_GET_TIMERSLACK = 30
REALTIME_PRIORITY = 10  # of 1..99: above every normal thread, below the kernel's own


@dataclass
class Priority:
    """What :func:`prefer_this_thread` obtained, and what to restore."""

    realtime: bool
    detail: str
    policy: int
    param: int
    timer_slack_ns: int  # before (restored), -1 when unknown

    def describe(self) -> str:
        return self.detail


def _libc():
    try:
        return ctypes.CDLL(ctypes.util.find_library("c") or "libc.so.6", use_errno=True)
    except OSError:
        return None


def _timer_slack(libc, ns: int | None) -> int:
    """Set the calling thread's timer slack to ``ns`` (None: only read); return the old."""
    if libc is None:
        return -1
    old = libc.prctl(_PR_GET_TIMERSLACK, 0, 0, 0, 0)
    if ns is not None:
        libc.prctl(_PR_SET_TIMERSLACK, ctypes.c_ulong(ns), 0, 0, 0)
    return old


def prefer_this_thread(realtime: bool = True) -> Priority:
    """Give the calling thread a real-time policy when allowed and a 1 us timer slack."""
    libc = _libc()
    slack = _timer_slack(libc, 1000)
    if not hasattr(os, "sched_setscheduler"):
        return Priority(False, "no scheduling policies on this OS", 0, 0, slack)
    policy = os.sched_getscheduler(0)
    param = os.sched_getparam(0).sched_priority
    if not realtime:
        return Priority(False, "normal scheduling (real time not asked for)", policy, param, slack)
    prio = min(REALTIME_PRIORITY, os.sched_get_priority_max(os.SCHED_FIFO))
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except PermissionError:
        return Priority(
            False,
            "normal scheduling: real time not permitted (needs root, CAP_SYS_NICE or an "
            "rtprio limit, `ulimit -r`)",
            policy,
            param,
            slack,
        )
    except OSError as e:
        return Priority(False, f"normal scheduling: {e}", policy, param, slack)
    return Priority(True, f"SCHED_FIFO {prio}", policy, param, slack)


def restore(p: Priority) -> None:
    """Give the calling thread back the policy and timer slack it had."""
    if p.realtime:
        try:
            os.sched_setscheduler(0, p.policy, os.sched_param(p.param))
        except OSError:
            pass
    if p.timer_slack_ns > 0:
        _timer_slack(_libc(), p.timer_slack_ns)


def realtime_permitted() -> bool:
    """Whether this process may give its threads a real-time policy (tried on the calling
    thread, which gets its own back at once)."""
    if not hasattr(os, "sched_setscheduler"):
        return False
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
    except OSError:
        return False
    os.sched_setscheduler(0, policy, param)
    return True


def prefer_threads(
    prefixes: tuple[str, ...], realtime: bool = True, *, only_new: bool = False
) -> list[str]:
    """Give every thread of this process whose name starts with one of ``prefixes`` the
    real-time policy (Linux; where allowed). Returns the names of the threads it gave it;
    ``only_new``: only of those that did not have it yet (a router's new links bring new
    threads: :func:`keep_threads_preferred` calls this every second)."""
    if not realtime or not hasattr(os, "sched_setscheduler"):
        return []
    prio = min(REALTIME_PRIORITY, os.sched_get_priority_max(os.SCHED_FIFO))
    done = []
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return []
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
            if name.startswith(prefixes):
                if only_new and os.sched_getscheduler(int(tid)) == os.SCHED_FIFO:
                    continue
                os.sched_setscheduler(int(tid), os.SCHED_FIFO, os.sched_param(prio))
                done.append(name)
        except OSError:  # gone, or not permitted: the thread keeps its policy
            continue
    return sorted(done)


def keep_threads_preferred(prefixes: tuple[str, ...], stop, period: float = 1.0, on_new=None):
    """Until ``stop`` (a :class:`threading.Event`) is set, give every ``period`` s the
    real-time policy to the threads named ``prefixes`` that appeared since (a router's
    ``rx-N`` come with each new link). ``on_new(names)`` hears of each that got it."""
    while True:
        new = prefer_threads(prefixes, only_new=True)
        if new and on_new is not None:
            on_new(new)
        if stop.wait(period):
            return


try:
    from resource import RUSAGE_THREAD as _RUSAGE_THREAD
    from resource import getrusage as _getrusage
except ImportError:  # not Linux
    _getrusage = None


def voluntary_switches() -> int:
    """The calling thread's voluntary context switches so far (Linux ``RUSAGE_THREAD``; 0
    elsewhere): each time it blocked. ~1 us a call."""
    if _getrusage is None:
        return 0
    return _getrusage(_RUSAGE_THREAD).ru_nvcsw


def thread_census() -> dict[str, dict]:
    """Every thread of this process (``/proc/self/task``): name -> threads, CPU ns so far,
    voluntary switches, and whether Python's ``threading`` knows it (then named
    ``python:<its name>``: in 3.11 they all carry the process's name); threads that share a
    name are summed. Zenoh's threads run Python only for the callbacks the process declared,
    through its ``pyo3-closure`` Python threads, so the Python rows are the ones that can
    hold the GIL."""
    import threading

    python = {t.native_id: t.name for t in threading.enumerate()}
    out: dict[str, dict] = {}
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
            with open(f"/proc/self/task/{tid}/schedstat") as f:
                cpu_ns = int(f.read().split()[0])
            with open(f"/proc/self/task/{tid}/status") as f:
                vol = next(int(ln.split()[1]) for ln in f if ln.startswith("voluntary_ctxt"))
        except (OSError, StopIteration, ValueError):
            continue  # gone meanwhile
        if int(tid) in python:
            name = f"python:{python[int(tid)]}"
        row = out.setdefault(name, {"threads": 0, "cpu_ns": 0, "voluntary": 0, "python": False})
        row["threads"] += 1
        row["cpu_ns"] += cpu_ns
        row["voluntary"] += vol
        row["python"] = row["python"] or int(tid) in python
    return out


def census_delta(before: dict, after: dict) -> dict[str, dict]:
    """What each thread name did between two :func:`thread_census` calls: threads, whether
    Python's, CPU ms and voluntary switches in between."""
    out = {}
    for name, a in after.items():
        b = before.get(name, {"cpu_ns": 0, "voluntary": 0})
        out[name] = {
            "threads": a["threads"],
            "python": a["python"],
            "cpu_ms": (a["cpu_ns"] - b["cpu_ns"]) / 1e6,
            "voluntary": a["voluntary"] - b["voluntary"],
        }
    return out
