"""Ambiguous subsets of a marker layout: markers that another assignment fits as well.

Two markers always fit themselves reversed, and on a layout with near-repeated distances
more do: on the symmetric three-limb hub three markers (0, 3, 4) fit three others (0, 2, 3)
within 0.5 mm at 29.8 deg off, so a fit on such a subset says nothing about which of the
two it is, and a pose fitted on it can be 30 deg wrong with a tiny residual.
:func:`ambiguous_subsets` enumerates those subsets (every other assignment of the layout's
markers that fits within a tolerance, the layout's own rotational symmetry left out:
continuity resolves that one, as the localizer's module doc says), :func:`ambiguity_table`
is the localizer's cached table of the subsets of three or more markers within
``AMBIGUITY_NOISE``, and :func:`rank_assignments` re-checks a fit on one against the motion
since the last sure pose (the nearest-neighbour rule's ratio, for a whole assignment);
:func:`settle_tie` does the same for the whole-image search's winner and its rival when
they fit one frame about as well (the four-limb layout's 180-deg turn), or by the
placement before the first sure pose.

Figures (``python tests/support/marker_use.py --ambiguity``): the three-limb layout, 6 of
its 20 triples within 1 mm (0.47 mm, rivals at 29.8, 90.2 and 149.8 deg), none of its
quadruples, all 15 pairs; the four-limb layout, all 6 pairs, no triple within 1 mm (its
triples' rivals are 2.56-2.86 mm off, 178.5-179.1 deg).
"""

from __future__ import annotations

import functools
import itertools
import math
from dataclasses import dataclass

import numpy as np

from agents.camera.rigid import planar_fit

__all__ = [
    "AMBIGUITY_NOISE",
    "SURE_MARGIN",
    "layout_symmetry",
    "Alternative",
    "ambiguity_table",
    "ambiguous_subsets",
    "rank_assignments",
    "settle_tie",
    "symmetry_maps",
]

# m: another assignment of a subset's markers that fits it this closely cannot be told from
# it by the camera (sub-pixel centroids are good to ~0.15 mm on rendered frames, but the real
# soft hub bends by a millimetre: its inner markers' radii differ by 1 mm, see terresoro3.toml)
AMBIGUITY_NOISE = 0.001
# Before the first pose (no markers to measure the motion from), a pose on an ambiguous
# subset is sure when its heading is nearer the robot's placement (``initial_heading``) than
# every rival's by at least this (the three-limb hub's rival is 29.8 deg away)
SURE_MARGIN = math.radians(15.0)

SYMMETRY_TOLERANCE = 0.002  # m: a layout turned by 360/k deg this close to itself is k-fold


def layout_symmetry(layout, tolerance: float = SYMMETRY_TOLERANCE) -> int:
    """The rotational order k of a marker layout about its centroid: the largest k for which
    the layout turned by 360/k degrees lands within ``tolerance`` of itself (1: asymmetric,
    one frame tells the markers apart)."""
    pts = np.asarray(layout, dtype=float)
    pts = pts - pts.mean(axis=0)
    for k in range(len(pts), 1, -1):
        a = 2.0 * math.pi / k
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        gap = np.linalg.norm((pts @ rot.T)[:, None] - pts[None], axis=2).min(axis=1).max()
        if gap <= tolerance:
            return k
    return 1


@dataclass(frozen=True)
class Alternative:
    """Another assignment that fits a subset of a layout's markers: marker ``ids[k]`` of the
    layout is where marker ``other[k]`` would be at another pose. ``residual`` (m): the
    largest distance of that fit; ``turn`` (rad): the other pose's heading minus the
    subset's."""

    ids: tuple[int, ...]
    other: tuple[int, ...]
    residual: float
    turn: float


def symmetry_maps(layout, tolerance: float = 0.002) -> list[tuple[int, ...]]:
    """The layout's rotations onto itself about its centroid (the identity left out), each as
    the marker each marker lands on: ``m[i]`` is the marker nearest marker ``i`` turned."""
    n = len(layout)
    cx = sum(p[0] for p in layout) / n
    cy = sum(p[1] for p in layout) / n
    out = []
    for k in range(2, n + 1):
        for j in range(1, k):
            a = 2.0 * math.pi * j / k
            c, s = math.cos(a), math.sin(a)
            turned = [
                (c * (x - cx) - s * (y - cy) + cx, s * (x - cx) + c * (y - cy) + cy)
                for x, y in layout
            ]
            m = tuple(min(range(n), key=lambda q, t=t: math.dist(t, layout[q])) for t in turned)
            if len(set(m)) == n and all(
                math.dist(t, layout[q]) <= tolerance for t, q in zip(turned, m, strict=True)
            ):
                if m not in out:
                    out.append(m)
    return out


