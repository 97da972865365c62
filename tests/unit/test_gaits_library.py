"""Gait libraries per robot and surface: today's files unchanged, per-surface files round-trip,
every bad file refused naming the file, the key and the reason."""

from __future__ import annotations

import dataclasses
import tomllib

import numpy as np
import pytest
from support import ROOT

from common.gaits import (
    GaitError,
    GaitLibraries,
    GaitLibrary,
    load_libraries,
    load_library,
)


def _three_limb(name: str, surface: str, shift: float = 0.0) -> GaitLibrary:
    """A three-limb library (states 1..8, 0.55 s a state) of the gait runs' gaits A and D."""
    pub = load_library("published")
    r = dataclasses.replace(pub["B"], name="D", states=(4, 2, 1), period=3 * 0.55)
    t = dataclasses.replace(
        pub["G"], name="A", states=(6, 3), period=2 * 0.55, mean=pub["G"].mean + shift
    )
    return GaitLibrary(name, {"D": r, "A": t}, f"{surface} gaits", robot="terresoro3",
                       surface=surface)  # fmt: skip


def test_todays_four_limb_files_load_unchanged_as_one_library_for_an_unnamed_surface(tmp_path):
    # today's files: every shipped library but the other robots' (gaits/terresoro3.toml)
    # (terresoro4_surfaces.toml: one library per synthetic surface, not one of those files)
    others = ("terresoro3", "terresoro4_surfaces")
    shipped = [p for p in sorted((ROOT / "gaits").glob("*.toml")) if p.stem not in others]
    assert shipped, "no shipped library"
    for path in shipped:
        lib = load_library(path)
        assert (lib.robot, lib.surface, lib.n_states) == ("terresoro4", "", 16)
        libs = load_libraries(path)
        assert libs.robot == "terresoro4" and libs.surfaces == [""]
        assert libs[""].gaits.keys() == lib.gaits.keys()
        # Written back, the file has no robot or surface key: it is the file it was.
        data = lib.to_toml_data()
        assert "robot" not in data and "surface" not in data
        assert tomllib.loads(lib.to_toml()) == {
            k: v for k, v in tomllib.loads(path.read_text()).items() if k in data
        }
        lib.save(tmp_path / "again.toml")
        assert (tmp_path / "again.toml").read_text() == lib.to_toml()
    # The positional form of before still builds a four-limb library.
    pub = load_library("published")
    same = GaitLibrary("p", pub.gaits, "d", "somewhere")
    assert same.robot == "terresoro4" and same.surface == ""


def test_a_per_surface_library_round_trips(tmp_path):
    libs = GaitLibraries("terresoro3", description="the three-limb robot")
    for k, surface in enumerate(("black_mat", "whiteboard", "carpet")):
        libs.add(_three_limb(surface, surface, shift=0.001 * k))
    path = libs.save(tmp_path / "terresoro3.toml")
    text = path.read_text()
    assert text.startswith("# terresoro gait library.") and text.count("[[library]]") == 3
    back = load_libraries(path)
    assert back.robot == "terresoro3" and back.surfaces == ["black_mat", "whiteboard", "carpet"]
    for surface in back.surfaces:
        a, b = libs[surface], back[surface]
        assert (b.name, b.surface, b.robot, b.description) == (a.name, a.surface, "terresoro3",
                                                                a.description)  # fmt: skip
        for g in a:
            h = b[g.name]
            assert (h.states, h.role, h.period, h.label) == (g.states, g.role, g.period, g.label)
            np.testing.assert_array_equal(h.mean, g.mean)
            np.testing.assert_array_equal(h.cov, g.cov)
    carpet = load_library(path, surface="carpet")
    assert carpet.surface == "carpet" and carpet["A"].mean[0] == pytest.approx(
        libs["carpet"]["A"].mean[0]
    )
    with pytest.raises(GaitError, match="holds libraries for surfaces 'black_mat', 'whiteboard'"):
        load_library(path)
    with pytest.raises(GaitError, match="no library for surface 'sand'.*'carpet'"):
        load_library(path, surface="sand")
    # One library per file, and the files together, are the same libraries.
    files = []
    for surface in back.surfaces:
        p = tmp_path / f"{surface}.toml"
        back[surface].save(p)
        files.append(p)
        flat = tomllib.loads(p.read_text())
        assert flat["robot"] == "terresoro3" and flat["surface"] == surface
    joined = load_libraries(*files)
    assert joined.surfaces == back.surfaces
    # A period left out is the robot's time per state times the states.
    short = path.read_text().replace("period = 1.1\n", "", 1)
    (tmp_path / "short.toml").write_text(short)
    assert load_library(tmp_path / "short.toml", "black_mat")["A"].period == pytest.approx(1.1)


