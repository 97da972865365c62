"""The bridge against the emulated board, both dialects, over a real pty and over TCP."""

from __future__ import annotations

import time

import pytest
import serial
from support import free_port, wait_until
from support.actuator import (
    Recorder,
    bridge_for,
    command,
    expected_kinds,
    serve,
    wait_ready,
)

from agents.actuator.emulator import Board, TcpServer

BOTH = pytest.mark.parametrize("dialect", ["legacy", "v1"])


@pytest.fixture
def rig(request):
    """Factory: rig(dialect, transport, **bridge options) -> (board, server, bridge, rec)."""
    made = []

    def make(dialect, transport="tcp", board_kw=None, **kw):
        board, server, url = serve(dialect, transport, **(board_kw or {}))
        rec = Recorder()
        bridge = bridge_for(url, dialect, rec, **kw)
        made.append((board, server, bridge))
        wait_ready(bridge)
        return board, server, bridge, rec

    yield make
    for board, server, bridge in made:
        bridge.close()
        server.close()
        board.close()


@BOTH
@pytest.mark.parametrize("transport", ["pty", "tcp"])
def test_command_runs_to_completion_with_every_status(rig, dialect, transport):
    board, _, bridge, rec = rig(dialect, transport)
    bridge.submit(command("G", (3, 15, 1), cycles=2, command_id=11))
    wait_until(lambda: rec.final(11), what="final status")
    got = rec.of(11)
    assert [s.kind for s in got] == expected_kinds((3, 15, 1), 2)
    assert [s.state for s in got if s.kind == "state"] == [3, 15, 1, 3, 15, 1]
    assert [s.cycle for s in got if s.kind == "state"] == [0, 0, 0, 1, 1, 1]
    assert [s.cycle for s in got if s.kind == "cycle"] == [1, 2]
    assert [s.done for s in got] == [False] * (len(got) - 1) + [True]
    assert got[-1].cycle == 2 and got[-1].cycles == 2 and got[-1].gait == "G"
    # The board's limbs went through exactly the gait's states, twice.
    assert [s for _, s in board.changes][-6:] == [3, 15, 1, 3, 15, 1]
    if dialect == "v1":
        assert all(s.board_millis >= 0 for s in got if s.kind == "state")
    # The same gait again is not defined again.
    bridge.submit(command("G", (3, 15, 1), cycles=1, command_id=12))
    wait_until(lambda: rec.final(12), what="second command")
    assert rec.final(12).kind == "done"
    verb = b"define " if dialect == "legacy" else b" def "
    assert board.received.count(verb) == 1


def test_legacy_gait_k_gets_a_free_letter_slot(rig):
    board, _, bridge, rec = rig("legacy", "tcp")
    bridge.submit(command("K", (5, 14, 1), cycles=1, command_id=3))
    wait_until(lambda: rec.final(3), what="K done")
    assert rec.final(3).kind == "done"
    sent = board.received.decode()
    assert "define K" not in sent
    slot = sent.split("define ", 1)[1][0]
    assert slot in "ABCDEFGHIJ" and f"start {slot} 1 " in sent


def test_command_id_minus_one_uses_seq(rig):
    _, _, bridge, rec = rig("v1", "tcp")
    cmd = command(command_id=-1, cycles=1)
    cmd.seq = 42
    bridge.submit(cmd)
    wait_until(lambda: rec.final(42), what="status numbered by seq")
    assert rec.final(42).kind == "done"


def test_zero_cycles_is_done_at_once(rig):
    _, _, bridge, rec = rig("legacy", "tcp")
    bridge.submit(command(cycles=0, command_id=5))
    wait_until(lambda: rec.final(5), what="done")
    assert rec.kinds(5) == ["accepted", "done"]


@BOTH
def test_port_missing_at_start_is_retried_until_it_appears(dialect):
    port = free_port()
    rec = Recorder()
    bridge = bridge_for(f"socket://127.0.0.1:{port}", dialect, rec)
    try:
        wait_until(lambda: rec.event_kinds().count("serial_fault") >= 2, what="retries")
        assert not bridge.connected
        first = next(e for e in rec.events if e.kind == "serial_fault")
        assert f"127.0.0.1:{port}" in first.message and "retrying" in first.message
        bridge.submit(command(command_id=1))
        assert rec.final(1).kind == "error" and "not connected" in rec.final(1).error
        board = Board(dialect, speed=20)
        server = TcpServer(board, port=port)
        board.start()
        try:
            wait_ready(bridge)
            bridge.submit(command(command_id=2, cycles=1))
            wait_until(lambda: rec.final(2), what="command after the port appeared")
            assert rec.final(2).kind == "done"
        finally:
            server.close()
            board.close()
    finally:
        bridge.close()


