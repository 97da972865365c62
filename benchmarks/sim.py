"""Simulator speed: body primitives, rendered frames, one in-process eval run.

    .venv/bin/python benchmarks/sim.py

Prints microseconds per body primitive, milliseconds per rendered 640x480 frame beside the
cost of a bare copy of the same frame (the floor: every frame starts as a copy of the cached
static scene), the frame rate one core can render, and seconds per `terresoro eval` run
(noisy truth) on world1. Under ~30 s.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from agents.evaluation.evaluate import run_once
from agents.sim.body import Body, BodyKnobs
from agents.sim.model import load_model
from agents.sim.render import CameraModel, render_frame
from common.config import Config
from common.gaits import load_library
from common.world import load_world


def main() -> None:
    cv2.setNumThreads(1)
    world = load_world("world1")
    model = load_model()
    lib = load_library()
    body = Body(model, None, (0.5, 0.5, 0.0), state=1, knobs=BodyKnobs(seed=1))
    states = [3, 15, 1] * 2000
    t = time.perf_counter()
    for s in states:
        body.transition(s)
    prim_us = (time.perf_counter() - t) / len(states) * 1e6
    wbody = Body(model, world, world.start, state=1, knobs=BodyKnobs(seed=1))
    t = time.perf_counter()
    for s in states[:3000]:
        wbody.transition(s)
    prim_world_us = (time.perf_counter() - t) / 3000 * 1e6

    cam = CameraModel.default()
    rng = np.random.default_rng(0)
    render_frame(world, (0.3, 0.3, 0.2), 5, cam, rng)  # warm the static-scene cache
    n = 300
    t = time.perf_counter()
    for k in range(n):
        img = render_frame(world, (0.3 + k * 1e-3, 0.3, 0.2), 3 if k % 2 else 15, cam, rng)
    render_ms = (time.perf_counter() - t) / n * 1e3
    t = time.perf_counter()
    for _ in range(n):
        img.copy()
    copy_ms = (time.perf_counter() - t) / n * 1e3

    cfg = Config()
    t = time.perf_counter()
    runs = 3
    for seed in range(runs):
        run_once(world, lib, model, cfg, seed)
    eval_s = (time.perf_counter() - t) / runs

    print(f"body primitive (no world):     {prim_us:8.1f} us")
    print(f"body primitive (world1):       {prim_world_us:8.1f} us (collision sampling)")
    print(
        f"render 640x480 frame:          {render_ms:8.2f} ms  -> {1e3 / render_ms:.0f} fps on one core"
    )
    print(
        f"bare frame copy (floor):       {copy_ms:8.3f} ms  ratio render/copy {render_ms / copy_ms:.1f}"
    )
    print(f"eval run, world1 closed loop:  {eval_s:8.2f} s per run (noisy truth)")


if __name__ == "__main__":
    main()
