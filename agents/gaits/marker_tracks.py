"""The hub's pose from the three-limb robot's marker tracking (``three_limb/*.npz``).

Pure numpy, no bus. Each file holds ``tracking`` (n x 42: the K = 6 markers' pixel x, y, z,
then the authors' rotation and translation fits), ``t`` (n, seconds from the video) and
``meta`` (JSON: ``mm_per_px``, surface, ...); see ``shared/data/reference/three_limb/
README.md``. What this module trusts, and what it does not:

- Marker positions, yes; their column order, no (it differs from file to file) and the
  stored rotation columns, no (sometimes a mirrored fit, restarted at a stitch). Identity
  comes from the hub's geometry at the first frame (the robot description's marker layout
  fitted under every assignment of columns to markers; the layout is 3-fold symmetric, so
  of the assignments that fit equally well the one whose heading in the camera's axes lies
  in [-60, 60) deg is taken, which depends on the positions only, not the column order),
  then by continuity: a frame keeps the previous frame's assignment while that fits the
  layout whole and turns little; otherwise every assignment is fitted and the one whose fit
  is closest (each marker's distance capped, so a lost marker cannot drag the others) and
  whose heading is nearest the previous one wins: of the layout's symmetric twins, which fit
  alike, the one that keeps the heading continuous.
- The pose per frame: the layout fitted rigidly (no mirror) to the assigned markers, markers
  farther than ``OUTLIER`` from the fit dropped and the fit repeated (a tracker that sat on
  another marker for a while); ``x, y`` the hub centre in metres (pixels times
  ``meta.mm_per_px``; y already runs up in these files), ``theta`` counter-clockwise,
  unwrapped to stay continuous and 0 at the first frame: the body frame is the camera's
  axes at the run's first frame, carried along by the tracked heading (as for the
  four-limb raw files).
- Time: the file's ``t`` (15.6 or 31.2 frames a second, with dropped frames), never a
  fixed frame rate.
- The still start: the robot sits still for some seconds before it first moves. The start
  of motion is found from the markers (:func:`motion_start`): the first frame that has
  surely moved (markers displaced within ``LOOK_BACK`` s well beyond anything in the first
  ``REST_WINDOW`` s), walked back to where the marker speed left its still noise.

:func:`read_track` returns a :class:`MarkerTrack` with per-file figures (frames, duration,
frame rate, start of motion, path length: :meth:`MarkerTrack.summary`).

Measured on the 27 shipped files (``tests/unit/test_marker_tracks.py``): where the authors'
rotation fit is sound, this heading equals it to 2 mrad; black-mat tour 4's 355 mirrored
frames and the stitched whiteboard tours are where they differ. Black-mat tour 5 is damaged
from frame 207 on (one tracker sits on another marker; at frame 506 the point set turns into
its mirror image): those frames are flagged (:attr:`MarkerTrack.off_layout`, ``notes``),
their poses rest on the markers that still fit and are not to be trusted.
"""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from common.robot import Robot, load_robot

__all__ = [
    "TrackError",
    "MarkerTrack",
    "load_marker_file",
    "track_markers",
    "motion_start",
    "read_track",
    "track_pixels",
    "measured_layout",
    "OUTLIER",
]

COLUMNS = 42
OUTLIER = 0.010  # m: a marker this far from the fitted layout is not used (the hub bends ~3 mm)
KEEP_RMS = 0.004  # m: the previous assignment is kept while its fit is this close ...
KEEP_TURN = 0.15  # rad ... and it turns less than this from one frame to the next
HUB_RADIUS = 0.03  # m: a heading change costs as much as a marker moved this far out
REST_WINDOW = 1.0  # s at the start of a file that are still (every shipped file: >= 1.3 s)
LOOK_BACK = 0.3  # s: departure is measured from where the markers were this long before
STILL_FACTOR = 4.0  # motion: a departure beyond this many times the still one ...
STILL_FLOOR = 0.0005  # m ... and beyond 0.5 mm (the first slot of tour 5, in state 1, moves
# the hub 0.5-1 mm half a second before its first transition: that is the start too)
_PERMS: dict[int, np.ndarray] = {}


