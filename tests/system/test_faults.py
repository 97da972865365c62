"""Faults across a real network: hosts as network namespaces (tests/support/netlab.py), every host
running `terresoro up` of one deployment file, the closed loop on the simulator.

One run, faults in sequence, each timed from the fault to the robot stopped and from the
recovery to the robot moving again (the emulated board's limb changes, wall-stamped on the
robot host), printed as a table; beside it, the longest silence each healthy host heard from
each other healthy host during the fault and the :data:`WATCH` seconds after its recovery (a
window that never reaches into the next fault: the next one waits for it to close).
"""

from __future__ import annotations

import dataclasses
import json
import math
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pytest
from support import ROOT, limb_changes
from support.netlab import NetLab, Proc, unavailable

WHY = unavailable()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(bool(WHY), reason=f"no netns: {WHY}")]

SPEED = 6.0  # sim and board clocks; a legacy state is 0.45 / SPEED s of wall time
STATE = 0.45 / SPEED
HOSTS = ["router", "vision", "desktop", "robot", "logger"]
WATCH = 3.0  # s after a recovery that still count as the fault's (and the next one waits)
# What each host's probe listens to, and the host each topic comes from: the beats
# (tests/support/netlab_beat.py) are the bus alone, the others the agents' own traffic.
SOURCE = {
    "beat/vision": "vision",
    "beat/desktop": "desktop",
    "pose": "vision",
    "supervisor/status": "desktop",
    "gait/status": "robot",
}
LISTENS = {
    "desktop": ["pose", "supervisor/status", "gait/status", "beat/vision"],
    "vision": ["supervisor/status", "beat/desktop"],
    "robot": ["supervisor/status", "beat/desktop", "beat/vision"],
    "logger": ["supervisor/status", "beat/desktop", "beat/vision"],
}


def deployment(lab: NetLab, out: Path, world: str) -> Path:
    a = lab.addr
    speed = f"{SPEED:g}"
    text = f"""
robot = "r1"
log_dir = "logs"
[hosts.router]
address = "{a["router"]}"
router = true
[hosts.vision]
address = "{a["vision"]}"
router = true  # the vision site's own router: frames stay on this host
[hosts.vision.agents.sim]
args = ["--world", "{world}", "--speed", "{speed}", "--seed", "1", "--publish-world"]
[hosts.vision.agents.camera]
args = ["--source", "bus"]
[hosts.desktop]
address = "{a["desktop"]}"
connect = ["router", "vision"]
[hosts.desktop.agents.planner]
args = ["--world", "{world}", "--goal", "0.6,0.3"]
[hosts.robot]
address = "{a["robot"]}"
connect = ["router", "vision"]
[hosts.robot.agents.emulator]
command = ["actuator", "emulate"]
args = ["--dialect", "legacy", "--listen", "127.0.0.1:7600", "--speed", "{speed}",
        "--publish-limbs", "--log-limbs"]
[hosts.robot.agents.actuator]
args = ["--port", "socket://127.0.0.1:7600", "--dialect", "legacy"]
[hosts.logger]
address = "{a["logger"]}"
connect = ["router", "vision"]
[hosts.logger.agents.record]
args = ["-o", "run.mcap"]
"""
    path = out / "deployment.toml"
    path.write_text(text)
    return path


@dataclass
class Probe:
    """Samples a host received: (topic, receive time, stamp, extra)."""

    proc: Proc

    def samples(self, topic: str, t0: float = 0.0, t1: float = 1e18) -> list[tuple]:
        out = []
        for _, line in list(self.proc.lines):
            parts = line.split()
            if len(parts) >= 4 and parts[0] == "S" and parts[1] == topic:
                t = float(parts[2])
                if t0 <= t <= t1:
                    out.append((t, float(parts[3]), parts[4] if len(parts) > 4 else ""))
        return out

    def silence(self, topic: str, t0: float, t1: float) -> float:
        """The longest time without a sample of ``topic`` within [t0, t1]."""
        times = [t0] + [t for t, _, _ in self.samples(topic, t0, t1)] + [t1]
        return max(b - a for a, b in zip(times, times[1:], strict=False))

    def mode(self) -> str:
        s = self.samples("supervisor/status")
        return s[-1][2] if s else ""


def wait_for(pred, timeout: float, what: str):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        v = pred()
        if v:
            return v
        time.sleep(0.05)
    pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")


