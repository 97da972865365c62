"""Camera frames -> ``foxglove.CompressedImage``, and what the view draws on them
(``foxglove.ImageAnnotations``): the markers of the measured pose (where the camera detected
them, from ``Pose.markers_px``), the pose itself, the plan, the measured path and the goal's
acceptance circle, projected through the camera's calibration
(:mod:`adapters.foxglove.projection`)."""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
from foxglove.messages import (
    CircleAnnotation,
    Color,
    CompressedImage,
    ImageAnnotations,
    Point2,
    PointsAnnotation,
    PointsAnnotationType,
    TextAnnotation,
)

from adapters.foxglove.geometry import circle_points
from adapters.foxglove.projection import FloorProjection
from adapters.foxglove.scene import timestamp
from common import messages as m

__all__ = [
    "CAMERA_FRAME",
    "jpeg_bytes",
    "compressed_image",
    "annotations",
    "marker_colour",
    "marker_marks",
]

CAMERA_FRAME = "camera"
HEADING_LENGTH = 0.07  # m: the pose's heading line on the image


def _c(r: float, g: float, b: float, a: float = 1.0) -> Color:
    return Color(r=r, g=g, b=b, a=a)


def jpeg_bytes(frame: m.Frame, quality: int = 75) -> bytes:
    """The frame as JPEG bytes: as it is when already JPEG, else encoded by OpenCV."""
    if frame.encoding == "jpeg":
        return bytes(frame.data)
    if frame.encoding == "bgr8":
        img = np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width, 3)
    else:  # mono8
        img = np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"OpenCV could not encode a {frame.width}x{frame.height} frame as JPEG")
    return buf.tobytes()


def compressed_image(frame: m.Frame, quality: int = 75) -> CompressedImage:
    """A frame as a JPEG ``foxglove.CompressedImage`` stamped with its capture time."""
    return CompressedImage(
        timestamp=timestamp(frame.stamp),
        frame_id=CAMERA_FRAME,
        data=jpeg_bytes(frame, quality),
        format="jpeg",
    )


# Foxglove's schemas require every colour field; "no fill" is a transparent one.
_CLEAR = Color(r=0.0, g=0.0, b=0.0, a=0.0)
# Marker colours (r, g, b in 0..1).
FITTED = (0.2, 0.9, 1.0)  # cyan: a marker where the fitted pose puts it (no pixels given)
RECONSTRUCTED = (1.0, 0.55, 0.1)  # orange: a marker the localizer placed from the pose
# A detected marker, by id: colours apart from the others drawn (and from each other).
MARKER_COLOURS = (
    (1.0, 0.2, 0.85),  # 0 magenta
    (0.55, 1.0, 0.2),  # 1 lime
    (0.65, 0.45, 1.0),  # 2 violet
    (1.0, 0.6, 0.65),  # 3 pink
)


def marker_colour(i: int) -> tuple[float, float, float]:
    """The colour (r, g, b) of detected marker ``i`` (cycling past four markers)."""
    return MARKER_COLOURS[i % len(MARKER_COLOURS)]


def _points(px: Sequence[tuple[float, float]]) -> list[Point2]:
    return [Point2(x=u, y=v) for u, v in px]