class TrackError(ValueError):
    """A tracking file that cannot be read or tracked; the text names the file and why."""


@dataclass
class MarkerTrack:
    """The hub's track from one file.

    ``t`` (n,) s from the video; ``pose`` (n, 3) x m, y m (camera axes, y up), theta rad
    (continuous, 0 at the first frame); ``markers`` (n, K, 2) m, in the layout's marker
    order; ``column`` (n, K) the file column of each marker per frame; ``used`` (n, K)
    whether a marker entered the frame's fit; ``residual`` (n,) m, RMS distance of the used
    markers to the fitted layout; ``start`` the frame where the robot first moves.
    """

    source: str
    meta: dict
    t: np.ndarray
    pose: np.ndarray
    markers: np.ndarray
    column: np.ndarray
    used: np.ndarray
    residual: np.ndarray
    start: int
    layout_heading: float = 0.0  # rad: the layout's x axis in the camera's axes at frame 0
    notes: list[str] = field(default_factory=list)

    @property
    def frames(self) -> int:
        """Number of frames."""
        return len(self.t)

    @property
    def duration(self) -> float:
        """Seconds from the first frame to the last."""
        return float(self.t[-1] - self.t[0])

    @property
    def frame_rate(self) -> float:
        """Frames a second, from the median frame interval (dropped frames do not count)."""
        return float(1.0 / np.median(np.diff(self.t)))

    @property
    def start_time(self) -> float:
        """Seconds into the file (from its first frame) when the robot first moves."""
        return float(self.t[self.start] - self.t[0])

    @property
    def path_length(self) -> float:
        """Metres the hub centre travels from the start of motion to the end (frame to
        frame, so it includes the tracking jitter: about 0.1 mm a frame at 1.16 mm/px)."""
        xy = self.pose[self.start :, :2]
        return float(np.linalg.norm(np.diff(xy, axis=0), axis=1).sum())

    @property
    def off_layout(self) -> np.ndarray:
        """(n,) frames where a marker was left out of the fit: its tracker was off (the
        black-mat tour 5 has one tracker sitting on another marker from frame 207 on)."""
        return ~self.used.all(axis=1)

    def summary(self) -> dict:
        """The per-file figures (SI units)."""
        return {
            "source": self.source,
            "frames": self.frames,
            "duration": round(self.duration, 3),
            "frame_rate": round(self.frame_rate, 2),
            "start_frame": self.start,
            "start_time": round(self.start_time, 3),
            "path_length": round(self.path_length, 4),
            "off_layout_frames": int(self.off_layout.sum()),
            "first_off_layout": int(np.argmax(self.off_layout)) if self.off_layout.any() else None,
        }


# -- the file -----------------------------------------------------------------------------------


def load_marker_file(path: str | Path, markers: int = 6) -> tuple[np.ndarray, np.ndarray, dict]:
    """``(pixels (n, K, 2), t (n,), meta)`` of a three-limb tracking ``.npz``, checked."""
    p = Path(path)
    try:
        with np.load(p) as data:
            missing = {"tracking", "t", "meta"} - set(data.files)
            if missing:
                raise TrackError(f"{p}: missing {sorted(missing)} (has {data.files})")
            a = np.asarray(data["tracking"], dtype=float)
            t = np.asarray(data["t"], dtype=float)
            meta_text = str(data["meta"])
    except (OSError, ValueError) as exc:
        if isinstance(exc, TrackError):
            raise
        raise TrackError(f"{p}: not a tracking .npz ({exc})") from None
    try:
        meta = json.loads(meta_text)
    except ValueError as exc:
        raise TrackError(f"{p}: 'meta' is not JSON ({exc})") from None
    if a.ndim != 2 or a.shape[1] != COLUMNS:
        raise TrackError(f"{p}: 'tracking' must be (frames, {COLUMNS}), got {a.shape}")
    if t.shape != (len(a),):
        raise TrackError(f"{p}: 't' has shape {t.shape}, 'tracking' {len(a)} frames")
    if len(a) < 10:
        raise TrackError(f"{p}: only {len(a)} frames")
    if not np.all(np.diff(t) > 0):
        k = int(np.flatnonzero(np.diff(t) <= 0)[0])
        raise TrackError(f"{p}: time stamps do not increase at frame {k + 1}")
    px = a[:, : 3 * markers].reshape(len(a), markers, 3)[:, :, :2]
    if not np.isfinite(px).all():
        k = int(np.flatnonzero(~np.isfinite(px).all(axis=(1, 2)))[0])
        raise TrackError(f"{p}: frame {k} has NaN or infinite marker coordinates")
    mm = meta.get("mm_per_px") if isinstance(meta, dict) else None
    if not isinstance(mm, int | float) or not 0 < mm < 100:
        raise TrackError(f"{p}: meta.mm_per_px must be a positive number, got {mm!r}")
    return px, t, meta


