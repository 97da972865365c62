"""Replay timing (issue 25): the schedule's thread asks for a real-time policy where the OS
allows it and puts itself back; each late message is explained (GC, put, wake-up, spin)."""

from __future__ import annotations

import gc
import json
import os

import msgpack
import pytest

from agents.recorder.log_writer import LogWriter
from agents.recorder.replay import Replayer, ReplaySettings
from agents.recorder.replay_timing import explain, write_timing_file
from common.realtime import prefer_this_thread, restore

T0 = 1_760_000_000.0


def _log(path, n=30, period=0.005):
    log = LogWriter(path)
    for i in range(n):
        log.write("terresoro/r1/bench", msgpack.packb({"stamp": T0, "seq": i}), T0 + i * period)
    log.close()


def test_explain_puts_each_late_message_in_its_class():
    ms = 1e-3
    detail = [
        (1.0, 0.999, 1.0, 1.0 + 0.05 * ms),  # on time
        (2.0, 1.999, 2.0, 2.0 + 3 * ms),  # the put took the 3 ms
        (3.0, 3.0 + 2 * ms, 3.0 + 2 * ms, 3.0 + 2.1 * ms),  # woke 2 ms late
        (4.0, 3.999, 4.0 + 1.5 * ms, 4.0 + 1.6 * ms),  # woke in time, put started late
        (5.0, 4.999, 5.0 + 1 * ms, 5.0 + 1.1 * ms),  # ... during a collection
        (6.0, 0.0, 6.0 + 0.9 * ms, 6.0 + 1 * ms),  # did not sleep: late from before
    ]
    gc_pauses = [(4.9995, 5.0008, 2)]
    out = explain(detail, gc_pauses)
    assert out["count"] == 6 and out["late"] == 5
    assert out["causes"] == {"gc": 1, "put": 1, "wake": 1, "spin": 2}
    w = out["worst"]
    assert w["cause"] == "put" and w["put"] == pytest.approx(3 * ms)
    assert out["max"] == pytest.approx(3 * ms) and out["gc_count"] == 1
    assert out["wake_overshoot_max"] == pytest.approx(2 * ms)


def test_prefer_this_thread_says_what_it_got_and_restores():
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    p = prefer_this_thread(realtime=True)
    try:
        if p.realtime:  # root, CAP_SYS_NICE or an rtprio limit
            assert os.sched_getscheduler(0) == os.SCHED_FIFO and "SCHED_FIFO" in p.describe()
        else:
            assert "not permitted" in p.describe() or "normal" in p.describe()
    finally:
        restore(p)
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before
    q = prefer_this_thread(realtime=False)
    restore(q)
    assert not q.realtime and "not asked" in q.describe()


def test_replay_keeps_the_detail_of_each_message_and_leaves_gc_as_it_was(tmp_path):
    _log(tmp_path / "a.mcap")
    got = []
    s = ReplaySettings(rate=1.0, timing_detail=True, realtime=True)
    r = Replayer(tmp_path / "a.mcap", lambda k, p: got.append(p), s)
    frozen = gc.get_freeze_count()
    report = r.run()
    assert len(got) == 30 and len(r.detail) == 30
    assert gc.get_freeze_count() == frozen and r._on_gc not in gc.callbacks
    assert os.sched_getscheduler(0) == os.SCHED_OTHER
    for due, woke, put_start, put_end in r.detail:
        assert put_end >= put_start >= due  # never early
        assert woke == 0.0 or woke <= put_start
    assert "scheduling" in r.timing_setup and r.timing_setup["spin_ms"] > 0
    out = write_timing_file(tmp_path / "t.json", r.detail, r.gc_pauses, {"setup": r.timing_setup})
    assert json.loads((tmp_path / "t.json").read_text())["count"] == 30 == out["count"]
    assert out["max"] == pytest.approx(report.lateness.max)


