"""Gait libraries per surface made from one library, for the planner's tests across surfaces."""

from __future__ import annotations

import dataclasses

from common.gaits import GaitLibraries, GaitLibrary


def renamed(lib: GaitLibrary, surface: str, speed: float = 1.0, drop=()) -> GaitLibrary:
    """``lib`` as the library of ``surface``, its translations ``speed`` times as far per
    cycle (the same heading change), without the gaits named in ``drop``."""
    gaits = {}
    for g in lib:
        if g.name in drop:
            continue
        if g.role == "translation" and speed != 1.0:
            m = g.mean.copy()
            m[:2] *= speed
            g = dataclasses.replace(g, mean=m)
        gaits[g.name] = g
    return GaitLibrary(surface, gaits, robot=lib.robot, surface=surface)


def libraries(*libs: GaitLibrary) -> GaitLibraries:
    """The libraries as one file's, the robot the first one's."""
    out = GaitLibraries(robot=libs[0].robot)
    for lib in libs:
        out.add(lib)
    return out
