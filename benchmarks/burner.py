"""A documented background load for the benchmarks that are judged "at load N".

``Burner(n, seconds)`` starts ``n`` processes that each spin a pure-Python loop (one busy
core each, no I/O, no memory) and end by themselves after ``seconds`` (bounded, whatever
happens to the benchmark); leaving the ``with`` block ends them at once. On the 2-core
machine ``n`` burners add about ``n`` to the load average once it has settled (it is a
1-minute average: the benchmark prints ``/proc/loadavg`` beside each figure, and the
run-queue length of the moment, which is what a thread waiting for a core meets).
"""

from __future__ import annotations

import bisect
import os
import subprocess
import sys
import threading
import time

__all__ = ["Burner", "StealSampler", "burners_for", "loadavg", "runnable", "steal_ms"]

_SPIN = "import time\nend = time.monotonic() + {s}\nwhile time.monotonic() < end:\n    pass\n"


def loadavg() -> str:
    """The 1, 5 and 15 minute load averages, as ``/proc/loadavg`` says."""
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def runnable() -> int:
    """Threads runnable right now, machine-wide (``procs_running`` of ``/proc/stat``)."""
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith("procs_running"):
                return int(line.split()[1])
    return 0


def steal_ms() -> float:
    """CPU time the hypervisor took from this virtual machine so far, all cores (ms; the
    ``steal`` column of ``/proc/stat``, in ticks): no priority inside the machine helps a
    thread while its core is not running at all."""
    with open("/proc/stat") as f:
        fields = f.readline().split()
    return int(fields[8]) * 1000 / os.sysconf("SC_CLK_TCK")


def burners_for(load: float) -> int:
    """How many burners bring the 1-minute load to about ``load`` (none when it is above):
    the machine is shared, so "at load 4" is topped up, not added."""
    return max(0, round(load - float(loadavg().split()[0])))


class Burner:
    """``n`` CPU-bound background processes for at most ``seconds`` (see the module)."""

    def __init__(self, n: int, seconds: float = 300.0):
        self.n, self.seconds = int(n), float(seconds)
        self.procs: list[subprocess.Popen] = []

    def __enter__(self) -> Burner:
        code = _SPIN.format(s=self.seconds)
        self.procs = [subprocess.Popen([sys.executable, "-c", code]) for _ in range(self.n)]
        return self

    def __exit__(self, *exc) -> None:
        for p in self.procs:
            p.kill()
        for p in self.procs:
            p.wait()
        self.procs = []


def _steal_per_cpu() -> list[int]:
    """Steal ticks of each CPU so far (``cpuN`` lines of ``/proc/stat``)."""
    out = []
    with open("/proc/stat") as f:
        for line in f:
            if line.startswith("cpu") and line[3].isdigit():
                out.append(int(line.split()[8]))
            elif out:
                break
    return out


class StealSampler:
    """Samples each CPU's steal every ``period`` s in a thread (``with`` block), so that a
    late message (its ``time.monotonic()`` time, the machine's clock) can be set beside what
    the hypervisor took then: :meth:`around`. The kernel counts steal in ticks (10 ms at
    ``USER_HZ`` 100), so a window is widened to whole ticks."""

    def __init__(self, period: float = 0.005):
        self.period = period
        self.times: list[float] = []
        self.ticks: list[list[int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="steal-sampler", daemon=True)
        self.tick_ms = 1000 / os.sysconf("SC_CLK_TCK")

    def _run(self) -> None:
        while not self._stop.is_set():
            self.times.append(time.monotonic())
            self.ticks.append(_steal_per_cpu())
            self._stop.wait(self.period)

    def __enter__(self) -> StealSampler:
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)

    def around(self, t: float, before: float = 0.02, after: float = 0.02) -> list[float]:
        """Steal (ms) of each CPU between the samples around ``[t - before, t + after]``."""
        if len(self.times) < 2:
            return []
        i = max(0, bisect.bisect_left(self.times, t - before) - 1)
        j = min(len(self.times) - 1, bisect.bisect_right(self.times, t + after))
        return [(b - a) * self.tick_ms for a, b in zip(self.ticks[i], self.ticks[j], strict=True)]
