"""``terresoro demo``: the whole closed loop on one machine, every agent its own process.

Starts, on a private loopback port, a Zenoh router, then the recorder, the sim (body and
overhead camera), the firmware emulator (the robot's dialect: legacy for the paper's
robot, publishing its limb states), the camera agent (localizing the sim's frames), the
planner + supervisor (pursuing the world's goal) and the actuator bridge (the same dialect,
talking real bytes to the emulator over TCP). ``--robot-kind`` reaches every agent as
``robot.kind``. It shows progress once a second, stops everything at the end, on a timeout or on
Ctrl-C (process groups: SIGTERM, then SIGKILL), prints a summary and writes ``run.mcap``,
``run.png`` (the paper's three panels, drawn by the recorder's plot function) and
``run.foxglove.mcap`` (the log with Foxglove's schemas, ``terresoro log export``).
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass
from pathlib import Path

from agents.demo.runstats import RunSummary, RunTracker
from common.bus import Bus, BusConfig
from common.config import Config
from common.processes import ProcessSet, free_port, port_open
from common.world import load_world

__all__ = ["DemoOptions", "run_demo", "agent_commands"]


@dataclass
class DemoOptions:
    world: str = "world1"
    speed: float = 20.0
    seed: int = 0
    out: str = "runs"
    timeout: float = 170.0  # s wall
    config: str | None = None
    overrides: tuple[str, ...] = ()
    quiet: bool = False
    frames: bool = False  # record the camera frames too
    # The board's serial dialect, emulated and spoken by the bridge: the robot's first
    # (the published legacy sketch for the four-limb robot; v1 for the three-limb one).
    dialect: str = "legacy"
    setup: str = ""  # what runs: robot, motion model, gait library (preflight)
    gaits: str = "published"  # the planner's gait library ([planner] gaits), for the labels
    model: str = "default"  # the simulated robot's model ([sim] model), for the labels
    label: str = ""  # what the labels say instead, when the world's surfaces decide both


def _short(name: str) -> str:
    # A file given by path reads as its name: "my-gaits", not /home/.../my-gaits.toml.
    p = Path(name)
    return p.stem if p.suffix in (".toml", ".json") or len(p.parts) > 1 else name


def run_label(opts: DemoOptions) -> str:
    """``gaits published, robot model default``: what the header, the summary and the
    figure title say the run used."""
    if opts.label:
        return opts.label
    return f"gaits {_short(opts.gaits)}, robot model {_short(opts.model)}"


def surfaces_label(world, gaits: str) -> str:
    """The label of a run on a world with surfaces: the planner takes every surface's library
    of the file and the body walks each surface's model, so the label names them, not the
    one library and model a world without surfaces runs on."""
    return (
        f"gaits {_short(gaits.split(':')[0])} per surface "
        f"({', '.join(world.surface_names('map'))}), robot model per surface of the floor "
        f"({', '.join(world.surface_names('floor'))})"
    )


def agent_commands(opts: DemoOptions, endpoint: str, board_port: int, mcap: Path) -> list:
    """(name, argv after ``terresoro``) of every agent, in starting order (the planner last:
    it starts the run as soon as it has a pose)."""
    common = ["--connect", endpoint]
    if opts.config:
        common += ["--config", opts.config]
    for o in opts.overrides:
        common += ["--set", o]
    speed = f"{opts.speed:g}"
    record = ["record", "-o", str(mcap), *common]
    if opts.frames:
        record.append("--frames")
    return [
        ("recorder", record),
        # The sim publishes its world once so that the log (and its plot) holds it.
        (
            "sim",
            ["sim", "--world", opts.world, "--speed", speed, "--seed", str(opts.seed),
             "--publish-world", *common],
        ),  # fmt: skip
        (
            "emulator",
            [
                "actuator", "emulate", "--dialect", opts.dialect,
                "--listen", f"127.0.0.1:{board_port}", "--speed", speed, "--publish-limbs",
                *common,
            ],
        ),
        ("camera", ["camera", "--source", "bus", *common]),
        (
            "actuator",
            ["actuator", "--port", f"socket://127.0.0.1:{board_port}", "--dialect", opts.dialect,
             *common],
        ),
        ("planner", ["planner", "--world", opts.world, "--world-goal", *common]),
    ]  # fmt: skip


@dataclass(frozen=True)
class DemoSetup:
    """What :func:`preflight` found: ``text`` for the header; ``gaits`` and ``model`` for
    :class:`DemoOptions` (the labels, the body's radius)."""

    text: str
    gaits: str
    model: str


def preflight(cfg: Config) -> DemoSetup:
    """What the demo will run, checked before any process starts: the robot of
    ``[robot] kind``, its motion model on ``[sim] surface`` and the library it plans with
    (:func:`common.robot_gaits.planner_library`: the robot's shipped library for that
    surface by default). Raises (ModelError, GaitError) naming the file and the reason: a
    four-limb library given to the three-limb robot, a surface it has no model of, ..."""
    from agents.sim.model import robot_model
    from common.robot_gaits import DEFAULT_GAITS, planner_library

    robot = cfg.robot.description()
    model = robot_model(cfg.sim.model, robot, cfg.sim.surface)
    library = planner_library(cfg.planner.gaits, robot, cfg.sim.surface)
    text = f"robot {robot.name}, model {model.name}, gaits {library.name}" + (
        f" (surface {library.surface})" if library.surface else ""
    )
    # The labels name what was given, and the robot's own choice where the default was
    # (the three-limb robot's "default" model is terresoro3_<surface>, its library that
    # surface's section of gaits/terresoro3.toml).
    gaits = cfg.planner.gaits
    if gaits == DEFAULT_GAITS and library.robot != "terresoro4":
        gaits = f"{library.robot}:{library.surface or library.name}"
    given = cfg.sim.model not in ("", "default")
    return DemoSetup(text, gaits, cfg.sim.model if given else model.name)


def _say(opts: DemoOptions, text: str) -> None:
    if not opts.quiet:
        print(text, flush=True)


def _wait(pred, timeout: float, stop: threading.Event) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline and not stop.is_set():
        if pred():
            return True
        time.sleep(0.05)
    return bool(pred())


def run_demo(opts: DemoOptions, stop: threading.Event | None = None) -> tuple[RunSummary, Path]:
    """Run one demo; returns its summary and the run folder (``run.mcap``, ``run.png``)."""
    stop = stop or threading.Event()
    world = load_world(opts.world)
    if world.start is None or world.goal is None:
        raise ValueError(f"world {opts.world!r} needs a start and a goal for the demo")
    if not opts.speed > 0:
        raise ValueError(f"--speed must be > 0, got {opts.speed}")
    # Never overwrite an earlier run's log: the same world and seed again get -2, -3...
    base = Path(opts.out) / f"{world.name}-seed{opts.seed}"
    run_dir, k = base, 1
    while (run_dir / "run.mcap").exists():
        k += 1
        run_dir = base.with_name(f"{base.name}-{k}")
    run_dir.mkdir(parents=True, exist_ok=True)
    mcap = run_dir / "run.mcap"
    png = run_dir / "run.png"
    port, board_port = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    procs = ProcessSet(run_dir / "logs")
    tracker = RunTracker(world, body_radius=_body_radius(opts.model))
    why_not = ""
    t0 = time.monotonic()
    bus = None
    try:
        router = procs.start("router", "router", "--listen", endpoint)
        if not _wait(lambda: port_open(port) or not router.alive(), 20, stop) or not router.alive():
            raise RuntimeError(f"the router did not start:\n{router.tail()}")
        bus = Bus(BusConfig(mode="client", connect=[endpoint]), agent=None)
        lock = threading.Lock()

        def feed(msg):
            with lock:
                tracker.feed(msg)

        for topic in ("sim/truth", "supervisor/status", "gait/status", "plan", "events"):
            bus.subscribe(topic, feed, queue=100000)
        _say(opts, f"terresoro demo: {world.name}, {run_label(opts)}, speed {opts.speed:g}x, "
             f"seed {opts.seed}, router {endpoint}, logs in {run_dir / 'logs'}")  # fmt: skip
        if opts.setup:
            _say(opts, f"terresoro demo: {opts.setup}, {opts.dialect} board")
        for name, argv in agent_commands(opts, endpoint, board_port, mcap):
            procs.start(name, *argv)
            # Wait where order matters: everything after the recorder is recorded; the
            # bridge needs the emulated board listening; the planner, which starts the run
            # at once, needs the bridge.
            if name in ("recorder", "emulator", "actuator"):
                child = procs.children[-1]

                def up(n=name, c=child):
                    if n == "emulator":  # it says where it serves once it listens
                        return f"127.0.0.1:{board_port}" in c.tail(5)
                    return bus.is_alive(n)

                ok = _wait(lambda: up() or procs.dead(), 30, stop)
                if not ok and not procs.dead() and not stop.is_set():
                    why_not = f"agent {name} did not come up within 30 s"
                    _say(opts, f"terresoro demo: {why_not}; its last output:\n{child.tail()}")
                if not ok or procs.dead():
                    break
        want = ("sim", "camera", "planner", "actuator", "emulator")
        _wait(lambda: all(bus.is_alive(a) for a in want) or procs.dead(), 40, stop)
        last_print = 0.0
        while not stop.is_set() and not why_not:
            now = time.monotonic() - t0
            dead = procs.dead()
            if dead:
                c = dead[0]
                why_not = f"agent {c.name} exited with code {c.proc.returncode}"
                _say(opts, f"terresoro demo: {why_not}; its last output:\n{c.tail()}")
                break
            with lock:
                finished = tracker.finished
                line = tracker.progress_line(now)
            if now - last_print >= 1.0 or finished:
                _say(opts, line)
                last_print = now
            if finished:
                break
            if now > opts.timeout:
                why_not = f"timed out after {opts.timeout:.0f} s wall"
                break
            stop.wait(0.1)
        if stop.is_set() and not why_not and not tracker.finished:
            why_not = "interrupted (Ctrl-C)"
        # Let the last messages (final status, truth) reach the recorder and us.
        time.sleep(0.3)
    finally:
        if bus is not None:
            bus.close()
        codes = procs.stop_all()
        _say(opts, "terresoro demo: stopped " + ", ".join(f"{k} ({v})" for k, v in codes.items()))
    with lock:
        summary = tracker.summary(time.monotonic() - t0, why_not)
    _write_plot(mcap, png, opts)
    _write_foxglove(mcap, run_dir / "run.foxglove.mcap", opts)
    return summary, run_dir


def _body_radius(model: str) -> float:
    """The simulated body's radius (m): closest approach is measured from its edge, as
    ``eval`` measures it."""
    from agents.sim.model import load_model

    return load_model(model).body_radius


def _write_plot(mcap: Path, png: Path, opts: DemoOptions) -> None:
    try:
        from agents.recorder.plot import plot_file
    except ImportError as e:
        _say(opts, f"terresoro demo: no run.png: the recorder's plot is not available ({e})")
        return
    try:
        from common.figures import save_figure

        _say(opts, f"terresoro demo: drawing {png}")
        title = f"terresoro demo: {mcap.parent.name} ({run_label(opts)})"
        save_figure(plot_file(mcap, title=title), png)
    except Exception as e:  # a plot failure must not hide the run's summary
        _say(opts, f"terresoro demo: could not draw {png}: {e}")


def _write_foxglove(mcap: Path, out: Path, opts: DemoOptions) -> None:
    try:
        from adapters.foxglove.projection import load_projection
        from agents.recorder.export import export_foxglove

        # The sim's camera: frames recorded with --frames get their annotations.
        export_foxglove(mcap, out, projection=load_projection(), overwrite=True)
    except Exception as e:  # an export failure must not hide the run's summary
        _say(opts, f"terresoro demo: could not write {out}: {e}")


def demo_main(opts: DemoOptions, worlds: list[str], cfg: Config | None = None) -> int:
    """Run the demo on each world; print summaries; 0 when every run reached its goal."""
    from common.lifecycle import install_stop_handlers

    stop = install_stop_handlers()
    results = []
    for w in worlds:
        if stop.is_set():
            break
        o = DemoOptions(**{**opts.__dict__, "world": w})
        summary, run_dir = run_demo(o, stop)
        print(f"\n== {w} ({run_label(o)}) ==")
        for line in summary.lines():
            print("  " + line)
        print(f"  log:               {run_dir / 'run.mcap'}")
        print(f"  figure:            {run_dir / 'run.png'}")
        print(f"  Foxglove:          {run_dir / 'run.foxglove.mcap'}\n", flush=True)
        results.append(summary)
    ok = results and all(r.reached for r in results) and len(results) == len(worlds)
    return 0 if ok else 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(demo_main(DemoOptions(), ["world1"]))
