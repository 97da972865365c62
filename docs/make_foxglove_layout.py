"""Write ``docs/foxglove-layout.json``: the Foxglove layout for ``terresoro view`` and
exported logs (robot r1), built with the SDK's ``foxglove.layouts``; and beside it
``docs/foxglove-layout-lichtblick.json``, the same layout in the format Lichtblick (and the
old Foxglove Studio) imports: they do not read the Foxglove app's ``version``/``content``
layouts, but panels keyed ``Type!id`` in ``configById`` and a binary split tree.

    .venv/bin/python docs/make_foxglove_layout.py            # robot r1
    .venv/bin/python docs/make_foxglove_layout.py r2 out.json   # and out-lichtblick.json

Panels: the 3D scene (world frame; points clicked with the publish tool go to
/clicked_point, a goal with ``terresoro view --allow-goals``), the camera image with its
annotations, the position and heading errors over time (the paper's Fig. 5) with the
distance to the goal, the surface posterior (the probability of every surface the shipped
gait libraries name, one series each, and of the confident surface; issue 22), and the log
(events, plans, mode changes). Run it again after shipping a library of a new surface.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
from common.gaits import GAITS_DIR, load_libraries  # noqa: E402

OUT = Path(__file__).resolve().parent / "foxglove-layout.json"


# The surfaces of the shipped libraries: the three-limb robot's real ones
# (gaits/terresoro3.toml) and the four-limb robot's synthetic ones named after the
# simulator's variants (gaits/terresoro4_surfaces.toml). Listed here so that the layout
# does not depend on which of those files a tree has; a library of another surface in
# gaits/ is added after them.
SURFACES = ("black_mat", "whiteboard", "carpet", "default", "slippery", "lopsided")


def shipped_surfaces() -> list[str]:
    """:data:`SURFACES`, then any other surface a library in ``gaits/`` names."""
    names = list(SURFACES)
    for f in sorted(GAITS_DIR.glob("*.toml")):
        names += [s for s in load_libraries(f).surfaces if s and s not in names]
    return names


def layout(robot: str = "r1") -> fl.Layout:
    """The layout of robot ``robot``'s view."""
    p = f"/{robot}"
    scene = {
        f"{p}/scene/{name}": fl.BaseRendererSceneUpdateTopicSettings(visible=True)
        for name in ("world", "robot", "plan", "path")
    }
    three_d = fl.ThreeDeePanel(
        config=fl.ThreeDeeConfig(
            follow_tf="world",
            follow_mode="follow-none",
            topics={
                **scene,
                f"{p}/scene/grid": fl.BaseRendererGridTopicSettings(
                    visible=True, color_mode="gradient", color_field="occupied",
                    gradient=("#00000000", "#f050abff"), min_value=0, max_value=1,
                ),
                f"{p}/pose": fl.BaseRendererPoseTopicSettings(visible=False),
                # The simulator's ground truth beside the drawn (measured) robot.
                f"{p}/sim/truth": fl.BaseRendererPoseTopicSettings(
                    visible=True, type="arrow", color="#40ff60ff", arrow_scale=(0.08, 0.015, 0.015)
                ),
            },
            publish=fl.ThreeDeePublishSettings(type="point", point_topic="/clicked_point"),
        )
    )  # fmt: skip
    image = fl.ImagePanel(
        config=fl.ImageConfig(
            image_mode=fl.ImageModeConfig(
                image_topic=f"{p}/camera/image",
                annotations={f"{p}/camera/annotations": fl.ImageAnnotationSettings(visible=True)},
            )
        )
    )
    status = f"{p}/supervisor/status"
    errors = fl.PlotPanel(
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(value=f"{status}.position_error", label="position error (m)"),
                fl.PlotSeries(value=f"{status}.distance_to_goal", label="distance to goal (m)"),
            ],
            show_legend=True,
        )
    )
    heading = fl.PlotPanel(
        config=fl.PlotConfig(
            paths=[fl.PlotSeries(value=f"{status}.heading_error_deg", label="heading error (deg)")],
            show_legend=True,
        )
    )
    surface = f"{p}/surface"
    posterior = fl.PlotPanel(
        config=fl.PlotConfig(
            paths=[
                fl.PlotSeries(
                    value=f'{surface}.probabilities[:]{{surface=="{name}"}}.p', label=f"p({name})"
                )
                for name in shipped_surfaces()
            ]
            + [fl.PlotSeries(value=f"{surface}.confident_p", label="p(confident surface)")],
            show_legend=True,
        )
    )
    logs = fl.LogPanel(config=fl.LogConfig(topic_to_render=f"{p}/log"))

    def item(content, proportion):
        return fl.SplitItem(proportion=proportion, content=content)

    right = fl.SplitContainer(
        direction="column",
        items=[
            item(image, 2),
            item(errors, 1),
            item(heading, 1),
            item(posterior, 1),
            item(logs, 1),
        ],
    )
    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[item(three_d, 3), item(right, 2)])
    )


# The Foxglove app's panel types -> Lichtblick's panel ids.
LICHTBLICK_PANELS = {"ThreeDee": "3D", "Image": "Image", "Plot": "Plot", "Log": "RosOut"}


def lichtblick_layout(doc: dict) -> dict:
    """The Foxglove layout ``doc`` (``version``/``content``) as Lichtblick's layout data:
    each panel's config under ``configById`` (``3D!1``, ...) and the splits as Lichtblick's
    binary tree (``first``, ``second``, ``direction``, ``splitPercentage``); a split of n
    items becomes the first item beside a split of the rest."""
    config_by_id: dict[str, dict] = {}

    def panel(node: dict) -> str:
        kind = LICHTBLICK_PANELS[node["panelType"]]
        key = f"{kind}!{len(config_by_id) + 1}"
        config = json.loads(json.dumps(node.get("config", {})))
        if kind == "Plot":  # Lichtblick wants each series switched on, and its time axis
            config["paths"] = [
                {**p, "enabled": True, "timestampMethod": "receiveTime"} for p in config["paths"]
            ]
        config_by_id[key] = config
        return key

    def tree(node: dict) -> str | dict:
        if node["type"] == "panel":
            return panel(node)
        items = node["items"]
        if len(items) == 1:
            return tree(items[0]["content"])
        first = tree(items[0]["content"])
        rest = {**node, "items": items[1:]}
        total = sum(i.get("proportion", 1) for i in items)
        return {
            "first": first,
            "second": tree(rest),
            "direction": node["direction"],
            "splitPercentage": round(100 * items[0].get("proportion", 1) / total, 3),
        }

    mosaic = tree(doc["content"])
    return {
        "configById": config_by_id,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1},
        "layout": mosaic,
    }


def main(argv: list[str]) -> int:
    robot = argv[0] if argv else "r1"
    out = Path(argv[1]) if len(argv) > 1 else OUT
    doc = json.loads(layout(robot).to_json())
    out.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    print(f"wrote {out}")
    lb = out.with_name(f"{out.stem}-lichtblick{out.suffix}")
    lb.write_text(json.dumps(lichtblick_layout(doc), indent=2) + "\n", encoding="utf-8")
    print(f"wrote {lb}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
