"""Occlusion scenes for the localizer's tests: the robot along real tracked trajectories,
fingers, a hand and a second cable passing over its markers, frames compressed as a webcam
recording is, and each marker's true covered fraction.

Occluders live in the robot's body frame (a finger resting on the hub moves with it) and
slide in and out over a few frames, so that markers go through every partly covered state
a real hand produces. Coverage is computed from the geometry, not from the image: the
fraction of each marker disc under an occluder or the tether.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from agents.camera.rigid import rigid_fit
from agents.sim.render import MARKER_LAYOUT, MARKER_RADIUS, CameraModel, render_frame
from common import se2

MM_PER_PX_GAIT_RUNS = 2.426
# The reference data, as tests/support finds it (for the benchmark, which has no fixture).
REFERENCE_DEFAULT = Path(
    os.environ.get(
        "TERRESORO_REFERENCE", Path(__file__).resolve().parents[3] / "shared/data/reference"
    )
)
SKIN = (120, 150, 205)  # BGR, a light hand
CABLE = (30, 30, 34)
TETHER_WIDTH = 0.006  # the renderer's default


def real_trajectory(reference, n: int = 3000, start=(1.0, 0.55, 0.3)) -> np.ndarray:
    """Hub poses (x, y, theta) of gait run B, continued by gait run E, from ``start``.

    Hub = centroid of the 8 tracked markers (2.426 mm/px, image y down -> world y up);
    heading = Arun's fit of each frame's markers to the first frame's. 30 frames/s.
    """
    poses = []
    for name in ("gait_B", "gait_E"):
        a = np.load(reference / "gait_runs" / f"{name}.npz")["all_pt"]
        m = np.stack([a[:, 0:24:3], -a[:, 1:24:3]], axis=2) * MM_PER_PX_GAIT_RUNS / 1000
        first = m[0] - m[0].mean(axis=0)
        rel = []
        for k in range(len(m)):
            fit = rigid_fit(first, m[k])
            rel.append([*m[k].mean(axis=0), fit.theta])
        rel = np.array(rel)
        base = poses[-1] if poses else np.array(start, float)
        g0_inv = se2.inverse([rel[0, 0], rel[0, 1], 0.0])
        for r in rel[1 if poses else 0 :]:
            poses.append(se2.compose(base, se2.compose(g0_inv, r)))
        if len(poses) >= n:
            break
    return np.array(poses[:n])


@dataclass
class Cover:
    """One occluder over markers ``targets`` from frame ``start`` for ``frames`` frames,
    sliding in over ``ramp`` frames and out over as many.

    ``kind``: ``finger`` (a 22 mm wide capsule coming in radially over one marker),
    ``hand`` (the edge of a hand: everything beyond a line that separates the targets from
    the other markers, ``margin`` from the nearest of those), ``cable`` (a dark 8 mm cable straight across the targets' centres).
    """

    kind: str
    targets: tuple[int, ...]
    start: int
    frames: int
    ramp: int = 6
    margin: float = 0.003  # m: hand edge to the nearest uncovered marker's edge

    def reach(self, k: int) -> float:
        """0 (out of the way) .. 1 (fully in place) at frame ``k``."""
        t = k - self.start
        if t < 0 or t >= self.frames:
            return 0.0
        r = max(self.ramp, 1)
        return min(1.0, (t + 1) / r, (self.frames - t) / r)


def _other_markers(targets) -> list[int]:
    return [i for i in range(len(MARKER_LAYOUT)) if i not in targets]


def _shape(cover: Cover, reach: float) -> tuple[str, np.ndarray, float]:
    """The occluder in body-frame metres: ("capsule", 2 end points, width) or ("poly",
    vertices, 0)."""
    lay = np.array(MARKER_LAYOUT)
    tgt = lay[list(cover.targets)]
    if cover.kind == "finger":
        (p,) = tgt
        u = p / np.linalg.norm(p)
        # Fully in: the fingertip (a half disc of 11 mm) 12 mm past the marker's centre,
        # towards the hub; out: 60 mm further out.
        tip = p - u * 0.012 + u * 0.06 * (1 - reach)
        return "capsule", np.array([tip, tip + u * 0.3]), 0.022
    if cover.kind == "hand":
        rest = lay[_other_markers(cover.targets)]
        n = tgt.mean(axis=0) - rest.mean(axis=0)
        n /= np.linalg.norm(n)
        c = max(rest @ n) + MARKER_RADIUS + cover.margin
        c += 0.08 * (1 - reach)
        t = np.array([-n[1], n[0]])
        o = n * c
        poly = np.array([o - 0.3 * t, o + 0.3 * t, o + 0.3 * t + 0.3 * n, o - 0.3 * t + 0.3 * n])
        return "poly", poly, 0.0
    if cover.kind == "cable":
        a, b = tgt
        d = (b - a) / np.linalg.norm(b - a)
        # Slides in sideways, away from the hub.
        side = np.array([-d[1], d[0]])
        if side @ (0.5 * (a + b)) < 0:
            side = -side
        off = side * 0.05 * (1 - reach)
        return "capsule", np.array([a - d * 0.4 + off, b + d * 0.4 + off]), 0.008
    raise ValueError(f"unknown cover kind {cover.kind!r}")


def _to_world(pts: np.ndarray, pose) -> np.ndarray:
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return pts @ np.array([[c, s], [-s, c]]) + np.asarray(pose[:2])


def _seg_dist(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-18), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * ab), axis=1)


def _inside_convex(p: np.ndarray, poly: np.ndarray) -> np.ndarray:
    inside = np.ones(len(p), bool)
    for i in range(len(poly)):
        a, b = poly[i], poly[(i + 1) % len(poly)]
        cross = (b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0])
        inside &= cross >= 0
    if not inside.any():  # clockwise vertices
        inside = np.ones(len(p), bool)
        for i in range(len(poly)):
            a, b = poly[i], poly[(i + 1) % len(poly)]
            cross = (b[0] - a[0]) * (p[:, 1] - a[1]) - (b[1] - a[1]) * (p[:, 0] - a[0])
            inside &= cross <= 0
    return inside


# Sample points of a unit disc (sunflower pattern), for the covered fraction of a marker.
_N = 120
_R = np.sqrt((np.arange(_N) + 0.5) / _N)
_A = np.arange(_N) * math.pi * (3 - math.sqrt(5))
_DISC = np.stack([_R * np.cos(_A), _R * np.sin(_A)], axis=1)


def tether_direction(pose) -> float:
    """World heading of the tether: out of the hub through the widest gap between markers,
    so that the robot's own tether covers none of them (the scene's covers do)."""
    ang = sorted(math.atan2(y, x) for x, y in MARKER_LAYOUT)
    gaps = [(ang[(i + 1) % 4] - ang[i]) % (2 * math.pi) for i in range(4)]
    i = int(np.argmax(gaps))
    return pose[2] + ang[i] + gaps[i] / 2


class Scene:
    """Frames of the robot along ``traj`` with the ``covers`` over it."""

    def __init__(self, world, traj: np.ndarray, covers: list[Cover], cam: CameraModel, seed=0):
        self.world, self.traj, self.covers, self.cam = world, traj, covers, cam
        self.rng = np.random.default_rng(seed)

    def shapes(self, k: int) -> list[tuple[str, np.ndarray, float]]:
        """Occluders in world metres at frame ``k`` (the tether included, as a capsule)."""
        pose = self.traj[k]
        out = []
        for c in self.covers:
            r = c.reach(k)
            if r > 0:
                kind, pts, width = _shape(c, r)
                out.append((kind, _to_world(pts, pose), width))
        d = tether_direction(pose)
        end = np.array(pose[:2]) + 0.5 * np.array([math.cos(d), math.sin(d)])
        out.append(("capsule", np.array([pose[:2], end]), TETHER_WIDTH))
        return out

    def coverage(self, k: int) -> np.ndarray:
        """Fraction (0..1) of each marker's disc covered at frame ``k``."""
        pose = self.traj[k]
        shapes = self.shapes(k)
        mk = _to_world(np.array(MARKER_LAYOUT), pose)
        out = np.zeros(len(mk))
        for i, m in enumerate(mk):
            pts = m + MARKER_RADIUS * _DISC
            hit = np.zeros(len(pts), bool)
            for kind, sp, width in shapes:
                if kind == "capsule":
                    hit |= _seg_dist(pts, sp[0], sp[1]) <= width / 2
                else:
                    hit |= _inside_convex(pts, sp)
            out[i] = hit.mean()
        return out

    def frame(self, k: int) -> np.ndarray:
        pose = self.traj[k]
        cam = self.cam
        hub = cam.world_to_pixel([pose[:2]])[0]
        d = tether_direction(pose)
        out = np.array(pose[:2]) + 0.2 * np.array([math.cos(d), math.sin(d)])
        far = cam.world_to_pixel([out])[0]
        img = render_frame(
            self.world,
            pose,
            (16, 7, 5, 11, 14)[(k // 14) % 5],
            cam,
            self.rng,
            tether_anchor=tuple(hub + 1000 * (far - hub)),
        )
        shapes = self.shapes(k)[:-1]  # the tether is the renderer's
        if shapes:
            self._draw(img, shapes, pose)
        return img

    def _draw(self, img: np.ndarray, shapes, pose) -> None:
        """Draw the occluders (anti-aliased, then blurred like the rest of the frame) in a
        window around the hub: further out they change nothing the localizer looks at."""
        cam = self.cam
        hub = cam.world_to_pixel([pose[:2]])[0]
        scale = float(np.linalg.norm(cam.world_to_pixel([pose[:2] + np.array([0.01, 0])])[0] - hub))
        half = int(0.2 * scale / 0.01)
        x0, y0 = max(int(hub[0]) - half, 0), max(int(hub[1]) - half, 0)
        x1, y1 = min(int(hub[0]) + half, cam.width), min(int(hub[1]) + half, cam.height)
        roi = img[y0:y1, x0:x1]
        layer = roi.copy()
        S = 4  # OpenCV's fixed-point shift: quarter pixels
        for kind, pts, width in shapes:
            px = np.round((cam.world_to_pixel(pts) - [x0, y0]) * (1 << S)).astype(np.int32)
            if kind == "capsule":
                color = SKIN if width > 0.015 else CABLE
                thick = max(1, round(width * scale / 0.01))
                cv2.line(layer, tuple(px[0]), tuple(px[1]), color, thick, cv2.LINE_AA, S)
            else:
                cv2.fillPoly(layer, [px], SKIN, cv2.LINE_AA, S)
        changed = cv2.dilate(
            np.any(layer != roi, axis=2).astype(np.uint8), np.ones((5, 5), np.uint8)
        )
        blurred = cv2.GaussianBlur(layer, (0, 0), 0.7)
        np.copyto(roi, blurred, where=changed.astype(bool)[:, :, None])


def compress(frames, how: str = "mp4v", quality: int = 75) -> list[np.ndarray]:
    """``frames`` after a round trip through a webcam-like codec: ``mp4v`` or ``MJPG``
    through OpenCV's VideoWriter at 30 fps, or ``jpeg`` (imencode at ``quality``)."""
    if how == "jpeg":
        params = [cv2.IMWRITE_JPEG_QUALITY, quality]
        return [cv2.imdecode(cv2.imencode(".jpg", f, params)[1], cv2.IMREAD_COLOR) for f in frames]
    h, w = frames[0].shape[:2]
    ext = {"mp4v": ".mp4", "MJPG": ".avi"}[how]
    with tempfile.TemporaryDirectory() as tmp:
        path = str(Path(tmp) / f"scene{ext}")
        writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*how), 30.0, (w, h))
        if not writer.isOpened():
            raise RuntimeError(f"OpenCV cannot write {how} video here")
        for f in frames:
            writer.write(f)
        writer.release()
        cap = cv2.VideoCapture(path)
        out = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            out.append(f)
        cap.release()
    if len(out) != len(frames):
        raise RuntimeError(f"{how} round trip gave {len(out)} of {len(frames)} frames")
    return out