def ambiguous_subsets(
    layout, sizes=(2, 3, 4), tolerance: float = 0.001
) -> dict[frozenset, list[Alternative]]:
    """Every subset of ``sizes`` markers of ``layout`` (body frame, (x, y) pairs, m) that
    another assignment of the layout's markers fits within ``tolerance`` (the largest
    distance of the rigid fit), with those assignments. The layout's own symmetries
    (:func:`symmetry_maps`) are left out: a subset turned by one lands on the same pose of
    the whole layout's twin, which continuity tells apart. Two markers are always fitted by
    themselves reversed (180 deg)."""
    pts = [(float(x), float(y)) for x, y in layout]
    n = len(pts)
    twins = symmetry_maps(pts)
    out: dict[frozenset, list[Alternative]] = {}
    for k in sizes:
        if k > n:
            continue
        for ids in itertools.combinations(range(n), k):
            at = [pts[i] for i in ids]
            found = []
            for other in itertools.permutations(range(n), k):
                if other == ids or any(other == tuple(m[i] for i in ids) for m in twins):
                    continue
                fit = planar_fit([pts[i] for i in other], at)
                worst = max(fit.residuals)
                if worst <= tolerance:
                    found.append(Alternative(ids, other, worst, fit.theta))
            if found:
                out[frozenset(ids)] = found
    return out


@functools.lru_cache(maxsize=8)
def ambiguity_table(layout: tuple) -> dict[frozenset, list[Alternative]]:
    """The subsets of three or more markers of ``layout`` (a tuple of (x, y) pairs) that
    another assignment fits within ``AMBIGUITY_NOISE`` (:func:`ambiguous_subsets`), by id
    set. Sizes are tried upwards until one has none (a larger subset's rival would make its
    subsets ambiguous too). Cached: the three-limb layout's enumeration is ~8000 small
    fits (0.1 s)."""
    table: dict = {}
    for k in range(3, len(layout)):
        found = ambiguous_subsets(layout, (k,), AMBIGUITY_NOISE)
        if not found:
            break
        table.update(found)
    return table


def rank_assignments(
    ids,
    points,
    theta: float,
    rivals: list[Alternative],
    layout,
    max_residual: float,
    last_markers,
    last_heading: float,
    ratio: float,
) -> tuple[list[int], bool]:
    """Which assignment of the blobs ``points`` (world (x, y), one per marker of ``ids``,
    fitted at heading ``theta``) to believe, and whether it is sure.

    The candidates: ``ids`` and every rival (:class:`Alternative` of the id set) whose fit
    to the same blobs is within ``max_residual``. Each is scored by the motion it implies
    since the last sure pose: the largest distance of a blob from its marker in
    ``last_markers`` (world, per marker id), or with no last pose (None) the turn from
    ``last_heading``. The least wins; it is sure when every other moves the markers at least
    ``ratio`` times as far (with no last pose: turns ``SURE_MARGIN`` further). Returns the
    winner's ids (per blob) and sure."""

    def moved(labels, heading) -> float:
        if last_markers is None:
            return abs(math.remainder(heading - last_heading, 2 * math.pi))
        return max(math.dist(p, last_markers[i]) for p, i in zip(points, labels, strict=True))

    cands = [(moved(ids, theta), list(ids))]
    for alt in rivals:
        label = dict(zip(alt.ids, alt.other, strict=True))
        other = [label[i] for i in ids]
        fit = planar_fit([layout[i] for i in other], points)
        if max(fit.residuals) <= max_residual:
            cands.append((moved(other, fit.theta), other))
    cands.sort(key=lambda c: c[0])
    best = cands[0][0]
    if last_markers is None:
        sure = all(c[0] - best >= SURE_MARGIN for c in cands[1:])
    else:
        sure = all(c[0] >= ratio * best for c in cands[1:])
    return cands[0][1], sure


def settle_tie(candidates, last_markers, last_heading: float | None, ratio: float) -> int | None:
    """Which of two or more candidate assignments that fit one frame about as well (the
    whole-image search's winner and its rival, :func:`agents.camera.acquisition.is_tie`) to
    believe: the index into ``candidates`` of the one that is sure, or None when none is.

    ``candidates``: ``(labels, points, theta)`` each, the layout marker id of each blob, the
    blobs' world (x, y) and the fit's heading. As :func:`rank_assignments`: each is scored
    by the motion since the last sure pose, the largest distance of a blob from its marker
    in ``last_markers`` (world, per marker id), sure when every other moves them at least
    ``ratio`` times as far; with no last pose (None) by the turn from ``last_heading`` (the
    robot's placement), sure by ``SURE_MARGIN``; with neither, none is sure."""
    if last_markers is not None:
        moved = [
            max(math.dist(p, last_markers[i]) for p, i in zip(pts, labels, strict=True))
            for labels, pts, _ in candidates
        ]
    elif last_heading is not None:
        moved = [abs(math.remainder(th - last_heading, 2 * math.pi)) for _, _, th in candidates]
    else:
        return None
    best = min(range(len(moved)), key=moved.__getitem__)
    others = [m for k, m in enumerate(moved) if k != best]
    if last_markers is not None:
        sure = all(m >= ratio * moved[best] for m in others)
    else:
        sure = all(m - moved[best] >= SURE_MARGIN for m in others)
    return best if sure else None
