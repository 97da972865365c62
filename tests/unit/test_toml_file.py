"""Every TOML writer of the project (common/toml_file.py under each) round-trips a string
holding a quote, a backslash and a line end, and keeps its header comment."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np

from agents.gaits.library_file import read_record, save_library
from agents.gaits.synthesis import Weights, synthesize
from common import toml_file
from common.config import Config
from common.gaits import GaitLibrary, load_library
from common.world import Obstacle, Polygon, WorldMap, load_world

NASTY = 'say "hi" \\ C:\\path\\n\nsecond line'


def test_helper_prepends_the_header_as_comments_and_writes_atomically(tmp_path):
    text = toml_file.dumps({"a": NASTY, "t": {"b": 1}}, "two\nlines")
    assert text.startswith("# two\n# lines\na = ")
    assert tomllib.loads(text) == {"a": NASTY, "t": {"b": 1}}
    p = toml_file.write(tmp_path / "x.toml", {"a": NASTY})
    assert tomllib.loads(p.read_text(encoding="utf-8")) == {"a": NASTY}
    assert sorted(f.name for f in tmp_path.iterdir()) == ["x.toml"]  # no .tmp left behind


def test_config_round_trips():
    cfg = Config()
    cfg.bus.robot = NASTY
    cfg.bus.connect = [NASTY, "tcp/127.0.0.1:7447"]
    text = cfg.to_toml()
    assert text.startswith("# defaults (no configuration file)")
    data = tomllib.loads(text)
    assert data["bus"]["robot"] == NASTY
    assert data["bus"]["connect"] == [NASTY, "tcp/127.0.0.1:7447"]
    want = {
        s: {k: list(v) if isinstance(v, tuple) else v for k, v in t.items()}
        for s, t in cfg.to_dict().items()
    }
    assert data == want


def test_gait_library_round_trips(tmp_path):
    shipped = load_library("published")
    gaits = {n: dataclasses.replace(g, note=NASTY) for n, g in shipped.gaits.items()}
    lib = GaitLibrary("nasty", gaits, description=NASTY)
    assert lib.to_toml().startswith("# terresoro gait library.")
    lib.save(tmp_path / "lib.toml")
    back = load_library(tmp_path / "lib.toml")
    assert back.description == NASTY and list(back.gaits) == list(lib.gaits)
    for name, g in lib.gaits.items():
        h = back.gaits[name]
        fields = ("name", "role", "states", "period", "label", "cycles_measured", "note")
        assert [getattr(h, f) for f in fields] == [getattr(g, f) for f in fields]
        assert np.array_equal(h.mean, g.mean) and np.array_equal(h.cov, g.cov)


def test_world_round_trips(tmp_path):
    w = WorldMap(
        "nasty",
        2.0,
        1.5,
        obstacles=[
            Obstacle(0.5, 0.5, 0.1, 0.2, 0.3),
            Polygon(((1.0, 1.0), (1.2, 1.0), (1.1, 1.3))),
        ],
        start=(0.2, 0.2, 0.0),
        goal=(1.8, 1.2),
        description=NASTY,
    )
    assert w.to_toml().startswith("# terresoro world:")
    back = load_world(w.save(tmp_path / "w.toml"))
    assert back.description == NASTY
    assert (back.width, back.height, back.start, back.goal) == (w.width, w.height, w.start, w.goal)
    assert back.obstacles == w.obstacles


def test_synthesized_library_round_trips(tmp_path, reference):
    from common.primitives import load_reference_npz

    prims = load_reference_npz(reference / "motion_primitives.npz", drop_trials=(2,))
    res = synthesize(prims, Weights(directions_deg=[90.0]))
    res.warnings.append(NASTY)
    out = save_library(res, tmp_path / "syn.toml", made_by=NASTY)
    assert out.read_text(encoding="utf-8").startswith("# terresoro gait library.")
    rec = read_record(out)
    assert rec["made_by"] == NASTY and rec["warnings"][-1] == NASTY
    assert [s["name"] for s in rec["solved"]] == [g.name for g in res.gaits]
    assert set(load_library(out).gaits) == set(res.library("syn").gaits)
