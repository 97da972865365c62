"""The surface posterior in Foxglove (issue 22): its JSON channel (a schema the open-source
viewers read), the surface in the status line, and ``log export --foxglove`` carrying it."""

from __future__ import annotations

import json

import foxglove
from mcap.reader import make_reader
from support import ROOT
from support.viewer_schema import viewer_refusals

from adapters.foxglove import status
from adapters.foxglove.model import CHANNELS, TOPICS, ViewChannels, ViewModel
from agents.recorder.export import export_foxglove
from agents.recorder.log_writer import LogWriter
from common import messages as m

T0 = 1_700_000_000.0


def _surface(p_carpet: float, k: int, switched=False) -> m.Surface:
    probs = {"black_mat": 1 - p_carpet, "carpet": p_carpet}
    best = max(probs, key=probs.get)
    return m.Surface(
        probabilities=probs, most_likely=best, cycles_since_change=k, cycle=k + 1, gait="T1",
        confident=best, switched=switched, map_surface="black_mat", source="planner",
        stamp=T0 + k,
    )  # fmt: skip


def test_the_surface_channel_is_read_by_the_viewers_and_holds_the_posterior():
    assert "surface" in TOPICS and CHANNELS["surface"] == status.SURFACE_SCHEMA["title"]
    ch = ViewChannels("r1", foxglove.Context()).by_suffix["surface"]
    assert viewer_refusals(json.loads(ch.schema().data), "/r1/surface") == []
    doc = status.surface_json(_surface(0.97, 3, switched=True))
    assert set(doc) == set(status.SURFACE_SCHEMA["properties"])
    assert doc["probabilities"] == [
        {"surface": "black_mat", "p": 1 - 0.97},
        {"surface": "carpet", "p": 0.97},
    ]
    assert doc["confident"] == "carpet" and doc["confident_p"] == 0.97 and doc["switched"]


def test_the_status_line_names_the_surface_only_with_several():
    one = m.SupervisorStatus(mode="executing", distance_to_goal=0.123)
    assert status.status_line(one) == "executing  goal 12.3 cm"
    assert "surface" not in status.supervisor_json(one)  # one library: as before
    two = m.SupervisorStatus(mode="executing", distance_to_goal=0.123, surface="carpet")
    assert status.status_line(two) == "executing  goal 12.3 cm  on carpet"
    assert (
        status.status_line(two, _surface(0.97, 2)) == "executing  goal 12.3 cm  on carpet (p 0.97)"
    )
    assert status.supervisor_json(two)["surface"] == "carpet"


def test_the_model_draws_the_surface_in_the_status_line():
    view = ViewModel("r1", foxglove.Context())
    assert view.handle("surface", _surface(0.95, 4), 1)
    view.handle("supervisor/status", m.SupervisorStatus(mode="executing", surface="carpet"), 2)
    assert view._status_line == "executing  on carpet (p 0.95)"
    view.close()


def test_log_export_carries_the_surface(tmp_path):
    src = tmp_path / "run.mcap"
    log = LogWriter(src)
    for k, p in enumerate((0.02, 0.4, 0.93, 0.99)):
        msg = _surface(p, k, switched=k == 2)
        log.write(f"terresoro/r1/{msg.TOPIC}", msg.encode(), msg.stamp + 0.001)
    st = m.SupervisorStatus(mode="executing", surface="carpet", stamp=T0 + 4)
    log.write("terresoro/r1/supervisor/status", st.encode(), st.stamp)
    log.close()
    with open(src, "rb") as f:  # the recorder's writer names the message type
        summary = make_reader(f).get_summary()
    kinds = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
    assert kinds["terresoro/r1/surface"] == "terresoro.Surface"
    out = tmp_path / "run.foxglove.mcap"
    export_foxglove(src, out)
    with open(out, "rb") as f:
        reader = make_reader(f)
        got = [(c.topic, json.loads(msg.data)) for _, c, msg in reader.iter_messages()
               if c.topic in ("/r1/surface", "/r1/supervisor/status")]  # fmt: skip
    surfaces = [d for t, d in got if t == "/r1/surface"]
    assert [d["confident_p"] for d in surfaces] == [0.98, 0.6, 0.93, 0.99]
    assert [d["switched"] for d in surfaces] == [False, False, True, False]
    assert [d["surface"] for t, d in got if t == "/r1/supervisor/status"] == ["carpet"]


def test_the_layout_plots_every_shipped_surface():
    from common.gaits import GAITS_DIR, load_libraries

    doc = json.loads((ROOT / "docs" / "foxglove-layout-lichtblick.json").read_text())
    plotted = {
        path["value"]
        for key, config in doc["configById"].items()
        if key.startswith("Plot!")
        for path in config["paths"]
    }
    shipped = {s for f in GAITS_DIR.glob("*.toml") for s in load_libraries(f).surfaces if s}
    assert "carpet" in shipped
    for name in shipped:
        assert f'/r1/surface.probabilities[:]{{surface=="{name}"}}.p' in plotted, name
    assert "/r1/surface.confident_p" in plotted