@pytest.mark.slow  # about a second of real time on the serial line (make test runs it)
@BOTH
def test_unplugged_mid_run_reports_reconnects_and_does_not_resume(rig, dialect):
    board, server, bridge, rec = rig(dialect, "tcp")
    bridge.submit(command(cycles=20, command_id=7))
    wait_until(lambda: "cycle" in rec.kinds(7), what="first cycle")
    server.unplug()
    wait_until(lambda: rec.final(7), what="error after unplug")
    assert rec.final(7).kind == "error" and "lost" in rec.final(7).error
    assert "serial_fault" in rec.event_kinds()
    wait_until(lambda: bridge.connects >= 2 and bridge.ready, what="reconnected")
    n = len(rec.of(7))
    # Reconnecting reset the board; the interrupted command is not resumed.
    bridge.submit(command(cycles=1, command_id=8))
    wait_until(lambda: rec.final(8), what="next command")
    assert rec.final(8).kind == "done"
    assert len(rec.of(7)) == n
    verb = b"define " if dialect == "legacy" else b" def "
    assert board.received.count(verb) == 2  # re-defined after the reconnect


@BOTH
def test_board_reset_mid_run_fails_the_command_and_redefines(rig, dialect):
    board, _, bridge, rec = rig(dialect, "pty")
    resets = bridge.resets
    bridge.submit(command(cycles=20, command_id=4))
    wait_until(lambda: "state" in rec.kinds(4), what="running")
    board.reset()
    wait_until(lambda: rec.final(4), what="error after reset")
    assert rec.final(4).kind == "error" and "reset" in rec.final(4).error
    assert bridge.resets == resets + 1
    wait_ready(bridge)
    bridge.submit(command(cycles=1, command_id=5))
    wait_until(lambda: rec.final(5), timeout=10, what="command after reset")
    assert rec.final(5).kind == "done"
    verb = b"define " if dialect == "legacy" else b" def "
    assert board.received.count(verb) == 2


@BOTH
def test_garbage_and_truncated_lines_are_counted_and_ignored(rig, dialect):
    board, _, bridge, rec = rig(dialect, "pty")
    noise = b"\x00\xff\xfe garbage\r\nSta\r\n" if dialect == "legacy" else b"st 5 0 3*00\n\xffzz\n"
    board.write(noise)
    wait_until(lambda: bridge.garbage >= 2, what="garbage counted")
    bridge.submit(command(cycles=1, command_id=9))
    wait_until(lambda: rec.final(9), what="command after garbage")
    assert rec.final(9).kind == "done"


@BOTH
def test_corrupted_bytes_mid_run_never_hang_the_command(rig, dialect):
    board, _, bridge, rec = rig(dialect, "pty")
    bridge.submit(command(cycles=4, command_id=1))
    wait_until(lambda: "state" in rec.kinds(1), what="running")
    board.corrupt_output(6)
    wait_until(lambda: rec.final(1), timeout=15, what="final status despite corruption")
    assert rec.final(1).kind in ("done", "error")
    wait_ready(bridge)
    bridge.submit(command(cycles=1, command_id=2))
    wait_until(lambda: rec.final(2), timeout=15, what="bridge still usable")
    assert rec.final(2).kind == "done"


@pytest.mark.slow  # about a second of real time on the serial line (make test runs it)
@BOTH
def test_silent_board_fails_the_command_after_the_deadline(rig, dialect):
    board, _, bridge, rec = rig(dialect, "tcp", reply_timeout=0.5)
    board.silent = True
    bridge.submit(command(cycles=2, command_id=6))
    wait_until(lambda: rec.final(6), what="deadline error")
    assert rec.final(6).kind == "error" and "no reply" in rec.final(6).error
    assert "board_timeout" in rec.event_kinds()
    board.silent = False
    wait_ready(bridge)
    bridge.submit(command(cycles=1, command_id=7))
    wait_until(lambda: rec.final(7), what="recovered")
    assert rec.final(7).kind == "done"


