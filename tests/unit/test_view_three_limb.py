"""The Foxglove view of the three-limb robot: three limbs drawn 120 degrees apart, the limb
state shown with three bits, the robot's six markers; the four-limb drawing unchanged
(tests/unit/test_view_convert.py)."""

from __future__ import annotations

import math

import foxglove
import pytest

from adapters.foxglove import scene
from adapters.foxglove.geometry import limb_bits, limb_shapes
from adapters.foxglove.model import ViewModel
from adapters.foxglove.projection import load_projection
from adapters.foxglove.status import gait_json
from common import messages as m
from common.robot import load_robot

R3 = load_robot("terresoro3")


def test_three_limbs_120_degrees_apart_limb_1_along_x():
    relaxed = limb_shapes(1, 3)
    assert [s.limb for s in relaxed] == [1, 2, 3] and not any(s.curled for s in relaxed)
    for s, deg in zip(relaxed, (0, 120, 240), strict=True):
        assert math.degrees(math.atan2(s.tip[1], s.tip[0])) % 360 == pytest.approx(deg)
    assert [s.curled for s in limb_shapes(5, 3)] == [True, False, False]  # 100
    assert [s.curled for s in limb_shapes(None, 3)] == [False] * 3
    assert limb_bits(8, 3) == (1, 1, 1)
    with pytest.raises(ValueError, match=r"not in 1\.\.8"):
        limb_bits(9, 3)
    # The four-limb robot's limbs as before: limb 2 along +y.
    assert abs(limb_shapes(9)[1].tip[0]) < 1e-12


def test_the_robot_entity_has_three_limbs_six_markers_and_three_bits(monkeypatch):
    made = {"cubes": 0, "spheres": 0}
    real_cube, real_sphere = scene.CubePrimitive, scene.SpherePrimitive

    def cube(**kw):
        made["cubes"] += 1
        return real_cube(**kw)

    def sphere(**kw):
        made["spheres"] += 1
        return real_sphere(**kw)

    monkeypatch.setattr(scene, "CubePrimitive", cube)
    monkeypatch.setattr(scene, "SpherePrimitive", sphere)
    entity = scene.robot_entity("r1", 5, 1.0, R3.marker_layout, 3)
    assert made == {"cubes": 3, "spheres": 6 + 1}  # three limbs; six markers, one knot
    assert b"r1: state 5 (100)" in entity.encode()
    made.update(cubes=0, spheres=0)
    four = scene.robot_entity("r1", 9, 1.0, [(0.038, 0.0)] * 4)
    assert made == {"cubes": 4, "spheres": 4 + 1}
    assert b"r1: state 9 (1000)" in four.encode()


def test_gait_status_shows_the_robots_limb_bits():
    g = m.GaitStatus(gait="T1", cycle=0, state=5, done=False)
    assert gait_json(g, 3)["limbs"] == "100"
    assert gait_json(g)["limbs"] == "0100"  # the four-limb default
    assert gait_json(m.GaitStatus(gait="T1", cycle=0, state=9, done=False), 3)["limbs"] == ""


def test_the_view_model_draws_the_three_limb_robot(tmp_path):
    ctx = foxglove.Context()
    logged: list[tuple[str, object]] = []
    with foxglove.open_mcap(tmp_path / "view.mcap", context=ctx):
        view = ViewModel("r1", ctx, projection=load_projection(), description=R3)
        real = view.ch.log

        def log(suffix, msg, t_ns, **kw):
            logged.append((suffix, msg))
            real(suffix, msg, t_ns, **kw)

        view.ch.log = log
        # The sim camera's calibration holds the four-limb markers: the robot's six instead.
        assert len(view.projection.marker_layout) == 6
        t = 1_800_000_000_000_000_000
        view.handle("pose", m.Pose(x=0.5, y=0.5, theta=0.0, stamp=1.0), t)
        view.handle("sim/limbs", m.LimbState(state=5, stamp=1.1), t + 1)
        view.handle("gait/status", m.GaitStatus(gait="T1", cycle=0, state=7, done=False), t + 2)
        view.handle("sim/limbs", m.LimbState(state=12, stamp=1.2), t + 3)  # not a state of 8
        view.close()
    robots = [msg.encode() for suffix, msg in logged if suffix == "scene/robot"]
    assert len(robots) == 3  # unknown state, then 5 and 7; 12 is ignored
    assert b"state ?" in robots[0] and b"state 5 (100)" in robots[1]
    assert b"state 7 (110)" in robots[2]
    status = [msg for suffix, msg in logged if suffix == "gait/status"]
    assert status and status[0]["limbs"] == "110"
