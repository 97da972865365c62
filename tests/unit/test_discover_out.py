"""``gaits discover --out DIR`` knows which robot and settings a folder holds and refuses
another's tours (issue 24), before it starts anything: a ``tours.mcap`` it did not record,
one of other settings, or a file that is no MCAP log at all (it was a traceback)."""

from __future__ import annotations

import json

import pytest

from agents.gaits.discover import DiscoverOptions, run_discover
from agents.gaits.tour import plan_tours
from agents.recorder.log_writer import LogWriter
from common.config import load_config
from common.messages import Event


def _tours(path, seed=0, repeats=3):
    log = LogWriter(path)
    plan = plan_tours(repeats, seed)
    ev = Event(kind="tour_plan", message="tours", source="gaits-tour", data=plan.to_data())
    log.write("terresoro/r1/events", ev.encode(), 1.0)
    log.close()


def _run(out, **kw):
    opts = DiscoverOptions(out=str(out), sim=True, repeats=3, **kw)
    return run_discover(opts, load_config(None, []), say=lambda s: None)


def test_tours_it_did_not_record_are_refused(tmp_path):
    _tours(tmp_path / "tours.mcap")
    with pytest.raises(ValueError, match="not recorded by this discovery") as e:
        _run(tmp_path)
    assert "tours.mcap" in str(e.value) and "--out" in str(e.value)


def test_tours_of_other_settings_are_refused(tmp_path):
    _run_state = {"options": DiscoverOptions(sim=True, repeats=3).identity(), "done": {},
                  "gaits": {}, "figures": {}, "recordings": ["tours.mcap"]}  # fmt: skip
    (tmp_path / "discover.json").write_text(json.dumps(_run_state))
    _tours(tmp_path / "tours.mcap", seed=7)
    with pytest.raises(ValueError, match="seed 7") as e:
        _run(tmp_path)
    assert "tours.mcap" in str(e.value)


def test_a_file_that_is_no_log_is_named_not_a_traceback(tmp_path):
    state = {"options": DiscoverOptions(sim=True, repeats=3).identity(), "done": {},
             "gaits": {}, "figures": {}, "recordings": ["tours.mcap"]}  # fmt: skip
    (tmp_path / "discover.json").write_text(json.dumps(state))
    (tmp_path / "tours.mcap").write_bytes(b"\x89PNG not a log")
    with pytest.raises(ValueError, match="not an MCAP file") as e:
        _run(tmp_path)
    assert "tours.mcap" in str(e.value)