def test_each_late_message_says_where_its_thread_was():
    ms, ns = 1e-3, 1_000_000
    detail = [
        (1.0, 0.999, 1.0, 1.0 + 0.05 * ms),  # on time
        (2.0, 2.0 + 3 * ms, 2.0 + 3 * ms, 2.0 + 3.1 * ms),  # woke 3 ms late
        (3.0, 2.999, 3.0 + 2 * ms, 3.0 + 2.1 * ms),  # woke in time, put started late
    ]
    # (ns on a CPU, ns waiting runnable) after each put: asleep through the first miss,
    # waiting for a CPU through the second
    sched = [(10 * ns, 0), (10 * ns + ns // 5, ns // 10), (11 * ns, 2 * ns)]
    rows = {round(r[1] / ms, 1): r for r in explain(detail, [], sched=sched)["late_ones"]}
    assert rows.keys() == {3.1, 2.1}
    assert rows[3.1][2] == "wake" and rows[3.1][3:] == pytest.approx([0.2 * ms, 0.1 * ms])
    assert rows[2.1][2] == "spin" and rows[2.1][3:] == pytest.approx([0.8 * ms, 1.9 * ms])
    assert [len(r) for r in explain(detail, [])["late_ones"]] == [3, 3]  # without schedstat


def test_replay_reads_its_threads_clock_and_calls_on_realtime(tmp_path):
    _log(tmp_path / "a.mcap", n=10)
    s = ReplaySettings(rate=1.0, timing_detail=True, realtime=True)
    r = Replayer(tmp_path / "a.mcap", lambda k, p: None, s)
    r.on_realtime = lambda: "tx-test"
    r.run()
    assert len(r.sched) == len(r.detail) == 10
    if os.path.exists("/proc/thread-self/schedstat"):
        on_cpu = [c for c, _w in r.sched]
        assert on_cpu == sorted(on_cpu) and on_cpu[-1] > on_cpu[0]
    if r.timing_setup["scheduling"].startswith("SCHED_FIFO"):
        assert r.timing_setup["senders"] == "tx-test"
    else:
        assert "senders" not in r.timing_setup
    assert set(r.timing_setup["thread"]) == {"preempted", "minor_faults", "major_faults"}


def test_explain_counts_blocks_besides_the_sleep():
    ms = 1e-3
    detail = [
        (1.0, 0.999, 1.0, 1.0 + 0.05 * ms),  # slept, on time
        (2.0, 2.0 + 3 * ms, 2.0 + 3 * ms, 2.0 + 3.1 * ms),  # slept, then waited (the GIL)
        (3.0, 3.0 + 2 * ms, 3.0 + 2 * ms, 3.0 + 2.1 * ms),  # slept, woke late, no other wait
        (4.0, 3.999, 4.0, 4.0 + 2 * ms),  # slept; the put blocked
    ]
    # voluntary switches before and after each put: a sleep is one
    switches = [(10, 10), (13, 13), (14, 14), (15, 16)]
    out = explain(detail, [], switches=switches)
    assert out["blocked"] == 1 and out["blocked_late"] == 1
    assert out["blocked_max_late"] == pytest.approx(3.1 * ms)
    assert out["put_blocked"] == 1 and out["put_blocked_late"] == 1
    # in late_ones' order (latest first): 3.1 ms (GIL), 2.1 ms (woke late), 2 ms (put)
    assert out["late_blocks"] == [[2, 0], [0, 0], [0, 1]]
    assert "blocked" not in explain(detail, [])  # without the counts


@pytest.mark.skipif(not os.path.exists("/proc/self/task"), reason="needs Linux /proc")
def test_replay_sees_a_python_thread_holding_the_gil(tmp_path):
    """The GIL test's instrument: another Python thread that keeps the GIL makes the
    schedule's thread block on it after its sleeps (counted), and the census names that
    thread as Python's and busy; without it, no message blocks besides its sleep."""
    import sys
    import threading

    _log(tmp_path / "a.mcap", n=40)
    old = sys.getswitchinterval()
    stop = threading.Event()

    def hog():
        while not stop.is_set():
            sum(range(50))

    def replay():
        s = ReplaySettings(rate=1.0, timing_detail=True, realtime=False)
        r = Replayer(tmp_path / "a.mcap", lambda k, p: None, s)
        r.run()
        return r, explain(r.detail, r.gc_pauses, switches=r.switches)

    try:
        sys.setswitchinterval(0.005)  # CPython's default: a waiter waits up to 5 ms
        quiet, out_quiet = replay()
        t = threading.Thread(target=hog, name="gil-hog")
        t.start()
        try:
            busy, out_busy = replay()
        finally:
            stop.set()
            t.join()
    finally:
        sys.setswitchinterval(old)
    assert out_quiet["blocked"] <= 2  # a stray wait at most (the machine is shared)
    assert out_busy["blocked"] >= 10 and out_busy["blocked_max_late"] > 1e-3
    hog_row = busy.timing_setup["threads"]["python:gil-hog"]
    assert hog_row["python"] and hog_row["cpu_ms"] > 50
    assert busy.timing_setup["switch_interval_ms"] == pytest.approx(5.0)
    assert "python:gil-hog" not in quiet.timing_setup["threads"]


def test_switch_interval_flag_defaults_to_half_a_millisecond_and_checks_its_range(capsys):
    from agents.cli import build_parser

    args = build_parser().parse_args(["replay", "x.mcap"])
    assert args.switch_interval == 0.5  # as the command always set it
    assert (
        build_parser().parse_args(["replay", "x.mcap", "--switch-interval", "5"]).switch_interval
        == 5
    )
    with pytest.raises(SystemExit):
        build_parser().parse_args(["replay", "x.mcap", "--switch-interval", "0"])
    assert "--switch-interval" in capsys.readouterr().err


@pytest.mark.system
def test_replay_command_writes_the_gil_test_into_its_timing_file(router, tmp_path):
    import subprocess

    from support import ROOT, terresoro_cmd

    _log(tmp_path / "a.mcap", n=40)
    timing = tmp_path / "t.json"
    proc = subprocess.run(
        terresoro_cmd("replay", str(tmp_path / "a.mcap"), "--connect", router.endpoint)
        + ["--wait-subscribers", "0", "--switch-interval", "5", "--timing-file", str(timing)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = json.loads(timing.read_text())
    assert out["setup"]["switch_interval_ms"] == pytest.approx(5.0)
    assert out["blocked"] >= 0 and len(out["late_blocks"]) == out["late"] or out["late"] > 100
    assert out["setup"]["threads"]["python:MainThread"]["cpu_ms"] > 0
