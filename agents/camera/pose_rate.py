"""How many frames give a pose, and the loud message when most do not.

A camera configured into silent failure (a hue given in degrees, the wrong calibration size,
markers smaller than ``marker_min_area``) loses every frame; ``terresoro localize`` and the
camera agent say so with :func:`few_poses_message`, and the agent watches a sliding window
of recent frames with :class:`PoseRate`.
"""

from __future__ import annotations

from collections import deque

__all__ = ["PoseRate", "few_poses_message"]

HINT = (
    "check the marker colours (camera.marker_hsv_low / marker_hsv_high; hue is on OpenCV's "
    "0-179 scale: `terresoro camera pick FRAME --region ...` suggests bounds), that the "
    "calibration is for this image size, and the blob areas (camera.marker_min_area, "
    "marker_max_area; docs/camera.md, 'First run with your webcam')"
)


def few_poses_message(frames: int, poses: int, what: str = "frames") -> str | None:
    """The warning when fewer than half of ``frames`` gave a pose, else None."""
    if frames <= 0 or 2 * poses >= frames:
        return None
    share = 100.0 * poses / frames
    return f"only {poses} of {frames} {what} ({share:.0f}%) gave a pose: {HINT}"


class PoseRate:
    """The share of the last ``window`` frames that gave a pose. :meth:`add` returns the
    warning once when a full window falls under half, and again only after the share has
    come back above ``recover``."""

    def __init__(self, window: int = 100, recover: float = 0.8):
        self.recent: deque[bool] = deque(maxlen=window)
        self.with_pose = 0  # of self.recent (a running count: this runs on every frame)
        self.recover = recover
        self.warned = False

    @property
    def share(self) -> float:
        """Share of the recent frames with a pose (1.0 before any frame)."""
        return self.with_pose / len(self.recent) if self.recent else 1.0

    def add(self, got_pose: bool) -> str | None:
        if len(self.recent) == self.recent.maxlen:
            self.with_pose -= self.recent[0]
        self.recent.append(bool(got_pose))
        self.with_pose += bool(got_pose)
        full = len(self.recent) == self.recent.maxlen
        if self.warned and self.share >= self.recover:
            self.warned = False
        if full and not self.warned:
            msg = few_poses_message(len(self.recent), self.with_pose, "recent frames")
            if msg is not None:
                self.warned = True
                return msg
        return None
