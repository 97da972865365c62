"""Learning from the three-limb robot's Euler tours (``three_limb/euler_tours/<surface>/``).

Pure numpy, no bus. Each ``euler_N.npz`` holds the 6 hub markers in a column order of its
own, the video's time stamps (15.6 or 31.2 frames a second) and ``meta`` (surface,
``mm_per_px``, the tour number and the row of ``state_orders.npz`` it executed); see
``shared/data/reference/three_limb/README.md``. Per file:

1. Poses: :func:`agents.gaits.marker_tracks.read_track` (identity from the hub's geometry,
   continuous heading, the body frame the camera's axes at the run's first frame carried
   along by the tracked heading, as for the four-limb raw files; y already up; metres by
   ``meta.mm_per_px`` or the caller's override).
2. The clock fitted to the motion (:func:`agents.gaits.gait_cycles.fit_clock`: the period
   within 3% of the robot's transition time and the first boundary near the start of
   motion), extended over the whole recording: slot boundaries ``b_k = t0 + k P``. Each slot
   gives its activity (marker travel in the ``ACTIVE`` s after ``b_k``) and its motion
   ``D_k = g(b_k)^-1 g(b_k+1)``, ``g(b)`` the mean pose of the ``REST`` s before ``b``.
3. The slots as a :class:`agents.gaits.raw_tours.RawRun`: aligned to the tour's state order
   by the four-limb raw format's dynamic programme (a held slot or a skipped transition
   costs only the edges it damaged), the run's row from ``meta.state_order_row`` when the
   file has it (every candidate row otherwise).

:func:`learn_marker_tours` returns the :class:`common.primitives.Primitives` of one
surface (robot and surface in the table) with the per-surface agreement report
(:func:`agents.gaits.agreement.surface_report`) in ``provenance["agreement"]``.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from agents.gaits.agreement import surface_report
from agents.gaits.gait_cycles import REST, fit_clock
from agents.gaits.learn import LearnError, learn
from agents.gaits.marker_tracks import MarkerTrack, TrackError, load_marker_file, track_pixels
from agents.gaits.raw_tours import RawRun, learn_raw, load_state_orders
from common.robot import Robot

__all__ = ["ACTIVE", "check_robot_file", "run_from_track", "learn_marker_tours"]

ACTIVE = 0.3  # s after a state boundary whose marker travel is the slot's activity

Say = Callable[[str], None]


def check_robot_file(path: str | Path, robot: Robot) -> str:
    """``"three_limb"`` or ``"four_limb"``: which raw format ``path`` is; raises
    :class:`LearnError` naming the file when it is not ``robot``'s (the four-limb raw
    files hold ``all_pt`` at 30 frames/s, the marker files ``tracking``, ``t`` and ``meta``)."""
    p = Path(path)
    try:
        with np.load(p) as data:
            names = set(data.files)
            cols = data["tracking"].shape[-1] if "tracking" in names else None
    except (OSError, ValueError) as exc:
        raise LearnError(f"{p}: not a tracking .npz ({exc})") from None
    if "all_pt" in names:
        kind, markers = "four_limb", 8
    elif {"tracking", "t", "meta"} <= names:
        kind, markers = "three_limb", (int(cols) - 24) // 3 if cols else 0
    else:
        raise LearnError(f"{p}: neither a four-limb raw file (all_pt) nor a marker file "
                         f"(tracking, t, meta); has {sorted(names)}")  # fmt: skip
    if kind == "four_limb" and robot.limbs != 4:
        raise LearnError(
            f"{p}: a four-limb raw tracking file (all_pt, 8 markers, no time stamps), but the "
            f"robot is {robot.name} ({robot.limbs} limbs); drop --limbs {robot.limbs} (or use "
            "--robot-kind terresoro4)"
        )
    if kind == "three_limb" and (robot.limbs == 4 or markers != robot.marker_count):
        raise LearnError(
            f"{p}: a marker tracking file of {markers} markers (the three-limb robot's "
            f"format), but the robot is {robot.name} ({robot.limbs} limbs, "
            f"{robot.marker_count} markers); give --limbs 3 (or --robot-kind terresoro3)"
        )
    return kind


def _one_surface(files) -> None:
    """Refuse files of more than one surface (by ``meta.surface``), naming them."""
    by: dict[str, list[str]] = {}
    for f in files:
        with np.load(f) as data:
            try:
                meta = json.loads(str(data["meta"]))
            except ValueError as exc:
                raise LearnError(f"{f}: 'meta' is not JSON ({exc})") from None
        surface = meta.get("surface", "") if isinstance(meta, dict) else ""
        by.setdefault(str(surface) or "(none)", []).append(str(f))
    if len(by) > 1:
        raise LearnError(
            "files of different surfaces in one call (a table holds one surface): "
            + "; ".join(f"{s}: {', '.join(v)}" for s, v in sorted(by.items()))
        )


def _travel(track: MarkerTrack) -> np.ndarray:
    step = np.linalg.norm(np.diff(track.markers, axis=0), axis=2).mean(axis=1)
    return np.concatenate([[0.0], np.cumsum(step)])


def _rest(track: MarkerTrack, b: np.ndarray) -> np.ndarray:
    """(len(b), 3) mean pose of the frames in the ``REST`` s before each boundary (theta is
    continuous, so a plain mean is right); the frame before ``b`` when none is inside."""
    lo, hi = np.searchsorted(track.t, b - REST), np.searchsorted(track.t, b)
    cs = np.vstack([np.zeros(3), np.cumsum(track.pose, axis=0)])
    lo = np.minimum(lo, hi - 1)
    return (cs[hi] - cs[lo]) / (hi - lo)[:, None]


def run_from_track(track: MarkerTrack, robot: Robot, slots: int) -> RawRun:
    """The state slots of one tour (module docstring, step 2); ``slots`` = states in the
    tour (57 for three limbs). ``period`` is in seconds here."""
    period, t0 = fit_clock(track, slots, robot.transition_time)
    t = track.t
    k0 = -int(np.floor((t0 - t[0] - REST) / period))
    k1 = int(np.floor((t[-1] - ACTIVE - t0) / period))
    b = t0 + np.arange(k0, k1 + 1) * period
    if len(b) < slots // 2:
        raise LearnError(f"{track.source}: only {len(b)} state slots in the recording")
    travel = _travel(track)
    activity = np.interp(b[:-1] + ACTIVE, t, travel) - np.interp(b[:-1], t, travel)
    rest = _rest(track, b)
    c, s = np.cos(rest[:-1, 2]), np.sin(rest[:-1, 2])
    d = rest[1:, :2] - rest[:-1, :2]
    motion = np.column_stack(
        [c * d[:, 0] + s * d[:, 1], -s * d[:, 0] + c * d[:, 1], rest[1:, 2] - rest[:-1, 2]]
    )
    start = np.searchsorted(t, b[:-1])
    return RawRun(track.source, activity, motion, start, period, track.frames)


def _read(path: Path, robot: Robot, mm_per_px: float | None) -> MarkerTrack:
    try:
        px, t, meta = load_marker_file(path, robot.marker_count)
        if mm_per_px is not None:
            if not mm_per_px > 0:
                raise LearnError(f"--mm-per-px must be > 0, got {mm_per_px}")
            meta = {**meta, "mm_per_px": float(mm_per_px)}
        return track_pixels(px, t, meta, robot, str(path))
    except TrackError as e:
        raise LearnError(str(e)) from None


def _known_row(track: MarkerTrack, candidates) -> int | None:
    """Index of the candidate the file says it executed (``meta.state_order_row``, 1-based),
    when the candidates are the rows of one array in order."""
    row = track.meta.get("state_order_row")
    if isinstance(row, bool) or not isinstance(row, int):
        return None
    hits = [
        c
        for c, cand in enumerate(candidates)
        if any(part.endswith(f"[{row - 1}]") for part in cand.name.split(" = "))
    ]
    return hits[0] if len(hits) == 1 else None


def learn_marker_tours(
    files: Sequence[str | Path],
    state_orders: str | Path,
    robot: Robot,
    *,
    mm_per_px: float | None = None,
    keep_all: bool = False,
    say: Say = lambda _t: None,
) -> tuple:
    """``(Primitives, tracks)``: the table of one surface from its tours (module
    docstring). Files of two surfaces, or of another robot, are refused by name."""
    if not files:
        raise LearnError("no --euler-npz files given")
    for f in files:
        check_robot_file(f, robot)
    _one_surface(files)
    candidates = load_state_orders(state_orders, robot.n_states)
    tracks, runs, known = [], [], []
    for k, f in enumerate(files):
        tr = _read(Path(f), robot, mm_per_px)
        run = run_from_track(tr, robot, robot.n_primitives + 1)
        run.source = Path(f).parent.name + "/" + Path(f).name
        say(
            f"[{k + 1}/{len(files)}] {f}: {tr.frames} frames at {tr.frame_rate:.1f}/s, still "
            f"for {tr.start_time:.1f} s, {len(run.activity)} state slots of {run.period:.4f} s"
            + "".join(f"; {n}" for n in tr.notes)
        )
        tracks.append(tr)
        runs.append(run)
        known.append(_known_row(tr, candidates))
    surface = str(tracks[0].meta.get("surface", ""))
    say(f"aligning {len(runs)} run(s) against {len(candidates)} candidate state orders")
    trials, _ = learn_raw(runs, candidates, known=known)
    for tr, track in zip(trials, tracks, strict=True):
        i = tr.info
        i["start_time"] = round(float(track.t[max(i["start_frame"], 0)] - track.t[0]), 3)
        say(
            f"  {tr.source}: order {i['order']}, tour from frame {i['start_frame']}, "
            f"{i['trusted']} edges trusted, {i['untrusted']} untrusted "
            f"({i['holds']} extra slot(s), {i['skips']} skipped transition(s))"
        )
    prov = {
        "source": [str(f) for f in files],
        "state_orders": str(state_orders),
        "mm_per_px": sorted({float(t.meta["mm_per_px"]) for t in tracks}),
        "clock_s": [round(r.period, 5) for r in runs],
        "method": "marker tracking (identity from the hub's geometry), clock fitted to the "
        "motion, slots aligned to the tour's state order",
        "frame": "body frame: the camera's axes at the run's first frame carried along by the "
        "tracked heading; y up; SI",
    }
    prim = learn(trials, keep_all=keep_all, provenance=prov, robot=robot.name, surface=surface)
    prim.provenance["agreement"] = surface_report(prim)
    return prim, tracks


def format_report(prim, file=None) -> str:
    """The per-surface agreement report as lines of text (``gaits learn`` prints them)."""
    r = prim.provenance.get("agreement") or surface_report(prim)
    ax = r["axis_agreement"]
    lines = [
        f"surface {prim.surface or '(unnamed)'}: {r['edges_trusted']} of {r['edges']} edges "
        f"trusted (>= {r['min_trials']} agreeing trials)",
        "agreement between trials (median correlation over trial pairs): "
        + ", ".join(f"{k} {_f(ax[k])}" for k in ("dx", "dy", "dtheta")),
        "outlier trials: " + (", ".join(r["outliers"]) if r["outliers"] else "none"),
    ]
    if r["untrusted_edges"]:
        lines.append(
            "edges not trusted: "
            + ", ".join(f"{e['from']}->{e['to']} ({e['why']})" for e in r["untrusted_edges"])
        )
    return "\n".join(lines)


def dumps_report(prim) -> str:
    """The report as JSON text."""
    return json.dumps(prim.provenance.get("agreement") or surface_report(prim))


def _f(v) -> str:
    return "-" if v is None else f"{v:.2f}"