@dataclass
class FrameResult:
    """One frame: its true pose, covered fractions, and what the localizer said."""

    k: int
    truth: np.ndarray
    coverage: np.ndarray
    est: object  # PoseEstimate or None

    @property
    def covered(self) -> int:
        """Markers not plainly in view (any part covered)."""
        return int(np.sum(self.coverage > 0))

    def errors(self) -> tuple[float, float]:
        """(position error m, heading error rad) of the estimate."""
        e = self.est
        dth = abs(math.remainder(e.theta - self.truth[2], 2 * math.pi))
        return math.hypot(e.x - self.truth[0], e.y - self.truth[1]), dth

    def swapped(self) -> bool:
        """Whether any reported marker is nearer another true marker than its own."""
        mk = _to_world(np.array(MARKER_LAYOUT), self.truth)
        d = np.linalg.norm(np.asarray(self.est.markers)[:, None] - mk[None], axis=2)
        return bool(np.any(np.argmin(d, axis=1) != np.arange(len(mk))))


def run(scene: Scene, localizer, how: str = "mp4v", chunk: int = 300) -> list[FrameResult]:
    """Render, compress (``how``; ``None`` = raw) and localize every frame of ``scene``."""
    out = []
    n = len(scene.traj)
    for k0 in range(0, n, chunk):
        ks = range(k0, min(n, k0 + chunk))
        frames = [scene.frame(k) for k in ks]
        if how:
            frames = compress(frames, how)
        for k, img in zip(ks, frames, strict=True):
            est = localizer.step(img, k / 30.0)
            out.append(FrameResult(k, scene.traj[k], scene.coverage(k), est))
    return out


