"""The v1 firmware: built with avr-gcc, run in simavr, talked to over its pty.

The same byte-level scenario runs against the compiled sketch and against the Python
emulator (so the two agree), then the real bridge drives the simulated board. Skips with
a clear message where the AVR tools are missing; fails instead when CI=true.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import threading
import time
from pathlib import Path

import pytest
import serial
from support import IN_CI, ROOT, wait_until
from support.actuator import Recorder, bridge_for, command, wait_ready

from agents.actuator import protocol as P
from agents.actuator.emulator import Board, PtyServer

ARDUINO = Path("/usr/share/arduino/hardware/arduino/avr/cores/arduino")
NEEDED = {
    "avr-gcc (gcc-avr)": lambda: shutil.which("avr-gcc"),
    "avr-libc": lambda: Path("/usr/lib/avr/include/avr/io.h").is_file(),
    "arduino-core-avr": lambda: (ARDUINO / "Arduino.h").is_file(),
    "make": lambda: shutil.which("make"),
    "a C compiler (cc)": lambda: shutil.which("cc") or shutil.which("gcc"),
    "libsimavr-dev": lambda: Path("/usr/include/simavr/sim_avr.h").is_file(),
    "libsimavrparts (uart_pty)": lambda: Path("/usr/include/simavr/parts/uart_pty.h").is_file(),
}


def _require_tools():
    missing = [name for name, ok in NEEDED.items() if not ok()]
    if missing:
        msg = (
            "firmware tests need " + ", ".join(missing) + " (apt-get install "
            "--no-install-recommends gcc-avr avr-libc arduino-core-avr simavr libsimavr-dev "
            "libsimavrparts1)"
        )
        if IN_CI:
            pytest.fail(msg)
        pytest.skip(msg)


def _make_firmware(out: Path, limbs: int | None = None) -> Path:
    """Build the sketch into ``out`` (``LIMBS=limbs`` when given); its elf."""
    argv = ["make", "-s", "-j2", "-C", str(ROOT / "firmware"), f"BUILD={out}"]
    if limbs is not None:
        argv.append(f"LIMBS={limbs}")
    r = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, f"firmware build failed:\n{r.stdout}\n{r.stderr}"
    assert "warning" not in r.stderr.lower(), r.stderr
    return out / "terresoro.elf"


@pytest.fixture(scope="module")
def build(tmp_path_factory):
    """(firmware elf, harness executable), built once for this module."""
    _require_tools()
    out = tmp_path_factory.mktemp("fw")
    _make_firmware(out)
    harness = out / "harness"
    cc = shutil.which("cc") or shutil.which("gcc")
    r = subprocess.run(
        [
            cc,
            "-O2",
            "-o",
            str(harness),
            str(ROOT / "tests/simavr/harness.c"),
            "-I/usr/include/simavr",
            "-I/usr/include/simavr/parts",
            "-lsimavr",
            "-lsimavrparts",
            "-lpthread",
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert r.returncode == 0, f"harness build failed:\n{r.stderr}"
    return out / "terresoro.elf", harness


@pytest.fixture(scope="module")
def build3(build, tmp_path_factory):
    """(three-limb firmware elf, harness): the sketch built with TERRESORO_LIMBS=3."""
    return _make_firmware(tmp_path_factory.mktemp("fw3"), limbs=3), build[1]


def _limb_pins(n: int) -> tuple[dict[str, int], dict[str, int]]:
    """simavr port pins of the IN1 (spool) and IN2 pins of limbs 0..n-1 (Arduino pins 2k+2,
    2k+3: pins 0..7 are port D, 8..13 port B)."""

    def name(pin: int) -> str:
        return f"D{pin}" if pin < 8 else f"B{pin - 8}"

    return (
        {name(2 + 2 * k): k for k in range(n)},
        {name(3 + 2 * k): k for k in range(n)},
    )


class SimBoard:
    """The compiled firmware running in simavr; ``limbs`` follows the H-bridge pins of its
    ``n`` limbs (``others`` counts level changes of the pins of limbs it does not have)."""

    def __init__(self, elf: Path, harness: Path, n: int = 4):
        self.proc = subprocess.Popen(
            [str(harness), str(elf)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            cwd=elf.parent,
        )
        self.path = None
        self.lines: list[str] = []
        deadline = time.monotonic() + 20
        while self.path is None:
            line = self.proc.stdout.readline()
            if not line or time.monotonic() > deadline:
                self.close()
                pytest.fail(f"simavr harness did not print its pty: {self.lines}")
            self.lines.append(line)
            m = re.match(r"PTY (/dev/\S+)", line)
            if m:
                self.path = m.group(1)
        self.n = n
        self.in1_pins, self.in2_pins = _limb_pins(n)
        spare1, spare2 = _limb_pins(6)
        self.spare = (set(spare1) | set(spare2)) - set(self.in1_pins) - set(self.in2_pins)
        self.others = 0
        self.in1 = [0] * n
        self.in2 = [0] * n
        # (time.monotonic() when read, state, simulated µs): the simulated time is the
        # firmware's own clock; the read time lags it when the machine is loaded.
        self.changes: list[tuple[float, int, int]] = []
        self.pulses = 0  # unspool pulses seen (IN2 high)
        self._cond = threading.Condition()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _state(self) -> int:
        v = 0
        for b in self.in1:
            v = (v << 1) | b
        return 1 + v

    @property
    def limbs(self) -> int:
        with self._cond:
            return self._state()

    def _read(self) -> None:
        for line in self.proc.stdout:
            parts = line.split()
            if len(parts) != 4 or parts[0] != "PIN":
                continue
            pin, level, sim_us = parts[1], int(parts[2]), int(parts[3])
            with self._cond:
                if pin in self.in1_pins:
                    self.in1[self.in1_pins[pin]] = level
                elif pin in self.in2_pins:
                    self.in2[self.in2_pins[pin]] = level
                    self.pulses += level
                else:
                    self.others += pin in self.spare and level
                    continue
                self.changes.append((time.monotonic(), self._state(), sim_us))
                self._cond.notify_all()

    def wait_for_limbs(self, state: int, timeout: float = 5.0) -> float | None:
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                if self.changes and self.changes[-1][1] == state:
                    return self.changes[-1][0]
                left = deadline - time.monotonic()
                if left <= 0:
                    return None
                self._cond.wait(left)

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait(timeout=10)


@pytest.fixture
def simboard(build):
    b = SimBoard(*build)
    yield b
    b.close()


@pytest.fixture
def emuboard():
    board = Board("v1", speed=1.0)
    server = PtyServer(board)
    board.start()
    board.path = server.path
    yield board
    server.close()
    board.close()


class Host:
    """A raw v1 host over a serial port: send a command, read the board's lines."""

    def __init__(self, path: str):
        self.ser = serial.serial_for_url(path, baudrate=9600, timeout=0.02)
        self.dec = P.V1Decoder()
        self.items: list = []

    def send(self, cid: int, verb: str, *args: int) -> None:
        self.ser.write(P.encode_v1_command(P.V1Command(cid, verb, args)))

    def expect(self, pred, timeout: float = 10.0, what: str = ""):
        deadline = time.monotonic() + timeout
        while True:
            for i, it in enumerate(self.items):
                if pred(it):
                    del self.items[i]
                    return it
            if time.monotonic() > deadline:
                pytest.fail(f"no {what or pred} within {timeout}s; got {self.items}")
            self.items += [x for x in self.dec.feed(self.ser.read(256)) if isinstance(x, P.V1Reply)]

    def reply(self, verb, cid, timeout=10.0):
        return self.expect(lambda r: r.verb == verb and r.id == cid, timeout, f"{verb} {cid}")

    def close(self) -> None:
        self.ser.close()


