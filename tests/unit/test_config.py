"""Configuration: defaults, file, overrides, errors that name the key, `config show`."""

import subprocess

import pytest
from support import ROOT, terresoro_cmd

from common.config import ConfigError, load_config


def test_defaults_without_file(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("TERRESORO_CONFIG", raising=False)
    cfg = load_config()
    assert cfg.bus.connect == ["tcp/127.0.0.1:7447"]
    assert cfg.bus.mode == "client" and cfg.bus.multicast_scouting is False
    assert cfg.path == ""


def test_file_then_overrides(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text('[bus]\nrobot = "r7"\n[planner]\nresolution = 0.01\n[camera]\nsource = 0\n')
    cfg = load_config(f, ["planner.resolution=0.02", "bus.connect=tcp/127.0.0.5:7447"])
    assert cfg.bus.robot == "r7"
    assert cfg.planner.resolution == 0.02
    assert cfg.bus.connect == ["tcp/127.0.0.5:7447"]
    assert cfg.camera.source == "0"


def test_env_var(tmp_path, monkeypatch):
    f = tmp_path / "env.toml"
    f.write_text("[supervisor]\nerror_threshold = 0.05\n")
    monkeypatch.setenv("TERRESORO_CONFIG", str(f))
    assert load_config().supervisor.error_threshold == 0.05


@pytest.mark.parametrize(
    "text, needle",
    [
        ("[bus]\nrobt = 'r1'\n", "bus.robt"),
        ("[buss]\nrobot = 'r1'\n", "[buss]"),
        ("[planner]\nresolution = 'fine'\n", "planner.resolution"),
        ("[bus]\nconnect = 5\n", "bus.connect"),
        ("[bus]\nwait = 1\n", "bus.wait"),
        ("[bus\n", "not valid TOML"),
    ],
)
def test_bad_files_name_the_key(tmp_path, text, needle):
    f = tmp_path / "bad.toml"
    f.write_text(text)
    with pytest.raises(ConfigError) as e:
        load_config(f)
    assert needle in str(e.value) and str(f) in str(e.value)


def test_bad_override_names_the_key():
    with pytest.raises(ConfigError, match="sim.sped"):
        load_config(None, ["sim.sped=3"])
    with pytest.raises(ConfigError, match="section.key=value"):
        load_config(None, ["oops"])


def test_missing_file_is_an_error(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "nope.toml")


@pytest.mark.system
def test_config_show_prints_effective_values(tmp_path):
    f = tmp_path / "t.toml"
    f.write_text("[sim]\nseed = 42\n")
    out = subprocess.run(
        terresoro_cmd(
            "config", "show", "--config", str(f), "--robot", "r9", "--set", "sim.speed=5"
        ),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    assert (
        'robot = "r9"' in out.stdout and "seed = 42" in out.stdout and "speed = 5.0" in out.stdout
    )
    # What it prints is itself a valid configuration file.
    again = tmp_path / "again.toml"
    again.write_text(out.stdout)
    assert load_config(again).sim.seed == 42


@pytest.mark.system
def test_config_show_reports_bad_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[camera]\nfps = 'fast'\n")
    out = subprocess.run(
        terresoro_cmd("config", "show", "--config", str(f)),
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 2
    assert "camera.fps" in out.stderr and "Traceback" not in out.stderr


def test_robot_kind_names_a_shipped_description_or_a_file_and_refuses_others(tmp_path):
    """[robot] kind (and --robot-kind) picks the robot description; an unknown one is a
    ConfigError naming the key and the shipped descriptions."""
    from agents.cli import build_parser
    from agents.cli.flags import config_from_args

    assert load_config(None, []).robot.kind == "terresoro4"
    assert load_config(None, ["robot.kind=terresoro3"]).robot.description().limbs == 3
    with pytest.raises(
        ConfigError, match=r"robot\.kind.*terresoro5.*shipped: terresoro3, terresoro4"
    ):
        load_config(None, ["robot.kind=terresoro5"])
    args = build_parser().parse_args(["config", "show", "--robot-kind", "terresoro3"])
    assert config_from_args(args).robot.description().n_states == 8