def summary(results: list[FrameResult]) -> dict[str, dict]:
    """Per class (``0``, ``1``, ``2`` markers covered, ``3+``): frames, share with a full
    pose (two or more markers measured), share with a degraded pose, position / heading
    RMSE (mm, deg) and worst errors of full poses, identity swaps."""
    classes: dict[str, list[FrameResult]] = {}
    for r in results:
        key = str(r.covered) if r.covered < 3 else "3+"
        classes.setdefault(key, []).append(r)
    out = {}
    for key in sorted(classes):
        rs = classes[key]
        full = [r for r in rs if r.est is not None and r.est.markers_seen >= 2]
        degraded = [r for r in rs if r.est is not None and r.est.markers_seen < 2]
        errs = np.array([r.errors() for r in full]) if full else np.zeros((0, 2))
        out[key] = {
            "frames": len(rs),
            "pose": len(full) / len(rs),
            "degraded": len(degraded) / len(rs),
            "pos_rmse_mm": 1000 * float(np.sqrt(np.mean(errs[:, 0] ** 2))) if full else math.nan,
            "head_rmse_deg": math.degrees(float(np.sqrt(np.mean(errs[:, 1] ** 2))))
            if full
            else math.nan,
            "pos_max_mm": 1000 * float(errs[:, 0].max()) if full else math.nan,
            "head_max_deg": math.degrees(float(errs[:, 1].max())) if full else math.nan,
            "swaps": sum(r.swapped() for r in full),
        }
    return out


