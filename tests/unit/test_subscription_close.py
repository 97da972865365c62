"""``Subscription.close()`` delivers what its ring still holds (real Zenoh sessions).

Zenoh deletes a ring channel's samples when the subscriber is undeclared: a close that
undeclared at once lost every message published before it that the worker had not taken
yet (the recorder fixed its own path; these tests hold every subscriber to it).
"""

from __future__ import annotations

import threading
import time

import msgpack
import pytest
from support import free_port, wait_until

from common.bus import Bus, BusConfig
from common.messages import Goal

N = 200


@pytest.fixture
def bus():
    """One peer session (samples it puts reach its own subscribers through the rings)."""
    b = Bus(BusConfig(mode="peer", connect=[], listen=[f"tcp/127.0.0.1:{free_port()}"]))
    yield b
    b.close()


def _fill(bus: Bus, slow) -> None:
    """Publish N goals; return once a free-running subscription has all N, i.e. once the
    slow one's ring holds every sample its worker has not taken yet."""
    witness = bus.subscribe("goal", lambda m: None)
    pub = bus.publisher("goal")
    for i in range(N):
        pub.put(Goal(x=float(i), y=0.0))
    assert wait_until(lambda: witness.received == N, timeout=10.0)
    assert slow.received < N, "the slow worker kept up: the test proves nothing"


def _x(kind: str, item) -> float:
    if kind == "typed":
        return item.x
    if kind == "any":
        return item[1].x
    return msgpack.unpackb(item.payload)["x"]  # raw: the bytes as published


@pytest.mark.parametrize("kind", ["typed", "any", "raw"])
def test_close_delivers_what_the_ring_holds(bus, kind):
    got: list[float] = []

    def slow(item) -> None:  # a consumer that falls behind a burst
        time.sleep(0.002)
        got.append(_x(kind, item))

    key = bus.keys.topic("goal")
    if kind == "typed":
        sub = bus.subscribe("goal", slow)
    elif kind == "any":
        sub = bus.subscribe_any(key, slow)
    else:
        sub = bus.subscribe_raw(key, slow)
    _fill(bus, sub)
    sub.close()
    assert got == [float(i) for i in range(N)]  # all of them, in order
    assert sub.dropped == 0 and sub.received == N


def test_bus_close_delivers_what_the_rings_hold():
    b = Bus(BusConfig(mode="peer", connect=[], listen=[f"tcp/127.0.0.1:{free_port()}"]))
    got: list[float] = []
    sub = b.subscribe("goal", lambda m: (time.sleep(0.002), got.append(m.x)))
    _fill(b, sub)
    b.close()
    assert len(got) == N


def test_close_called_by_its_own_callback_returns(bus):
    done = threading.Event()
    holder: dict = {}

    def closing(msg: Goal) -> None:
        holder["sub"].close()
        done.set()

    holder["sub"] = bus.subscribe("goal", closing)
    bus.publisher("goal").put(Goal(x=1.0, y=0.0))
    assert done.wait(5.0)


def test_close_of_a_quiet_subscription_is_prompt(bus):
    sub = bus.subscribe("goal", lambda m: None)
    t0 = time.monotonic()
    sub.close()
    assert time.monotonic() - t0 < 1.0
    assert not sub._worker.is_alive()
