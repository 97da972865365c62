"""The plan's prediction against the measured pose, after every completed gait cycle.

Paper, Sec. "Path Recalculation": the supervisor compares the pose the plan predicted for the
end of each cycle with the latest measured pose: position and heading error, and (where the
plan carries covariances) the squared Mahalanobis distance of the measurement from the
predicted distribution, which the surprise policy (:mod:`agents.planner.replan_policy`) tests.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from agents.planner import uncertainty
from common import se2

__all__ = ["CycleRecord", "CycleErrors", "cycle_errors"]


@dataclass
class CycleRecord:
    """One completed gait cycle: the plan's prediction and the measured pose then."""

    plan_id: int
    index: int  # index into the plan's predicted poses
    gait: str
    predicted: tuple[float, float, float]
    measured: tuple[float, float, float] | None
    position_error: float | None
    heading_error: float | None
    time: float
    surprise: float | None = None  # squared Mahalanobis distance from the prediction


@dataclass(frozen=True)
class CycleErrors:
    """How far a measured pose is from a predicted one."""

    position: float  # m
    heading: float  # rad, absolute
    surprise: float | None  # squared Mahalanobis distance (None: the plan has no covariance)


def cycle_errors(
    measured: np.ndarray,
    predicted,
    predicted_cov: np.ndarray | None,
    pose_cov: np.ndarray,
) -> CycleErrors:
    """Errors of ``measured`` (x, y, theta) against ``predicted``; the surprise is measured
    against the predicted covariance plus one measurement's (``pose_cov``)."""
    position = math.hypot(measured[0] - predicted[0], measured[1] - predicted[1])
    heading = abs(se2.wrap(measured[2] - predicted[2]))
    surprise = None
    if predicted_cov is not None:
        surprise = uncertainty.mahalanobis2(measured, predicted, predicted_cov + pose_cov)
    return CycleErrors(position, heading, surprise)
