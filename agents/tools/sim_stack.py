"""The simulated robot for the tools that drive a robot without the planner (``gaits tour``):
a private router, the sim body (and its overhead camera), the firmware emulator and the
actuator bridge, each its own process (:class:`~agents.tools.procs.ProcessSet`), on free
loopback ports. :meth:`SimStack.start` returns the router's endpoint once the bridge is up.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

from agents.tools.procs import ProcessSet, free_port, port_open

__all__ = ["SimStack"]


class SimStack:
    """Router + sim + emulator + bridge (+ camera when ``args.poses == 'camera'``).

    ``args`` gives ``speed``, ``dialect``, ``world``, ``robot_model``, ``sim_seed`` and
    ``poses``; ``cfg`` the shared flags (``--config``/``--set`` reach every agent)."""

    def __init__(self, args, cfg, log_dir: Path):
        self.args = args
        self.procs = ProcessSet(log_dir)
        self.endpoint = ""

    def _common(self) -> list[str]:
        out = ["--connect", self.endpoint]
        if getattr(self.args, "config", None):
            out += ["--config", self.args.config]
        for o in getattr(self.args, "set", None) or ():
            out += ["--set", o]
        return out

    def start(self, stop: threading.Event) -> str:
        a = self.args
        port, board = free_port(), free_port()
        self.endpoint = f"tcp/127.0.0.1:{port}"
        router = self.procs.start("router", "router", "--listen", self.endpoint)
        self._until(lambda: port_open(port), "the router", router, stop)
        speed = f"{a.speed:g}"
        sim = ["sim", "--world", a.world, "--speed", speed, "--seed", str(a.sim_seed)]
        if a.robot_model:
            sim += ["--robot-model", a.robot_model]
        if a.poses != "camera":
            sim.append("--no-frames")
        self.procs.start("sim", *sim, *self._common())
        emu = self.procs.start(
            "emulator", "actuator", "emulate", "--dialect", a.dialect,
            "--listen", f"127.0.0.1:{board}", "--speed", speed, "--publish-limbs",
            *self._common(),
        )  # fmt: skip
        self._until(lambda: f"127.0.0.1:{board}" in emu.tail(5), "the emulated board", emu, stop)
        if a.poses == "camera":
            self.procs.start("camera", "camera", "--source", "bus", *self._common())
        bridge = ["actuator", "--port", f"socket://127.0.0.1:{board}", "--dialect", a.dialect]
        if a.dialect == "v1":
            # The emulated board's clock runs --speed times fast, its heartbeat timeout too.
            bridge += ["--set", f"actuator.heartbeat_timeout={min(2.0 * a.speed, 60.0):g}"]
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