def v1_scenario(path: str, board) -> None:
    """hello, cfg, define, run two cycles, stop mid-cycle, refusals, heartbeat loss."""
    host = Host(path)
    try:
        host.send(1, "hello")
        ack = host.reply("ack", 1)
        assert ack.args == (P.V1_VERSION, P.V1_SLOTS, P.V1_MAX_STATES)
        host.send(2, "cfg", 100, 20, 2000)
        host.reply("ack", 2)
        host.send(3, "def", 0, 3, 15, 1)
        host.reply("ack", 3)
        host.send(4, "run", 0, 2)
        host.reply("ack", 4)
        seen = []
        while True:
            r = host.expect(lambda r: r.id == 4 and r.verb in ("st", "cyc", "done"))
            seen.append(r)
            if r.verb == "done":
                break
        assert [r.verb for r in seen] == ["st"] * 3 + ["cyc"] + ["st"] * 3 + ["cyc", "done"]
        sts = [r for r in seen if r.verb == "st"]
        assert [r.args[1] for r in sts] == [3, 15, 1, 3, 15, 1]
        assert [r.args[0] for r in sts] == [0, 0, 0, 1, 1, 1]
        steps = [b.args[2] - a.args[2] for a, b in zip(sts, sts[1:], strict=False)]
        # On the board's own clock; only the lower bound is strict (a loaded machine delays).
        assert all(95 <= s <= 300 for s in steps), f"transition times {steps} ms (cfg 100)"
        assert seen[-1].args[0] == 2
        # stop relaxes everything mid-cycle
        host.send(5, "def", 1, 16, 7, 5, 11, 14)
        host.reply("ack", 5)
        host.send(6, "run", 1, 50, 400)
        host.reply("ack", 6)
        last_st = host.expect(lambda r: r.verb == "st" and r.id == 6 and r.args[1] == 7)
        host.send(7, "stop")
        host.reply("ack", 7)
        while True:
            r = host.expect(lambda r: r.id == 6, what="run 6 lines")
            if r.verb == "stopped":
                break
            if r.verb == "st" and r.args[2] > last_st.args[2]:
                last_st = r
        # Gait B curls a limb in every state, so any stop cuts a cycle: it came at once,
        # inside the state (400 ms), not at the cycle's end.
        assert r.text == "stop" and r.args[0] < 50
        assert r.args[1] - last_st.args[2] < 400
        assert board.wait_for_limbs(1, timeout=10) is not None
        # refusals name their reason
        host.send(8, "run", 5, 1)
        assert host.reply("nack", 8).text == "slot"
        host.ser.write(b"9 hb*00\n")
        assert host.reply("nack", 0).text == "checksum"
        host.ser.write(b"1" * 100 + b"\n")
        assert host.reply("nack", 0).text == "toolong"
        host.ser.write(P.v1_frame("10 fly"))
        assert host.reply("nack", 10).text == "verb"
        host.ser.write(P.v1_frame("11 run 0 1 5"))
        assert host.reply("nack", 11).text == "range"
        host.send(12, "run", 0, 1000)
        host.reply("ack", 12)
        host.send(13, "run", 0, 1)
        assert host.reply("nack", 13).text == "busy"
        host.send(14, "stop")
        host.reply("stopped", 12)
        # heartbeat loss: nothing for 300 ms -> all limbs relaxed, reported
        host.send(15, "cfg", 100, 20, 300)
        host.reply("ack", 15)
        host.send(16, "run", 1, 1000)
        host.reply("ack", 16)
        first = host.expect(lambda r: r.verb == "st" and r.id == 16, what="run 16 started")
        # Generous wall-clock timeout: simavr slows down on a loaded machine; its millis()
        # is what must show the 300 ms.
        lost = host.reply("stopped", 16, timeout=20)
        assert lost.text == "heartbeat"
        waited = lost.args[1] - first.args[2]
        assert 300 <= waited <= 600, f"relaxed {waited} ms after the last command (cfg 300)"
        assert board.wait_for_limbs(1, timeout=10) is not None
    finally:
        host.close()


