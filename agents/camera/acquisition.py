"""The whole-image acquisition's search: which blobs are which markers, with no track.

Paper, Sec. "Localization": the pose is the rigid fit of the layout to the identified
markers. With no last pose to identify them by nearest neighbour (the first frame, a lost
track, a check of a doubtful one), :func:`search` tries every assignment of three
or more of the blobs to the layout's markers, pruned by pairwise distances while it is built
(a pair of blobs whose distance is not their markers' within 2.5 ``max_residual`` ends the
branch), and fits each (:func:`agents.camera.rigid.planar_fit`). Among the fits within
``max_residual``, those that explain more markers win; among them the smallest RMS, or for a
symmetric layout (rotational order > 1) the heading nearest a reference (continuity: the
layout fits equally well at its k headings).

An asymmetric layout can still nearly fit itself at another pose: the four-limb robot's four
markers fit themselves turned 180 deg within 2.24 mm, under ``max_residual``, so with a
marker cut by the image's border or the tether (its centroid biased by a millimetre or two)
the smallest RMS can be the 180-deg rival's. :func:`search` therefore also returns the
**rival**: the best-scoring assignment of as many markers at another pose (heading
``RIVAL_TURN`` or position ``RIVAL_SHIFT`` away), which the localizer weighs against the
winner (:func:`is_tie`: the nearest-neighbour rule's ratio, for residuals).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from agents.camera.rigid import PlanarFit, planar_fit

__all__ = ["search", "is_tie", "apart", "Assignment", "Found", "MAX_BLOBS"]

MAX_BLOBS = 8  # the largest blobs tried (the search grows as their permutations)
# Another assignment is at another pose when its heading is this far from the winner's, or
# its hub this far (m): nearer, it is the same pose with a marker swapped for a neighbour.
RIVAL_TURN = math.radians(10.0)
RIVAL_SHIFT = 0.010


@dataclass(frozen=True)
class Assignment:
    """Layout markers ``lids`` (ids) matched to blobs ``bids`` (indices into the points), and
    the rigid fit of the one onto the other."""

    lids: tuple[int, ...]
    bids: tuple[int, ...]
    fit: PlanarFit


@dataclass(frozen=True)
class Found:
    """What :func:`search` found: the ``best`` assignment and its ``rival`` (None: no
    assignment of as many markers fits at another pose)."""

    best: Assignment
    rival: Assignment | None


def is_tie(found: Found, ratio: float) -> bool:
    """Whether the rival fits nearly as well as the winner: its RMS residual less than
    ``ratio`` times the winner's (the nearest-neighbour rule's test, for fits)."""
    if found.rival is None:
        return False
    return found.rival.fit.rms < ratio * found.best.fit.rms


def apart(a: PlanarFit, b: PlanarFit) -> bool:
    """Whether two fits are at different poses (``RIVAL_TURN`` or ``RIVAL_SHIFT`` apart)."""
    turned = abs(math.remainder(a.theta - b.theta, 2 * math.pi))
    return turned > RIVAL_TURN or math.hypot(a.tx - b.tx, a.ty - b.ty) > RIVAL_SHIFT


def search(points, layout, max_residual: float, symmetry: int, ref_heading: float):
    """The best assignment of the blobs to the layout and its rival (:class:`Found`); None
    when no assignment of three or more (two for a two-marker layout) fits within
    ``max_residual``. ``points``: the blobs' world (x, y), largest first (the first
    ``MAX_BLOBS`` are tried); ``layout``: body-frame (x, y) pairs; ``symmetry``: the layout's
    rotational order; ``ref_heading`` (rad): the heading a symmetric layout's fit should be
    nearest. The winner explains the most markers, then scores least (the RMS, or for a
    symmetric layout the turn from ``ref_heading``); the rival is the least-scoring of as
    many markers whose pose is apart from the winner's (``RIVAL_TURN``, ``RIVAL_SHIFT``)."""
    n = len(layout)
    pts = list(points[:MAX_BLOBS])
    m = len(pts)
    if m < min(3, n):
        return None
    layout_d = [[math.dist(p, q) for q in layout] for p in layout]
    blob_d = [[math.dist(p, q) for q in pts] for p in pts]
    tol = 2.5 * max_residual

    def assignments(lids, bids):
        # Blob choices for layout markers ``lids`` in the order of itertools.permutations,
        # skipping any whose pairwise distances already disagree.
        k = len(bids)
        if k == len(lids):
            yield tuple(bids)
            return
        lk = lids[k]
        for j in range(m):
            if j in bids:
                continue
            row = blob_d[j]
            lrow = layout_d[lk]
            if all(abs(row[bids[q]] - lrow[lids[q]]) <= tol for q in range(k)):
                bids.append(j)
                yield from assignments(lids, bids)
                bids.pop()

    def score(fit) -> float:
        if symmetry == 1:
            return fit.rms
        return abs(math.remainder(fit.theta - ref_heading, 2 * math.pi))

    for r in range(min(n, m), min(3, n) - 1, -1):
        fits = []  # (score, Assignment) of every assignment of r markers that fits
        for lids in itertools.combinations(range(n), r):
            body = [layout[i] for i in lids]
            for bids in assignments(lids, []):
                fit = planar_fit(body, [pts[j] for j in bids])
                if max(fit.residuals) <= max_residual:
                    fits.append((score(fit), Assignment(tuple(lids), tuple(bids), fit)))
        if fits:  # prefer assignments that explain more markers
            fits.sort(key=lambda f: f[0])  # stable: the first found wins a tie, as before
            best = fits[0][1]
            rival = next((a for _, a in fits[1:] if apart(a.fit, best.fit)), None)
            return Found(best, rival)
    return None
