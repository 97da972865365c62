"""``terresoro view`` blames what failed: a missing router is not a busy port."""

from agents.cli import main
from agents.view.agent import ViewAgent
from common.bus import BusError


def test_a_bus_failure_while_starting_is_not_reported_as_the_port(monkeypatch, capsys):
    def setup(self):
        raise BusError("cannot reach a Zenoh router at tcp/127.0.0.1:1: no answer")

    monkeypatch.setattr(ViewAgent, "open_bus", lambda self: None)
    monkeypatch.setattr(ViewAgent, "setup", setup)
    monkeypatch.setattr(ViewAgent, "teardown", lambda self: None)
    assert main(["view", "--port", "0"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach a Zenoh router" in err and "cannot serve" not in err
