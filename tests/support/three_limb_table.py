"""A synthetic three-limb primitives table whose truth is known (the gait-synthesis tests)."""

from __future__ import annotations

import math

import numpy as np

from common.primitives import Primitives
from common.robot import load_robot

LIMB = np.array([0.3, 1.0, 1.0])  # limb 1 pushes little: a rotated gait falls short


def three_limb_table(tours: int, seed: int = 0) -> Primitives:
    """Three limbs: curling limb k pushes 6 mm along its direction (120 deg apart) times
    LIMB[k], relaxing pulls 2 mm back, each step up in state number turns 0.05 rad;
    ``tours`` noisy draws of every edge."""
    robot = load_robot("terresoro3")
    m = robot.n_primitives
    mean = np.zeros((m, 3))
    for e in range(m):
        i, j = robot.primitive_of(e + 1)
        d = np.zeros(2)
        for k, (a, b) in enumerate(zip(robot.state_bits(i), robot.state_bits(j), strict=True)):
            u = np.array([math.cos(2 * math.pi * k / 3), math.sin(2 * math.pi * k / 3)])
            d += LIMB[k] * (0.006 if b > a else -0.002 if b < a else 0.0) * u
        mean[e] = [*d, 0.05 * np.sign(j - i)]
    rng = np.random.default_rng(seed)
    draws = mean[None] + rng.normal(0, [0.0008, 0.0008, 0.012], (tours, m, 3))
    return Primitives.from_samples(draws, robot="terresoro3", surface="synthetic")
