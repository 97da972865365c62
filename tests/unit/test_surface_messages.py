"""The surface fields and the ``surface`` topic on the wire.

The bytes below were captured when the fields were added (issue 22) and pin them from then
on, as test_messages_golden.py pins the older types: a World, Plan or SupervisorStatus that
names no surface keeps its old bytes there (``LATE_FIELDS``), one that does carries the new
keys last, and ``Surface`` is a plain map any msgpack script reads.
"""

import msgpack
import pytest

from common import messages as m
from common.world import WorldMap, load_world

PINNED = [
    (
        lambda: m.Surface(
            probabilities={"black_mat": 0.9, "carpet": 0.1},
            most_likely="black_mat",
            cycles_since_change=4,
            cycle=12,
            gait="T1",
            confident="black_mat",
            map_surface="black_mat",
            source="planner",
            stamp=3.0,
            seq=5,
        ),
        "8bad70726f626162696c697469657382a9626c61636b5f6d6174cb3feccccccccccccda6636172706574cb3f"
        "b999999999999aab6d6f73745f6c696b656c79a9626c61636b5f6d6174b36379636c65735f73696e63655f63"
        "68616e676504a56379636c650ca467616974a25431a9636f6e666964656e74a9626c61636b5f6d6174a87377"
        "697463686564c2ab6d61705f73757266616365a9626c61636b5f6d6174a6736f75726365a7706c616e6e6572"
        "a57374616d70cb4008000000000000a373657105",
    ),
    (
        lambda: m.World(
            name="w",
            width=2.0,
            height=1.0,
            surface="black_mat",
            surfaces=[m.SurfaceArea("carpet", [[0.5, 0.0], [1.0, 0.0], [1.0, 1.0], [0.5, 1.0]])],
        ),
        "8ea46e616d65a177a57769647468cb4000000000000000a6686569676874cb3ff0000000000000a96f627374"
        "61636c657390a467726964c0a57374617274c0a4676f616cc0ab676f616c5f726164697573cb3fa99999999999"
        "9aa57374616d70cb0000000000000000a3736571ffa6736f75726365a0a8706f6c79676f6e7390a773757266"
        "616365a9626c61636b5f6d6174a873757266616365739183a773757266616365a6636172706574a6706f696e"
        "74739492cb3fe0000000000000cb000000000000000092cb3ff0000000000000cb000000000000000092cb3f"
        "f0000000000000cb3ff000000000000092cb3fe0000000000000cb3ff0000000000000a56c61796572a4626f"
        "7468",
    ),
    (
        lambda: m.Plan(
            plan_id=2,
            steps=[m.PlanStep("R", 1), m.PlanStep("T1", 2)],
            predicted=[[0, 0, 0]] * 4,
            surfaces=["black_mat", "carpet"],
        ),
        "8fa7706c616e5f696402a573746570739282a467616974a152a66379636c65730182a467616974a25431a663"
        "79636c657302a97072656469637465649493000000930000009300000093000000a6726561736f6ea7696e69"
        "7469616ca4636f7374cb0000000000000000a5737461727493cb0000000000000000cb0000000000000000cb"
        "0000000000000000a4676f616c92cb0000000000000000cb0000000000000000ab676f616c5f726164697573"
        "cb3fa999999999999aa6737461747573a26f6bae6e6f5f706c616e5f726561736f6ea0aa657870616e73696f"
        "6e7300ad706c616e6e696e675f74696d65cb0000000000000000a57374616d70cb0000000000000000a37365"
        "71ffa8737572666163657392a9626c61636b5f6d6174a6636172706574",
    ),
]


@pytest.mark.parametrize("make, golden", PINNED, ids=lambda v: getattr(v, "__name__", "bytes"))
def test_surface_fields_keep_their_bytes(make, golden):
    msg = make()
    assert msg.encode().hex() == golden
    back = type(msg).decode(bytes.fromhex(golden))
    assert back == msg
    assert msgpack.unpackb(bytes.fromhex(golden)) == msg.to_dict()


