"""A missing host certificate says which host name was assumed and how to give another."""

import socket

import pytest

from agents.deployment.certs import init_ca
from common.processes import free_port
from common.zenoh_session import BusConfig, BusError, open_session


def test_the_hostname_assumed_is_named_with_the_way_to_set_another(tmp_path):
    init_ca(tmp_path)
    ep = f"tls/127.0.0.1:{free_port()}"
    with pytest.raises(BusError) as e:
        open_session(BusConfig(connect=[ep], certs=str(tmp_path)))
    text = str(e.value)
    assert f"host {socket.gethostname()!r} (this machine's hostname, assumed" in text
    assert "--set bus.host=NAME" in text and "certs issue" in text
    with pytest.raises(BusError) as e:
        open_session(BusConfig(connect=[ep], certs=str(tmp_path), host="logger"))
    assert "host 'logger' ([bus] host)" in str(e.value) and "logger.pem" in str(e.value)
