"""How many of the markers a frame shows the localizer uses, on rendered frames (real OpenCV).

The measurement behind ``tests/unit/test_localize_marker_use.py`` and the figures of
``docs/camera.md``: the robot wanders about random centres on the plain mat (the floor of
``tests/unit/test_localize_surfaces.py`` without its regions), the tether over one or two
markers on 20 % of the frames and the default tether (hub to the top edge) on the others.
Per frame, the markers the frame *shows* are judged without the localizer: a blob of the
camera's default segmentation (:func:`agents.camera.markers.find_blobs` on the whole image)
within ``NEAR_PX`` of a marker's true projection; a **clean** one has no dark pixel beside it
(the tether is not on it) and at least ``CLEAN_AREA`` of the median area of the frame's
blobs that show markers (no part of it hidden). A frame is **short** when a clean marker
it shows is not among the markers the pose was measured from (the localizer may set aside
a partly covered marker, never a clean one).

Two motions: ``wander``, the surfaces test's (about 7 mm and 2.9 deg a frame, pulled back to
its centre), and ``gait``, the gait runs' pace (up to 4.5 mm and 4 deg a frame).

Run ``python tests/support/marker_use.py [FRAMES_PER_PATH] [PATHS]`` for the table of both
robots (the localizer of the tree on ``PYTHONPATH``).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from agents.camera.calibration import load_calibration
from agents.camera.localizer import Localizer
from agents.camera.markers import find_blobs
from agents.sim.render import CameraModel, marker_points, render_frame, robot_marker_layout
from common.config import CameraSection
from common.world import WorldMap

W, H = 2.0412288, 1.1481912
NEAR_PX = 1.5  # a blob this close to a marker's true projection shows that marker
CLEAN_AREA = 0.6  # of the median shown blob's area: smaller is partly hidden
MOTIONS = ("wander", "gait")


def plain_mat() -> WorldMap:
    """The floor of the surfaces test with its regions removed (the black mat)."""
    return WorldMap("bands", W, H, surface="black_mat")


def wander(rng, centre, n: int, spread: float = 0.02):
    """The surfaces test's motion (``test_localize_surfaces._wander``): small steps of
    ``spread / 4`` per axis, a turn of about 0.05 rad a frame, pulled back to ``centre``."""
    pose = np.array([centre[0], centre[1], rng.uniform(-math.pi, math.pi)])
    out = []
    for _ in range(n):
        pull = (np.asarray(centre) - pose[:2]) * 0.2
        pose = pose + [*(pull + rng.normal(0, spread * 0.25, 2)), 0.05 + rng.normal(0, 0.01)]
        out.append(pose.copy())
    return out


def gait_pace(rng, centre, n: int):
    """The gait runs' pace: a forward creep of up to 4.5 mm a frame and turn bursts of up
    to 4 deg a frame."""
    pose = np.array([centre[0], centre[1], rng.uniform(-math.pi, math.pi)])
    out = []
    for k in range(n):
        turn = rng.uniform(-0.07, 0.07) if (k // 20) % 2 else rng.normal(0, 0.005)
        step = rng.uniform(0.0, 0.0045)
        pose = pose + [step * math.cos(pose[2]), step * math.sin(pose[2]), turn]
        out.append(pose.copy())
    return out


def tether_over(cam, pose, layout, rng) -> dict:
    """The surfaces test's occlusions: on 20 % of the frames the tether laid over one or two
    neighbouring markers (12 mm wide), else the default tether."""
    if rng.random() >= 0.2:
        return {}
    n = len(layout)
    i = int(rng.integers(0, n))
    which = [i] if rng.random() < 0.5 else [i, (i + 1) % n]
    mk = marker_points(pose, layout)
    hub = cam.world_to_pixel([pose[:2]])[0]
    last = cam.world_to_pixel([mk[which[-1]]])[0]
    return {
        "tether_via": [tuple(mk[j]) for j in which],
        "tether_anchor": tuple(hub + 1000.0 * (last - hub)),
        "tether_width": 0.012,
    }


@dataclass
class FrameUse:
    """One frame: the markers it shows (``shown``, ``clean``: ids), the pose's ``used`` ids
    (None: no pose), and the pose's errors (m, rad)."""

    shown: list[int]
    clean: list[int]
    used: list[int] | None
    pos_err: float = math.nan
    head_err: float = math.nan

    @property
    def short(self) -> bool:
        """A clean marker shown but not used (or no pose although three clean ones show:
        two with no track are not enough to tell the markers apart)."""
        if self.used is None:
            return len(self.clean) >= 3
        return bool(set(self.clean) - set(self.used))


def surfaces_frames(robot, centre, seed: int, n: int):
    """The frames of ``tests/unit/test_localize_surfaces.py``'s ``_localize`` on the plain mat
    (the same random draws in the same order): ``(pose, image)`` for each of ``n`` frames
    wandering about ``centre``. Its seed 101 is the issue's case (the ``on carpet`` centre,
    ``(0.729, 0.55)``; the ``on whiteboard`` one, ``(0.437, 0.55)``, shows it too)."""
    world, cam = plain_mat(), CameraModel.default()
    layout = robot_marker_layout(cam.marker_layout, robot)
    rng = np.random.default_rng(seed)
    for pose in wander(rng, centre, n):
        kw = tether_over(cam, pose, layout, rng)
        state = int(rng.integers(1, robot.n_states + 1))
        yield pose, render_frame(world, pose, state, cam, rng, robot=robot, **kw)


