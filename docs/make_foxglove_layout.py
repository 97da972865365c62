"""Write ``docs/foxglove-layout.json``: the Foxglove layout for ``terresoro view`` and
exported logs (robot r1), built with the SDK's ``foxglove.layouts``.

    .venv/bin/python docs/make_foxglove_layout.py            # robot r1
    .venv/bin/python docs/make_foxglove_layout.py r2 out.json

Panels: the 3D scene (world frame; points clicked with the publish tool go to
/clicked_point, a goal with ``terresoro view --allow-goals``), the camera image with its
annotations, the position and heading errors over time (the paper's Fig. 5) with the
distance to the goal, and the log (events, plans, mode changes).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import foxglove.layouts as fl

OUT = Path(__file__).resolve().parent / "foxglove-layout.json"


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
    logs = fl.LogPanel(config=fl.LogConfig(topic_to_render=f"{p}/log"))

    def item(content, proportion):
        return fl.SplitItem(proportion=proportion, content=content)

    right = fl.SplitContainer(
        direction="column",
        items=[item(image, 2), item(errors, 1), item(heading, 1), item(logs, 1)],
    )
    return fl.Layout(
        content=fl.SplitContainer(direction="row", items=[item(three_d, 3), item(right, 2)])
    )


def main(argv: list[str]) -> int:
    robot = argv[0] if argv else "r1"
    out = Path(argv[1]) if len(argv) > 1 else OUT
    text = json.dumps(json.loads(layout(robot).to_json()), indent=2) + "\n"
    out.write_text(text, encoding="utf-8")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
