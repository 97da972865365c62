"""The emulated v1 board's heartbeat watchdog counts wall time at any speed-up (issue 21):
a real board's millis() at 1x, so a host's heartbeat timeout is wall seconds whatever
``--speed`` the emulator runs at; the gait's timing stays on the fast clock."""

from __future__ import annotations

import time

import serial
from support import wait_until

from agents.actuator import protocol as P
from agents.actuator.emulator import Board, TcpServer, V1Firmware


def _feed(fw, cid, verb, *args, now, wall=None):
    line = P.encode_v1_command(P.V1Command(cid, verb, args))[:-1]
    return P.V1Decoder().feed(fw.on_line(line, now, wall))


def test_the_watchdog_runs_on_the_wall_clock_and_the_gait_on_the_board_clock():
    fw = V1Firmware(lambda s, ms: None)
    # A board at 20x: board ms = 20 x wall ms.
    assert _feed(fw, 1, "cfg", 100, 10, 1000, now=0, wall=0) == [P.V1Reply("ack", 1)]
    assert _feed(fw, 2, "def", 3, 2, 8, now=0, wall=0) == [P.V1Reply("ack", 2)]
    assert _feed(fw, 3, "run", 3, 100, now=0, wall=0)[-1] == P.V1Reply("st", 3, (0, 2, 0))
    # 100 board ms a state: the next state at board time 100 (5 wall ms), as before.
    assert fw.next_deadline(0, 0, speed=20.0) == 100
    assert P.V1Decoder().feed(fw.poll(100, 5)) == [P.V1Reply("st", 3, (0, 8, 100))]
    # 1000 board ms without a heartbeat is only 50 wall ms: the gait goes on.
    out = P.V1Decoder().feed(fw.poll(1000, 50))
    assert all(r.verb != "stopped" for r in out) and fw.running
    # The watchdog's deadline in board time: 1000 wall ms after the last line, at 20x.
    fw.running = False  # (only the watchdog left planned)
    assert fw.next_deadline(1000, 50, speed=20.0) == 1000 + 950 * 20
    fw.running = True
    assert P.V1Decoder().feed(fw.poll(19980, 999))[-1].verb != "stopped"
    stopped = P.V1Decoder().feed(fw.poll(20000, 1000))
    assert stopped[0] == P.V1Reply("stopped", 3, (fw.done, 20000), "heartbeat")
    assert not fw.running


def test_without_a_wall_clock_the_firmware_is_a_board_at_1x():
    fw = V1Firmware(lambda s, ms: None)
    _feed(fw, 1, "cfg", 100, 10, 1000, now=0)
    _feed(fw, 2, "def", 3, 2, 8, now=0)
    _feed(fw, 3, "run", 3, 100, now=0)
    assert P.V1Decoder().feed(fw.poll(999))[-1].verb != "stopped"
    assert P.V1Decoder().feed(fw.poll(1000))[0].verb == "stopped"


def test_a_board_at_20x_relaxes_a_heartbeat_timeout_of_wall_time():
    board = Board("v1", speed=20.0)
    server = TcpServer(board)
    board.start()
    try:
        with serial.serial_for_url(server.url, timeout=0.02) as port:
            wait_until(lambda: server.connections == 1, what="connection")
            replies = P.V1Decoder()
            got: list[P.V1Reply] = []

            def ask(cid, verb, *args):
                port.write(P.encode_v1_command(P.V1Command(cid, verb, args)))
                wait_until(
                    lambda: (
                        got.extend(replies.feed(port.read(256)))
                        or any(r.verb == "ack" and r.id == cid for r in got)
                    ),
                    what=f"ack {cid}",
                )

            ask(1, "cfg", 450, 50, 400)  # a 400 ms watchdog, 450 board ms a state
            ask(2, "def", 0, 16, 7)
            t_last = time.monotonic()  # just before the last line the board hears
            ask(3, "run", 0, 1000)  # 1000 cycles: runs until the watchdog stops it
            wait_until(
                lambda: (
                    got.extend(replies.feed(port.read(256)))
                    or any(r.verb == "stopped" for r in got)
                ),
                timeout=5.0,
                what="the watchdog's stop",
            )
        stop = next(r for r in got if r.verb == "stopped")
        assert stop.text == "heartbeat"
        t_relaxed = next(t for t, s in reversed(board.changes) if s == 1)
        waited = t_relaxed - t_last
        print(f"20x board: relaxed {waited * 1000:.0f} ms of wall time after the last line")
        # 400 ms of wall time (a board-time watchdog would have fired after 20 ms).
        assert 0.39 < waited < 1.5
        # The gait ran on the fast clock meanwhile: ~0.4 s x 20 / 0.9 s a cycle.
        states = [r for r in got if r.verb == "st"]
        assert len(states) >= 10
    finally:
        server.close()
        board.close()
