"""The whole-image acquisition's search: which blobs are which markers, with no track.

Paper, Sec. "Localization": the pose is the rigid fit of the layout to the identified
markers. With no last pose to identify them by nearest neighbour (the first frame, a lost
track, a check of a doubtful one), :func:`best_assignment` tries every assignment of three
or more of the blobs to the layout's markers, pruned by pairwise distances while it is built
(a pair of blobs whose distance is not their markers' within 2.5 ``max_residual`` ends the
branch), and fits each (:func:`agents.camera.rigid.planar_fit`). Among the fits within
``max_residual``, those that explain more markers win; among them the smallest RMS, or for a
symmetric layout (rotational order > 1) the heading nearest a reference (continuity: the
layout fits equally well at its k headings).
"""

from __future__ import annotations

import itertools
import math

from agents.camera.rigid import planar_fit

__all__ = ["best_assignment", "MAX_BLOBS"]

MAX_BLOBS = 8  # the largest blobs tried (the search grows as their permutations)


def best_assignment(points, layout, max_residual: float, symmetry: int, ref_heading: float):
    """``(lids, bids)``: the layout markers ``lids`` (a tuple of ids) and, per marker, the
    index in ``points`` of its blob; None when no assignment of three or more (two for a
    two-marker layout) fits within ``max_residual``. ``points``: the blobs' world (x, y),
    largest first (the first ``MAX_BLOBS`` are tried); ``layout``: body-frame (x, y) pairs;
    ``symmetry``: the layout's rotational order; ``ref_heading`` (rad): the heading a
    symmetric layout's fit should be nearest."""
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

    best = None
    for r in range(min(n, m), min(3, n) - 1, -1):
        for lids in itertools.combinations(range(n), r):
            body = [layout[i] for i in lids]
            for bids in assignments(lids, []):
                fit = planar_fit(body, [pts[j] for j in bids])
                if max(fit.residuals) <= max_residual and (best is None or score(fit) < best[0]):
                    best = (score(fit), lids, bids)
        if best is not None:
            break  # prefer assignments that explain more markers
    return None if best is None else (best[1], best[2])
