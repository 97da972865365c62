"""The simulated camera on worlds with surfaces: frame time and static-scene time against a
world without regions, in the same run.

    .venv/bin/python benchmarks/render_surfaces.py

Per world (world1, no regions: the baseline; strip3, patch3_carpet, wrongmap3 with regions):
milliseconds per rendered 640x480 frame once the static scene is cached (the robot, the
tether, blur and noise: what the sim agent pays per published frame) and milliseconds to
build the static scene (a cache miss: once per world and camera), each with its ratio to the
baseline. The frame time must not grow with regions (the floor is in the cached scene).
One thread, under ~15 s.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from agents.sim import render
from agents.sim.render import CameraModel, render_frame
from common.robot import load_robot
from common.world import load_world

WORLDS = ("world1", "strip3", "patch3_carpet", "wrongmap3")


def _frame_ms(world, cam, robot, n: int = 300) -> float:
    rng = np.random.default_rng(0)
    render_frame(world, (0.9, 0.57, 0.2), 5, cam, rng, robot=robot)  # the scene cached
    t = time.perf_counter()
    for k in range(n):
        pose = (0.85 + k * 4e-4, 0.57, 0.2 + k * 1e-3)
        render_frame(world, pose, 3 if k % 2 else 5, cam, rng, robot=robot)
    return (time.perf_counter() - t) / n * 1e3


def _scene_ms(world, cam, n: int = 10) -> float:
    best = float("inf")
    for _ in range(n):
        render._cache.clear()
        t = time.perf_counter()
        render._background(world, cam, 0.7)
        best = min(best, time.perf_counter() - t)
    return best * 1e3


def main() -> None:
    cv2.setNumThreads(1)
    cam = CameraModel.default()
    robot = load_robot("terresoro3")
    rows = []
    for name in WORLDS:
        world = load_world(name)
        rows.append(
            (name, len(world.surfaces), _frame_ms(world, cam, robot), _scene_ms(world, cam))
        )
    base_frame, base_scene = rows[0][2], rows[0][3]
    print("world           regions  frame ms  ratio   static scene ms (best of 10)  ratio")
    for name, n, frame, scene in rows:
        print(
            f"{name:15s} {n:7d}  {frame:8.2f}  {frame / base_frame:5.2f}   "
            f"{scene:8.1f}                      {scene / base_scene:5.2f}"
        )


if __name__ == "__main__":
    main()
