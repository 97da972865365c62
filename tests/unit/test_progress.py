"""Progress lines: ``\\r`` bars only on a terminal, plain lines now and then elsewhere (a
log file got 32 KB of bars for 441 edges), and no ETA before it can be measured."""

from __future__ import annotations

import io

import pytest

from common.progress import Eta, ProgressLine


class _Tty(io.StringIO):
    def isatty(self):
        return True


def test_a_terminal_gets_one_line_redrawn():
    out = _Tty()
    p = ProgressLine(out, clock=lambda: 0.0)
    for i in range(5):
        p.show(f"{i}/4")
    p.end()
    assert out.getvalue() == "\r0/4\r1/4\r2/4\r3/4\r4/4\n"


def test_a_file_gets_a_plain_line_at_each_step_and_the_last():
    out = io.StringIO()
    now = [0.0]
    p = ProgressLine(out, step=0.05, interval=30.0, clock=lambda: now[0])
    for i in range(440):
        now[0] = i * 0.1  # 44 s in all
        p.show(f"{i}/440 edges", i / 440)
    p.end()
    text = out.getvalue()
    assert "\r" not in text and len(text) < 32_000 / 20
    lines = text.splitlines()
    assert lines[0] == "0/440 edges" and lines[-1] == "439/440 edges"
    assert "22/440 edges" in lines and "110/440 edges" in lines  # 5 %, 25 %
    assert len(lines) == 21  # 0 %, each 5 % up to 95 %, and the last


def test_without_a_fraction_a_file_gets_a_line_every_interval():
    out = io.StringIO()
    now = [0.0]
    p = ProgressLine(out, interval=10.0, clock=lambda: now[0])
    for i in range(441):
        now[0] = i * 0.1  # 44 s in all
        p.show(f"{i} cycles")
    p.end()
    lines = out.getvalue().splitlines()
    assert lines == ["0 cycles", "100 cycles", "200 cycles", "300 cycles", "400 cycles",
                     "440 cycles"]  # fmt: skip
    p2 = ProgressLine(io.StringIO())
    p2.end()  # nothing shown: nothing written
    assert p2.stream.getvalue() == ""


def test_no_eta_until_a_few_edges_are_measured():
    eta = Eta(total=100, done=10, warmup=3)
    assert eta.left(10, now=0.0) is None  # nothing done yet
    assert eta.left(11, now=5.0) is None  # the first edge: it includes the start-up
    assert eta.left(13, now=6.0) is None
    # From the first edge on: 3 edges in 1.5 s, 86 left.
    assert eta.left(14, now=6.5) == pytest.approx(86 * 0.5)
