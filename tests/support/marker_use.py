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
its centre), and ``gait``, the gait runs' pace (up to 4.5 mm and 4 deg a frame). Two kinds of
occlusion: ``tether`` (above), and ``edge``: the path's centre on the image's border, so the
frame's edge cuts off part of the hub as it wanders in and out (the tether as above too).

A pose **rests on an ambiguous subset** when the markers it was measured from are one of
the layout's subsets that another assignment fits within 1 mm
(:func:`agents.camera.ambiguity.ambiguous_subsets`: the three-limb hub's triples such as
0, 3, 4, whose rival is 30 deg off); a pose is **wrong** when its heading is off by more
than 5 deg. A localizer that withholds an unsettled ambiguous pose (``Localizer.withheld``)
gives no pose on that frame; its error is kept as ``withheld_err``.

Run ``python tests/support/marker_use.py [FRAMES_PER_PATH] [PATHS] [--ambiguity]`` for the
table of both robots (the localizer of the tree on ``PYTHONPATH``); ``--ambiguity`` prints
the layouts' ambiguous subsets and the rows with the frame-edge paths (and the four-limb
robot's again with no placement given, as the camera agent runs).
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass

import numpy as np

from agents.camera.ambiguity import ambiguous_subsets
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
OCCLUSIONS = ("tether", "edge")
WRONG_DEG = 5.0  # a pose's heading off by more than this is wrong
AMBIGUITY_NOISE = 0.001  # m: another assignment fitting this closely is a rival


def ambiguous_ids(layout, tolerance: float = AMBIGUITY_NOISE) -> set[frozenset]:
    """The id sets of three or more markers of ``layout`` that another assignment fits
    within ``tolerance`` (two markers always are: their reversal)."""
    sizes = range(3, len(layout))
    return set(ambiguous_subsets([tuple(p) for p in layout], sizes, tolerance))


def edge_centre(rng, cam) -> tuple[float, float]:
    """A point on a random side of the image's border, up to 20 mm inside it (the hub's outer
    markers are 35 mm from its centre): the frame's edge cuts the hub."""
    side = int(rng.integers(0, 4))
    t = rng.uniform(0.15, 0.85)
    u, v = [(t * cam.width, 0.0), (t * cam.width, cam.height), (0.0, t * cam.height),
            (cam.width, t * cam.height)][side]  # fmt: skip
    edge = cam.pixel_to_world([(u, v)])[0]
    inward = cam.pixel_to_world([(cam.width / 2, cam.height / 2)])[0] - edge
    return tuple(edge + inward / np.linalg.norm(inward) * rng.uniform(0.0, 0.02))


def plain_mat() -> WorldMap:
    """The floor of the surfaces test with its regions removed (the black mat)."""
    return WorldMap("bands", W, H, surface="black_mat")


