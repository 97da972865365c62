"""The bus across real processes through a real `terresoro router` on loopback."""

import json
import queue
import signal
import subprocess
import sys
import threading
import time

import msgpack
import pytest
from support import ROOT, RouterProcess, free_port, stop_processes, terresoro_cmd, wait_until

from common.bus import Bus, BusConfig, BusError
from common.messages import Pose

PEER = [sys.executable, str(ROOT / "tests" / "support" / "bus_peer.py")]


class Proc:
    """A child process whose stdout and stderr lines are collected by threads."""

    def __init__(self, cmd):
        self.p = subprocess.Popen(
            cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        self.out: queue.Queue = queue.Queue()
        self.lines: list[str] = []
        self.err: list[str] = []
        threading.Thread(target=self._pump, args=(self.p.stdout, self.out), daemon=True).start()
        threading.Thread(target=self._pump_err, daemon=True).start()

    @staticmethod
    def _pump(stream, q):
        for line in stream:
            q.put(line.rstrip("\n"))

    def _pump_err(self):
        for line in self.p.stderr:
            self.err.append(line.rstrip("\n"))

    def collect(self):
        while True:
            try:
                self.lines.append(self.out.get_nowait())
            except queue.Empty:
                return self.lines

    def wait_line(self, pred, timeout=15, what="a line"):
        return wait_until(
            lambda: next((ln for ln in self.collect() if pred(ln)), None),
            timeout=timeout,
            what=f"{what} (stderr: {self.err[-3:]})",
        )

    def stop(self, sig=signal.SIGTERM):
        return stop_processes([self.p], sig)[0]


@pytest.fixture
def procs():
    started: list[Proc] = []

    def start(cmd):
        pr = Proc(cmd)
        started.append(pr)
        return pr

    yield start
    for pr in started:
        pr.stop(signal.SIGKILL)


def test_three_processes_and_a_plain_script(router, procs):
    ep = router.endpoint
    ours = procs(PEER + [ep, "subscribe", "5"])
    plain = procs(PEER + [ep, "plain-subscribe", "5"])
    ours.wait_line(lambda s: s == "ready", what="our subscriber ready")
    plain.wait_line(lambda s: s == "ready", what="plain subscriber ready")
    pub = procs(PEER + [ep, "publish-forever"])
    for sub in (ours, plain):
        wait_until(lambda s=sub: s.p.poll() == 0, timeout=30, what="5 poses received")
        got = [json.loads(x) for x in sub.collect() if x.startswith("{")]
        assert len(got) == 5
        seqs = [g["seq"] for g in got]
        # Decoded, numbered by the publisher, in order.
        assert seqs == sorted(seqs) and all(s >= 0 for s in seqs)
        assert all(g["x"] == float(g["seq"]) for g in got)
    assert pub.stop() == 0  # SIGTERM: clean exit


def test_liveliness_agent_killed_disappears(router, procs):
    agent = procs(PEER + [router.endpoint, "alive", "testagent"])
    agent.wait_line(lambda s: s == "ready", what="agent ready")

    def listed():
        out = subprocess.run(
            terresoro_cmd("agents", "--json", "--connect", router.endpoint, "--timeout", "0.5"),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert out.returncode == 0, out.stderr
        return [json.loads(x) for x in out.stdout.splitlines()]

    entries = wait_until(
        lambda: [a for a in listed() if a["agent"] == "testagent"], what="agent listed"
    )
    assert entries[0]["robot"] == "r1" and entries[0]["pid"] == agent.p.pid
    assert entries[0]["host"]
    agent.stop(signal.SIGKILL)
    wait_until(
        lambda: not [a for a in listed() if a["agent"] == "testagent"],
        timeout=20,
        what="killed agent gone",
    )


def test_sigterm_closes_cleanly_and_withdraws_token(bus_config, procs):
    seen = []
    with Bus(bus_config) as bus:
        bus.watch_alive("cleanagent", seen.append)
        agent = procs(PEER + [bus_config.connect[0], "alive", "cleanagent"])
        wait_until(lambda: True in seen, what="agent alive")
        assert agent.stop(signal.SIGTERM) == 0
        assert "closed" in agent.collect()
        wait_until(lambda: seen[-1] is False, what="agent gone after SIGTERM")


def test_router_restart_subscriber_resumes(procs):
    router = RouterProcess().start()
    try:
        with Bus(BusConfig(connect=[router.endpoint])) as bus:
            sub = bus.subscribe("pose", queue=100000)
            pub = procs(PEER + [router.endpoint, "publish-forever"])
            wait_until(lambda: sub.get(timeout=0.1), what="poses before restart")
            router.kill()
            router.proc = None
            router.start()  # same port
            sub.drain()
            before = sub.received
            # The same subscription object receives again: nothing was re-created.
            wait_until(lambda: sub.received > before + 5, timeout=30, what="poses after restart")
            pub.stop()
    finally:
        router.stop()


def test_echo_reports_garbage_and_survives(router, procs):
    echo = procs(terresoro_cmd("echo", "--connect", router.endpoint))
    with Bus(BusConfig(connect=[router.endpoint])) as bus:
        raw = bus.publisher("pose")
        good = Pose(x=4.5, y=1.0, theta=0.0)

        def round_trip():
            raw.put_bytes(b"\x93garbage\xff")
            raw.put(good)
            return any('"x": 4.5' in ln for ln in echo.collect()) and echo.err

        wait_until(round_trip, timeout=20, what="echo output")
    assert any("terresoro/r1/pose" in e and "malformed" in e for e in echo.err)
    assert echo.p.poll() is None  # still running


def test_pub_validates_against_key_type(router):
    out = subprocess.run(
        terresoro_cmd("pub", "--connect", router.endpoint, "goal", '{"x": 1, "y": "far"}'),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 2
    assert "field 'y'" in out.stderr and "terresoro/r1/goal" in out.stderr


def test_pub_reaches_a_subscriber(bus_config):
    with Bus(bus_config) as bus:
        sub = bus.subscribe("goal")
        out = subprocess.run(
            terresoro_cmd(
                "pub", "--connect", bus_config.connect[0], "goal", '{"x": 1.5, "y": 0.5}'
            ),
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=30,
        )
        assert out.returncode == 0, out.stderr
        msg = sub.get(timeout=10)
    assert msg is not None and (msg.x, msg.y, msg.radius) == (1.5, 0.5, 0.05)


def test_no_router_error_says_what_to_do():
    port = free_port()
    with pytest.raises(BusError) as e:
        Bus(BusConfig(connect=[f"tcp/127.0.0.1:{port}"]))
    text = str(e.value)
    assert f"tcp/127.0.0.1:{port}" in text and "terresoro router" in text and "--wait" in text
    out = subprocess.run(
        terresoro_cmd("echo", "--connect", f"tcp/127.0.0.1:{port}"),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=30,
    )
    assert out.returncode == 2 and "terresoro router" in out.stderr
    assert ".rs:" not in out.stderr  # no Rust source locations in a user-facing error


def test_wait_flag_waits_for_router(procs):
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    sub = procs(PEER + [ep, "subscribe", "1", "--wait"])
    router = RouterProcess(port).start()
    try:
        sub.wait_line(lambda s: s == "ready", timeout=30, what="subscriber connected")
        with Bus(BusConfig(connect=[ep])) as bus:
            pub = bus.publisher("pose")
            wait_until(
                lambda: pub.put(Pose(x=1.0, y=0.0, theta=0.0)) and sub.p.poll() == 0,
                timeout=30,
                what="pose received by the waiting subscriber",
            )
    finally:
        router.stop()


def test_slow_callback_never_blocks_and_counts_drops(bus_config):
    release = threading.Event()
    got = []

    def slow(msg):
        release.wait(10)
        got.append(msg)

    with Bus(bus_config) as a, Bus(bus_config) as b:
        sub = b.subscribe("pose", slow, queue=1)  # keep newest
        witness = b.subscribe("pose", queue=1000)  # same session: sees what reaches `sub`
        pub = a.publisher("pose")
        wait_until(
            lambda: pub.put(Pose(x=0.0, y=0.0, theta=0.0)) and sub.received >= 1,
            what="first pose",
        )
        # The callback is blocked; publishing goes on regardless (nothing waits on it).
        for i in range(200):
            pub.put(Pose(x=float(i + 1), y=0.0, theta=0.0))
        wait_until(lambda: witness.received >= 201, what="all poses reached the session")
        release.set()
        wait_until(lambda: got and got[-1].x == 200.0, what="newest pose delivered")
        # The poses the ring dropped in between show up as a gap in seq numbers.
        assert sub.dropped > 0
        assert len(got) <= 3


def test_malformed_counted_on_typed_subscription(bus_config):
    errors = []
    with Bus(bus_config) as a, Bus(bus_config) as b:
        sub = b.subscribe("estop", on_error=errors.append)
        raw = a.publisher("estop")
        wait_until(
            lambda: raw.put_bytes(msgpack.packb({"active": True})) or sub.malformed >= 1,
            what="malformed estop counted",
        )
    assert "reason" in str(errors[0]) and "missing" in str(errors[0])


def test_peer_mode_without_router():
    port = free_port()
    ep = f"tcp/127.0.0.1:{port}"
    with Bus(BusConfig(mode="peer", connect=[], listen=[ep])) as a:
        with Bus(BusConfig(mode="peer", connect=[ep])) as b:
            sub = b.subscribe("pose")
            pub = a.publisher("pose")
            wait_until(
                lambda: pub.put(Pose(x=2.0, y=0.0, theta=0.0)) and sub.get(timeout=0.05),
                what="pose peer to peer",
            )


def test_every_session_gets_the_fault_settings(tmp_path):
    """What keeps a vanished host from stalling the others and brings it back soon (README,
    "Faults"): our Zenoh runtime, wait_before_close and connect retry, unless the user set
    their own or asked for Zenoh's stock settings (TERRESORO_ZENOH_STOCK=1, the benchmark's
    baseline)."""
    import os

    from common.zenoh_session import CONNECT_RETRY, WAIT_BEFORE_CLOSE_US, ZENOH_RUNTIME

    show = (
        "import os, sys; from common.zenoh_session import BusConfig, zenoh_config; "
        "c = zenoh_config(BusConfig(zenoh_config=sys.argv[1])); "
        "print(os.environ.get('ZENOH_RUNTIME')); "
        "print(c.get_json('transport/link/tx/queue/congestion_control/block/wait_before_close')); "
        "print(c.get_json('connect/retry'))"
    )
    mine = tmp_path / "zenoh.json5"
    mine.write_text("{connect: {retry: {period_init_ms: 3000, period_max_ms: 3000}}}")

    def run(config: str = "", **env: str) -> list[str]:
        e = {
            k: v
            for k, v in os.environ.items()
            if k not in ("ZENOH_RUNTIME", "TERRESORO_ZENOH_STOCK")
        }
        e.update(env)
        r = subprocess.run(
            [sys.executable, "-c", show, config], cwd=ROOT, env=e, capture_output=True, text=True
        )
        assert r.returncode == 0, r.stderr
        return r.stdout.splitlines()

    runtime, wait, retry = run()
    assert (runtime, wait, json.loads(retry)) == (
        ZENOH_RUNTIME,
        str(WAIT_BEFORE_CLOSE_US),
        CONNECT_RETRY,
    )
    assert run(ZENOH_RUNTIME="(rx: (worker_threads: 8))")[0] == "(rx: (worker_threads: 8))"
    assert json.loads(run(str(mine))[2])["period_init_ms"] == 3000  # the user's file wins
    assert run(TERRESORO_ZENOH_STOCK="1") == ["None", "5000000", "null"]


def test_closing_a_bus_lets_callbacks_in_flight_publish(bus_config):
    """Bus.close() closes subscriptions before publishers: a callback still finishing its
    sample publishes (as the planner's handlers do) instead of failing on an undeclared
    publisher, which printed a traceback at every Ctrl-C."""
    from common.messages import Estop, Event

    failures: list[Exception] = []
    with Bus(bus_config) as sender:
        receiver = Bus(bus_config)

        def echo(ev: Event) -> None:
            time.sleep(0.002)  # a handler with some work in it
            try:
                receiver.publish(Estop(active=False, reason=ev.message))  # declared lazily
            except Exception as e:
                failures.append(e)

        sub = receiver.subscribe("events", echo)
        pub = sender.publisher("events")
        wait_until(lambda: pub.matching, what="receiver subscribed")
        for i in range(300):
            pub.put(Event(kind="probe", message=str(i)))
        wait_until(lambda: sub.received > 20, what="samples arriving")
        receiver.close()
    assert sub.received > 20 and not failures, failures[:1]