@dataclass
class Fault:
    name: str
    at: float  # the fault
    back: float  # the recovery
    down: str = ""  # the host cut off ("" when none is)
    gone: tuple[str, ...] = ()  # topics whose publisher was killed
    end: float = 0.0  # the end of its window: WATCH s after the recovery, or the next fault
    stopped: float | None = None  # the robot's last limb change after the fault
    moving: float | None = None  # its first limb change after the recovery
    silence: dict | None = None  # "host <- topic" -> longest silence in [at, end] (s)

    def healthy(self, host: str, topic: str) -> bool:
        """Whether ``host`` should keep hearing ``topic`` through this fault."""
        return self.down not in (host, SOURCE[topic]) and topic not in self.gone


def _stopped_and_moving(changes: list[float], f: Fault, quiet: float) -> None:
    after = [t for t in changes if t >= f.at]
    # Stopped: the last change before a pause longer than ``quiet`` (or before the recovery).
    prev = f.at
    for t in after:
        if t - prev > quiet or t >= f.back:
            break
        prev = t
    f.stopped = prev
    f.moving = next((t for t in changes if t > max(f.back, f.stopped + quiet)), None)


def _table(faults: list[Fault]) -> str:
    lines = [
        f"{'fault':<34} {'fault->stopped':>14} {'recovery->moving':>17}  "
        f"longest silences a healthy host heard (3 worst of N pairs)",
    ]
    for f in faults:
        stop = f"{f.stopped - f.at:.2f} s" if f.stopped is not None else "-"
        move = f"{f.moving - f.back:.2f} s" if f.moving is not None else "never"
        worst = sorted((f.silence or {}).items(), key=lambda kv: -kv[1])[:3]
        sil = f"N={len(f.silence or {})}: " + ", ".join(f"{h} {v:.2f} s" for h, v in worst)
        lines.append(f"{f.name:<34} {stop:>14} {move:>17}  {sil}")
    return "\n".join(lines)


