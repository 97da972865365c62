"""What the simulated overhead camera shows on a world with surfaces (docs/simulator.md,
"The simulated camera").

    python docs/make_sim_frame.py [-o docs/sim-surfaces.png]

Two frames of ``agents.sim.render.render_frame`` exactly as the sim agent publishes them on
``camera/frame`` (the shipped camera ``worlds/sim_camera.json``, sensor noise, blur, the
tether), the three-limb robot on ``strip3`` (stepping onto the whiteboard strip) and on
``patch3_carpet`` (on the carpet patch's edge), each cropped to the middle of the floor
(the robot, the region and the goal) and labelled, side by side. Seeded: the same PNG on
every run.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from agents.sim.render import CameraModel, render_frame  # noqa: E402
from common.robot import load_robot  # noqa: E402
from common.world import load_world  # noqa: E402

# (world, hub pose, state): the robot where its floor changes.
SCENES = (
    ("strip3", (0.9, 0.574, 0.25), 3),
    ("patch3_carpet", (0.86, 0.52, -0.4), 5),
)
CROP = (140, 130, 500, 350)  # u0, v0, u1, v1 of the 640x480 frame: the floor's middle


def render(out: Path) -> Path:
    cam = CameraModel.default()
    robot = load_robot("terresoro3")
    panels = []
    for k, (name, pose, state) in enumerate(SCENES):
        img = render_frame(
            load_world(name), pose, state, cam, np.random.default_rng(k), robot=robot
        )
        u0, v0, u1, v1 = CROP
        panel = img[v0:v1, u0:u1].copy()
        cv2.rectangle(panel, (0, 0), (8 + 9 * len(name), 18), (0, 0, 0), -1)
        cv2.putText(panel, name, (4, 13), cv2.FONT_HERSHEY_SIMPLEX, 0.42, (255, 255, 255), 1,
                    cv2.LINE_AA)  # fmt: skip
        panels.append(panel)
    gap = np.full((CROP[3] - CROP[1], 4, 3), 255, np.uint8)
    sheet = np.hstack([panels[0], gap, panels[1]])
    out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(out), sheet, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        raise SystemExit(f"could not write {out}")
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, default=ROOT / "docs/sim-surfaces.png")
    args = ap.parse_args(argv)
    out = render(args.out)
    print(f"wrote {out} ({out.stat().st_size // 1024} KB)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
