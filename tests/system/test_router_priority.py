"""``terresoro router`` runs its forwarding threads (Zenoh's rx-N, tx-N) real time where the
OS allows it, those of links that connect later too, and says so; ``--no-priority`` leaves
them to the plain scheduler. Where real time is not permitted it says why and runs."""

from __future__ import annotations

import os
import subprocess

import pytest
from support import ROOT, free_port, port_open, stop_processes, terresoro_cmd, wait_until

from agents.cli.bus_commands import ROUTER_FORWARDERS
from common.bus import Bus, BusConfig
from common.realtime import realtime_permitted


def _threads(pid: int) -> dict[str, int]:
    """name/tid -> scheduling policy of each Zenoh thread of process ``pid``."""
    out = {}
    for tid in os.listdir(f"/proc/{pid}/task"):
        try:
            with open(f"/proc/{pid}/task/{tid}/comm") as f:
                name = f.read().strip()
            if name.startswith(ROUTER_FORWARDERS):
                out[f"{name}/{tid}"] = os.sched_getscheduler(int(tid))
        except OSError:
            continue
    return out


@pytest.mark.parametrize("flags", [[], ["--no-priority"]], ids=["default", "no-priority"])
def test_router_forwarding_threads_real_time(flags):
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    proc = subprocess.Popen(
        terresoro_cmd("router", "--listen", endpoint, *flags),
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    try:
        wait_until(lambda: port_open(port) or proc.poll() is not None, what="the router")
        assert proc.poll() is None
        # two clients, one after the other: the second link's rx thread comes later
        with Bus(BusConfig(connect=[endpoint])), Bus(BusConfig(connect=[endpoint])):
            wait_until(lambda: any(n.startswith("rx-") for n in _threads(proc.pid)))
            if flags or not realtime_permitted():
                wait_until(lambda: _threads(proc.pid), what="the forwarding threads")
                assert set(_threads(proc.pid).values()) == {os.SCHED_OTHER}
            else:  # every forwarding thread, including the later link's, within ~1 s
                wait_until(
                    lambda: set(_threads(proc.pid).values()) == {os.SCHED_FIFO},
                    what="every rx/tx thread SCHED_FIFO",
                )
    finally:
        stop_processes([proc])
    out = proc.stdout.read()
    if flags:
        assert "forwarding threads" not in out
    elif realtime_permitted():
        assert "forwarding threads (Zenoh's) SCHED_FIFO" in out
    else:
        assert "forwarding threads on normal scheduling (real time not permitted" in out