@pytest.mark.timeout(900)
def test_closed_loop_across_hosts_survives_faults(tmp_path):
    with NetLab(HOSTS) as lab:
        path = deployment(lab, tmp_path, "world1")
        ups = {h: lab.terresoro(h, f"up-{h}", "up", str(path), "--host", h) for h in HOSTS}
        ep = {h: f"tcp/{lab.addr[h]}:7447" for h in ("router", "vision")}
        probe = [sys.executable, str(ROOT / "tests/support/netlab_probe.py")]
        # Every host but the router's listens, through the routers its agents use: poses
        # (30 Hz) from the vision host, the supervisor's status (5 Hz) from the desktop, the
        # bridge's statuses from the robot host, and the beats.
        probes = {
            h: Probe(
                lab.start(
                    h,
                    f"probe-{h}",
                    [*probe, ",".join(ep[r] for r in _routers_of(h)), *topics],
                )
            )
            for h, topics in LISTENS.items()
        }
        desk = probes["desktop"]
        # The bus alone, without an agent in between: a beat from each of those two hosts
        # (tests/support/netlab_beat.py), heard by the other one's probe.
        beat = [sys.executable, str(ROOT / "tests/support/netlab_beat.py")]
        lab.start("vision", "beat-vision", [*beat, ep["vision"], "vision"])
        lab.start("desktop", "beat-desktop", [*beat, f"{ep['router']},{ep['vision']}", "desktop"])
        limbs = tmp_path / "logs/robot/emulator.log"
        quiet = max(1.0, 4 * STATE)
        faults: list[Fault] = []

        def moving_since(t: float) -> bool:
            return sum(1 for c in limb_changes(limbs) if c > t) >= 3

        def settle(what: str) -> None:
            now = time.time()
            wait_for(lambda: moving_since(now) and desk.mode() == "executing", 60, what)
            # The fault's window closes before the next fault opens its own.
            time.sleep(max(0.0, faults[-1].back + WATCH - time.time()))

        def cut(host: str, seconds: float, name: str) -> Fault:
            t = lab.cut(host)
            time.sleep(seconds)  # the fault lasts this long: wall time is the point here
            f = Fault(name, t, lab.restore(host), down=host)
            faults.append(f)
            return f

        def kill(host: str, name: str, label: str, gone: tuple[str, ...] = ()) -> Fault:
            pid = _pid(ups[host], name)
            t = time.time()
            subprocess.run(["kill", "-9", str(pid)], check=True)
            wait_for(lambda: _pid(ups[host], name) != pid, 30, f"{name} restarted by up")
            f = Fault(label, t, time.time(), gone=gone)
            faults.append(f)
            return f

        t_start = time.time()
        try:
            wait_for(lambda: moving_since(0) and desk.mode() == "executing", 90, "the robot moving")
            print(f"\nmoving {time.time() - t_start:.1f} s after the start")
            cut("robot", 3, "robot link cut 3 s")
            settle("moving after the 3 s cut")
            cut("robot", 15, "robot link cut 15 s (> lease)")
            settle("moving after the 15 s cut")
            cut("vision", 6, "vision link cut 6 s")
            settle("moving after the vision cut")
            cut("logger", 6, "logger link cut 6 s")
            settle("moving after the logger cut")
            # The link cuts healed without `up` restarting anything.
            restarted = [
                f"{h}: {line.strip()}"
                for h, p in ups.items()
                for _, line in list(p.lines)
                if "restarting in" in line
            ]
            kill("desktop", "planner", "planner SIGKILL (up restarts it)", ("supervisor/status",))
            settle("moving after the planner's restart")
            kill("router", "router", "router SIGKILL (1 of 2 meshed)")
            settle("moving after the router's restart")
            # 2 Mbit/s on the vision host's link (poses out, limb states in, frames to the
            # logger's recorder): control keeps its latency.
            before = (time.time() - 8, time.time())
            lab.limit("vision", "2mbit")
            t_lim = time.time()
            time.sleep(8)
            lab.unlimit("vision")
            limited = (t_lim, time.time())
            wait_for(lambda: desk.mode() in ("reached", "failed"), 400, "the run's end")
            t_end = time.time()
        finally:
            for p in ups.values():
                lab.kill(p, signal.SIGTERM)
            for p in ups.values():
                try:
                    p.popen.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    pass
        # What the probes heard, kept beside the logs for a look afterwards.
        for h, p in probes.items():
            (tmp_path / f"probe-{h}.txt").write_text(p.proc.text())
        changes = limb_changes(limbs)
        for f, nxt in zip(faults, [*faults[1:], None], strict=True):
            _stopped_and_moving(changes, f, quiet)
            f.end = min(f.back + WATCH, nxt.at if nxt else t_end)
            f.silence = {
                f"{h} <- {topic}": p.silence(topic, f.at, f.end)
                for h, p in probes.items()
                for topic in LISTENS[h]
                if topic != "gait/status" and f.healthy(h, topic)  # (only while it moves)
            }
        print(
            f"\nrun: {t_end - t_start:.0f} s, ended {desk.mode()}; board and sim at {SPEED:g}x "
            f"(a legacy state {STATE:.3f} s of wall time), actuator watchdog 1 s, pose timeout 3 s"
        )
        print(_table(faults))
        # The same per fault for programs (benchmarks/network.py --faults reads it).
        (tmp_path / "faults.json").write_text(json.dumps([dataclasses.asdict(f) for f in faults]))
        lat = {}
        for name, probe_, topic in [
            ("pose at desktop", desk, "pose"),
            ("gait/status at desktop", desk, "gait/status"),
            ("supervisor/status at vision", probes["vision"], "supervisor/status"),
        ]:
            for label, (a, b) in [("before", before), ("2 Mbit/s", limited)]:
                ms = sorted((t - st) * 1000 for t, st, _ in probe_.samples(topic, a, b) if st)
                lat[name, label] = ms
            base, lim = lat[name, "before"], lat[name, "2 Mbit/s"]
            print(
                f"latency {name:<28} before p50 {_p(base, 50):6.1f} ms p99 {_p(base, 99):6.1f} "
                f"ms | vision link at 2 Mbit/s p50 {_p(lim, 50):6.1f} ms p99 {_p(lim, 99):6.1f} ms"
                f" ({len(lim)} samples)"
            )
        record_log = (tmp_path / "logs/logger/record.log").read_text()
        print(
            "recorder:",
            *[x for x in record_log.splitlines() if "missed" in x or "drops" in x],
            sep="\n  ",
        )

        assert desk.mode() == "reached", "the run did not end at the goal"
        assert not restarted, f"agents restarted during the link cuts: {restarted}"
        by = {f.name.split(" (")[0]: f for f in faults}
        cycle = 4 * STATE
        for name in ("robot link cut 3 s", "robot link cut 15 s"):
            # The bridge's watchdog: at rest within one cycle plus the watchdog.
            assert by[name].stopped - by[name].at < 1.0 + cycle + 0.4, name
        assert by["vision link cut 6 s"].stopped - by["vision link cut 6 s"].at < 3.0 + cycle + 0.6
        assert by["planner SIGKILL"].stopped - by["planner SIGKILL"].at < 1.0 + cycle + 0.4
        for f in faults:
            assert f.moving is not None, f"never moved again after {f.name}"
        # A healthy host keeps hearing every other healthy host while one host is gone or an
        # agent or a router was killed: the bus itself (the beats, no agent in between) and
        # the agents' topics, through the fault and the WATCH s after it.
        for f in faults:
            assert f.silence, f"{f.name}: no healthy host listened"
            host, worst = max(f.silence.items(), key=lambda kv: kv[1])
            assert worst < 1.0, f"{f.name}: {host} heard nothing for {worst:.2f} s"
        # Control keeps its latency on the limited link (frames may drop).
        for name in ("pose at desktop", "supervisor/status at vision"):
            lim, base = lat[name, "2 Mbit/s"], lat[name, "before"]
            assert lim and _p(lim, 99) < max(250.0, 3 * _p(base, 99)), name
        _check_recording(tmp_path / "run.mcap", record_log)
        # After the robot's long cut the supervisor re-planned from the pose it measured.
        long_cut = by["robot link cut 15 s"]
        plans = [
            (t, start, pose)
            for t, reason, start, pose in _plans(tmp_path / "run.mcap")
            if reason == "recovery" and long_cut.back < t < long_cut.back + 15
        ]
        assert plans, "no recovery plan after the 15 s robot cut"
        t, start, pose = plans[0]
        assert pose is not None and math.dist(start[:2], pose[:2]) < 0.01, (start, pose)