# -- identity and pose --------------------------------------------------------------------------


def _perms(k: int) -> np.ndarray:
    if k not in _PERMS:
        if k > 8:
            raise TrackError(f"{k} markers: too many to try every assignment")
        _PERMS[k] = np.array(list(itertools.permutations(range(k))), dtype=np.intp)
    return _PERMS[k]


def _fit(layout: np.ndarray, obs: np.ndarray, w: np.ndarray) -> tuple[float, np.ndarray]:
    """Rigid fit (rotation, no mirror) of ``layout`` (K, 2) onto ``obs`` (..., K, 2) with
    weights ``w`` (..., K): ``(phi (...), centre (..., 2))`` with obs ~ R(phi) layout + c."""
    sw = w.sum(axis=-1, keepdims=True)
    lc = (w[..., None] * layout).sum(axis=-2) / sw
    oc = (w[..., None] * obs).sum(axis=-2) / sw
    lv, ov = layout - lc[..., None, :], obs - oc[..., None, :]
    cross = (w * (lv[..., 0] * ov[..., 1] - lv[..., 1] * ov[..., 0])).sum(axis=-1)
    dot = (w * (lv[..., 0] * ov[..., 0] + lv[..., 1] * ov[..., 1])).sum(axis=-1)
    phi = np.arctan2(cross, dot)
    c, s = np.cos(phi), np.sin(phi)
    rl = np.stack([c * lc[..., 0] - s * lc[..., 1], s * lc[..., 0] + c * lc[..., 1]], axis=-1)
    return phi, oc - rl


def _wrap(a):
    return np.mod(a + math.pi, 2 * math.pi) - math.pi


def _place(layout: np.ndarray, phi: float, centre: np.ndarray) -> np.ndarray:
    c, s = math.cos(phi), math.sin(phi)
    return layout @ np.array([[c, s], [-s, c]]) + centre


def _robust_fit(layout: np.ndarray, obs: np.ndarray) -> tuple[float, np.ndarray, np.ndarray, float]:
    """``(phi, centre, used, rms)``: the fit with markers beyond ``OUTLIER`` left out (at least
    three kept: the nearest ones)."""
    used = np.ones(len(layout), dtype=bool)
    for _ in range(3):
        phi, centre = _fit(layout, obs, used.astype(float))
        d = np.linalg.norm(obs - _place(layout, float(phi), centre), axis=1)
        new = d <= OUTLIER
        if new.sum() < 3:
            new = d <= np.sort(d)[2]
        if np.array_equal(new, used):
            break
        used = new
    rms = float(np.sqrt(np.mean(d[used] ** 2)))
    return float(phi), centre, used, rms


