"""The board emulator: the published firmware's bytes and timing, v1 logic, faults."""

from __future__ import annotations

import time

import pytest
import serial
from support import wait_until

from agents.actuator import protocol as P
from agents.actuator.emulator import Board, PtyServer, TcpServer, V1Firmware


@pytest.fixture
def legacy():
    """Factory: a legacy board on a pty at ``speed`` -> (board, open pyserial port)."""
    made = []

    def make(speed=20.0):
        changes = []
        board = Board("legacy", speed=speed, on_limbs=lambda s, ms: changes.append((s, ms)))
        server = PtyServer(board)
        port = serial.serial_for_url(server.path, baudrate=9600, timeout=0.02)
        board.start()
        board.reported = changes
        made.append((board, server, port))
        return board, port

    yield make
    for board, server, port in made:
        port.close()
        server.close()
        board.close()


def read_until(port, marker: bytes, timeout=5.0) -> bytes:
    data = b""
    deadline = time.monotonic() + timeout
    while marker not in data:
        if time.monotonic() > deadline:
            pytest.fail(f"no {marker!r} within {timeout}s; got {data!r}")
        data += port.read(512)
    return data


@pytest.mark.slow  # the legacy board's boot delay in real time (make test runs it)
def test_legacy_boot_banner_and_delay_in_real_time(legacy):
    # Real timing at 1/5 scale: the banner, then 5 s of deafness, then the first reply.
    board, port = legacy(speed=5.0)
    t0 = time.monotonic()
    port.write(P.legacy_define("G", [3, 15, 1]))
    data = read_until(port, b"#Defined\r\n", timeout=10)
    elapsed = time.monotonic() - t0
    print(f"legacy first reply after {elapsed:.2f} s at 5x (the robot: ~5.25 s)")
    assert data.startswith(P.legacy_banner())
    assert data[len(P.legacy_banner()) :] == P.legacy_define_reply("G", [3, 15, 1])
    assert 0.9 < elapsed < 4.0


def test_legacy_start_prints_each_state_at_its_begin_and_its_end(legacy):
    board, port = legacy()
    port.write(P.legacy_define("B", [16, 7, 5, 11, 14]))
    read_until(port, b"#Defined\r\n")
    port.write(P.legacy_start("B", 2))
    data = read_until(port, b"#Completed Cycle B 2 times\r\n")
    body = b"".join(P.legacy_state_begin(s) + b"\r\n" for s in [16, 7, 5, 11, 14] * 2)
    assert data == body + P.legacy_completed("B", 2)
    states = [s for s, _ in board.reported]
    assert states[-10:] == [16, 7, 5, 11, 14] * 2
    # 450 ms per state on the board's own clock
    ms = [m for _, m in board.reported][-10:]
    steps = [b - a for a, b in zip(ms, ms[1:], strict=False)]
    # (only the lower bound is strict: a loaded machine delays the thread, x20 on this clock)
    assert all(445 <= s <= 3000 for s in steps), steps


def test_legacy_quirks_newline_is_no_separator_and_bad_count_runs_zero(legacy):
    board, port = legacy()
    port.write(P.legacy_define("A", [2, 8, 1]))
    read_until(port, b"#Defined\r\n")
    port.write(b"\nstart A 1 start A x ")
    data = read_until(port, b"#Completed Cycle A 0 times\r\n")
    # "\nstart" is not "start": its words are skipped; "x" counts as 0 cycles.
    assert b"State" not in data
    assert board.limbs == 1


def test_legacy_slot_outside_a_to_j_answers_index_minus_one(legacy):
    board, port = legacy()
    port.write(b"define K 5 14 1 end ")
    assert b"The index is -1\r\n" in read_until(port, b"#Defined\r\n")