def _p(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    return values[min(len(values) - 1, int(round(q / 100 * (len(values) - 1))))]


def _check_recording(mcap: Path, record_log: str) -> None:
    """The log is valid with everything written; the recorder's "missed" lines name exactly
    the numbers absent from it for each publisher."""
    from agents.recorder.log_reader import read_messages
    from agents.recorder.log_writer import read_header

    seqs: dict[str, list[int]] = {}
    for lm in read_messages(mcap):
        _, seq, source = read_header(lm.payload)
        if seq >= 0:
            seqs.setdefault(f"{lm.key} ({source})" if source else lm.key, []).append(seq)
    missed = {}
    for line in record_log.splitlines():
        if line.startswith("terresoro record: missed "):
            pub, _, numbers = line.removeprefix("terresoro record: missed ").rpartition(": seq ")
            missed[pub] = numbers
    assert missed, "the logger's link was cut, yet the recorder missed nothing"
    for pub, numbers in missed.items():
        seen = seqs.get(pub, [])
        if "restart" in numbers or any(
            b < a - 1000 or b == 0 for a, b in zip(seen, seen[1:], strict=False)
        ):
            continue  # a restarted publisher numbers again from 0: its numbers are ambiguous
        gone = set()
        for part in numbers.split(", "):
            a, _, b = part.partition("-")
            gone.update(range(int(a), int(b or a) + 1))
        have = set(seqs.get(pub, []))
        assert not gone & have, f"{pub}: reported missed but in the log"
        assert have | gone == set(range(min(have | gone), max(have | gone) + 1)), pub


def _plans(mcap: Path) -> list[tuple[float, str, list[float], list[float] | None]]:
    """(stamp, reason, start) of every plan in the log, with the last pose before it."""
    from agents.recorder.log_reader import read_messages
    from common.codec import decode_for_key

    out, pose = [], None
    for lm in read_messages(mcap):
        if lm.key.endswith("/pose"):
            p = decode_for_key(lm.key, lm.payload)
            pose = [p.x, p.y, p.theta]
        elif lm.key.endswith("/plan"):
            p = decode_for_key(lm.key, lm.payload)
            out.append((p.stamp, p.reason, list(p.start), pose))
    return out


def _routers_of(host: str) -> list[str]:
    """The routers ``host``'s agents connect to, in order (as in :func:`deployment`)."""
    return ["vision", "router"] if host == "vision" else ["router", "vision"]


def _pid(up: Proc, name: str) -> int:
    pids = [
        int(line.split("(pid ")[1].split(")")[0])
        for _, line in list(up.lines)
        if f"started {name} (pid " in line
    ]
    return pids[-1] if pids else 0


CLIENT = """
import sys, time
from common.bus import Bus, BusConfig
from common.messages import Event, GaitCommand
ep, pki, host, mode = sys.argv[1:5]
with Bus(BusConfig(connect=[ep], certs=pki, host=host, wait=True)) as bus:
    got = bus.subscribe("gait/status")
    deadline = time.monotonic() + 60
    while True:  # both alive and answering who they are (host, pid)
        agents = [a for a in bus.alive_agents() if "host" in a]
        if {"actuator", "planner"} <= {a["agent"] for a in agents}:
            break
        assert time.monotonic() < deadline, "no actuator and planner"
    print("agents", *sorted(f"{a['agent']}@{a['host']}" for a in agents), flush=True)
    pub = bus.publisher("gait/command")
    while not pub.matching:
        time.sleep(0.05)
    pub.put(GaitCommand(gait="B", states=[16, 7], cycles=1, command_id=7, source="planner"))
    bus.publish(Event(kind="probe", message="after the command", source=host))
    end = time.monotonic() + 8
    while time.monotonic() < end:
        st = got.get(timeout=0.2)
        if st is not None and st.command_id == 7 and st.done:
            print("status", st.kind, flush=True)
            break
    else:
        print("status none", flush=True)
"""


@pytest.mark.timeout(300)
def test_secure_deployment_across_hosts(tmp_path):
    """`certs issue --deployment` and `up` with [security]: every link mutual TLS across the
    hosts; the planner's host moves the robot, another authenticated host cannot."""
    with NetLab(["router", "desktop", "robot", "intruder"]) as lab:
        a = lab.addr
        path = tmp_path / "deployment.toml"
        path.write_text(
            f"""
[security]
certs = "pki"
[hosts.router]
address = "{a["router"]}"
router = true
[hosts.desktop]
address = "{a["desktop"]}"
[hosts.desktop.agents.planner]
args = ["--world", "world1"]
[hosts.robot]
address = "{a["robot"]}"
[hosts.robot.agents.emulator]
command = ["actuator", "emulate"]
args = ["--dialect", "v1", "--speed", "20", "--listen", "127.0.0.1:7600"]
[hosts.robot.agents.actuator]
args = ["--port", "socket://127.0.0.1:7600", "--dialect", "v1"]
set = ["actuator.heartbeat_timeout=40"]
[hosts.intruder]
address = "{a["intruder"]}"
"""
        )
        pki = tmp_path / "pki"
        cli = [sys.executable, "-m", "agents.cli"]
        subprocess.run([*cli, "certs", "init", str(pki)], cwd=ROOT, check=True)
        subprocess.run(
            [*cli, "certs", "issue", str(pki), "--deployment", str(path)],
            cwd=ROOT, check=True, capture_output=True,
        )  # fmt: skip
        ups = [
            lab.terresoro(h, f"up-{h}", "up", str(path), "--host", h)
            for h in ("router", "desktop", "robot")
        ]
        ep = f"tls/{a['router']}:7447"
        run = [sys.executable, "-c", CLIENT, ep, str(pki)]
        try:
            desk = lab.start("desktop", "client-desktop", [*run, "desktop", "command"])
            wait_for(
                lambda: "status " in desk.text() or not desk.alive(), 90, "the desktop's command"
            )
            intr = lab.start("intruder", "client-intruder", [*run, "intruder", "command"])
            wait_for(lambda: "status " in intr.text() or not intr.alive(), 90, "the intruder's try")
        finally:
            for p in ups:
                lab.kill(p, signal.SIGTERM)
            for p in ups:
                p.popen.wait(timeout=20)
        print(desk.text(), intr.text(), sep="\n")
        assert "actuator@robot" in desk.text() and "planner@desktop" in desk.text()
        assert "status done" in desk.text()  # the planner's host moved the robot
        assert "status none" in intr.text()  # the router dropped the other host's command
        assert "tls/" in (tmp_path / "logs/router/router.log").read_text()