@pytest.mark.slow  # about a second of real time on the serial line (make test runs it)
@pytest.mark.parametrize("transport", ["pty", "tcp"])
def test_v1_estop_relaxes_all_limbs_within_50_ms(rig, transport):
    # Real time here: the board runs at 1x so 50 ms mean 50 ms.
    board, _, bridge, rec = rig("v1", transport, board_kw={"speed": 1.0}, heartbeat_timeout=2.0)
    bridge.submit(command("B", (16, 7, 5, 11, 14), cycles=10, command_id=3))
    wait_until(lambda: board.limbs == 16, what="limbs curled")
    t0 = time.monotonic()
    bridge.estop("test")
    t1 = board.wait_for_limbs(1, timeout=2)
    assert t1 is not None, "the board never relaxed"
    latency = (t1 - t0) * 1000
    print(f"v1 estop over {transport}: all limbs relaxed {latency:.1f} ms after estop()")
    assert latency < 50, f"estop took {latency:.1f} ms (spec: < 50 ms)"
    wait_until(lambda: rec.final(3), what="stopped status")
    assert rec.final(3).kind == "stopped" and "estop" in rec.final(3).error
    assert rec.final(3).stop_cause == "estop"
    # Latched: refused until released.
    bridge.submit(command(command_id=4))
    assert rec.final(4).kind == "error" and "estop active" in rec.final(4).error
    bridge.estop("", active=False)
    bridge.submit(command(cycles=1, command_id=5))
    wait_until(lambda: rec.final(5), what="command after release")
    assert rec.final(5).kind == "done"


def test_legacy_estop_stops_after_the_running_chunk_and_says_so(rig):
    board, _, bridge, rec = rig("legacy", "tcp", chunk_cycles=1)
    bridge.submit(command(cycles=10, command_id=2))
    bridge.submit(command(cycles=1, command_id=3))  # queued behind it
    wait_until(lambda: "state" in rec.kinds(2), what="running")
    bridge.estop("operator")
    wait_until(lambda: rec.final(2), what="stopped")
    final = rec.final(2)
    assert final.kind == "stopped" and "after the running chunk" in final.error
    assert 1 <= final.cycle <= 2
    assert rec.final(3).kind == "stopped"
    assert final.stop_cause == rec.final(3).stop_cause == "estop"  # running and queued
    deferred = [e for e in rec.events if e.kind == "stop_deferred"]
    assert deferred and "cannot interrupt" in deferred[0].message
    assert board.received.count(b"start ") == final.cycle


def test_v1_heartbeat_loss_relaxes_the_board_and_fails_the_command(rig):
    # The bridge beats every 5 s but the board wants one every 0.3 s (wall time: the
    # emulated board's watchdog counts wall time at any speed-up).
    board, _, bridge, rec = rig("v1", "tcp", heartbeat_interval=5.0, heartbeat_timeout=0.3)
    bridge.submit(command("B", (16, 7, 5, 11, 14), cycles=200, command_id=1))
    wait_until(lambda: rec.final(1), what="heartbeat loss")
    assert rec.final(1).kind == "error" and "heartbeat" in rec.final(1).error
    assert board.limbs == 1


def test_bridge_never_dies_on_an_unopenable_url():
    rec = Recorder()
    bridge = bridge_for("nosuchscheme://x", "legacy", rec)
    try:
        wait_until(lambda: rec.event_kinds().count("serial_fault") >= 2, what="faults reported")
        assert bridge._thread.is_alive()
    finally:
        bridge.close()


def test_bad_settings_are_refused_with_a_clear_error():
    from agents.actuator.bridge import BridgeConfig

    with pytest.raises(ValueError, match="dialect"):
        BridgeConfig(port="x", dialect="v2")
    with pytest.raises(ValueError, match="--port"):
        BridgeConfig(port="")


def test_pty_port_can_be_opened_by_pyserial_directly():
    board, server, url = serve("v1", "pty")
    try:
        with serial.serial_for_url(url, baudrate=9600, timeout=0.05) as s:
            s.write(b"1 hello*" + b"%02X" % (ord("1") ^ ord(" ") ^ 0) + b"\n")
            # a wrong checksum on purpose: the board names the reason
            data = b""
            deadline = time.monotonic() + 3
            while b"nack" not in data and time.monotonic() < deadline:
                data += s.read(100)
            assert b"nack 0 checksum" in data
    finally:
        server.close()
        board.close()


@BOTH
def test_commands_queue_and_run_in_order(rig, dialect):
    _, _, bridge, rec = rig(dialect, "tcp")
    bridge.submit(command("G", (3, 15, 1), cycles=1, command_id=1))
    bridge.submit(command("I", (2, 8, 1), cycles=1, command_id=2))
    wait_until(lambda: rec.final(2), what="second command")
    assert rec.final(1).kind == "done" and rec.final(2).kind == "done"
    first_of_2 = rec.statuses.index(rec.of(2)[0])
    assert rec.statuses.index(rec.final(1)) < first_of_2


