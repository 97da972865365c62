"""Whether the next chunk of gait cycles, run from the measured pose, would hit something.

The supervisor asks before it sends a chunk in closed loop (``[supervisor] check_next_chunk``):
a blocked chunk is re-planned (``error_threshold``) instead. The chunk is blocked when its
sampled path enters occupied cells deeper into the cost map's margin than the robot already
is; in risk mode (``[planner] mode = "risk"``) also when the chunk's position ellipses,
propagated from the measured pose's covariance, do not clear the occupied cells (the
planner's own chance constraint).
"""

from __future__ import annotations

import math

import numpy as np

from agents.planner import uncertainty
from agents.planner.costmap import CostMap
from common import se2
from common.config import PlannerSection
from common.gaits import Gait

__all__ = ["next_chunk_blocked"]


def next_chunk_blocked(
    pose: np.ndarray,
    gait: Gait,
    cycles: int,
    costmap: CostMap,
    psec: PlannerSection,
    pose_cov: np.ndarray,
) -> bool:
    """Whether ``cycles`` cycles of ``gait`` from ``pose`` (x, y, theta) would enter occupied
    cells of ``costmap`` (deeper into the margin than ``pose`` already is), or in risk mode
    come closer to them than the propagated uncertainty allows."""
    cm = costmap
    k = max(1, psec.collision_samples)
    s = np.arange(1, cycles * k + 1) / k
    pts = se2.compose(pose, se2.exp(np.outer(s * gait.period, gait.twist)))
    threshold = max(cm.threshold, float(cm.cost_at(pose[0], pose[1])) + 1e-9)
    if np.any(cm.cost_at(pts[:, 0], pts[:, 1]) > threshold):
        return True
    if psec.mode != "risk":
        return False
    # The planner's chance constraint, from the measured pose and its covariance.
    scale = uncertainty.ellipse_scale(psec.risk)
    rel, q = uncertainty.along_gait(gait, s)
    extent = scale * uncertainty.largest_position_std(uncertainty.propagate(pose_cov, rel, q))
    slack0 = float(cm.margin_at(pose[0], pose[1])) - scale * float(
        uncertainty.largest_position_std(pose_cov)
    )
    slack_min = min(0.0, slack0 - math.sqrt(2.0) * cm.resolution) - 1e-9
    return bool(np.any(cm.margin_at(pts[:, 0], pts[:, 1]) - extent < slack_min))
