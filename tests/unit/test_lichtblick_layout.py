"""The layout Lichtblick imports (its own format: ``configById`` and a binary mosaic
``layout``; it does not read the Foxglove app's ``version``/``content`` layouts), shipped
beside ``docs/foxglove-layout.json`` and made from it by ``docs/make_foxglove_layout.py``."""

from __future__ import annotations

import json
import subprocess
import sys

from support import ROOT

from adapters.foxglove import status
from adapters.foxglove.model import channel_topics

SHIPPED = ROOT / "docs" / "foxglove-layout-lichtblick.json"
# Lichtblick's panel ids (the part of a configById key before "!").
PANELS = {"3D", "Image", "Plot", "RosOut"}


def _leaves(node):
    if isinstance(node, str):
        return [node]
    assert set(node) >= {"first", "second", "direction"}, node
    assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
    return _leaves(node["first"]) + _leaves(node["second"])


def test_the_lichtblick_layout_is_shipped_and_made_by_the_script(tmp_path):
    out = tmp_path / "layout.json"
    subprocess.run([sys.executable, str(ROOT / "docs" / "make_foxglove_layout.py"), "r1", str(out)],
                   check=True, capture_output=True)  # fmt: skip
    made = tmp_path / "layout-lichtblick.json"
    assert made.read_text() == SHIPPED.read_text(), "run docs/make_foxglove_layout.py"


def test_the_lichtblick_layout_shows_the_view_s_channels():
    doc = json.loads(SHIPPED.read_text())
    assert set(doc) >= {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    leaves = _leaves(doc["layout"])
    assert sorted(leaves) == sorted(doc["configById"])
    kinds = [k.split("!")[0] for k in leaves]
    assert set(kinds) == PANELS and kinds.count("Plot") == 3
    topics = channel_topics("r1")
    schemas = {
        s["title"]: s for s in (status.SUPERVISOR_SCHEMA, status.GAIT_SCHEMA, status.SURFACE_SCHEMA)
    }
    for key, config in doc["configById"].items():
        kind = key.split("!")[0]
        if kind == "Plot":
            for path in config["paths"]:
                topic, _, field = path["value"].partition(".")
                # a field, or a filtered array's element: probabilities[:]{surface=="x"}.p
                root = field.split("[")[0].split(".")[0]
                assert root in schemas[topics[topic]]["properties"], path
                assert path["enabled"] is True and path["timestampMethod"] == "receiveTime"
        elif kind == "Image":
            assert config["imageMode"]["imageTopic"] in topics
        elif kind == "RosOut":
            assert config["topicToRender"] in topics
        else:
            assert set(config["topics"]) <= set(topics)
