"""Euler tours of the state digraph and their chunking across the boards' limits."""

from __future__ import annotations

import pytest

from agents.actuator import protocol as P
from agents.actuator.sequence import chunk_sequence, legacy_fits, v1_fits
from agents.gaits.euler import euler_circuit, is_euler_circuit, tour_edges, tours


def test_tours_are_seeded_euler_circuits():
    ts = tours(5, seed=3)
    assert len(ts) == 5 and all(is_euler_circuit(t) for t in ts)
    assert all(len(t) == 241 and t[0] == t[-1] for t in ts)
    assert len({tuple(t) for t in ts}) == 5  # one circuit per repeat, all different
    assert tours(5, seed=3) == ts  # reproducible
    assert tours(5, seed=4) != ts
    assert len({t[0] for t in tours(20, seed=0)}) > 3  # the start is drawn too
    assert is_euler_circuit(euler_circuit(7, n_states=4), n_states=4)
    broken = list(ts[0])
    broken[5], broken[6] = broken[6], broken[5]
    assert not is_euler_circuit(broken)
    with pytest.raises(ValueError, match="at least 1"):
        tours(0)


@pytest.mark.parametrize("fits", [legacy_fits, v1_fits], ids=["legacy", "v1"])
def test_chunking_keeps_every_edge_once_within_the_limits(fits):
    for tour in tours(5, seed=11):
        chunks = chunk_sequence(tour, fits)
        assert [s for c in chunks for s in c] == tour  # nothing repeated, nothing dropped
        assert len(chunks) > 1
        for c in chunks:
            if fits is legacy_fits:
                assert len(P.legacy_define("J", c)) <= P.LEGACY_RX_BUFFER
            else:
                assert len(c) <= P.V1_MAX_STATES
                P.encode_v1_command(P.V1Command(P.V1_MAX_ID, "def", (7, *c)))
        # What the board executes: each chunk's own transitions, and between chunks the
        # transition from one chunk's last state into the next chunk's first.
        executed = []
        for k, c in enumerate(chunks):
            if k:
                executed.append((chunks[k - 1][-1], c[0]))
            executed += tour_edges(c)
        assert executed == tour_edges(tour)
        assert len(set(executed)) == 240
    with pytest.raises(ValueError, match="empty"):
        chunk_sequence([], fits)


@pytest.mark.parametrize("dialect", ["legacy", "v1"])
@pytest.mark.slow
def test_the_bridge_runs_a_whole_tour_on_the_emulated_board(dialect):
    """A 241-state tour as one sequence command: the board stores it chunk by chunk within
    its limits, every edge is executed once in order, nothing else happens between chunks,
    and the statuses number every state's position."""
    from support import wait_until
    from support.actuator import Recorder, bridge_for, command, serve, wait_ready

    tour = euler_circuit(5)
    board, server, url = serve(dialect, "tcp")
    rec = Recorder()
    bridge = bridge_for(url, dialect, rec)
    try:
        wait_ready(bridge)
        bridge.submit(command("tour1", tour, cycles=1, command_id=7, sequence=True))
        wait_until(lambda: rec.final(7), timeout=60, what="the tour's final status")
        got = rec.of(7)
        assert got[-1].kind == "done" and got[-1].index == 240
        states = [s for s in got if s.kind == "state"]
        assert [s.index for s in states] == list(range(241))
        assert [s.state for s in states] == tour
        assert [s.kind for s in got].count("accepted") == 1 and "cycle" not in [s.kind for s in got]
        # The board's limbs: from rest into the tour's first state, then exactly the tour.
        limbs = [s for _, s in board.changes]
        assert limbs[-241:] == tour or limbs[-240:] == tour[1:]
        verb = b"define " if dialect == "legacy" else b" def "
        assert board.received.count(verb) == len(chunk_sequence(tour, FITS[dialect])) > 1
    finally:
        bridge.close()
        server.close()
        board.close()


FITS = {"legacy": legacy_fits, "v1": v1_fits}


def test_a_stop_during_a_tour_ends_it_and_the_statuses_say_where():
    from support import wait_until
    from support.actuator import Recorder, bridge_for, command, serve, wait_ready

    tour = euler_circuit(6)
    board, server, url = serve("v1", "tcp")
    rec = Recorder()
    bridge = bridge_for(url, "v1", rec)
    try:
        wait_ready(bridge)
        bridge.submit(command("tour1", tour, cycles=1, command_id=8, sequence=True))
        wait_until(lambda: any(s.index >= 30 for s in rec.of(8)), timeout=30, what="30 states")
        bridge.stop("operator")
        wait_until(lambda: rec.final(8), timeout=30, what="the stopped status")
        last = rec.final(8)
        assert last.kind == "stopped"
        began = [s.index for s in rec.of(8) if s.kind == "state"]
        assert began == list(range(len(began))) and 30 <= began[-1] < 240
    finally:
        bridge.close()
        server.close()
        board.close()