def test_v1_scenario_on_the_python_emulator(emuboard):
    v1_scenario(emuboard.path, emuboard)


def test_v1_scenario_on_the_compiled_firmware_in_simavr(simboard):
    v1_scenario(simboard.path, simboard)
    assert simboard.pulses > 0, "the sketch never drove an unspool pulse"


def test_firmware_bounds_its_input(simboard):
    # Long lines, binary noise and NUL bytes: the board refuses them and keeps working.
    host = Host(simboard.path)
    try:
        for junk in (b"\x00" * 200 + b"\n", bytes(range(256)) + b"\n", b"9" * 300 + b"\n"):
            host.ser.write(junk)
            host.expect(lambda r: r.verb == "nack", what="a refusal")
        host.send(1, "hello")
        assert host.reply("ack", 1).args[0] == P.V1_VERSION
    finally:
        host.close()


def test_bridge_drives_the_simulated_board(simboard):
    rec = Recorder()
    bridge = bridge_for(simboard.path, "v1", rec, speed=1.0, state_duration=0.1, reply_timeout=8.0)
    try:
        wait_ready(bridge, timeout=15)
        bridge.submit(command("G", (3, 15, 1), cycles=2, command_id=1, state_duration=0.1))
        wait_until(lambda: rec.final(1), timeout=20, what="two cycles on the firmware")
        assert rec.kinds(1) == ["accepted"] + (["state"] * 3 + ["cycle"]) * 2 + ["done"]
        assert [s.state for s in rec.of(1) if s.kind == "state"] == [3, 15, 1, 3, 15, 1]
        # estop mid-cycle: every limb relaxed at once
        bridge.submit(command("B", (16, 7, 5, 11, 14), cycles=50, command_id=2))
        assert simboard.wait_for_limbs(16, timeout=10) is not None
        t0 = time.monotonic()
        bridge.estop("test")
        t1 = simboard.wait_for_limbs(1, timeout=10)
        assert t1 is not None, "the firmware never relaxed"
        latency = (t1 - t0) * 1000
        print(f"v1 estop on the simulated firmware: relaxed {latency:.1f} ms after estop()")
        # 11 bytes at 9600 baud alone take 11.5 ms; the rest is simavr and the pipe. The
        # 50 ms spec is asserted on the emulator (test_actuator_bridge); simavr slows down
        # when the machine is loaded, so here the bound is loose and the figure printed.
        assert latency < 500, f"estop took {latency:.1f} ms"
        wait_until(lambda: rec.final(2), what="stopped status")
        assert rec.final(2).kind == "stopped"
    finally:
        bridge.close()


