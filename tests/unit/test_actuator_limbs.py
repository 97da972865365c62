"""Boards of N limbs: the v1 hello reply's limb count, states 1..2^N checked by the board
and by the bridge, the robot description's limb count against the board's, and a whole
three-limb Euler tour (57 states) through the bridge on the emulated three-limb board."""

from __future__ import annotations

import time

import pytest
import serial
from support import wait_until
from support.actuator import Recorder, bridge_for, command, serve, wait_ready

from agents.actuator import protocol as P
from agents.actuator.agent import bridge_config
from agents.actuator.bridge import BridgeConfig
from agents.actuator.emulator import Board, PtyServer, V1Firmware
from agents.actuator.robot_fit import check_dialect, default_dialect
from agents.actuator.sequence import chunk_sequence, v1_fits
from agents.gaits.euler import euler_circuit, is_euler_circuit
from common.config import Config
from common.robot import load_robot

# -- protocol ---------------------------------------------------------------------------------


def test_the_hello_reply_says_the_limb_count_only_when_it_is_not_four():
    four = P.encode_v1_reply(P.V1Reply("ack", 1, P.hello_ack_args(4)))
    assert four == b"ack 1 1 8 20*53\n"  # the documented four-limb bytes, unchanged
    three = P.encode_v1_reply(P.V1Reply("ack", 1, P.hello_ack_args(3)))
    assert three == P.v1_frame("ack 1 1 8 20 3")
    assert P.hello_limbs(P.decode_v1_reply(four[:-1])) == 4
    assert P.hello_limbs(P.decode_v1_reply(three[:-1])) == 3
    with pytest.raises(P.ProtocolError, match="limb count"):
        P.hello_ack_args(0)


def test_states_range_over_2_to_the_n():
    assert P.bits_of(5, 3) == "100" and P.bits_of(15) == "1110"
    with pytest.raises(P.ProtocolError, match=r"state 9 is not in 1\.\.8 \(3 limbs\)"):
        P.bits_of(9, 3)
    with pytest.raises(P.ProtocolError, match=r"state 9 is not in 1\.\.8 \(3 limbs\)"):
        P.encode_v1_command(P.V1Command(3, "def", (0, 1, 9)), limbs=3)
    assert P.encode_v1_command(P.V1Command(3, "def", (0, 1, 9))) == P.v1_frame("3 def 0 1 9")
    line = P.v1_frame("3 def 0 1 9")[:-1]
    assert P.decode_v1_command(line, limbs=3) == "range"
    assert P.decode_v1_command(line) == P.V1Command(3, "def", (0, 1, 9))
    st9 = P.v1_frame("st 4 0 9 100")[:-1]
    assert isinstance(P.decode_v1_reply(st9, limbs=3), P.Garbage)
    assert P.decode_v1_reply(st9).args == (0, 9, 100)
    assert [r.args[1] for r in P.V1Decoder(limbs=3).feed(P.v1_frame("st 4 0 8 100"))] == [8]


# -- the emulated board -------------------------------------------------------------------------


def test_a_three_limb_v1_firmware_answers_hello_and_refuses_states_over_8():
    limbs = []
    fw = V1Firmware(lambda s, ms: limbs.append(s), limbs=3)
    fw.boot(0)
    assert fw.on_line(P.v1_frame("1 hello")[:-1], 1) == P.v1_frame("ack 1 1 8 20 3")
    assert fw.on_line(P.v1_frame("2 def 0 9 1")[:-1], 2) == P.v1_frame("nack 2 range")
    assert fw.on_line(P.v1_frame("3 def 0 8 5 1")[:-1], 3) == P.v1_frame("ack 3")
    out = fw.on_line(P.v1_frame("4 run 0 1 10")[:-1], 4)
    assert out == P.v1_frame("ack 4") + P.v1_frame("st 4 0 8 4")
    assert limbs[-1] == 8
    # four limbs: the reply of protocol 1, as ever
    fw4 = V1Firmware(lambda s, ms: None)
    assert fw4.on_line(P.v1_frame("1 hello")[:-1], 1) == P.v1_frame("ack 1 1 8 20")
    assert fw4.on_line(P.v1_frame("2 def 0 9 1")[:-1], 2) == P.v1_frame("ack 2")


def test_the_legacy_board_is_four_limbs_only():
    with pytest.raises(ValueError, match="legacy dialect is the published four-limb sketch"):
        Board("legacy", limbs=3)
    with pytest.raises(ValueError, match="limb count"):
        Board("v1", limbs=0)


def test_the_emulated_three_limb_board_on_a_pty():
    board = Board("v1", speed=20.0, limbs=3)
    server = PtyServer(board)
    board.start()
    port = serial.serial_for_url(server.path, baudrate=9600, timeout=0.02)
    got = bytearray()
    try:
        port.write(P.encode_v1_command(P.V1Command(1, "hello")))
        port.write(P.v1_frame("2 def 0 16 1"))
        want = P.v1_frame("ack 1 1 8 20 3") + P.v1_frame("nack 2 range")
        wait_until(lambda: got.extend(port.read(200)) or want in got, what="hello and nack")
    finally:
        port.close()
        server.close()
        board.close()


# -- the robot description picks the dialect and the limb count ---------------------------------