GOOD3 = """
robot = "terresoro3"
surface = "carpet"
name = "c"
[[gait]]
name = "D"
role = "rotation"
states = [4, 2, 1]
motion = [0.0, 0.0, 0.2]
[[gait]]
name = "A"
role = "translation"
states = [6, 3]
motion = [0.01, 0.0, 0.0]
"""


def _last(text: str, old: str, new: str) -> str:
    k = text.rindex(old)
    return text[:k] + new + text[k + len(old) :]


def _sections(*surfaces):
    body = 'robot = "terresoro3"\n'
    for s in surfaces:
        body += f'[[library]]\nsurface = "{s}"\n'
        for name, role, states in (("D", "rotation", "[4, 2, 1]"), ("A", "translation", "[6, 3]")):
            body += (
                f'[[library.gait]]\nname = "{name}"\nrole = "{role}"\nstates = {states}\n'
                "motion = [0.0, 0.0, 0.1]\n"
            )
    return body


@pytest.mark.parametrize(
    "text, message",
    [
        (GOOD3.replace('"terresoro3"', '"terresoro5"'),
         r"key 'robot': unknown robot 'terresoro5'.*shipped: terresoro3, terresoro4"),
        (GOOD3.replace('"terresoro3"', "3"), r"key 'robot' must be a robot's name"),
        (GOOD3.replace("[6, 3]", "[6, 9]"),
         r"gait #2: gait 'A': state 9 is not a state number in 1..8 \(robot 'terresoro3' has 8"),
        (GOOD3.replace("[6, 3]", "[3, 15, 1]"),
         r"state 15 is not a state number in 1..8.*a gait of a robot with more limbs"),
        (GOOD3.replace("[6, 3]", "[0, 3]"), r"state 0 is not a state number in 1..8"),
        (GOOD3.replace('surface = "carpet"', "surface = 7"), r"key 'surface' must be a surface"),
        (GOOD3.replace('surface = "carpet"', 'surface = " carpet"'), r"key 'surface'"),
        (_sections("carpet", "carpet"),
         r"library #2: key 'surface': two libraries for surface 'carpet' \(the first in "
         r".*library #1\)"),
        (_sections("carpet") + GOOD3.split('name = "c"')[1],
         r"keys 'gait' and 'library': a file holds either one library"),
        (_sections("carpet").replace('surface = "carpet"\n', ""),
         r"library #1: key 'surface' must be a surface's name, got None"),
        (_sections("carpet").replace('surface = "carpet"', 'surface = "carpet"\nspeed = 2'),
         r"library #1: unknown keys \['speed'\]"),
        (_last(_sections("mat", "carpet"), "[6, 3]", "[6, 12]"),
         r"library #2 \(surface 'carpet'\), gait #2: gait 'A': state 12"),
        ('robot = "terresoro3"\nlibrary = 3\n', r"key 'library' must be \[\[library\]\] tables"),
    ],
)  # fmt: skip
def test_every_bad_file_is_refused_naming_file_key_and_reason(tmp_path, text, message):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(GaitError, match=message) as e:
        load_libraries(p)
    assert str(p) in str(e.value)


def test_two_files_for_one_surface_or_of_two_robots_are_refused(tmp_path):
    a, b, four = tmp_path / "a.toml", tmp_path / "b.toml", tmp_path / "four.toml"
    a.write_text(GOOD3)
    b.write_text(GOOD3.replace('name = "c"', 'name = "c2"'))
    with pytest.raises(GaitError, match=r"b.toml: key 'surface': two libraries for surface "
                       r"'carpet' \(the first in .*a.toml\)"):  # fmt: skip
        load_libraries(a, b)
    load_library("published").save(four)
    with pytest.raises(GaitError, match=r"four.toml: key 'robot': library 'published' is of "
                       r"robot 'terresoro4', the others of 'terresoro3'"):  # fmt: skip
        load_libraries(a, four)
    libs = load_libraries(a)
    with pytest.raises(GaitError, match="two libraries for surface 'carpet'"):
        libs.add(load_library(b))


def test_a_robot_described_in_a_file_beside_the_library(tmp_path):
    desc = (ROOT / "common/robots/terresoro3.toml").read_text()
    (tmp_path / "mine.toml").write_text(desc.replace('name = "terresoro3"', 'name = "mine"'))
    (tmp_path / "lib.toml").write_text(GOOD3.replace('"terresoro3"', '"mine.toml"'))
    lib = load_library(tmp_path / "lib.toml")
    assert lib.n_states == 8 and lib["A"].period == pytest.approx(2 * 0.55)
    assert lib.robot == str(tmp_path / "mine.toml")