def test_bridge_reports_the_firmware_heartbeat_loss(simboard):
    rec = Recorder()
    # The board wants a heartbeat every 0.3 s; this bridge beats every 5 s.
    bridge = bridge_for(
        simboard.path,
        "v1",
        rec,
        speed=1.0,
        state_duration=0.1,
        heartbeat_interval=5.0,
        heartbeat_timeout=0.3,
        reply_timeout=8.0,
    )
    try:
        wait_ready(bridge, timeout=15)
        bridge.submit(command("B", (16, 7, 5, 11, 14), cycles=50, command_id=1, state_duration=0.1))
        wait_until(lambda: rec.final(1), timeout=20, what="heartbeat loss")
        assert rec.final(1).kind == "error" and "heartbeat" in rec.final(1).error
        assert simboard.wait_for_limbs(1, timeout=10) is not None
    finally:
        bridge.close()


def test_ci_installs_the_firmware_tools():
    text = (ROOT / ".ci/run").read_text()
    for pkg in ("gcc-avr", "avr-libc", "arduino-core-avr", "simavr", "libsimavr-dev"):
        assert pkg in text
    assert text.strip().splitlines()[-1].strip() == "make test"
    assert os.access(ROOT / ".ci/run", os.X_OK)


def test_bridge_runs_a_long_sequence_on_the_firmware(simboard):
    """A sequence longer than a v1 slot (60 states of a tour, 3 chunks): the firmware's limbs
    go through exactly those states, each transition once, nothing between the chunks."""
    from agents.gaits.euler import euler_circuit

    seq = euler_circuit(2)[:60]
    rec = Recorder()
    bridge = bridge_for(simboard.path, "v1", rec, speed=1.0, state_duration=0.05, reply_timeout=8.0)
    try:
        wait_ready(bridge, timeout=15)
        n0 = len(simboard.changes)
        bridge.submit(
            command("tour", seq, cycles=1, command_id=5, sequence=True, state_duration=0.05)
        )
        wait_until(lambda: rec.final(5), timeout=40, what="the sequence on the firmware")
        assert rec.final(5).kind == "done"
        assert [s.index for s in rec.of(5) if s.kind == "state"] == list(range(60))
        # Pins change one by one: the limb states held for more than 20 ms of the 50, on the
        # firmware's clock (the simulated one: lines are read late and in bursts under load).
        ch = [(us, s) for _, s, us in simboard.changes[n0:]] + [(float("inf"), 0)]
        held = [s for (t, s), (t2, _) in zip(ch, ch[1:], strict=False) if t2 - t > 20_000]
        held = [s for k, s in enumerate(held) if k == 0 or held[k - 1] != s]
        assert held[-60:] == seq or held[-59:] == seq[1:]  # the first may be the resting one
    finally:
        bridge.close()


# -- the sketch built for three limbs (-DTERRESORO_LIMBS=3) ------------------------------------


@pytest.fixture
def simboard3(build3):
    b = SimBoard(*build3, n=3)
    yield b
    b.close()


@pytest.fixture
def emuboard3():
    board = Board("v1", speed=1.0, limbs=3)
    server = PtyServer(board)
    board.start()
    board.path = server.path
    yield board
    server.close()
    board.close()


def three_limb_scenario(path: str, board) -> None:
    """hello says 3 limbs; a state over 8 is refused; a gait over the three limbs runs."""
    host = Host(path)
    try:
        host.send(1, "hello")
        assert host.reply("ack", 1).args == (P.V1_VERSION, P.V1_SLOTS, P.V1_MAX_STATES, 3)
        host.send(2, "cfg", 100, 20, 2000)
        host.reply("ack", 2)
        host.ser.write(P.v1_frame("3 def 0 8 9 1"))
        assert host.reply("nack", 3).text == "range"
        host.ser.write(P.v1_frame("4 def 0 16"))
        assert host.reply("nack", 4).text == "range"
        # 8 = 111, 5 = 100, 3 = 010, 2 = 001: every limb curls, each alone once
        host.send(5, "def", 0, 8, 5, 3, 2, 1)
        host.reply("ack", 5)
        host.send(6, "run", 0, 1)
        host.reply("ack", 6)
        seen = []
        while True:
            r = host.expect(lambda r: r.id == 6 and r.verb in ("st", "cyc", "done"))
            seen.append(r)
            if r.verb == "done":
                break
        assert [r.args[1] for r in seen if r.verb == "st"] == [8, 5, 3, 2, 1]
        assert board.wait_for_limbs(1, timeout=10) is not None
    finally:
        host.close()