def format_summary(s: dict[str, dict]) -> str:
    lines = ["covered  frames   pose  degraded  pos RMSE  head RMSE  pos max  head max  swaps"]
    for key, v in s.items():
        lines.append(
            f"{key:>7}  {v['frames']:6d}  {100 * v['pose']:5.1f}%  {100 * v['degraded']:7.1f}%"
            f"  {v['pos_rmse_mm']:6.2f}mm  {v['head_rmse_deg']:6.2f}deg  {v['pos_max_mm']:5.1f}mm"
            f"  {v['head_max_deg']:5.1f}deg  {v['swaps']:5d}"
        )
    return "\n".join(lines)


def mixed_covers(n: int, seed: int = 5) -> list[Cover]:
    """Covers over ``n`` frames, in turn: one finger for 2-5 s; two fingers on neighbours
    for up to a second; a hand's edge over two neighbours for up to a second; a cable
    across two neighbours for up to a second; a hand-over (a finger over one marker for
    1-2 s, then a hand over the two next ones for a second as the finger lifts)."""
    rng = np.random.default_rng(seed)
    covers: list[Cover] = []
    k, turn = 30, 0
    while k < n - 80:
        i = int(rng.integers(0, 4))
        j, m = (i + 1) % 4, (i + 2) % 4
        kind = ("finger", "fingers", "hand", "cable", "handover")[turn % 5]
        turn += 1
        if kind == "finger":
            d = int(rng.integers(60, 151))
            covers.append(Cover("finger", (i,), k, d))
        elif kind == "fingers":
            d = int(rng.integers(10, 31))
            covers += [Cover("finger", (i,), k, d), Cover("finger", (j,), k + 2, d)]
        elif kind in ("hand", "cable"):
            d = int(rng.integers(10, 31))
            covers.append(Cover(kind, (i, j), k, d, margin=float(rng.uniform(0.001, 0.004))))
        else:
            d = int(rng.integers(30, 61))
            edge = float(rng.uniform(0.001, 0.004))
            covers += [
                Cover("finger", (i,), k, d),
                Cover("hand", (j, m), k + d - 3, 30, margin=edge),
            ]
            d += 30
        k += d + int(rng.integers(10, 41))
    return covers


