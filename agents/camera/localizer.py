"""Per-frame localization of the robot hub: markers -> identities -> SE(2) pose.

Paper, Sec. "Localization": markers are segmented, the pose is Arun's least-squares fit of
the body-frame marker layout to the measured markers, occluded markers are identified in
the next frame by nearest neighbour and reconstructed from the estimated pose.

:class:`Localizer` is an in-process class with no bus (the agent, ``terresoro localize``
and the Monte Carlo evaluator all use it):

>>> loc = Localizer(load_calibration(), CameraSection())          # doctest: +SKIP
>>> est = loc.step(image, stamp)   # PoseEstimate (markers_seen 1: degraded), or None

Per frame:

1. Segment (:func:`agents.camera.markers.find_blobs`) in a window around the predicted
   markers when tracking (the whole image otherwise, or when the window finds too few).
2. Pixels -> floor metres through the calibration (undistortion, then ``H^-1``).
3. Identities by the nearest-neighbour rule (:mod:`agents.camera.identities`): each marker
   of the last pose takes the nearest blob within ``gate`` metres (greedy, closest pairs
   first), only when the blob's next-nearest marker is at least ``AMBIGUITY`` times
   further. When two or more pass but blobs are left over (the hub moved by a third of the
   markers' spacing since the last frame), the rule is applied again against the markers
   those predict in this frame (their fit), so that every blob that fits is used.
   Evidence of a partly covered marker (a blob much smaller than that marker's reference,
   dark pixels beside it: the tether) sets it aside only while enough others remain to
   check each other, never below two markers: under compression a 3-pixel blob's area is
   not evidence enough.
4. Arun's fit (:func:`agents.camera.rigid.planar_fit`) of the layout to the matched markers;
   while more than two remain, a marker further than ``max_residual`` from the fit is
   dropped and the fit repeated; two that disagree with the layout give no pose. Missing
   markers are reconstructed from the pose. While only two markers are tracked, a
   whole-image acquisition every ``TWO_MARKER_CHECK_EVERY`` frames checks the track: taken
   when it disagrees, or when it agrees on more markers (set aside as the track would).
4b. A fit on an ambiguous subset (:mod:`agents.camera.ambiguity`: three or more markers
   that another assignment fits within ``AMBIGUITY_NOISE``, such as the three-limb hub's
   0, 3, 4 and 0, 2, 3 at 29.8 deg) is re-checked against the motion since the last sure
   pose (the last published on two or more markers): of its assignment and the rivals,
   the one that moves the markers least is taken, sure when every rival moves them at
   least ``AMBIGUITY`` times as far. Unsure, the whole image is searched for a subset that
   is not ambiguous; failing that the frame gives no pose (``withheld`` keeps it, a
   ``pose_ambiguous`` event once per spell): the Pose message has no field to say "maybe
   30 deg off". ``PoseEstimate.ambiguous`` marks the settled ones.
5. One marker left: a pose that follows it with the heading held, flagged
   ``markers_seen`` 1 (a ``tracking_degraded`` event), for at most
   ``ONE_MARKER_MAX_FRAMES`` frames.
6. No marker: no pose, a ``tracking_lost`` event. The last pose is kept, so two blobs
   re-acquire by step 3; every frame without a track also tries a whole-image
   acquisition: every assignment of 3 or more blobs to the layout is fitted and
   the best taken only if it fits within ``max_residual``, so a re-acquired marker keeps
   its identity; a partly covered marker is set aside from it as in step 3 (against the
   blobs' median area).
7. A near-symmetric layout's tie (:func:`agents.camera.acquisition.is_tie`): the four-limb
   layout fits itself turned 180 deg within 2.24 mm, so when a marker is cut by the image's
   edge or the tether the search's smallest RMS can be the 180-deg rival's. When the
   winner's partly covered markers are set aside (step 3's evidence) and three or more
   remain, the search is repeated on those. When the rival's RMS is then under
   ``AMBIGUITY`` times the winner's, the motion since the last sure
   pose settles it (the markers of one move at least ``AMBIGUITY`` times less), or before
   the first sure pose the placement (``initial_heading``, when the caller gives it; by
   ``SURE_MARGIN``). Otherwise the track follows the winner but is ``unsettled``: its
   poses are withheld (``withheld``, a ``pose_ambiguous`` event), and every frame searches
   the whole image until an acquisition is sure.

The layout: ``[camera] marker_layout``, else the calibration's when it has as many markers
as the robot (``robot``, a :class:`common.robot.Robot`; the paper's four-limb robot when
None), else the robot description's (the three-limb robot's six markers). An asymmetric
layout (the four-limb robot's) tells the markers apart in one frame. A layout of
rotational order k > 1 (the three-limb hub: 3-fold) fits one frame equally well at k
headings 360/k degrees apart, so geometry gives the identities only up to that turn, and
continuity does the rest: every acquisition takes, among the assignments that fit, the one
whose heading is nearest the track's (the last pose), or ``initial_heading`` (the robot's
placement, 0 by default) before the first pose; between frames the nearest-neighbour rule
of step 3 keeps identities as for any layout.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np

from agents.camera.acquisition import Assignment, Found, apart, is_tie, search
from agents.camera.ambiguity import (
    AMBIGUITY_NOISE,
    ambiguity_table,
    layout_symmetry,
    rank_assignments,
    settle_tie,
)
from agents.camera.calibration import Calibration
from agents.camera.estimate import LocalizerStats, PoseEstimate
from agents.camera.estimate import Track as _Track
from agents.camera.identities import nearest_neighbour, rematch
from agents.camera.markers import Blob, find_blobs
from agents.camera.rigid import planar_fit
from common.messages import Event

__all__ = [
    "LocalizeError",
    "PoseEstimate",
    "Localizer",
    "LocalizerStats",
    "layout_symmetry",
]


class LocalizeError(ValueError):
    """A frame the localizer cannot use (wrong size, not an image); the text says why."""


class Localizer:
    """Frames -> hub poses (see module doc). ``config`` is a
    :class:`common.config.CameraSection` (or anything with its fields)."""

    # While only two markers are tracked, re-check by a full acquisition on every n-th frame.
    TWO_MARKER_CHECK_EVERY = 5
    # With one marker the heading is not measured: a flagged pose for at most this many
    # frames in a row (1.5 s at 30 fps), then tracking counts as lost.
    ONE_MARKER_MAX_FRAMES = 45
    # Nearest-neighbour rule: a blob takes its nearest marker's identity only when the
    # next-nearest marker is at least this many times further away.
    AMBIGUITY = 2.0

    def __init__(
        self,
        calibration: Calibration,
        config,
        *,
        source: str = "camera",
        robot=None,
        initial_heading: float | None = None,
    ):
        self.cal = calibration
        self.cfg = config
        self.source = source
        check = getattr(config, "check", None)
        if check is not None:  # a CameraSection built in code: the ranges load_config checks
            check()
        self.low = np.array(config.marker_hsv_low, np.uint8)
        self.high = np.array(config.marker_hsv_high, np.uint8)
        layout = config.marker_layout or calibration.marker_layout
        if robot is not None and not config.marker_layout and len(layout) != robot.marker_count:
            layout = [list(p) for p in robot.marker_layout]  # the camera's is another robot's
        # The robot's placement (rad), when the caller knows it: it settles a first
        # acquisition that its rival ties (``placed``); unknown, the symmetric layout's
        # continuity starts from 0 as before and a tie waits for a frame that settles it.
        self.placed = initial_heading is not None
        self.initial_heading = float(initial_heading) if self.placed else 0.0
        self._ref_heading = self.initial_heading
        self.symmetry = 1  # rotational order of the layout (module doc)
        self._ambiguous: dict = {}  # id set -> rival assignments (ambiguity_table)
        self.layout: np.ndarray | None = None
        self.layout_list: list[tuple[float, float]] = []
        if layout:
            arr = np.array(layout, float)
            if arr.ndim != 2 or arr.shape[1] != 2:
                raise LocalizeError("marker_layout must be a list of [x, y] pairs (m)")
            if len(arr) < 2:
                raise LocalizeError("marker_layout needs at least 2 markers")
            self._set_layout(arr)
        self.gate = float(config.gate)
        self.max_residual = float(getattr(config, "max_residual", 0.004))
        self.partial_area = float(getattr(config, "partial_area", 0.6))
        self.use_window = bool(getattr(config, "window", True))
        self.track: _Track | None = None
        self._two_marker_frames = 0  # consecutive frames tracked on two markers only
        self._one_marker_frames = 0  # consecutive frames with one marker (flagged poses)
        self.lost = False
        # The heading of the last pose published on two or more markers (before the first:
        # the robot's placement), which an ambiguous pose is checked against.
        self._sure_heading = self.initial_heading
        self._sure_markers: list | None = None  # ... and its markers (world), None before
        self.withheld: PoseEstimate | None = None  # the last ambiguous pose not published
        self._withholding = False  # in a spell of withheld poses (one event per spell)
        self._fitted: tuple[list[int], list] = ([], [])  # the last fit's ids and blobs
        self._acquired: tuple[list[int], list] = ([], [])  # the last acquisition's
        self._acquired_sure = True  # the last acquisition's winner was not tied (_acquire)
        # The track's identities came from an acquisition that its rival tied and nothing
        # settled: its poses are withheld until an acquisition is sure (step 7).
        self.unsettled = False
        self.events: deque[Event] = deque(maxlen=100)
        self.stats = LocalizerStats()
        self._mpp = calibration.metres_per_pixel()

    def _set_layout(self, layout: np.ndarray) -> None:
        self.layout = layout
        self.layout_list = [(float(x), float(y)) for x, y in layout]
        self.symmetry = layout_symmetry(layout)
        self._ambiguous = ambiguity_table(tuple(self.layout_list))

    # -- public ----------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the track (the next frame acquires from scratch)."""
        self.track = None
        self.unsettled = False

    def check_frame(self, image) -> None:
        """Raise LocalizeError unless ``image`` is a BGR uint8 frame of the calibrated size."""
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
            raise LocalizeError("frame must be a uint8 numpy image")
        if image.ndim != 3 or image.shape[2] != 3:
            raise LocalizeError(f"frame must be BGR (h, w, 3), got shape {image.shape}")
        h, w = image.shape[:2]
        if (w, h) != (self.cal.width, self.cal.height):
            raise LocalizeError(
                f"frame is {w}x{h} but the calibration is for {self.cal.width}x{self.cal.height}"
            )

    def step(self, image: np.ndarray, stamp: float = 0.0) -> PoseEstimate | None:
        """Localize the hub in one frame. None when no marker can be identified; a pose with
        ``markers_seen`` 1 (heading held from the last pose) when only one can."""
        self.check_frame(image)
        self.stats.frames += 1
        est = None
        # The heading an acquisition of a symmetric layout stays nearest to: the last pose's
        # before this frame (a wrong two-marker fit of this frame must not move it).
        self._ref_heading = self.track.pose[2] if self.track is not None else self.initial_heading
        before = self.track
        searched = False
        if self.track is not None:
            allow_one = not self.lost and self._one_marker_frames < self.ONE_MARKER_MAX_FRAMES
            est = self._track_step(self._blobs_near_track(image), stamp, allow_one)
            if est is None:
                self.stats.window_misses += 1
        if est is None or est.markers_seen < 2 or self.unsettled:
            # Lost, down to one marker, or on identities a tie left open: look for the whole
            # layout in the whole image.
            kept = self.track
            alt = self._acquire(self._blobs(image), stamp)
            searched = True
            if alt is not None and (self._acquired_sure or not self.unsettled or est is None):
                est = alt
                self.unsettled = not self._acquired_sure
            else:
                self.track = kept
        elif self.layout is not None and est.markers_seen < min(3, len(self.layout)):
            # A full acquisition costs a whole-image search: every few frames is enough.
            if self._two_marker_frames % self.TWO_MARKER_CHECK_EVERY == 0:
                est = self._check_two_marker_track(image, est, stamp)
            self._two_marker_frames += 1
        if est is not None and self.unsettled:
            self.withheld = est
            return self._withhold(stamp, self._tie_message())
        if est is not None and est.markers_seen >= 3:
            self._two_marker_frames = 0
            if frozenset(self._fitted[0]) in self._ambiguous:
                est = self._settle(image, est, stamp, before, searched)
                if est is None:
                    return self._withhold(stamp, self._subset_message())
        if est is None:
            self.stats.lost_frames += 1
            if not self.lost:
                self.lost = True
                self._event(
                    "tracking_lost",
                    "no marker can be identified; no pose until two of them return",
                    "warning",
                    stamp,
                )
            return None
        if est.markers_seen < 2:
            self._one_marker_frames += 1
            self.stats.degraded_frames += 1
            if self._one_marker_frames == 1:
                self._event(
                    "tracking_degraded",
                    "one marker left: the pose follows it with the heading held "
                    "(markers_seen 1); not a pose to plan from",
                    "warning",
                    stamp,
                )
        else:
            if self.lost or self._one_marker_frames or self.withheld is not None:
                self._event("tracking_reacquired", "markers identified again", "info", stamp)
            self._one_marker_frames = 0
            self._sure_heading = est.theta
            self._sure_markers = self.track.marker_list
            self.withheld = None
            self._withholding = False
        self.lost = False
        self.stats.poses += 1
        if est.reconstructed:
            self.stats.reconstructed_frames += 1
        return est

    def _check_two_marker_track(self, image, est: PoseEstimate, stamp) -> PoseEstimate:
        """A track on two markers can be wrong and stay wrong: two points always fit, and a
        wrong pose puts the other markers outside the gate, so they are never matched
        again. While only two markers are tracked, try a full acquisition too and take it
        when it identifies three or more markers within ``max_residual`` and disagrees with
        the track by more than the gate (when it agrees, the track's own estimate is kept: it
        has already set aside blobs partly covered by the tether)."""
        tracked = self.track
        blobs = self._blobs(image)
        if len(blobs) >= 3:
            alt = self._acquire(blobs, stamp)
            if alt is not None and alt.markers_seen >= 3 and self._acquired_sure:
                apart = math.hypot(alt.x - est.x, alt.y - est.y)
                turned = abs(math.remainder(alt.theta - est.theta, 2 * math.pi))
                if apart > self.gate / 2 or turned > math.radians(10):
                    return alt
                # It agrees, on more markers: the track missed some (a window miss, an
                # identity the rule left out). Its blobs are set aside against the track's
                # reference areas, as tracking would, before they are taken.
                lids, found = self._acquired
                ids = self._set_aside(lids, found, tracked.areas)
                if len(ids) > est.markers_seen:
                    self.track = tracked
                    by_id = dict(zip(lids, found, strict=True))
                    more = self._fit(ids, [by_id[i] for i in ids], stamp)
                    if more is not None and more.markers_seen > est.markers_seen:
                        self.stats.two_marker_upgrades += 1
                        return more
        self.track = tracked
        return est

    def _settle(self, image, est: PoseEstimate, stamp, before, searched: bool):
        """``est`` was fitted on a subset of markers that other assignments fit within
        ``AMBIGUITY_NOISE`` (``ambiguity_table``): re-check it against the motion since the
        last sure pose (the last published on two or more markers). Of the fit and its
        rivals (the same blobs under the other assignments, within ``max_residual``), the
        one that moves the markers least from that pose (the largest distance of a blob
        from its marker there) is taken, the identities corrected when it is a rival; it is
        sure when every rival moves them at least ``AMBIGUITY`` times as far (the
        nearest-neighbour rule's ratio, for the whole assignment). Before the first pose:
        the heading nearest ``initial_heading``, sure by ``SURE_MARGIN``. When none is sure, the whole image is searched (unless this frame's
        acquisition already did) for a fit on a subset that is not ambiguous. Returns the
        settled pose (``ambiguous`` True, or the search's, which is not ambiguous), or None
        when nothing settled it: the pose is kept in ``withheld`` and the track follows it
        (the next frame's identities come from it), but it is not published as sure."""
        ids, measured = self._fitted
        best, sure = rank_assignments(
            ids,
            [b[0] for b in measured],
            est.theta,
            self._ambiguous[frozenset(ids)],
            self.layout_list,
            self.max_residual,
            self._sure_markers,
            self._sure_heading,
            self.AMBIGUITY,
        )
        if best != list(ids):
            self.track = before
            est = self._fit(best, measured, stamp)
            self.stats.ambiguity_corrections += 1
        est.ambiguous = True
        if sure:
            self.stats.ambiguous_poses += 1
            return est
        if not searched:
            self.stats.ambiguity_searches += 1
            kept = self.track
            self._ref_heading = self._sure_heading
            alt = self._acquire(self._blobs(image), stamp)
            if (
                alt is not None
                and self._acquired_sure
                and frozenset(self._fitted[0]) not in self._ambiguous
            ):
                return alt
            self.track = kept
        self.withheld = est
        return None

    def _withhold(self, stamp, message: str) -> None:
        """The frame's pose is ambiguous and unsettled (:meth:`_settle`, or an acquisition
        its rival tied): no pose."""
        self.stats.ambiguous_withheld += 1
        if self.unsettled:
            self.stats.tie_withheld += 1
        if not self._withholding:  # once per spell, as tracking_lost
            self._withholding = True
            est = self.withheld
            self._event(
                "pose_ambiguous",
                message,
                "warning",
                stamp,
                {"theta": est.theta, "markers_seen": est.markers_seen},
            )
        return None

    def _subset_message(self) -> str:
        return (
            f"the {self.withheld.markers_seen} markers in view fit another assignment within "
            f"{1000 * AMBIGUITY_NOISE:.0f} mm at another heading (30 deg apart on the "
            "three-limb hub), and the motion since the last sure pose does not tell "
            "which: no pose until more markers show"
        )

    def _tie_message(self) -> str:
        return (
            "the markers in view fit the layout about as well at another pose (the "
            "four-limb layout fits itself turned 180 deg within 2.24 mm; a marker cut by "
            "the image's edge or the tether tips the balance), and neither the motion since "
            "the last sure pose nor the placement tells which: no pose until a frame does"
        )

    def take_events(self) -> list[Event]:
        """Events queued since the last call (tracking lost / re-acquired)."""
        out = list(self.events)
        self.events.clear()
        return out

    # -- segmentation ----------------------------------------------------------------------
    def _find(self, image, offset=(0, 0)) -> list[Blob]:
        return find_blobs(
            image,
            self.low,
            self.high,
            min_area=self.cfg.marker_min_area,
            max_area=self.cfg.marker_max_area,
            offset=offset,
        )

    def _blobs(self, image) -> list[tuple[np.ndarray, float]]:
        blobs = self._find(image)
        return self._to_world(blobs)

    def _to_world(self, blobs: list[Blob]) -> list[tuple[tuple[float, float], float, bool, list]]:
        """(world (x, y), area, touches_dark, pixel [u, v]) of each blob, as plain floats."""
        if not blobs:
            return []
        world = self.cal.pixel_to_world_list([(b.u, b.v) for b in blobs])
        return [
            ((w[0], w[1]), b.area, b.touches_dark, [b.u, b.v])
            for w, b in zip(world, blobs, strict=True)
        ]

    def _blobs_near_track(self, image):
        if not self.use_window:
            return self._blobs(image)
        px = self.cal.world_to_pixel_list(self.track.marker_list)
        us = [p[0] for p in px]
        vs = [p[1] for p in px]
        margin = (self.gate + 0.01) / self._mpp
        h, w = image.shape[:2]
        x0 = int(max(0, math.floor(min(us) - margin)))
        y0 = int(max(0, math.floor(min(vs) - margin)))
        x1 = int(min(w, math.ceil(max(us) + margin)))
        y1 = int(min(h, math.ceil(max(vs) + margin)))
        if x1 - x0 < 4 or y1 - y0 < 4:
            return self._blobs(image)
        return self._to_world(self._find(image[y0:y1, x0:x1], offset=(x0, y0)))

    # -- tracking --------------------------------------------------------------------------
    # The per-frame work is on two to eight points: plain floats and lists, since numpy's
    # per-call overhead (several-fold on a core that idles between frames) would cost more
    # than the arithmetic.
    def _track_step(self, blobs, stamp, allow_one: bool = False) -> PoseEstimate | None:
        """Identities by the nearest-neighbour rule against the track (the last pose), then
        the fit. Also re-acquires from two blobs after a loss, since the track is kept."""
        tr = self.track
        n = len(tr.markers)
        if not blobs:
            return None
        pts = [b[0] for b in blobs]
        match = nearest_neighbour(pts, tr.marker_list, self.gate, self.AMBIGUITY)
        if 2 <= n - match.count(-1) < min(n, len(blobs)):
            # Blobs left out as ambiguous against the last pose (the hub moved by a third of
            # the markers' spacing): the rule again, against where the others put them.
            match = rematch(
                pts, match, self.layout_list, self.gate, self.AMBIGUITY, self.max_residual
            )
        matched = [i for i in range(n) if match[i] >= 0]
        if not matched:
            return None
        if len(matched) == 1:
            return (
                self._one_marker(matched[0], blobs[match[matched[0]]], stamp) if allow_one else None
            )
        ids = self._set_aside(matched, [blobs[match[i]] for i in matched], tr.areas)
        return self._fit(ids, [blobs[match[i]] for i in ids], stamp)

    def _set_aside(self, ids, measured, areas) -> list[int]:
        """The markers ``ids`` (their blobs ``measured``) to fit, partly covered ones set
        aside. Evidence that a marker is partly covered (its centroid biased): a blob far
        smaller than its marker's reference ``areas[i]`` (NaN: the median of ``measured``'s,
        as on an acquisition), or dark pixels (the tether) beside it. Such markers are set
        aside only while enough others remain: dark ones while three clean ones remain,
        small ones while two do. Under compression the area of a 3-pixel blob jumps by a
        quarter from frame to frame, so area alone never takes the track below two markers;
        with two left, the fit's residual (their distance against the layout's) is the
        test."""
        ref = [areas[i] for i in ids]
        if any(math.isnan(r) for r in ref):  # no reference yet (an acquisition)
            median = sorted(b[1] for b in measured)[len(measured) // 2]
            ref = [median if math.isnan(r) else r for r in ref]
        ratios = sorted(b[1] / max(r, 1e-9) for b, r in zip(measured, ref, strict=True))
        floor = self.partial_area * min(1.0, ratios[len(ratios) // 2])
        whole, clean = [], []
        for i, b, r in zip(ids, measured, ref, strict=True):
            if b[1] >= floor * r:
                whole.append(i)
                if not b[2]:
                    clean.append(i)
        return clean if len(clean) >= 3 else whole if len(whole) >= 2 else list(ids)

    def _one_marker(self, i: int, measured, stamp) -> PoseEstimate:
        """One marker left (``measured``: its blob as :meth:`_to_world` gives it): move the
        track with it, heading held (paper: the others are reconstructed from the estimated
        pose). Flagged ``markers_seen`` 1, quality 0."""
        blob = measured[0]
        tr = self.track
        x, y, theta = tr.pose
        dx, dy = blob[0] - tr.marker_list[i][0], blob[1] - tr.marker_list[i][1]
        markers = [(mx + dx, my + dy) for mx, my in tr.marker_list]
        markers[i] = blob
        self.track = _Track((x + dx, y + dy, theta), np.array(markers), tr.areas, stamp, markers)
        px: list[list[float]] = [[] for _ in markers]
        px[i] = measured[3]
        return PoseEstimate(
            x=x + dx,
            y=y + dy,
            theta=theta,
            stamp=float(stamp),
            markers_seen=1,
            reconstructed=[k for k in range(len(markers)) if k != i],
            quality=0.0,
            markers=self.track.markers,
            markers_px=px,
        )

    def _fit(self, ids, measured, stamp) -> PoseEstimate | None:
        """Fit the layout's markers ``ids`` to the blobs ``measured`` (as :meth:`_to_world`
        gives them, one per id), dropping the worst marker while it is further than
        ``max_residual`` and more than two remain; update the track."""
        layout = self.layout_list
        ids = list(ids)
        measured = list(measured)
        world_pts = [b[0] for b in measured]
        areas = [b[1] for b in measured]
        pixels = [b[3] for b in measured]
        while True:
            fit = planar_fit([layout[i] for i in ids], world_pts)
            res = fit.residuals
            worst = max(range(len(res)), key=res.__getitem__)
            if res[worst] <= self.max_residual:
                break
            if len(ids) <= 2:
                return None  # two markers that disagree with the layout: trust neither
            del ids[worst], world_pts[worst], areas[worst], pixels[worst], measured[worst]
        markers = [fit.apply(x, y) for x, y in layout]
        for k, i in enumerate(ids):
            markers[i] = world_pts[k]
        n = len(layout)
        ref = list(self.track.areas) if self.track is not None else [math.nan] * n
        for k, i in enumerate(ids):
            # Reference area: the larger blobs are the unoccluded ones; follow slowly.
            a = areas[k]
            if math.isnan(ref[i]):
                ref[i] = a
            elif a >= ref[i]:
                ref[i] = 0.7 * ref[i] + 0.3 * a
            else:
                ref[i] = 0.97 * ref[i] + 0.03 * a
        known = [r for r in ref if not math.isnan(r)]
        if len(known) < n:
            fill = float(np.median(known)) if known else 0.0
            ref = [fill if math.isnan(r) else r for r in ref]
        self.track = _Track((fit.tx, fit.ty, fit.theta), np.array(markers), ref, stamp, markers)
        self._fitted = (ids, measured)
        seen = set(ids)
        px: list[list[float]] = [[] for _ in range(n)]
        for k, i in enumerate(ids):
            px[i] = pixels[k]
        return PoseEstimate(
            x=fit.tx,
            y=fit.ty,
            theta=fit.theta,
            stamp=float(stamp),
            markers_seen=len(ids),
            reconstructed=[i for i in range(n) if i not in seen],
            quality=fit.rms,
            markers=self.track.markers,
            markers_px=px,
        )

    # -- acquisition -----------------------------------------------------------------------
    def _acquire(self, blobs, stamp) -> PoseEstimate | None:
        """The whole-image search (:func:`agents.camera.acquisition.search`: every
        assignment of 3 or more of the largest blobs to the layout, more markers first, then
        the smallest RMS, or for a symmetric layout the heading nearest ``_ref_heading``),
        then the fit of what it finds, partly covered markers set aside. None (the track
        untouched) when no assignment fits."""
        if self.layout is None:
            return self._learn_layout(blobs, stamp)
        found = search(
            [b[0] for b in blobs],
            self.layout_list,
            self.max_residual,
            self.symmetry,
            self._ref_heading,
        )
        if found is None:
            return None
        self.stats.acquisitions += 1
        self._acquired_sure = True
        if self.symmetry == 1:  # the near-symmetric rival (module doc, step 7)
            found = self._search_clean(found, blobs)
        lids, bids = found.best.lids, found.best.bids
        if self.symmetry == 1 and is_tie(found, self.AMBIGUITY):
            lids, bids = self._break_tie(found, blobs)
        # The same evidence of partly covered markers as the track's, against the
        # acquired blobs' median area (no reference yet).
        by_id = dict(zip(lids, bids, strict=True))
        self._acquired = (list(lids), [blobs[j] for j in bids])
        ids = self._set_aside(
            list(lids), [blobs[j] for j in bids], [math.nan] * len(self.layout_list)
        )
        return self._fit(ids, [blobs[by_id[i]] for i in ids], stamp)

    def _search_clean(self, found, blobs):
        """The search again on the winner's blobs that the fit will keep, when setting its
        partly covered ones aside (:meth:`_set_aside`) leaves three or more: a marker under
        the tether can be biased by 4-6 mm, enough for the four-limb layout's 180-deg rival
        to fit best or alone, while three clean ones fit that rival no closer than 2.56 mm.
        Returns the search's :class:`agents.camera.acquisition.Found` on those blobs (their
        indices into ``blobs``), or ``found`` when nothing is set aside."""
        best = found.best
        ids = self._set_aside(
            list(best.lids), [blobs[j] for j in best.bids], [math.nan] * len(self.layout_list)
        )
        if not 3 <= len(ids) < len(best.lids):
            return found
        kept = [best.bids[best.lids.index(i)] for i in ids]
        again = search(
            [blobs[j][0] for j in kept],
            self.layout_list,
            self.max_residual,
            self.symmetry,
            self._ref_heading,
        )
        if again is None:
            return found

        def back(a):
            return None if a is None else Assignment(a.lids, tuple(kept[j] for j in a.bids), a.fit)

        if apart(again.best.fit, best.fit):
            self.stats.acquisition_clean_changed += 1
        return Found(back(again.best), back(again.rival))

    def _break_tie(self, found, blobs) -> tuple[tuple, tuple]:
        """The search's winner and its rival fit this frame about as well (``is_tie``: the
        four-limb layout fits itself turned 180 deg within 2.24 mm, and a marker cut by the
        image's edge or the tether biases the RMS by as much): the one the motion since the
        last sure pose, or before the first the placement (``initial_heading``, when
        given), prefers (:func:`agents.camera.ambiguity.settle_tie`). Neither says: the
        winner, with ``_acquired_sure`` False (the caller withholds its poses)."""
        self.stats.acquisition_ties += 1
        cands = [found.best, found.rival]
        pick = settle_tie(
            [(a.lids, [blobs[j][0] for j in a.bids], a.fit.theta) for a in cands],
            self._sure_markers,
            self._sure_heading if self.placed else None,
            self.AMBIGUITY,
        )
        if pick is None:
            self._acquired_sure = False
            return found.best.lids, found.best.bids
        self.stats.acquisition_ties_settled += 1
        if pick == 1:
            self.stats.acquisition_ties_rival += 1
        return cands[pick].lids, cands[pick].bids

    def _learn_layout(self, blobs, stamp) -> PoseEstimate | None:
        """No layout configured: take the first frame with exactly four markers as the body
        frame (origin at their centroid, heading 0 along world x), identities by angle."""
        if len(blobs) != 4:
            return None
        pts = np.array([b[0] for b in blobs])
        c = pts.mean(axis=0)
        ang = np.arctan2(pts[:, 1] - c[1], pts[:, 0] - c[0])
        order = [int(i) for i in np.argsort(ang)]
        self._set_layout(pts[order] - c)
        self._event(
            "layout_learned",
            "marker layout learned from this frame: poses are relative to its heading",
            "info",
            stamp,
            {"layout": self.layout.tolist()},
        )
        return self._fit(list(range(4)), [blobs[i] for i in order], stamp)

    def _event(self, kind: str, message: str, level: str, stamp: float, data=None) -> None:
        self.stats.events.append(kind)
        self.events.append(
            Event(
                kind=kind,
                message=message,
                source=self.source,
                level=level,
                data=data or {},
                stamp=stamp,
            )
        )
