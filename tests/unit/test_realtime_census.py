"""The GIL test's instruments (issue 25, ``common/realtime.py``): the calling thread's
voluntary switches count its blocks, and the thread census says which threads of the
process ran, and which are Python's."""

from __future__ import annotations

import os
import threading
import time

import pytest

from common.realtime import census_delta, thread_census, voluntary_switches

pytestmark = pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="Linux /proc")


def test_voluntary_switches_count_each_block():
    before = voluntary_switches()
    for _ in range(5):
        time.sleep(0.001)
    assert voluntary_switches() - before >= 5
    spin = voluntary_switches()
    end = time.monotonic() + 0.002
    while time.monotonic() < end:  # a spin does not block
        pass
    assert voluntary_switches() - spin <= 1  # (an interrupt-driven wake-up at most)


def test_census_names_python_threads_and_what_they_ran():
    stop = threading.Event()

    def busy():
        end = time.monotonic() + 0.1
        while time.monotonic() < end:
            pass
        stop.wait()

    before = thread_census()
    t = threading.Thread(target=busy, name="census-busy")
    t.start()
    time.sleep(0.15)
    after = thread_census()
    stop.set()
    t.join()
    assert "python:census-busy" not in before
    row = census_delta(before, after)["python:census-busy"]
    assert row["python"] and row["threads"] == 1 and row["cpu_ms"] > 30
    main = census_delta(before, after)["python:MainThread"]
    assert main["python"] and main["voluntary"] >= 1  # it slept