def strip(scene: Scene, frames, how: str = "mp4v", half: int = 32, zoom: int = 3) -> np.ndarray:
    """Crops around the hub of ``frames`` (indices) after the codec, side by side: what the
    localizer sees (for docs/camera-occlusion.png)."""
    lo, hi = min(frames), max(frames)
    decoded = compress([scene.frame(k) for k in range(lo, hi + 1)], how)
    tiles = []
    for k in frames:
        u, v = (int(c) for c in scene.cam.world_to_pixel([scene.traj[k][:2]])[0])
        crop = decoded[k - lo][v - half : v + half, u - half : u + half]
        tile = cv2.resize(crop, None, fx=zoom, fy=zoom, interpolation=cv2.INTER_NEAREST)
        cov = scene.coverage(k)
        label = f"frame {k}: {int(np.sum(cov > 0))} covered"
        cv2.putText(
            tile, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA
        )
        tiles.append(tile)
    return np.hstack(tiles)


if __name__ == "__main__":
    # python tests/camera_scenes.py docs/camera-occlusion.png
    import sys

    from common.world import load_world

    covers = [
        Cover("finger", (0,), 0, 40),
        Cover("finger", (1,), 40, 30),
        Cover("finger", (2,), 42, 28),
        Cover("hand", (2, 3), 70, 30, margin=0.002),
        Cover("cable", (3, 0), 100, 30),
        Cover("finger", (1,), 130, 40),
        Cover("hand", (2, 3), 167, 30, margin=0.002),
    ]
    traj = real_trajectory(REFERENCE_DEFAULT, 200)
    scene = Scene(load_world("world1"), traj, covers, CameraModel.default(), seed=1)
    cv2.imwrite(sys.argv[1], strip(scene, [3, 20, 55, 85, 115, 150, 180]))
