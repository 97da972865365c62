"""Marker identities between frames: the paper's nearest-neighbour rule, and its second pass
from the frame's own markers.

Paper, Sec. "Localization": "occluded markers are identified in the next frame by nearest
neighbour". :func:`nearest_neighbour` is that rule as the localizer applies it: each marker
takes the nearest blob within ``gate`` (closest pairs first), only when the blob's
next-nearest marker is at least ``ambiguity`` times further, so that a blob halfway between
two markers gives no identity rather than a wrong one.

Against the *last* pose that rule leaves most blobs out once the markers have moved by a
third of their spacing since the last frame: a blob's nearest marker is then no longer
twice as near as the next. The three-limb hub's six markers are 31 mm apart, so 10 mm of motion
(a fast wander, a dropped frame) is enough; on such frames the rule kept two or three of six
clean blobs, and the pose rested on them (heading off by up to 4.5 deg when one of them was
partly covered). :func:`rematch` is the second pass: when two or more markers did pass,
their rigid fit (:func:`agents.camera.rigid.planar_fit`) predicts where every marker is in
*this* frame, and the rule is applied again against that prediction, which is off by a
millimetre or two instead of the frame's motion. One marker predicts nothing: its
identity may be the wrong one (the hub moved 20 mm in a frame of the surfaces test, and
the one blob that passed was a neighbour's), and three wrong neighbours of the symmetric
hub can fit its layout within a millimetre at 30 deg off; the localizer's whole-image
acquisition handles that frame, as it did before.
"""

from __future__ import annotations

import math

from agents.camera.rigid import planar_fit

__all__ = ["nearest_neighbour", "rematch", "REMATCH_PASSES"]

REMATCH_PASSES = 2  # two markers -> their fit -> more -> theirs -> the rest


def nearest_neighbour(points, markers, gate: float, ambiguity: float) -> list[int]:
    """``match[i]``: the index in ``points`` of the blob marker ``i`` takes, -1 for none.

    ``points`` and ``markers``: (x, y) pairs of plain floats (m). A blob is a candidate for
    its nearest marker when it is within ``gate`` of it and its next-nearest marker is at
    least ``ambiguity`` times as far; candidates are taken closest pairs first, each blob
    and each marker at most once."""
    pairs = []
    for j, (bx, by) in enumerate(points):
        d = sorted((math.hypot(mx - bx, my - by), i) for i, (mx, my) in enumerate(markers))
        if d[0][0] <= gate and (len(d) < 2 or d[1][0] >= ambiguity * d[0][0]):
            pairs.append((d[0][0], d[0][1], j))
    pairs.sort()
    match = [-1] * len(markers)
    used = set()
    for _, i, j in pairs:
        if match[i] >= 0 or j in used:
            continue
        match[i] = j
        used.add(j)
    return match


def rematch(
    points,
    match: list[int],
    layout,
    gate: float,
    ambiguity: float,
    max_residual: float,
) -> list[int]:
    """The nearest-neighbour rule again, against the markers predicted from those ``match``
    identified against the last pose: the rigid fit of ``layout`` (body frame) to their
    blobs' ``points`` (world); nothing is predicted from fewer than two.

    Returns the match with more markers, and only one that keeps every pair of ``match``
    (the first pass's identities are not undone by a prediction made from them); else
    ``match`` unchanged. The prediction's fit drops its worst marker while one is further
    than ``max_residual`` and more than two remain (a partly covered marker's biased
    centroid, or a wrong identity of the first pass); two that disagree predict nothing."""
    for _ in range(REMATCH_PASSES):
        ids = [i for i, j in enumerate(match) if j >= 0]
        if len(ids) < 2 or len(ids) >= min(len(layout), len(points)):
            return match
        fit = _consistent_fit(points, match, ids, layout, max_residual)
        if fit is None:
            return match
        predicted = [fit.apply(x, y) for x, y in layout]
        again = nearest_neighbour(points, predicted, gate, ambiguity)
        if any(again[i] != match[i] for i in ids) or sum(j >= 0 for j in again) <= len(ids):
            return match
        match = again
    return match


def _consistent_fit(points, match, ids, layout, max_residual: float):
    """The fit of markers ``ids`` to their blobs, dropping the worst while one is further
    than ``max_residual`` from it and more than two remain; None when two disagree."""
    ids = list(ids)
    while True:
        fit = planar_fit([layout[i] for i in ids], [points[match[i]] for i in ids])
        worst = max(range(len(ids)), key=fit.residuals.__getitem__)
        if fit.residuals[worst] <= max_residual:
            return fit
        if len(ids) <= 2:
            return None
        del ids[worst]
