"""Waiting for an absent router (``--wait``) is interruptible and says what it waits for."""

import threading
import time

import pytest

from common import lifecycle
from common.processes import free_port
from common.zenoh_session import BusConfig, open_session


def test_a_stop_ends_the_wait_for_an_absent_router(monkeypatch, capsys):
    stop = threading.Event()
    monkeypatch.setattr(lifecycle, "_current", stop)
    monkeypatch.setattr(lifecycle, "_signum", 15)
    ep = f"tcp/127.0.0.1:{free_port()}"
    threading.Timer(0.6, stop.set).start()
    t0 = time.monotonic()
    with pytest.raises(lifecycle.Interrupted) as e:
        open_session(BusConfig(connect=[ep], wait=True))
    assert time.monotonic() - t0 < 1.8
    assert e.value.exit_code == 143 and ep in e.value.what
    assert capsys.readouterr().err.count(f"waiting for the router at {ep}") == 1
