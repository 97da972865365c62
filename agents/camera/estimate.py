"""What the localizer returns and counts: :class:`PoseEstimate` (a measured hub pose, turned
into the bus's ``Pose`` message by :meth:`PoseEstimate.to_message`), :class:`LocalizerStats`
(its counters) and :class:`Track` (the last pose it identifies the next frame's markers
against). Plain data; :mod:`agents.camera.localizer` fills them in.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from common.messages import Pose

__all__ = ["PoseEstimate", "LocalizerStats", "Track"]


@dataclass
class PoseEstimate:
    """A measured hub pose (m, m, rad) with its frame's capture ``stamp``.

    ``markers_seen``: markers measured in this frame; ``reconstructed``: identities (0-based)
    of the markers filled in from the pose; ``quality``: RMS fit residual (m);
    ``markers``: world positions of all markers (measured or reconstructed);
    ``markers_px``: per marker, the centroid (u, v) in image pixels of the blob it was
    measured from, ``[]`` for a reconstructed one.
    """

    x: float
    y: float
    theta: float
    stamp: float
    markers_seen: int
    reconstructed: list[int]
    quality: float
    markers: np.ndarray
    markers_px: list[list[float]] = field(default_factory=list)
    seq: int = -1
    # Fitted on a subset of the markers that another assignment fits within the camera's
    # noise (the three-limb hub's three markers 0, 3, 4 fit 0, 2, 3 at 30 deg off), and
    # settled by the motion since the last sure pose or by the whole-image search. The Pose
    # message has no field for it (to_message leaves it out); an ambiguity that nothing
    # settles gives no pose at all (Localizer.withheld keeps it).
    ambiguous: bool = False

    def to_message(self, source: str = "camera") -> Pose:
        return Pose(
            x=self.x,
            y=self.y,
            theta=self.theta,
            stamp=self.stamp,
            markers_seen=self.markers_seen,
            reconstructed=list(self.reconstructed),
            quality=self.quality,
            source=source,
            markers_px=self.markers_px,
        )

    def to_dict(self) -> dict:
        return {
            "stamp": self.stamp,
            "seq": self.seq,
            "x": self.x,
            "y": self.y,
            "theta": self.theta,
            "markers_seen": self.markers_seen,
            "reconstructed": list(self.reconstructed),
            "quality": self.quality,
        }


@dataclass
class Track:
    """The last pose the next frame's markers are identified against."""

    pose: tuple[float, float, float]  # x, y, theta
    markers: np.ndarray  # (n, 2) world
    areas: list[float]  # reference blob area per marker (px^2)
    stamp: float = 0.0
    marker_list: list[tuple[float, float]] = field(default_factory=list)  # = markers


@dataclass
class LocalizerStats:
    """The localizer's counters since it was made (``events``: every event's kind)."""

    frames: int = 0
    poses: int = 0
    lost_frames: int = 0
    reconstructed_frames: int = 0
    degraded_frames: int = 0  # poses from one marker (markers_seen 1)
    acquisitions: int = 0
    window_misses: int = 0
    ambiguous_poses: int = 0  # poses fitted on an ambiguous subset, settled (published)
    ambiguity_corrections: int = 0  # ... whose identities the motion check changed
    ambiguity_searches: int = 0  # whole-image searches for an ambiguity motion left open
    ambiguous_withheld: int = 0  # frames whose ambiguous pose nothing settled: no pose
    two_marker_upgrades: int = 0  # two-marker checks that took more markers, agreeing
    # whole-image searches whose winner a rival at another pose fitted about as well (the
    # four-limb layout turned 180 deg), those settled by the motion or the placement, those
    # settled for the rival, and frames withheld on identities no frame had settled yet
    acquisition_ties: int = 0
    acquisition_ties_settled: int = 0
    acquisition_ties_rival: int = 0
    acquisition_clean_changed: int = 0  # searches whose clean markers chose another pose
    tie_withheld: int = 0
    events: list[str] = field(default_factory=list)