def test_the_robot_description_gives_the_dialect_and_the_limb_count():
    r3, r4 = load_robot("terresoro3"), load_robot("terresoro4")
    assert default_dialect(r4) == "legacy" and default_dialect(r3) == "v1"
    assert check_dialect(r3, None) == "v1" and check_dialect(r4, "v1") == "v1"
    with pytest.raises(ValueError, match="four-limb sketch and robot terresoro3 has 3 limbs"):
        check_dialect(r3, "legacy")
    cfg = Config()
    cfg.actuator.port = "loop://"
    assert (bridge_config(cfg).limbs, bridge_config(cfg).dialect) == (4, "legacy")
    cfg.robot.kind = "terresoro3"
    # [actuator] dialect not set: the robot's (v1); set to legacy: refused
    b = bridge_config(cfg)
    assert (b.limbs, b.robot, b.dialect) == (3, "terresoro3", "v1")
    cfg.actuator.dialect = "legacy"
    with pytest.raises(ValueError, match="actuator dialect legacy: .*use --dialect v1"):
        bridge_config(cfg)
    cfg.actuator.dialect = "v1"
    b = bridge_config(cfg)
    assert (b.limbs, b.robot, b.dialect) == (3, "terresoro3", "v1")
    with pytest.raises(ValueError, match="robot terresoro3 has 3 limbs: use --dialect v1"):
        BridgeConfig(port="loop://", dialect="legacy", limbs=3, robot="terresoro3")


# -- the bridge -----------------------------------------------------------------------------------


@pytest.fixture
def three_limb():
    board, server, url = serve("v1", "tcp", limbs=3)
    rec = Recorder()
    bridge = bridge_for(url, "v1", rec, limbs=3, robot="terresoro3")
    yield board, bridge, rec
    bridge.close()
    server.close()
    board.close()


@pytest.mark.slow  # a whole tour on the emulated board in real time (make test runs it)
def test_the_bridge_runs_a_whole_three_limb_tour_on_the_emulated_board(three_limb):
    """The 8-state digraph's Euler tour (56 edges, 57 states) as one sequence: chunked to
    the v1 board's 20 states, every edge once, in order, on a board of three limbs."""
    board, bridge, rec = three_limb
    tour = euler_circuit(3, n_states=8)
    assert len(tour) == 57 and is_euler_circuit(tour, n_states=8)
    wait_ready(bridge)
    assert bridge.board_limbs == 3 and bridge.stats()["limb_mismatch"] == ""
    assert any("3 limbs" in e.message for e in rec.events if e.kind == "ready")
    bridge.submit(command("tour1", tour, cycles=1, command_id=7, sequence=True))
    wait_until(lambda: rec.final(7), timeout=60, what="the tour's final status")
    got = rec.of(7)
    assert got[-1].kind == "done" and got[-1].index == 56
    states = [s for s in got if s.kind == "state"]
    assert [s.index for s in states] == list(range(57))
    assert [s.state for s in states] == tour
    limbs = [s for _, s in board.changes]
    assert limbs[-57:] == tour or limbs[-56:] == tour[1:]
    chunks = chunk_sequence(tour, v1_fits)
    assert [len(c) for c in chunks] == [20, 20, 17]
    assert board.received.count(b" def ") == len(chunks)


def test_the_bridge_refuses_a_state_over_8_for_a_three_limb_robot(three_limb):
    board, bridge, rec = three_limb
    wait_ready(bridge)
    sent = len(board.received)
    bridge.submit(command("G", (3, 9, 1), cycles=1, command_id=1))
    bridge.submit(command("tour", [1, 2, 16], cycles=1, command_id=2, sequence=True))
    for cid, state, pos in ((1, 9, 1), (2, 16, 2)):
        final = rec.final(cid)
        assert final is not None and final.kind == "error"
        assert f"state {state} (position {pos}) is not in 1..8" in final.error
        assert "robot terresoro3 has 3 limbs" in final.error
    time.sleep(0.05)
    assert b" def " not in board.received[sent:]  # nothing of them reached the board


@pytest.mark.parametrize(("board_limbs", "robot_limbs"), [(3, 4), (4, 3)])
def test_a_board_of_other_limbs_than_the_robots_is_reported(board_limbs, robot_limbs):
    board, server, url = serve("v1", "tcp", limbs=board_limbs)
    rec = Recorder()
    robot = f"terresoro{robot_limbs}"
    bridge = bridge_for(url, "v1", rec, limbs=robot_limbs, robot=robot)
    try:
        wait_until(lambda: "limb_mismatch" in rec.event_kinds(), what="a limb_mismatch event")
        ev = next(e for e in rec.events if e.kind == "limb_mismatch")
        assert ev.level == "error"
        assert f"has {board_limbs} limbs but robot {robot} has {robot_limbs}" in ev.message
        assert ev.data == {"board_limbs": board_limbs, "robot_limbs": robot_limbs}
        assert not bridge.ready and bridge.board_limbs == board_limbs
        bridge.submit(command("G", (3, 5, 1), cycles=1, command_id=1))
        assert rec.final(1).kind == "error" and "limbs but robot" in rec.final(1).error
        assert b" def " not in board.received and b" cfg " not in board.received
        # The board reflashed with the robot's count: its boot hello clears the mismatch.
        board.limb_count = robot_limbs
        board.reset()
        wait_ready(bridge)
        assert bridge.stats()["limb_mismatch"] == ""
    finally:
        bridge.close()
        server.close()
        board.close()


def test_the_emulator_agent_logs_limb_lines_of_n_bits(capsys):
    from agents.actuator.agent import EmulatorAgent, EmulatorOptions

    for limbs, bits in ((3, "100"), (4, "0100")):
        opts = EmulatorOptions(dialect="v1", limbs=limbs, log_limbs=True, pty=True)
        agent = EmulatorAgent(Config(), opts)
        agent._on_limbs(5, 10)
        assert capsys.readouterr().out.startswith(f"limbs  5 {bits} at 10 ms, wall ")
        assert agent.status()["limb_count"] == limbs
