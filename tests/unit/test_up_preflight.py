"""`terresoro up` and `up --print` check the whole deployment file and this host's
certificates before starting anything (issue 24), exit 2 with every problem found."""

from __future__ import annotations

import datetime as dt
import shutil

import pytest

from agents.cli import main
from agents.deployment import certs
from agents.deployment.deployment import DeploymentError, load_deployment
from agents.deployment.preflight import check_host

GOOD = """
robot = "r7"
[hosts.bench]
router = true
port = 17999
[hosts.bench.agents.actuator]
args = ["--port", "socket://127.0.0.1:1", "--dialect", "v1"]
set = ["actuator.heartbeat_timeout=40"]
[hosts.laptop.agents.planner]
args = ["--world", "world1"]
"""


def _file(tmp_path, text):
    path = tmp_path / "deployment.toml"
    path.write_text(text)
    return path


def test_a_good_file_prints_its_commands(tmp_path, capsys):
    path = _file(tmp_path, GOOD)
    assert main(["up", str(path), "--host", "bench", "--print"]) == 0
    assert "actuator: terresoro actuator --port" in capsys.readouterr().out


@pytest.mark.parametrize("command", [["--print"], []])
def test_every_bad_set_key_and_option_of_every_host_is_reported_before_anything_starts(
    tmp_path, capsys, command
):
    bad = (
        GOOD.replace('"actuator.heartbeat_timeout=40"', '"actuator.watchdg=1", "sim.speed=fast"')
        .replace('"--world", "world1"', '"--world", "world1", "--frobnicate"')
        .replace('"v1"', '"v3"')
    )
    path = _file(tmp_path, bad)
    assert main(["up", str(path), "--host", "bench", *command]) == 2
    err = capsys.readouterr().err
    assert "3 problem(s), nothing started" in err
    assert "[hosts.bench.agents.actuator]: set: config key 'actuator.watchdg' is unknown" in err
    assert "config key 'sim.speed' must be a number, got 'fast'" in err
    # laptop's planner is checked too, though this is bench.
    assert "[hosts.laptop.agents.planner]" in err and "unrecognized arguments: --frobnicate" in err
    assert not (tmp_path / "logs").exists()  # nothing ran


def test_a_bad_option_value_is_named(tmp_path):
    path = _file(tmp_path, GOOD.replace('"v1"', '"v3"'))
    with pytest.raises(DeploymentError) as e:
        check_host(load_deployment(path), "bench")
    assert "[hosts.bench.agents.actuator]" in str(e.value)
    assert "argument --dialect: invalid choice: 'v3'" in str(e.value)


def test_the_set_keys_are_read_against_the_config_file_the_agents_read(tmp_path):
    path = _file(tmp_path, GOOD)
    (tmp_path / "terresoro.toml").write_text("[actuator]\nwatchdg = 1.0\n")
    with pytest.raises(DeploymentError, match="terresoro.toml: config key 'actuator.watchdg'"):
        check_host(load_deployment(path), "bench")


@pytest.fixture
def secure(tmp_path):
    path = _file(tmp_path, GOOD.replace('robot = "r7"', 'robot = "r7"\n[security]\ncerts = "pki"'))
    pki = tmp_path / "pki"
    certs.init_ca(pki)
    for name in ("bench", "bench-router", "laptop"):
        certs.issue(pki, name)
    return path, pki


def test_the_hosts_certificates_are_checked_first(secure, capsys):
    path, pki = secure
    dep = load_deployment(path)
    check_host(dep, "bench")  # all good
    (pki / "bench-router.pem").unlink()
    with pytest.raises(DeploymentError) as e:
        check_host(dep, "bench")
    assert "bench-router.pem does not exist (host bench's router uses it)" in str(e.value)
    assert "terresoro certs issue" in str(e.value)
    check_host(dep, "laptop")  # laptop has no router: its own certificate only
    assert main(["up", str(path), "--host", "bench", "--print"]) == 2
    assert "bench-router.pem does not exist" in capsys.readouterr().err


def test_a_key_of_another_host_another_ca_and_an_expired_certificate_are_refused(secure):
    path, pki = secure
    dep = load_deployment(path)
    shutil.copy(pki / "laptop.key", pki / "bench.key")
    with pytest.raises(DeploymentError, match="bench.key does not belong to certificate"):
        check_host(dep, "bench")
    old = dt.datetime.now(dt.UTC) - dt.timedelta(days=30)
    certs.issue(pki, "bench", days=1, not_before=old, force=True)
    with pytest.raises(DeploymentError, match="bench.pem expired on"):
        check_host(dep, "bench")
    certs.issue(pki, "bench", force=True)
    other = pki.parent / "other-ca"
    certs.init_ca(other)
    certs.issue(other, "bench-router")
    for ext in ("pem", "key"):
        shutil.copy(other / f"bench-router.{ext}", pki / f"bench-router.{ext}")
    with pytest.raises(DeploymentError, match="bench-router.pem was not issued by the lab CA"):
        check_host(dep, "bench")