def frame_use(est, img, pose, layout, cfg, cam) -> FrameUse:
    """Judge the localizer's estimate ``est`` of ``img`` (None: no pose) against the truth
    ``pose``."""
    shown, clean = shown_markers(img, cam, pose, layout, cfg)
    if est is None:
        return FrameUse(shown, clean, None)
    used = [i for i, p in enumerate(est.to_message().markers_px) if p]
    err = abs(math.remainder(est.theta - pose[2], 2 * math.pi))
    return FrameUse(shown, clean, used, math.hypot(est.x - pose[0], est.y - pose[1]), err)


def shown_markers(img, cam, pose, layout, cfg) -> tuple[list[int], list[int]]:
    """(ids of the markers a blob shows, those of them with no dark pixel beside)."""
    blobs = find_blobs(
        img,
        cfg.marker_hsv_low,
        cfg.marker_hsv_high,
        min_area=cfg.marker_min_area,
        max_area=cfg.marker_max_area,
    )
    truth = cam.world_to_pixel(marker_points(pose, layout))
    near = {}
    for i, (u, v) in enumerate(truth):
        close = [b for b in blobs if math.hypot(b.u - u, b.v - v) <= NEAR_PX]
        if close:
            near[i] = close[0]
    shown = sorted(near)
    floor = CLEAN_AREA * float(np.median([b.area for b in near.values()])) if near else 0.0
    clean = [i for i in shown if not near[i].touches_dark and near[i].area >= floor]
    return shown, clean


def measure(robot, motion: str = "wander", paths: int = 10, frames: int = 40, seed: int = 0):
    """``paths`` paths of ``frames`` frames each about a random centre of the mat: a list of
    :class:`FrameUse`, and the localizer's own time per frame (s, the median)."""
    world, cam, cal, cfg = plain_mat(), CameraModel.default(), load_calibration(), CameraSection()
    layout = robot_marker_layout(cam.marker_layout, robot)
    rng = np.random.default_rng(seed)
    out: list[FrameUse] = []
    step_s: list[float] = []
    for _ in range(paths):
        centre = (rng.uniform(0.25, W - 0.25), rng.uniform(0.25, H - 0.25))
        path = (wander if motion == "wander" else gait_pace)(rng, centre, frames)
        loc = Localizer(cal, cfg, robot=robot, initial_heading=float(path[0][2]))
        for k, pose in enumerate(path):
            kw = tether_over(cam, pose, layout, rng)
            state = int(rng.integers(1, robot.n_states + 1))
            img = render_frame(world, pose, state, cam, rng, robot=robot, **kw)
            t0 = time.perf_counter()
            est = loc.step(img, float(k))
            step_s.append(time.perf_counter() - t0)
            out.append(frame_use(est, img, pose, layout, cfg, cam))
    return out, float(np.median(step_s))


def _rmse(v) -> float:
    return math.sqrt(float(np.mean(np.square(v)))) if len(v) else math.nan


def summary(frames: list[FrameUse]) -> dict:
    """Shares and errors: ``short`` (share of frames), ``lost`` (share without a pose), the
    position (mm) and heading (deg) RMSE and max over all poses and over the short ones,
    ``fewer`` (share using fewer markers than are shown, partly covered ones included)."""
    posed = [f for f in frames if f.used is not None]
    short = [f for f in posed if f.short]
    mm, deg = 1000.0, math.degrees(1.0)
    return {
        "frames": len(frames),
        "short": sum(f.short for f in frames) / len(frames),
        "fewer": sum(f.used is not None and len(f.used) < len(f.shown) for f in frames)
        / len(frames),
        "lost": 1.0 - len(posed) / len(frames),
        "pos_rmse": mm * _rmse([f.pos_err for f in posed]),
        "head_rmse": deg * _rmse([f.head_err for f in posed]),
        "pos_max": mm * max(f.pos_err for f in posed),
        "head_max": deg * max(f.head_err for f in posed),
        "short_pos_rmse": mm * _rmse([f.pos_err for f in short]),
        "short_head_rmse": deg * _rmse([f.head_err for f in short]),
        "short_head_max": deg * max((f.head_err for f in short), default=math.nan),
    }


def line(name: str, s: dict, step_s: float) -> str:
    """One row of the table for ``summary`` ``s``."""
    return (
        f"{name:22s} {s['frames']:5d} frames  short {100 * s['short']:5.1f} %  fewer than shown "
        f"{100 * s['fewer']:5.1f} %  lost {100 * s['lost']:4.1f} %  position RMSE "
        f"{s['pos_rmse']:.3f} mm (max {s['pos_max']:.2f})  heading RMSE {s['head_rmse']:.3f} deg "
        f"(max {s['head_max']:.2f})  on short frames {s['short_pos_rmse']:.2f} mm / "
        f"{s['short_head_rmse']:.2f} deg (max {s['short_head_max']:.2f})  "
        f"step {1e3 * step_s:.3f} ms"
    )


def main(argv: list[str]) -> None:
    from common.robot import load_robot

    frames = int(argv[0]) if argv else 40
    paths = int(argv[1]) if len(argv) > 1 else 10
    for robot in (load_robot("terresoro3"), load_robot()):
        for motion in MOTIONS:
            got, step_s = measure(robot, motion, paths, frames)
            print(line(f"{robot.name} {motion}", summary(got), step_s), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
