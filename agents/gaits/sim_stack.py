"""The simulated robot for the tools that drive a robot without the planner (``gaits tour``):
a private router, the sim body (and its overhead camera), the firmware emulator and the
actuator bridge, each its own process (:class:`~common.processes.ProcessSet`), on free
loopback ports. :meth:`SimStack.start` returns the router's endpoint once the bridge is up.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

from common.processes import ProcessSet, free_port, port_open

__all__ = ["SimOptions", "SimStack"]


@dataclass
class SimOptions:
    """What to simulate: ``speed`` (sim seconds per wall second), the emulated board's
    ``dialect``, the ``world``, the ``robot_model`` (None: default; a file or a variant),
    the body's ``seed``, ``frames`` (render and localize frames: start the camera agent),
    the shared ``config`` file and ``overrides`` (``SECTION.KEY=VALUE``) and the
    ``robot_kind`` (``--robot-kind``; None: the default) for every agent."""

    speed: float = 20.0
    dialect: str = "legacy"
    world: str = "world1"
    robot_model: str | None = None
    seed: int = 0
    frames: bool = False
    config: str | None = None
    overrides: tuple[str, ...] = ()
    robot_kind: str | None = None


class SimStack:
    """Router + sim + emulator + bridge (+ camera with ``opts.frames``); logs in
    ``log_dir``. ``start`` returns the router's endpoint, ``stop`` ends them all."""

    def __init__(self, opts: SimOptions, log_dir: Path):
        if not opts.speed > 0:
            raise ValueError(f"--speed must be > 0, got {opts.speed}")
        self.opts = opts
        self.procs = ProcessSet(log_dir)
        self.endpoint = ""

    def _common(self) -> list[str]:
        out = ["--connect", self.endpoint]
        if self.opts.config:
            out += ["--config", self.opts.config]
        for o in self.opts.overrides:
            out += ["--set", o]
        if self.opts.robot_kind:
            out += ["--robot-kind", self.opts.robot_kind]
        return out

    def start(self, stop: threading.Event) -> str:
        a = self.opts
        port, board = free_port(), free_port()
        self.endpoint = f"tcp/127.0.0.1:{port}"
        router = self.procs.start("router", "router", "--listen", self.endpoint)
        self._until(lambda: port_open(port), "the router", router, stop)
        speed = f"{a.speed:g}"
        sim = ["sim", "--world", a.world, "--speed", speed, "--seed", str(a.seed)]
        if a.robot_model:
            sim += ["--robot-model", a.robot_model]
        if not a.frames:
            sim.append("--no-frames")
        self.procs.start("sim", *sim, *self._common())
        emu = self.procs.start(
            "emulator", "actuator", "emulate", "--dialect", a.dialect,
            "--listen", f"127.0.0.1:{board}", "--speed", speed, "--publish-limbs",
            *self._common(),
        )  # fmt: skip
        self._until(lambda: f"127.0.0.1:{board}" in emu.tail(5), "the emulated board", emu, stop)
        if a.frames:
            self.procs.start("camera", "camera", "--source", "bus", *self._common())
        bridge = ["actuator", "--port", f"socket://127.0.0.1:{board}", "--dialect", a.dialect]
        self.procs.start("actuator", *bridge, *self._common())
        return self.endpoint

    def _until(self, pred, what: str, child, stop: threading.Event, timeout: float = 30) -> None:
        deadline = time.monotonic() + timeout
        while not pred():
            if not child.alive():
                raise RuntimeError(f"{what} exited:\n{child.tail()}")
            if time.monotonic() > deadline or stop.is_set():
                raise RuntimeError(f"{what} did not come up within {timeout:.0f} s")
            time.sleep(0.05)

    def dead(self) -> list:
        return self.procs.dead()

    def stop(self) -> dict:
        return self.procs.stop_all()
