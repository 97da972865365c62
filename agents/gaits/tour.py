"""``terresoro gaits tour``: run Euler tours through the bus and record them.

Paper, Sec. "Gait Synthesis": the robot executes Euler circuits of the complete state
digraph (every one of the m = N_s(N_s - 1) transitions once per circuit, five circuits:
240 for the paper's 16 states, 56 for the three-limb robot's 8) while the overhead camera
tracks it; ``terresoro gaits learn`` turns the recording into edge weights. The robot
description (``--robot-kind``, ``[robot] kind``) gives N_s = 2^N; with ``--sim`` it is
passed on to every agent of the simulated robot (the emulated board gets N limbs, and the
bridge checks the board's count against it).

Here each tour is one :class:`~common.messages.GaitCommand` with ``sequence`` set, which
the actuator bridge splits to fit its board (legacy: 63-byte defines; v1: 20 states), every
edge once and nothing between chunks. No supervisor: the bridge, the camera (or the sim's
truth) and a recorder process are all it needs. The plan (seed, repeats, the tours) is
published as an ``events`` message of kind ``tour_plan`` first, so that the recording alone
says what was to be run: ``--resume FILE`` reads it and the bridge's statuses, and goes on
from the last completed edge of each tour, recording to a new file beside it (learning
takes both files; a tour's pieces are merged by its name).

In-process entry points for ``terresoro gaits discover``: :func:`plan_tours`,
:func:`read_progress` and :func:`run_tours` (a bus, a progress callback, a stop event).
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from agents.gaits.euler import is_euler_circuit, tours
from common.keys import base_topic
from common.primitives import N_STATES
from common.progress import Eta, ProgressLine, format_left

__all__ = [
    "TourPlan",
    "TourError",
    "plan_tours",
    "read_progress",
    "run_tours",
    "resume_path",
    "tour_main",
]

SOURCE = "tour"  # the GaitCommand source of tour commands


class TourError(RuntimeError):
    """A tour run that cannot go on (no bridge, the bridge failed, a bad recording)."""


@dataclass
class TourPlan:
    """The tours to run: ``states[r]`` is tour ``names[r]`` (N_s(N_s - 1) + 1 states, first
    == last: 241 for 16 states)."""

    seed: int
    repeats: int
    states: list[list[int]]
    names: list[str] = field(default_factory=list)
    n_states: int = N_STATES

    def __post_init__(self) -> None:
        if not self.names:
            self.names = [f"tour{r + 1}-seed{self.seed}" for r in range(len(self.states))]

    @property
    def edges(self) -> int:
        return sum(len(s) - 1 for s in self.states)

    @property
    def edges_per_tour(self) -> int:
        """``N_s (N_s - 1)``: the transitions of one tour."""
        return self.n_states * (self.n_states - 1)

    def to_data(self) -> dict:
        """The plan as the ``tour_plan`` event's data (``n_states`` only when not 16, so a
        four-limb plan is recorded as before)."""
        d = {"seed": self.seed, "repeats": self.repeats, "names": self.names,
             "tours": self.states}  # fmt: skip
        if self.n_states != N_STATES:
            d["n_states"] = self.n_states
        return d


def plan_tours(repeats: int = 5, seed: int = 0, n_states: int = N_STATES) -> TourPlan:
    """``repeats`` seeded Euler circuits of the digraph on ``n_states`` states (module doc)."""
    return TourPlan(seed, repeats, tours(repeats, seed, n_states), n_states=n_states)


def read_progress(path: str | Path) -> tuple[TourPlan, dict[str, int]]:
    """The plan recorded in ``path`` and, per tour, its last completed position (edges
    done: edge k is states[k-1] -> states[k]; 0 = none). Raises TourError when the file
    holds no tour plan."""
    from agents.recorder.log_reader import LogError, read_messages
    from common.messages import Event, GaitCommand, GaitStatus, GaitStatusKind, MessageError

    p = Path(path)
    plan = None
    offsets: dict[int, tuple[str, int]] = {}  # command id -> (tour, position of states[0])
    done: dict[str, int] = {}
    try:
        for m in read_messages(p):
            topic = base_topic(m.key.split("/", 2)[-1])  # events/<agent> is an event
            try:
                if topic == "events" and plan is None:
                    ev = Event.decode(m.payload)
                    if ev.kind == "tour_plan":
                        d = ev.data
                        plan = TourPlan(int(d["seed"]), int(d["repeats"]),
                                        [list(t) for t in d["tours"]], list(d["names"]),
                                        int(d.get("n_states", N_STATES)))  # fmt: skip
                elif topic == "gait/command" and plan is not None:
                    c = GaitCommand.decode(m.payload)
                    if c.sequence and c.gait in plan.names:
                        full = plan.states[plan.names.index(c.gait)]
                        offsets[c.command_id] = (c.gait, len(full) - len(c.states))
                elif topic == "gait/status":
                    s = GaitStatus.decode(m.payload)
                    if s.command_id not in offsets:
                        continue
                    name, off = offsets[s.command_id]
                    if s.kind == GaitStatusKind.STATE and s.index >= 1:
                        done[name] = max(done.get(name, 0), off + s.index - 1)
                    elif s.kind == GaitStatusKind.DONE:
                        done[name] = max(done.get(name, 0), off + s.index)
            except (MessageError, KeyError, TypeError, ValueError):
                continue  # a malformed message: the others still say where the run was
    except LogError as e:
        raise TourError(str(e)) from None
    if plan is None:
        raise TourError(f"{p}: no tour plan in this recording (not made by `gaits tour`)")
    if not all(is_euler_circuit(s, plan.n_states) for s in plan.states):
        raise TourError(f"{p}: its tour plan is not a list of Euler circuits")
    return plan, {n: done.get(n, 0) for n in plan.names}


def resume_path(path: str | Path) -> Path:
    """A file beside ``path`` for the resumed run: ``<stem>-resume<N>.mcap``, never one that
    exists."""
    p = Path(path)
    stem = p.stem.split("-resume")[0]
    k = 1
    while (out := p.with_name(f"{stem}-resume{k}.mcap")).exists():
        k += 1
    return out


Progress = Callable[[int, int, float, str], None]  # edges done, total, s left, tour


def run_tours(
    bus,
    plan: TourPlan,
    done: dict[str, int] | None = None,
    *,
    progress: Progress | None = None,
    stop: threading.Event | None = None,
    state_duration: float = 0.45,
    reply_timeout: float = 30.0,
) -> dict[str, int]:
    """Run every tour of ``plan`` from its last completed position (``done``) through the
    bridge on ``bus``; returns the positions reached. Raises TourError when the bridge
    fails a command or goes silent (the positions so far are in the exception's
    ``reached``); returns early when ``stop`` is set (Ctrl-C)."""
    from common.keys import ESTOP_RELEASE
    from common.messages import Estop, Event, GaitCommand, GaitStatusKind

    stop = stop or threading.Event()
    reached = {n: int((done or {}).get(n, 0)) for n in plan.names}
    statuses = bus.subscribe("gait/status", queue=100000)
    bridge_gone = threading.Event()
    bus.watch_alive("actuator", lambda alive: bridge_gone.clear() if alive else bridge_gone.set())
    bus.publisher("events").put(
        Event(
            kind="tour_plan",
            message=f"Euler tours: {len(plan.names)} x {plan.edges_per_tour} edges",
            source=SOURCE,
            data=plan.to_data(),
        )  # fmt: skip
    )
    cmd_pub = bus.publisher("gait/command")
    total = plan.edges
    m = plan.edges_per_tour
    # Time left measured from the first edge on (it includes the start-up), else unknown.
    eta = Eta(total, sum(reached.values()))

    def report(name: str) -> None:
        if progress is None:
            return
        n = sum(reached.values())
        progress(n, total, eta.left(n), name)

    cid = int(time.time() * 1000) % 1_000_000_000  # unique across resumed runs
    for name, states in zip(plan.names, plan.states, strict=True):
        start = reached[name]
        if start >= len(states) - 1:
            continue
        cid += 1
        cmd = GaitCommand(gait=name, states=states[start:], cycles=1, command_id=cid,
                          state_duration=state_duration, sequence=True, source=SOURCE)  # fmt: skip
        cmd_pub.put(cmd)
        report(name)
        last_word = time.monotonic()
        stopping_since = None
        while True:
            if stop.is_set() and stopping_since is None:
                # Ctrl-C: stop the robot (v1 at once, legacy after the running chunk) and
                # wait for the bridge's last status, so the recording ends where it stood.
                stopping_since = time.monotonic()
                est = bus.publisher("estop")
                est.put(Estop(reason="gaits tour interrupted", active=True, source=SOURCE))
                # A secure deployment's bridge takes releases on estop/release only.
                rel = bus.publisher(ESTOP_RELEASE) if bus.cfg.certs else est
                rel.put(Estop(reason="gaits tour interrupted", active=False, source=SOURCE))
            if stopping_since is not None and time.monotonic() - stopping_since > reply_timeout:
                break
            st = statuses.get(timeout=0.2)
            if st is None and bridge_gone.is_set() and stopping_since is None:
                raise _failed(reached, f"lost the bridge (agent actuator left the bus) during "
                              f"{name} at edge {reached[name]}/{m}")  # fmt: skip
            if st is None:
                if stopping_since is None and time.monotonic() - last_word > reply_timeout:
                    raise _failed(reached, f"no status from the bridge for {reply_timeout:.0f} s"
                                  f" during {name} (edge {reached[name]}/{m})")  # fmt: skip
                continue
            if st.command_id != cid:
                continue
            last_word = time.monotonic()
            if st.kind == GaitStatusKind.STATE and st.index >= 1:
                reached[name] = max(reached[name], start + st.index - 1)
                report(name)
            elif st.kind == GaitStatusKind.DONE:
                reached[name] = start + st.index if st.index >= 0 else len(states) - 1
                report(name)
                break
            elif st.kind in (GaitStatusKind.ERROR, GaitStatusKind.STOPPED):
                if stopping_since is not None:
                    break
                raise _failed(reached, f"the bridge ended {name} at edge {reached[name]}/{m}: "
                              f"{st.kind} ({st.error or 'no reason given'})")  # fmt: skip
        if stop.is_set():
            break
    return reached


def _failed(reached: dict[str, int], why: str) -> TourError:
    e = TourError(why)
    e.reached = dict(reached)  # type: ignore[attr-defined]
    return e


def _bar(done: int, total: int, left: float | None, name: str, width: int = 30) -> str:
    n = int(round(width * done / max(total, 1)))
    return f"[{'#' * n}{'.' * (width - n)}] {done}/{total} edges, {format_left(left)} ({name})"


def tour_main(args, cfg) -> int:
    """The command (``agents/gaits/cli.py`` registers it); 0 when every tour completed,
    1 when interrupted or the bridge failed (the recording is resumable)."""
    try:
        return _tour(args, cfg)
    except RuntimeError as e:  # TourError, or an agent of --sim that did not come up
        print(f"\nterresoro gaits tour: {e}", file=sys.stderr)
        return 1


def _tour(args, cfg) -> int:
    from agents.actuator.robot_fit import check_dialect
    from agents.gaits.sim_stack import SimOptions, SimStack
    from common.bus import Bus, BusConfig
    from common.lifecycle import install_stop_handlers
    from common.processes import ProcessSet

    if args.speed <= 0:
        raise ValueError(f"--speed must be > 0, got {args.speed}")
    robot = cfg.robot.description()
    dialect = check_dialect(robot, getattr(args, "dialect", None))
    if args.resume:
        plan, done = read_progress(args.resume)
        if plan.n_states != robot.n_states:
            raise ValueError(
                f"{args.resume} holds tours of {plan.n_states} states, robot {robot.name} has "
                f"{robot.n_states}: pass the recording's --robot-kind"
            )
        out = Path(args.out) if args.out else resume_path(args.resume)
        left = plan.edges - sum(done.values())
        print(f"resuming {args.resume}: {sum(done.values())}/{plan.edges} edges done, "
              f"{left} to go; recording to {out}")  # fmt: skip
        if left == 0:
            print("every tour of this recording is complete: nothing to resume")
            return 0
    else:
        plan, done = plan_tours(args.repeats, args.seed, robot.n_states), {}
        out = Path(args.out or "tours.mcap")
    if out.exists():
        raise ValueError(f"{out} exists: give another -o (a recording is never overwritten)")
    out.parent.mkdir(parents=True, exist_ok=True)
    stop = install_stop_handlers()
    stack = None
    if args.sim and args.poses == "camera" and args.speed > 2:
        ms = robot.transition_time * 1000 / args.speed
        print(f"warning: at --speed {args.speed:g} a state lasts {ms:.0f} ms of wall "
              f"time, too short for the camera's frames to catch the robot at rest; learn "
              f"from --poses truth, or run the camera near --speed 1", file=sys.stderr)  # fmt: skip
    if args.sim:
        opts = SimOptions(
            speed=args.speed, dialect=dialect, world=args.world, robot_kind=_kind(cfg),
            robot_model=args.robot_model, seed=args.sim_seed, frames=args.poses == "camera",
            config=args.config, overrides=tuple(args.set or ()),
        )  # fmt: skip
        stack = SimStack(opts, out.resolve().parent / "logs")
    recorder = ProcessSet(out.resolve().parent / "logs")
    bus = None
    try:
        connect = list(cfg.bus.connect)
        if stack is not None:
            connect = [stack.start(stop)]
        bus = Bus(BusConfig(mode="client", connect=connect), agent="tour")
        argv = ["record", "-o", str(out.resolve())]
        for ep in connect:
            argv += ["--connect", ep]
        recorder.start("recorder", *argv)
        _wait_for(bus, "recorder", 20, stop, recorder)
        _wait_for(bus, "actuator", 30, stop, None)
        print(f"{len(plan.names)} tour(s) of {plan.edges_per_tour} edges, seed {plan.seed}, "
              f"recording to {out}")  # fmt: skip
        bar = ProgressLine()
        try:
            reached = run_tours(
                bus, plan, done, stop=stop, state_duration=robot.transition_time,
                progress=lambda n, t, s, name: bar.show(_bar(n, t, s, name), n / max(t, 1)),
            )  # fmt: skip
        except TourError as e:
            bar.end()
            print(f"\nterresoro gaits tour: {e}\nthe recording {out} is resumable: "
                  f"terresoro gaits tour --resume {out}", file=sys.stderr)  # fmt: skip
            return 1
        bar.end()
        if stop.is_set():
            print(f"interrupted: {sum(reached.values())}/{plan.edges} edges done; resume "
                  f"with: terresoro gaits tour --resume {out}", file=sys.stderr)  # fmt: skip
            return 1
        files = [str(args.resume)] if args.resume else []
        print(f"done: {plan.edges} edges; learn with: terresoro gaits learn "
              f"{' '.join(files + [str(out)])}")  # fmt: skip
        return 0
    finally:
        if bus is not None:
            time.sleep(0.3)  # the last statuses reach the recorder before it stops
            bus.close()
        recorder.stop_all()
        if stack is not None:
            stack.stop()


def _kind(cfg) -> str | None:
    """The robot kind to pass to the simulated robot's agents: None for the default (their
    command lines as before), a description file as an absolute path."""
    from common.robot import DEFAULT_ROBOT

    kind = cfg.robot.kind
    if kind == DEFAULT_ROBOT:
        return None
    return str(Path(kind).resolve()) if Path(kind).is_file() else kind


def _wait_for(bus, agent: str, timeout: float, stop, procs) -> None:
    deadline = time.monotonic() + timeout
    while not stop.is_set():
        try:
            if any(a["agent"] == agent for a in bus.alive_agents(timeout=0.3)):
                return
        except Exception:
            pass
        if procs is not None and procs.dead():
            raise TourError(f"the {agent} exited:\n{procs.children[0].tail()}")
        if time.monotonic() > deadline:
            raise TourError(f"no {agent} agent on the bus after {timeout:.0f} s"
                            + (" (start `terresoro actuator`, or use --sim)"
                               if agent == "actuator" else ""))  # fmt: skip
        time.sleep(0.1)
