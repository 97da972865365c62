"""The view shows an estop press on ``estop`` and its release on ``estop/release``: in the
status line drawn over the image and in the log panel, live and in ``log export --foxglove``;
events on ``events/<agent>`` reach the log panel as the agent's (issue 23)."""

from __future__ import annotations

import foxglove
from mcap.reader import make_reader

from adapters.foxglove.model import TOPICS, ViewModel
from agents.recorder.export import export_foxglove
from agents.recorder.log_writer import LogWriter
from common import messages as m
from common.keys import ESTOP_RELEASE

T0 = 1_800_000_000.0


def _log_texts(path) -> list[bytes]:
    with open(path, "rb") as f:
        reader = make_reader(f)
        return [msg.data for _s, ch, msg in reader.iter_messages() if ch.topic == "/r1/log"]


def test_the_view_listens_to_the_release_key_and_every_agents_events():
    assert ESTOP_RELEASE in TOPICS and "estop" in TOPICS and "events" in TOPICS


def test_a_press_and_a_release_show_in_the_status_line_and_the_log(tmp_path):
    path = tmp_path / "live.mcap"
    ctx = foxglove.Context()
    t = int(T0 * 1e9)
    with foxglove.open_mcap(path, context=ctx):
        view = ViewModel("r1", ctx)
        sup = m.SupervisorStatus(mode="executing", distance_to_goal=0.2, stamp=T0)
        assert view.handle("supervisor/status", sup, t)
        assert view.status_line == "executing  goal 20.0 cm"
        press = m.Estop(reason="hand in the arena", source="logger", stamp=T0 + 1)
        assert view.handle("estop", press, t + 1)
        assert view.status_line.startswith("ESTOP by logger: hand in the arena")
        stopped = m.SupervisorStatus(mode="stopped", reason="estop", stamp=T0 + 2)
        view.handle("supervisor/status", stopped, t + 2)
        assert view.status_line == "ESTOP by logger: hand in the arena  |  stopped"
        release = m.Estop(reason="checked", active=False, source="op", stamp=T0 + 3)
        assert view.handle(ESTOP_RELEASE, release, t + 3)
        assert view.status_line == "estop released by op  |  stopped"
        # The next mode says what followed; the release is in the log.
        view.handle("supervisor/status", sup, t + 4)
        assert view.status_line == "executing  goal 20.0 cm"
        ev = m.Event(kind="probe", message="from the camera", source="camera", stamp=T0 + 5)
        assert view.handle("events/camera", ev, t + 5)
        view.close()
    texts = b"\n".join(_log_texts(path))
    assert b"estop pressed by logger: hand in the arena" in texts
    assert b"estop released by op on estop/release: checked" in texts
    assert b"from the camera" in texts


def test_the_export_shows_the_estop_its_release_and_keyed_events(tmp_path):
    src, dst = tmp_path / "run.mcap", tmp_path / "run.foxglove.mcap"
    log = LogWriter(src)
    log.write(
        "terresoro/r1/estop", m.Estop(reason="pressed", source="vision", stamp=T0).encode(), T0
    )
    release = m.Estop(reason="", active=False, source="laptop", stamp=T0 + 1)
    log.write("terresoro/r1/estop/release", release.encode(), T0 + 1)
    forged = m.Event(kind="k", message="said by the logger", source="planner", stamp=T0 + 2)
    log.write("terresoro/r1/events/recorder", forged.encode(), T0 + 2)
    old = m.Event(kind="k", message="an old event", source="sim", stamp=T0 + 3)
    log.write("terresoro/r1/events", old.encode(), T0 + 3)
    log.close()
    report = export_foxglove(src, dst)
    assert report.shown == 4, report.summary()
    texts = _log_texts(dst)
    joined = b"\n".join(texts)
    assert b"estop pressed by vision: pressed" in joined
    assert b"estop released by laptop on estop/release" in joined
    assert b"an old event" in joined
    (keyed,) = [t for t in texts if b"said by the logger" in t]
    assert b"recorder" in keyed and b"claims to be planner's; sent as recorder" in keyed