def test_legacy_receive_buffer_loses_bytes_while_busy(legacy):
    board, port = legacy()
    port.write(P.legacy_define("G", [3, 15, 1]))
    read_until(port, b"#Defined\r\n")
    port.write(P.legacy_start("G", 3))
    wait_until(lambda: board.limbs != 1, what="start running")
    port.write(b"x" * 100)  # nothing reads the buffer while a start runs
    read_until(port, b"#Completed Cycle G 3 times\r\n")
    assert board.rx_lost == 100 - P.LEGACY_RX_BUFFER


def test_faults_drop_corrupt_silent_and_reset(legacy):
    board, port = legacy()
    port.write(P.legacy_define("G", [3]))
    read_until(port, b"#Defined\r\n")
    board.drop_output(4)
    port.write(P.legacy_define("G", [3]))
    assert read_until(port, b"#Defined\r\n").startswith(b"index is 6\r\n")
    board.corrupt_output(3)
    port.write(P.legacy_define("G", [3]))
    got = read_until(port, b"#Defined\r\n")
    assert not got.startswith(b"The") and got.endswith(b"3\r\n#Defined\r\n")
    board.silent = True
    port.write(P.legacy_define("G", [3]))
    wait_until(lambda: b"end " in board.received[-5:], what="bytes received")
    assert port.read(100) == b""
    board.silent = False
    boots = board.boots
    board.reset()
    assert read_until(port, b"State 16 = 1111 \r\n").endswith(P.legacy_banner())
    assert board.boots == boots + 1


def test_tcp_server_resets_the_board_on_connect():
    board = Board("v1", speed=20.0)
    server = TcpServer(board)
    board.start()
    try:
        for n in (1, 2):
            with serial.serial_for_url(server.url, timeout=0.02) as port:
                # pyserial discards what arrived while it opened (the boot hello may be
                # gone, as with a real board): ask.
                wait_until(lambda n=n: server.connections == n, what="connection")
                port.write(P.encode_v1_command(P.V1Command(n, "hello")))
                read_until(port, P.v1_frame(f"ack {n} 1 8 20"))
        assert board.boots >= 3  # the first boot plus one per connection
    finally:
        server.close()
        board.close()


def test_v1_firmware_logic_on_a_fake_clock():
    limbs = []
    fw = V1Firmware(lambda s, ms: limbs.append((s, ms)))
    assert fw.boot(0).startswith(b"hello terresoro 1 0*")

    def cmd(cid, verb, *args, now):
        line = P.encode_v1_command(P.V1Command(cid, verb, args))[:-1]
        return P.V1Decoder().feed(fw.on_line(line, now))

    assert cmd(1, "cfg", 100, 10, 1000, now=0) == [P.V1Reply("ack", 1)]
    assert cmd(2, "def", 3, 2, 8, now=0) == [P.V1Reply("ack", 2)]
    assert cmd(3, "run", 3, 1, now=10) == [P.V1Reply("ack", 3), P.V1Reply("st", 3, (0, 2, 10))]
    assert fw.next_deadline(10) == 110
    assert P.V1Decoder().feed(fw.poll(109)) == []
    assert P.V1Decoder().feed(fw.poll(110)) == [P.V1Reply("st", 3, (0, 8, 110))]
    assert P.V1Decoder().feed(fw.poll(210)) == [
        P.V1Reply("cyc", 3, (1, 210)),
        P.V1Reply("done", 3, (1, 210)),
    ]
    assert [s for s, _ in limbs] == [1, 2, 8]
    # Held in its last state until the heartbeat runs out 1000 ms after the last command.
    assert P.V1Decoder().feed(fw.poll(1009)) == []
    assert P.V1Decoder().feed(fw.poll(1010)) == [P.V1Reply("stopped", 0, (0, 1010), "heartbeat")]
    assert limbs[-1] == (1, 1010)
    assert fw.poll(5000) == b""  # reported once


def test_emulator_rejects_bad_settings():
    with pytest.raises(ValueError, match="dialect"):
        Board("v2")
    with pytest.raises(ValueError, match="speed"):
        Board("v1", speed=0)