def _fit_all(layout: np.ndarray, cand: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Robust rigid fit of ``layout`` onto every candidate assignment ``cand`` (P, K, 2) at
    once: ``(phi (P,), d (P, K))``, the heading and each marker's distance from the fit
    (markers beyond ``OUTLIER`` left out of a second fit, at least three kept)."""
    w = np.ones(cand.shape[:2])
    for _ in range(2):
        phi, centre = _fit(layout, cand, w)
        c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
        px = c * layout[:, 0] - s * layout[:, 1] + centre[:, :1]
        py = s * layout[:, 0] + c * layout[:, 1] + centre[:, 1:]
        d = np.hypot(cand[..., 0] - px, cand[..., 1] - py)
        third = np.sort(d, axis=1)[:, 2:3]
        w = (d <= np.maximum(OUTLIER, third)).astype(float)
    return phi, d


def _first_identity(layout: np.ndarray, obs: np.ndarray, symmetry: int) -> np.ndarray:
    """Column of each layout marker at the first frame, from the geometry alone: the
    assignment whose rigid fit is best; among those within 1 mm of it (the layout's
    symmetric twins) the one with heading in [-180/k, 180/k) deg in the camera's axes."""
    perms = _perms(len(layout))
    phi, d = _fit_all(layout, obs[perms])
    cost = np.sqrt((np.minimum(d, OUTLIER) ** 2).mean(axis=1))
    near = np.flatnonzero(cost <= cost.min() + 0.001)
    half = math.pi / symmetry
    off = np.abs(np.mod(phi[near] + half, 2 * half) - half - phi[near])  # 0 inside the sector
    return perms[near[int(np.argmin(off + 1e-9 * np.arange(len(near))))]]


def track_markers(
    xy: np.ndarray, layout: np.ndarray, symmetry: int = 1
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, float]:
    """Identity and pose per frame of markers ``xy`` (n, K, 2) m in any column order.

    A frame keeps the previous assignment while its fit uses every marker within
    ``KEEP_RMS`` and turns less than ``KEEP_TURN`` (the file's column order holds for long
    stretches). Otherwise every assignment of columns to layout markers is fitted; its cost is the
    fit's distances (each capped at ``OUTLIER``: a lost marker costs the same wherever it
    is) plus the heading change from the previous frame as a distance at ``HUB_RADIUS``,
    so that of the layout's symmetric twins, which fit alike, the one that keeps the heading
    continuous wins. Returns ``(pose (n, 3), column (n, K), used (n, K), residual (n,),
    phi0)``: pose x, y the layout's origin, theta unwrapped and 0 at frame 0; ``phi0`` the
    layout's heading at frame 0 in the camera's axes.
    """
    n, k = xy.shape[:2]
    if layout.shape != (k, 2):
        raise TrackError(f"the layout has {len(layout)} markers, the file {k}")
    perms = _perms(k)
    column = np.empty((n, k), dtype=np.intp)
    used = np.empty((n, k), dtype=bool)
    phi = np.empty(n)
    centre = np.empty((n, 2))
    residual = np.empty(n)
    col = _first_identity(layout, xy[0], symmetry)
    for f in range(n):
        if f:
            fit = _robust_fit(layout, xy[f, col])
            if fit[2].all() and fit[3] <= KEEP_RMS and abs(_wrap(fit[0] - phi[f - 1])) <= KEEP_TURN:
                phi[f], centre[f], used[f], residual[f] = fit
                column[f] = col
                continue
            heading, d = _fit_all(layout, xy[f][perms])
            turn = _wrap(heading - phi[f - 1])
            cost = (np.minimum(d, OUTLIER) ** 2).sum(axis=1) + (HUB_RADIUS * turn) ** 2
            col = perms[int(np.argmin(cost))]
        phi[f], centre[f], used[f], residual[f] = _robust_fit(layout, xy[f, col])
        column[f] = col
    theta = np.unwrap(phi)
    pose = np.column_stack([centre, theta - theta[0]])
    return pose, column, used, residual, float(phi[0])


# -- the still start ----------------------------------------------------------------------------


def motion_start(markers: np.ndarray, t: np.ndarray) -> int:
    """Frame where the robot first moves: markers (n, K, 2) m in a fixed order, t (n,) s.

    A frame's departure is its markers' mean distance from where they were ``LOOK_BACK`` s
    before (so a slow drift of the image does not add up). The robot has surely moved at
    the first frame departing by more than ``STILL_FACTOR`` times the largest departure of
    the first ``REST_WINDOW`` s (and ``STILL_FLOOR``). The frames before that, less the
    look-back, are the still start; their marker speed's 99th percentile is the still
    noise. The start is walked back from the sure move to the first frame of the rise that
    led to it: where the marker speed last left its still noise.
    """
    n = len(t)
    win = max(int(np.searchsorted(t, t[0] + REST_WINDOW)), 3)
    back = np.searchsorted(t, t - LOOK_BACK)  # frame LOOK_BACK s before each (or frame 0)
    dep = np.linalg.norm(markers - markers[back], axis=2).mean(axis=1)
    moved = np.flatnonzero(dep > max(STILL_FACTOR * float(dep[:win].max()), STILL_FLOOR))
    moved = moved[moved >= win]
    if not len(moved):
        return n - 1
    k = int(moved[0])
    step = np.linalg.norm(np.diff(markers, axis=0), axis=2).mean(axis=1)
    speed = np.concatenate([[0.0], step / np.diff(t)])
    noise = float(np.percentile(speed[1 : max(int(back[k]), win)], 99))
    while k > 1 and speed[k - 1] > noise:
        k -= 1
    return k


# -- all of it ----------------------------------------------------------------------------------


def read_track(path: str | Path, robot: Robot | str = "terresoro3") -> MarkerTrack:
    """The hub's :class:`MarkerTrack` from a three-limb tracking file (module docstring)."""
    r = robot if isinstance(robot, Robot) else load_robot(robot)
    px, t, meta = load_marker_file(path, r.marker_count)
    return track_pixels(px, t, meta, r, str(path))


def track_pixels(
    px: np.ndarray, t: np.ndarray, meta: dict, robot: Robot | str = "terresoro3", source=""
) -> MarkerTrack:
    """:func:`read_track` on arrays: marker pixels (n, K, 2) in any column order, ``t`` (n,)
    s and ``meta`` with ``mm_per_px``."""
    r = robot if isinstance(robot, Robot) else load_robot(robot)
    xy = np.asarray(px, dtype=float) * (float(meta["mm_per_px"]) / 1000.0)
    pose, column, used, residual, phi0 = track_markers(xy, r.markers(), r.marker_symmetry)
    ordered = np.take_along_axis(xy, column[:, :, None], axis=1)
    start = motion_start(ordered, t)
    notes = []
    bad = ~used.all(axis=1)
    if bad.any():
        notes.append(
            f"{int(bad.sum())} frames (first {int(np.argmax(bad))}) with a marker more than "
            f"{OUTLIER * 1000:g} mm off the layout: their poses rest on the other markers"
        )
    gaps = np.linalg.norm(ordered[:, :, None] - ordered[:, None], axis=3)
    gaps[:, np.arange(r.marker_count), np.arange(r.marker_count)] = np.inf
    twin = gaps.min(axis=(1, 2)) < OUTLIER
    if twin.any():
        notes.append(
            f"{int(twin.sum())} frames (first {int(np.argmax(twin))}) where two columns sit on "
            "one marker: a tracker lost its marker"
        )
    return MarkerTrack(source, meta, t, pose, ordered, column, used, residual, start, phi0, notes)


def measured_layout(track: MarkerTrack) -> np.ndarray:
    """(K, 2) m: each marker's median position in the hub's own frame (the fitted layout's
    axes), over the frames where it was used: the layout as the file shows it."""
    phi = track.pose[:, 2] + track.layout_heading
    c, s = np.cos(phi)[:, None], np.sin(phi)[:, None]
    d = track.markers - track.pose[:, None, :2]
    body = np.stack([c * d[..., 0] + s * d[..., 1], -s * d[..., 0] + c * d[..., 1]], axis=-1)
    body = np.where(track.used[..., None], body, np.nan)
    return np.nanmedian(body, axis=0)