def annotations(
    stamp: float,
    size: tuple[int, int],
    proj: FloorProjection,
    pose: m.Pose | None = None,
    plan: m.Plan | None = None,
    path: Sequence[tuple[float, float]] = (),
    goal: tuple[float, float, float] | None = None,
    status: str = "",
) -> ImageAnnotations:
    """What the view draws on an image of ``size`` (width, height) stamped ``stamp``:

    - the markers: each detected one at its blob centroid (``pose.markers_px``, image
      pixels of the localized frame, scaled to ``size``) in its id's colour
      (:func:`marker_colour`) and labelled with its id; the ones the localizer reconstructed
      rather than saw (``pose.reconstructed``) where the fitted pose puts them, in orange.
      A pose without pixels (older logs, other sources) has every marker drawn at its
      fitted position, cyan if seen;
    - the hub and its heading (white; red for a degraded pose, one marker seen);
    - the plan's predicted path (blue) and the measured path (yellow);
    - the goal's acceptance circle (green), and a line of text (pose, ``status``).
    """
    ts = timestamp(stamp)
    circles, points, texts = [], [], []
    if goal is not None:
        gx, gy, gr = goal
        ring = proj.to_pixels(circle_points(gx, gy, gr, 36), size)
        points.append(
            PointsAnnotation(
                timestamp=ts, type=PointsAnnotationType.LineLoop, points=_points(ring),
                outline_color=_c(0.16, 0.85, 0.24), fill_color=_CLEAR, thickness=2.0,
            )
        )  # fmt: skip
    if plan is not None and len(plan.predicted) >= 2:
        px = proj.to_pixels([(p[0], p[1]) for p in plan.predicted], size)
        points.append(
            PointsAnnotation(
                timestamp=ts, type=PointsAnnotationType.LineStrip, points=_points(px),
                outline_color=_c(0.2, 0.5, 1.0), fill_color=_CLEAR, thickness=2.0,
            )
        )  # fmt: skip
    if len(path) >= 2:
        points.append(
            PointsAnnotation(
                timestamp=ts, type=PointsAnnotationType.LineStrip,
                points=_points(proj.to_pixels(path, size)),
                outline_color=_c(1.0, 0.85, 0.1), fill_color=_CLEAR, thickness=2.0,
            )
        )  # fmt: skip
    if pose is not None:
        # One marker seen: a degraded pose the supervisor does not plan from (red).
        degraded = pose.markers_seen < 2
        hub_colour = _c(1.0, 0.2, 0.2) if degraded else _c(1.0, 1.0, 1.0)
        hub, tip = proj.to_pixels(
            [
                (pose.x, pose.y),
                (pose.x + HEADING_LENGTH * math.cos(pose.theta),
                 pose.y + HEADING_LENGTH * math.sin(pose.theta)),
            ],
            size,
        )  # fmt: skip
        points.append(
            PointsAnnotation(
                timestamp=ts, type=PointsAnnotationType.LineList, points=_points([hub, tip]),
                outline_color=hub_colour, fill_color=_CLEAR, thickness=2.0,
            )
        )  # fmt: skip
        circles.append(
            CircleAnnotation(
                timestamp=ts, position=Point2(x=hub[0], y=hub[1]), diameter=10.0,
                thickness=2.0, outline_color=hub_colour, fill_color=_CLEAR,
            )
        )  # fmt: skip
        circles += _markers(ts, size, proj, pose, texts)
        line = (
            f"x {pose.x:.3f} m  y {pose.y:.3f} m  theta {math.degrees(pose.theta):.1f} deg  "
            f"markers {pose.markers_seen}" + ("  DEGRADED" if degraded else "")
        )
        texts.append(
            TextAnnotation(
                timestamp=ts, position=Point2(x=8.0, y=18.0), text=line + (f"  {status}" if status else ""),
                font_size=14.0, text_color=_c(1, 1, 1), background_color=_c(0, 0, 0, 0.6),
            )
        )  # fmt: skip
    return ImageAnnotations(timestamp=ts, circles=circles, points=points, texts=texts)


def marker_marks(
    size: tuple[int, int], proj: FloorProjection, pose: m.Pose
) -> list[tuple[int, float, float, tuple[float, float, float], bool]]:
    """Where and how :func:`annotations` draws the markers of ``pose`` on an image of
    ``size``: (id, u, v, colour, detected) per marker, in id order. A detected marker sits at
    its centroid in ``pose.markers_px`` (pixels of the frame the camera localized, at the
    calibration's size, scaled to ``size``); any other at its fitted position."""
    fitted = proj.to_pixels(proj.markers(pose.x, pose.y, pose.theta), size)
    reconstructed = set(pose.reconstructed)
    detected = pose.markers_px
    sx, sy = size[0] / proj.width, size[1] / proj.height
    out = []
    for i in range(max(len(fitted), len(detected))):
        px = detected[i] if i < len(detected) else []
        if px:
            out.append((i, px[0] * sx, px[1] * sy, marker_colour(i), True))
        elif i < len(fitted):
            # Not detected in a pose that says which were (or in the pose's reconstructed
            # list): placed from the pose. A pose without pixels: every marker as fitted.
            lost = bool(detected) or i in reconstructed
            u, v = fitted[i]
            out.append((i, u, v, RECONSTRUCTED if lost else FITTED, False))
    return out


def _markers(ts, size, proj: FloorProjection, pose: m.Pose, texts: list) -> list:
    """Marker circles of ``pose`` (see :func:`annotations`); id labels go to ``texts``."""
    out = []
    for i, u, v, colour, detected in marker_marks(size, proj, pose):
        if detected:
            texts.append(
                TextAnnotation(
                    timestamp=ts, position=Point2(x=u + 6.0, y=v - 6.0), text=str(i),
                    font_size=11.0, text_color=_c(*colour), background_color=_CLEAR,
                )
            )  # fmt: skip
        out.append(
            CircleAnnotation(
                timestamp=ts, position=Point2(x=u, y=v), diameter=9.0, thickness=2.0,
                outline_color=_c(*colour), fill_color=_CLEAR,
            )
        )  # fmt: skip
    return out