@pytest.mark.system
def test_tours_on_the_sim_interrupted_resumed_and_learned(tmp_path):
    """The whole path on the simulated robot (router, sim, emulated legacy board, bridge,
    recorder as processes): two tours at 20x, Ctrl-C after the first quarter, --resume from
    the last completed edge into a second file, then learning from both files recovers the
    sim's own edge means within sampling error."""
    import signal
    import subprocess
    import threading

    import numpy as np
    from support import ROOT, terresoro_cmd, wait_until

    from agents.gaits.learn_command import learn_recordings
    from agents.gaits.tour import read_progress
    from agents.sim.model import load_model
    from common.primitives import edge_of

    out = tmp_path / "tours.mcap"
    sim = ["--sim", "--speed", "20", "--poses", "truth", "--repeats", "2"]
    p = subprocess.Popen(
        terresoro_cmd("gaits", "tour", *sim, "-o", str(out)), cwd=ROOT,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    seen: list[str] = []
    reader = threading.Thread(target=lambda: seen.extend(iter(lambda: p.stdout.read(64), "")))
    reader.start()
    try:
        wait_until(lambda: "120/480 edges" in "".join(seen) or p.poll() is not None, 90,
                   what="a quarter of the tours")  # fmt: skip
        p.send_signal(signal.SIGINT)
        assert p.wait(timeout=60) == 1, "".join(seen)
    finally:
        if p.poll() is None:
            p.kill()
        reader.join(timeout=10)
    text = "".join(seen)
    assert "resume with: terresoro gaits tour --resume" in text
    plan, done = read_progress(out)
    assert 120 <= sum(done.values()) < 480 and len(plan.names) == 2
    res = subprocess.run(
        terresoro_cmd("gaits", "tour", *sim, "--resume", str(out)), cwd=ROOT,
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    second = tmp_path / "tours-resume1.mcap"
    assert f"learn with: terresoro gaits learn {out} {second}" in res.stdout
    prim = learn_recordings([out, second], say=lambda s: None)
    assert np.all(prim.n == 2)  # every edge of both tours once: none lost, none twice
    assert [t["source"] for t in prim.trials] == plan.names
    model = load_model("default")
    mu = np.array([model.primitive(*edge_of(e + 1))[0] for e in range(240)])
    sd = np.array([np.sqrt(np.diag(model.primitive(*edge_of(e + 1))[1])) for e in range(240)])
    z = (prim.mean - mu) / (sd / np.sqrt(2))
    assert (np.abs(z) < 3).all(axis=1).mean() > 0.9


@pytest.mark.system
def test_a_lost_bridge_leaves_a_resumable_recording(router, bus_config, tmp_path):
    """The tour drives agents already running (as on a real robot); the bridge is killed
    mid-tour: the tour says so and exits 1, the recording says how far it got, and
    --resume with a new bridge completes the tour with every edge once."""
    import subprocess

    import numpy as np
    from support import ROOT, free_port, stop_processes, terresoro_cmd, wait_until

    from agents.gaits.learn_command import learn_recordings
    from agents.gaits.tour import read_progress
    from common.bus import Bus

    ep, board = router.endpoint, free_port()
    procs = []

    def start(*args):
        p = subprocess.Popen(terresoro_cmd(*args, "--connect", ep), cwd=ROOT,
                             stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT)  # fmt: skip
        procs.append(p)
        return p

    bus = Bus(bus_config, agent=None)
    try:
        start("sim", "--world", "world1", "--speed", "20", "--no-frames")
        start("actuator", "emulate", "--dialect", "v1", "--listen", f"127.0.0.1:{board}",
              "--speed", "20", "--publish-limbs")  # fmt: skip
        wait_until(lambda: any(a["agent"] == "emulator" for a in bus.alive_agents()), 30)
        bridge = ["actuator", "--port", f"socket://127.0.0.1:{board}", "--dialect", "v1",
                  "--set", "actuator.heartbeat_timeout=40"]  # fmt: skip
        actuator = start(*bridge)
        out = tmp_path / "t.mcap"
        tour = subprocess.Popen(
            terresoro_cmd("gaits", "tour", "--repeats", "1", "--connect", ep, "-o", str(out)),
            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        )  # fmt: skip
        statuses = bus.subscribe("gait/status", queue=10000)
        wait_until(lambda: (s := statuses.get(timeout=0.1)) is not None and s.index >= 60, 60,
                   what="60 states of the tour")  # fmt: skip
        actuator.kill()
        text = tour.communicate(timeout=60)[0]
        assert tour.returncode == 1, text
        assert "lost the bridge" in text and f"--resume {out}" in text
        _, done = read_progress(out)
        assert 50 <= sum(done.values()) < 240
        start(*bridge)
        res = subprocess.run(
            terresoro_cmd("gaits", "tour", "--connect", ep, "--resume", str(out)), cwd=ROOT,
            capture_output=True, text=True, timeout=120,
        )  # fmt: skip
        assert res.returncode == 0, res.stdout + res.stderr
        prim = learn_recordings([out, tmp_path / "t-resume1.mcap"], say=lambda s: None)
        assert np.all(prim.n == 1)
    finally:
        stop_processes(procs)
        bus.close()


def test_three_limb_tours_cover_the_8_state_digraph_and_record_their_size():
    from agents.gaits.tour import TourPlan, plan_tours

    plan = plan_tours(3, seed=2, n_states=8)
    assert plan.n_states == 8 and plan.edges_per_tour == 56 and plan.edges == 3 * 56
    assert all(len(t) == 57 and is_euler_circuit(t, n_states=8) for t in plan.states)
    assert plan.to_data()["n_states"] == 8
    # four limbs: the plan's data as before (no n_states key), the same circuits
    four = plan_tours(2, seed=2)
    assert set(four.to_data()) == {"seed", "repeats", "names", "tours"}
    assert four.states == tours(2, seed=2) and four.edges_per_tour == 240
    assert TourPlan(0, 1, [euler_circuit(1, 8)], n_states=8).names == ["tour1-seed0"]


@pytest.mark.parametrize("fits", [legacy_fits, v1_fits], ids=["legacy", "v1"])
def test_three_limb_tours_chunk_within_the_limits(fits):
    for tour in tours(3, seed=5, n_states=8):
        chunks = chunk_sequence(tour, fits)
        assert [s for c in chunks for s in c] == tour
        assert all(fits(c) for c in chunks)
    assert [len(c) for c in chunk_sequence(tours(1, 5, 8)[0], v1_fits)] == [20, 20, 17]


@pytest.mark.system
def test_a_three_limb_tour_on_the_sim_runs_on_a_three_limb_board(tmp_path):
    """``gaits tour --robot-kind terresoro3 --sim``: the emulated board is a three-limb v1
    one (the bridge refuses any other), the plan is of the 8-state digraph and every one
    of its 56 edges completes; resuming it as another robot is refused."""
    import subprocess

    from support import ROOT, terresoro_cmd

    from agents.gaits.tour import read_progress

    out = tmp_path / "t3.mcap"
    sim = ["--sim", "--speed", "20", "--poses", "truth", "--repeats", "1"]
    res = subprocess.run(
        terresoro_cmd("gaits", "tour", "--robot-kind", "terresoro3", *sim, "-o", str(out)),
        cwd=ROOT, capture_output=True, text=True, timeout=180,
    )  # fmt: skip
    assert res.returncode == 0, res.stdout + res.stderr
    assert "1 tour(s) of 56 edges" in res.stdout and "56/56 edges" in res.stdout
    log = (tmp_path / "logs" / "emulator.log").read_text()
    assert "v1 board with 3 limbs" in log, log
    plan, done = read_progress(out)
    assert plan.n_states == 8 and len(plan.states[0]) == 57
    assert done == {plan.names[0]: 56}
    from agents.recorder.log_reader import read_messages
    from common.messages import GaitCommand

    cmds = [GaitCommand.decode(m.payload) for m in read_messages(out)
            if m.key.endswith("/gait/command")]  # fmt: skip
    assert [c.state_duration for c in cmds] == [0.55]  # terresoro3's transition time
    res = subprocess.run(
        terresoro_cmd("gaits", "tour", "--resume", str(out)), cwd=ROOT,
        capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert res.returncode == 2 and "holds tours of 8 states" in res.stderr, res.stderr
    res = subprocess.run(
        terresoro_cmd("gaits", "tour", "--robot-kind", "terresoro3", "--dialect", "legacy",
                      *sim, "-o", str(tmp_path / "x.mcap")),
        cwd=ROOT, capture_output=True, text=True, timeout=60,
    )  # fmt: skip
    assert res.returncode == 2 and "four-limb sketch" in res.stderr, res.stderr