def test_v1_nack_from_the_board_fails_the_command_with_its_reason(rig):
    board, _, bridge, rec = rig("v1", "tcp")
    bridge.submit(command(cycles=1, command_id=1))
    wait_until(lambda: rec.final(1), what="defined and run")
    # Someone else (a second host, a stale line) keeps the board busy.
    from agents.actuator import protocol as P

    slot = int(board.received.split(b" def ", 1)[1].split()[0])
    board.receive(P.encode_v1_command(P.V1Command(999, "run", (slot, 1000))))
    wait_until(lambda: board.limbs != 1, what="busy board")
    bridge.submit(command(cycles=1, command_id=2))
    wait_until(lambda: rec.final(2), what="refusal")
    assert rec.final(2).kind == "error" and "busy" in rec.final(2).error


def test_legacy_define_over_the_receive_buffer_is_refused(rig):
    board, _, bridge, rec = rig("legacy", "tcp")
    bridge.submit(command("G", [16, 15, 14, 13, 12, 11, 10, 9] * 3, cycles=1, command_id=1))
    wait_until(lambda: rec.final(1), what="refusal")
    assert rec.final(1).kind == "error" and "63-byte" in rec.final(1).error
    assert b"define" not in board.received


@pytest.mark.slow  # about a second of real time on the serial line (make test runs it)
@BOTH
def test_watchdog_stops_the_robot_when_the_supervisor_falls_silent(rig, dialect):
    # Board at 20x: a 3-state cycle is 68 ms of wall time on legacy; the watchdog 0.3 s.
    board, _, bridge, rec = rig(dialect, "tcp", chunk_cycles=1, watchdog=0.3)
    states = (16, 7, 5)
    cycle = len(states) * 0.45 / 20
    bridge.heartbeat()
    bridge.submit(command("B", states, cycles=500, command_id=1))
    wait_until(lambda: "state" in rec.kinds(1), what="running")
    # The supervisor keeps talking for a while: nothing happens.
    until = time.monotonic() + 0.6
    while time.monotonic() < until:
        bridge.heartbeat()
        time.sleep(0.05)
    assert rec.final(1) is None and bridge.stats()["watchdog_trips"] == 0
    silent_from = time.monotonic()
    bridge.heartbeat()
    wait_until(lambda: rec.final(1), timeout=5, what="watchdog stop")
    final = rec.final(1)
    if dialect == "v1":
        at_rest = board.wait_for_limbs(1, timeout=2)  # relaxed
        assert at_rest is not None
    else:
        at_rest = board.changes[-1][0]  # the last limb change of the last cycle it ran
        assert board.received.count(b"start ") == final.cycle  # no chunk after the stop
    elapsed = at_rest - silent_from
    assert final.kind == "stopped" and "watchdog" in final.error, final
    assert final.stop_cause == "supervisor_lost"  # the supervisor may resume by itself
    assert "watchdog" in rec.event_kinds()
    # v1: the board's stop at once; legacy: the running cycle ends, no further one starts.
    limit = 0.3 + (0.1 if dialect == "v1" else cycle + 0.15)
    print(f"{dialect}: at rest {elapsed:.3f} s after the last heartbeat (limit {limit:.3f} s)")
    assert elapsed < limit
    assert 0.3 <= time.monotonic() - silent_from
    # The supervisor speaks again: its next command runs (the watchdog is fed again).
    bridge.heartbeat()
    bridge.submit(command("B", states, cycles=1, command_id=2))
    wait_until(lambda: rec.final(2), what="next command")
    assert rec.final(2).kind == "done"
    assert bridge.stats()["watchdog_trips"] == 1


@pytest.mark.slow  # about a second of real time on the serial line (make test runs it)
def test_watchdog_is_unarmed_without_a_supervisor_and_can_be_disarmed(rig):
    _, _, bridge, rec = rig("v1", "tcp", watchdog=0.1)
    # No heartbeat ever (a tool driving the bridge directly): commands run to the end.
    bridge.submit(command("B", (16, 7, 5), cycles=8, command_id=1))
    wait_until(lambda: rec.final(1), what="done")
    assert rec.final(1).kind == "done" and bridge.stats()["watchdog_trips"] == 0
    bridge.heartbeat()
    bridge.disarm_watchdog()  # the supervisor left cleanly
    bridge.submit(command("B", (16, 7, 5), cycles=8, command_id=2))
    wait_until(lambda: rec.final(2), what="done")
    assert rec.final(2).kind == "done" and not bridge.stats()["watchdog_armed"]