def test_a_message_without_surfaces_has_no_surface_keys():
    data = msgpack.unpackb(m.World(name="w", width=1.0, height=1.0).encode())
    assert "surface" not in data and "surfaces" not in data
    status = msgpack.unpackb(m.SupervisorStatus(mode="idle").encode())
    assert "surface" not in status


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(probabilities={}, most_likely="a"), "probabilities"),
        (dict(probabilities={"a": 1.0}, most_likely="b"), "most_likely"),
        (dict(probabilities={"a": 1.5}, most_likely="a"), "probabilities.a"),
        (
            dict(probabilities={"a": 1.0}, most_likely="a", cycles_since_change=-1),
            "cycles_since_change",
        ),
    ],
)
def test_a_bad_surface_message_names_its_field(kwargs, field):
    with pytest.raises(m.MessageError) as e:
        m.Surface(**kwargs).encode()
    assert e.value.field == field


def test_plan_surfaces_must_match_its_steps():
    plan = m.Plan(
        plan_id=1, steps=[m.PlanStep("R", 1)], predicted=[[0, 0, 0]] * 2, surfaces=["a", "b"]
    )
    with pytest.raises(m.MessageError) as e:
        plan.encode()
    assert e.value.field == "surfaces"


def _world(tmp_path, text: str):
    p = tmp_path / "w.toml"
    p.write_text('name = "w"\nwidth = 2.0\nheight = 1.0\n' + text)
    return load_world(p)


def test_world_file_surfaces_last_region_wins_and_layers(tmp_path):
    w = _world(
        tmp_path,
        'surface = "black_mat"\n'
        '[[surface_region]]\nsurface = "carpet"\nrect = [0.5, 0.0, 1.5, 1.0]\n'
        '[[surface_region]]\nsurface = "whiteboard"\npoints = [[1.0, 0.0], [1.2, 0.0], [1.2, 1.0], [1.0, 1.0]]\n'
        '[[surface_region]]\nsurface = "carpet"\nrect = [0.0, 0.0, 0.2, 0.2]\nlayer = "floor"\n',
    )
    assert w.surface_at(0.3, 0.5) == "black_mat"
    assert w.surface_at(0.7, 0.5) == "carpet"
    assert w.surface_at(1.1, 0.5) == "whiteboard"  # listed later: paints over the carpet
    assert w.surface_at(0.1, 0.1) == "black_mat"  # the floor-only patch is not on the map
    assert w.surface_at(0.1, 0.1, layer="floor") == "carpet"
    names, index = w.surface_index([0.3, 0.7, 1.1], [0.5, 0.5, 0.5])
    assert [names[i] for i in index] == ["black_mat", "carpet", "whiteboard"]
    # Through the message and the file and back, the same surfaces.
    back = WorldMap.from_message(m.World.decode(w.to_message().encode()))
    assert [back.surface_at(x, 0.5) for x in (0.3, 0.7, 1.1)] == [
        "black_mat",
        "carpet",
        "whiteboard",
    ]
    assert back.surface_at(0.1, 0.1, layer="floor") == "carpet"
    again = tmp_path / "again.toml"
    w.save(again)
    w2 = load_world(again)
    assert w2.surface == "black_mat" and len(w2.surfaces) == 3
    assert w2.surface_at(0.1, 0.1, layer="floor") == "carpet"


@pytest.mark.parametrize(
    "text, words",
    [
        (
            '[[surface_region]]\nsurface = "carpet"\nrect = [0, 0, 1, 1]\n',
            "must name the floor's 'surface'",
        ),
        ('surface = "a b"\n', "is not a name"),
        ('surface = "m"\n[[surface_region]]\nsurface = "c"\nrect = [1, 0, 0, 1]\n', "xmax > xmin"),
        ('surface = "m"\n[[surface_region]]\nsurface = "c"\n', "exactly one of 'rect'"),
        (
            'surface = "m"\n[[surface_region]]\nsurface = "c"\nrect = [0, 0, 1, 1]\nlayer = "x"\n',
            "'layer' must be one of",
        ),
        ('surface = "m"\n[[surface_region]]\nrect = [0, 0, 1, 1]\n', "missing 'surface'"),
    ],
)
def test_bad_surface_regions_are_refused_with_the_reason(tmp_path, text, words):
    from common.world import WorldError

    with pytest.raises(WorldError) as e:
        _world(tmp_path, text)
    assert words in str(e.value) and "w.toml" in str(e.value)


def test_unknown_surface_names_the_known_ones():
    from common.world_surfaces import SurfaceError, check_surfaces

    with pytest.raises(SurfaceError) as e:
        check_surfaces(["black_mat", "lino"], ["black_mat", "carpet"], "world w", "terresoro3")
    assert "'lino'" in str(e.value) and "'carpet'" in str(e.value) and "terresoro3" in str(e.value)