def test_three_limb_scenario_on_the_python_emulator(emuboard3):
    three_limb_scenario(emuboard3.path, emuboard3)
    assert [s for _, s in emuboard3.changes][-5:] == [8, 5, 3, 2, 1]


def test_three_limb_firmware_in_simavr_says_its_limbs_and_drives_three(simboard3):
    three_limb_scenario(simboard3.path, simboard3)
    # The pins of limbs 1..3 went through the states (a state's pins change one by one:
    # keep the states held for more than 20 ms of the 100, on the firmware's clock).
    ch = [(us, s) for _, s, us in simboard3.changes] + [(float("inf"), 0)]
    held = [s for (t, s), (t2, _) in zip(ch, ch[1:], strict=False) if t2 - t > 20_000]
    held = [s for k, s in enumerate(held) if k == 0 or held[k - 1] != s]
    assert held[-6:] == [1, 8, 5, 3, 2, 1], held
    assert simboard3.pulses > 0, "the sketch never drove an unspool pulse"
    assert simboard3.others == 0, "the three-limb build drove a fourth limb's pins"


def test_bridge_runs_a_three_limb_tour_on_the_firmware(simboard3):
    """The 8-state digraph's whole Euler tour (57 states, 3 chunks of a v1 slot) on the
    three-limb sketch: its limbs go through exactly the tour."""
    from agents.gaits.euler import euler_circuit

    tour = euler_circuit(2, n_states=8)
    rec = Recorder()
    bridge = bridge_for(
        simboard3.path,
        "v1",
        rec,
        speed=1.0,
        state_duration=0.05,
        reply_timeout=8.0,
        limbs=3,
        robot="terresoro3",
    )
    try:
        wait_ready(bridge, timeout=15)
        assert bridge.board_limbs == 3
        n0 = len(simboard3.changes)
        bridge.submit(
            command("tour", tour, cycles=1, command_id=5, sequence=True, state_duration=0.05)
        )
        wait_until(lambda: rec.final(5), timeout=40, what="the tour on the firmware")
        assert rec.final(5).kind == "done"
        assert [s.index for s in rec.of(5) if s.kind == "state"] == list(range(57))
        ch = [(us, s) for _, s, us in simboard3.changes[n0:]] + [(float("inf"), 0)]
        held = [s for (t, s), (t2, _) in zip(ch, ch[1:], strict=False) if t2 - t > 20_000]
        held = [s for k, s in enumerate(held) if k == 0 or held[k - 1] != s]
        assert held[-57:] == tour or held[-56:] == tour[1:]
        assert simboard3.others == 0
    finally:
        bridge.close()


@pytest.mark.parametrize("board_limbs", [3, 4])
def test_bridge_reports_a_firmware_of_other_limbs(board_limbs, build, build3):
    """A four-limb robot's bridge on the three-limb sketch, and a three-limb robot's on the
    four-limb sketch: a limb_mismatch event, nothing driven, commands refused."""
    board = SimBoard(*(build3 if board_limbs == 3 else build), n=board_limbs)
    robot_limbs = 7 - board_limbs
    rec = Recorder()
    bridge = bridge_for(
        board.path,
        "v1",
        rec,
        speed=1.0,
        reply_timeout=8.0,
        limbs=robot_limbs,
        robot=f"terresoro{robot_limbs}",
    )
    try:
        wait_until(lambda: "limb_mismatch" in rec.event_kinds(), timeout=15, what="mismatch")
        ev = next(e for e in rec.events if e.kind == "limb_mismatch")
        assert f"has {board_limbs} limbs but robot terresoro{robot_limbs}" in ev.message
        bridge.submit(command("G", (3, 5, 1), cycles=1, command_id=1))
        assert rec.final(1).kind == "error" and "limbs but robot" in rec.final(1).error
        assert not bridge.ready
        assert {s for _, s, _ in board.changes} <= {1}  # setup()'s pins low, nothing else
    finally:
        bridge.close()
        board.close()
