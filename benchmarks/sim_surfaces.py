"""The body on a world with surfaces against the same world without: microseconds per
primitive, and the ratio (the surface under the hub is looked up once a transition).

    .venv/bin/python benchmarks/sim_surfaces.py

On ``strip4`` (a floor and one strip) and ``wrongmap3`` (two regions, one on the floor),
each beside the same world with its surfaces taken away (the baseline, measured in the same
run). Under ~10 s.
"""

from __future__ import annotations

import dataclasses
import time

from agents.sim.body import Body, BodyKnobs
from agents.sim.floor import world_floor
from common.robot import load_robot
from common.world import load_world

N = 6000


def _per_primitive(body: Body, states) -> float:
    t = time.perf_counter()
    for s in states:
        body.transition(s)
    return (time.perf_counter() - t) / len(states) * 1e6


def main() -> None:
    for name, robot, states in (
        ("strip4", load_robot(), [3, 15, 1]),
        ("wrongmap3", load_robot("terresoro3"), [6, 3]),
    ):
        w = load_world(name)
        plain = dataclasses.replace(w, surface="", surfaces=[])
        fl = world_floor(w, robot)
        seq = states * (N // len(states))
        base = _per_primitive(Body(fl.default, plain, w.start, knobs=BodyKnobs(seed=1)), seq)
        surf = _per_primitive(Body(fl.default, w, w.start, knobs=BodyKnobs(seed=1), floor=fl), seq)
        print(
            f"{name:10s} body primitive: {surf:6.1f} us with surfaces, {base:6.1f} us without "
            f"(ratio {surf / base:.2f})"
        )


if __name__ == "__main__":
    main()