def wander(rng, centre, n: int, spread: float = 0.02):
    """The surfaces test's motion (``test_localize_surfaces``): small steps of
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
    ambiguous: bool = False  # the pose rests on an ambiguous subset (module doc)
    withheld_err: float = math.nan  # rad: the heading error of a withheld ambiguous pose

    @property
    def wrong(self) -> bool:
        """A pose whose heading is off by more than ``WRONG_DEG``."""
        return self.used is not None and math.degrees(self.head_err) > WRONG_DEG

    @property
    def withheld(self) -> bool:
        """No pose because the localizer withheld an ambiguous one."""
        return not math.isnan(self.withheld_err)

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


def frame_use(est, img, pose, layout, cfg, cam, ambiguous=frozenset(), withheld=None) -> FrameUse:
    """Judge the localizer's estimate ``est`` of ``img`` (None: no pose) against the truth
    ``pose``; ``ambiguous``: the layout's ambiguous id sets (:func:`ambiguous_ids`);
    ``withheld``: the ambiguous pose the localizer withheld on this frame, if any."""
    shown, clean = shown_markers(img, cam, pose, layout, cfg)
    if est is None:
        use = FrameUse(shown, clean, None)
        if withheld is not None:
            use.withheld_err = abs(math.remainder(withheld.theta - pose[2], 2 * math.pi))
        return use
    used = [i for i, p in enumerate(est.to_message().markers_px) if p]
    err = abs(math.remainder(est.theta - pose[2], 2 * math.pi))
    pos = math.hypot(est.x - pose[0], est.y - pose[1])
    return FrameUse(shown, clean, used, pos, err, frozenset(used) in ambiguous)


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


def measure(
    robot,
    motion: str = "wander",
    paths: int = 10,
    frames: int = 40,
    seed: int = 0,
    occlusion: str = "tether",
    placed: bool = True,
):
    """``paths`` paths of ``frames`` frames each about a random centre of the mat (on the
    image's border for ``occlusion`` ``edge``): a list of :class:`FrameUse`, and the
    localizer's own time per frame (s, the median). ``placed``: the localizer is told the
    path's first heading (``initial_heading``); False: not (the camera agent's default)."""
    world, cam, cal, cfg = plain_mat(), CameraModel.default(), load_calibration(), CameraSection()
    layout = robot_marker_layout(cam.marker_layout, robot)
    ambiguous = ambiguous_ids(layout)
    rng = np.random.default_rng(seed)
    out: list[FrameUse] = []
    step_s: list[float] = []
    for _ in range(paths):
        if occlusion == "edge":
            centre = edge_centre(rng, cam)
        else:
            centre = (rng.uniform(0.25, W - 0.25), rng.uniform(0.25, H - 0.25))
        path = (wander if motion == "wander" else gait_pace)(rng, centre, frames)
        placement = {"initial_heading": float(path[0][2])} if placed else {}
        loc = Localizer(cal, cfg, robot=robot, **placement)
        for k, pose in enumerate(path):
            kw = tether_over(cam, pose, layout, rng)
            state = int(rng.integers(1, robot.n_states + 1))
            img = render_frame(world, pose, state, cam, rng, robot=robot, **kw)
            t0 = time.perf_counter()
            est = loc.step(img, float(k))
            step_s.append(time.perf_counter() - t0)
            held = getattr(loc, "withheld", None) if est is None else None
            out.append(frame_use(est, img, pose, layout, cfg, cam, ambiguous, held))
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
        "ambiguous": sum(f.ambiguous for f in posed) / len(frames),
        "two": sum(len(f.used) == 2 for f in posed) / len(frames),  # pairs: always ambiguous
        "two_wrong": sum(len(f.used) == 2 and f.wrong for f in posed) / len(frames),
        "wrong": sum(f.wrong for f in frames) / len(frames),
        "wrong_ambiguous": sum(f.wrong and f.ambiguous for f in frames) / len(frames),
        "withheld": sum(f.withheld for f in frames) / len(frames),
        "withheld_wrong": sum(
            f.withheld and math.degrees(f.withheld_err) > WRONG_DEG for f in frames
        )
        / len(frames),  # fmt: skip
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


def ambiguity_line(s: dict) -> str:
    """The ambiguity columns of ``summary`` ``s``: shares of all frames."""
    return (
        f"    on an ambiguous subset {100 * s['ambiguous']:5.1f} % (on two markers "
        f"{100 * s['two']:.1f} %, wrong {100 * s['two_wrong']:.1f} %)  wrong (> {WRONG_DEG:g} deg) "
        f"{100 * s['wrong']:5.1f} % (on an ambiguous subset {100 * s['wrong_ambiguous']:5.1f} %)"
        f"  withheld {100 * s['withheld']:5.1f} % (of which wrong {100 * s['withheld_wrong']:.1f}"
        " %)"
    )


def subsets_table(robot) -> list[str]:
    """One line per size: the layout's ambiguous subsets within 1 mm and 4 mm (the
    localizer's ``max_residual``), their residuals and the rivals' turns."""
    layout = [tuple(p) for p in robot.marker_layout]
    out = []
    for tol in (AMBIGUITY_NOISE, 0.004):
        table = ambiguous_subsets(layout, (2, 3, 4), tol)
        for k in (2, 3, 4):
            subs = {s: a for s, a in table.items() if len(s) == k}
            alts = [x for a in subs.values() for x in a]
            total = math.comb(len(layout), k)
            if not alts:
                out.append(f"{robot.name} k={k} within {1000 * tol:.0f} mm: 0 of {total}")
                continue
            turns = sorted({round(math.degrees(abs(x.turn)), 1) for x in alts})
            res = [1000 * x.residual for x in alts]
            out.append(
                f"{robot.name} k={k} within {1000 * tol:.0f} mm: {len(subs)} of {total} subsets"
                f" ({', '.join(str(tuple(sorted(s))) for s in list(subs)[:6])}"
                f"{', ...' if len(subs) > 6 else ''}), {len(alts)} rivals, residual "
                f"{min(res):.2f}-{max(res):.2f} mm, |turn| {', '.join(map(str, turns[:6]))} deg"
            )
    return out


def main(argv: list[str]) -> None:
    from common.robot import load_robot

    amb = "--ambiguity" in argv
    argv = [a for a in argv if a != "--ambiguity"]
    frames = int(argv[0]) if argv else 40
    paths = int(argv[1]) if len(argv) > 1 else 10
    robots = (load_robot("terresoro3"), load_robot())
    if amb:
        for robot in robots:
            print("\n".join(subsets_table(robot)))
    for robot in robots:
        for occlusion in OCCLUSIONS if amb else ("tether",):
            for motion in MOTIONS:
                got, step_s = measure(robot, motion, paths, frames, occlusion=occlusion)
                name = f"{robot.name} {motion}" + (f" {occlusion}" if amb else "")
                s = summary(got)
                print(line(name, s, step_s), flush=True)
                if amb:
                    print(ambiguity_line(s), flush=True)
    if amb:  # the four-limb edge rows again, the placement not given
        for motion in MOTIONS:
            got, step_s = measure(robots[1], motion, paths, frames, occlusion="edge", placed=False)
            s = summary(got)
            print(line(f"{robots[1].name} {motion} edge unplaced", s, step_s), flush=True)
            print(ambiguity_line(s), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
