"""``terresoro gaits learn``: edge weights from recorded Euler tours (MCAP) or raw tracking.

The shell around :mod:`agents.gaits`: reads the recordings (the recorder's MCAP logs, or
the published raw ``euler_N.npz`` files with their state orders), hands plain arrays to the
pure functions, writes the primitives file and prints the report. In-process entry points
for ``terresoro gaits discover``: :func:`learn_recordings` and :func:`learn_npz`.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from agents.gaits.file_kinds import FileKindError, expect
from agents.gaits.learn import LearnError, Trial, learn, trials_from_samples
from agents.gaits.segment import SegmentError, StateChange, edge_samples
from common.primitives import Primitives, load_primitives

__all__ = [
    "read_recording",
    "learn_recordings",
    "learn_npz",
    "import_reference",
    "compare",
    "learn_main",
]

Say = Callable[[str], None]


def _stderr(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def read_recording(path: str | Path, poses: str = "auto"):
    """(pose stamps, poses (n, 3), state changes, pose topic used, malformed messages
    skipped, the body's state of each pose or None) of one MCAP log.

    ``poses``: ``camera`` (topic ``pose``), ``truth`` (``sim/truth``) or ``auto`` (the
    camera's poses when the log has any, else the sim's truth). Malformed messages are
    counted and skipped (their count is in the returned changes' report).
    """
    from agents.recorder.log_reader import LogError, read_messages
    from common.messages import (
        GaitCommand,
        GaitStatus,
        GaitStatusKind,
        MessageError,
        Pose,
        SimTruth,
    )

    p = Path(path)
    if poses not in ("auto", "camera", "truth"):
        raise ValueError(f"--poses must be auto, camera or truth, got {poses!r}")
    cam: list[tuple[float, float, float, float]] = []
    truth: list[tuple[float, float, float, float, int]] = []
    statuses: list[GaitStatus] = []
    sequences: dict[int, bool] = {}
    commands: list[GaitCommand] = []
    topics: dict[str, int] = {}
    bad = 0
    try:
        for m in read_messages(p):
            topic = m.key.split("/", 2)[-1] if m.key.count("/") >= 2 else m.key
            topics[topic] = topics.get(topic, 0) + 1
            try:
                if topic == "pose":
                    q = Pose.decode(m.payload, key=m.key)
                    cam.append((q.stamp, q.x, q.y, q.theta))
                elif topic == "sim/truth":
                    t = SimTruth.decode(m.payload, key=m.key)
                    truth.append((t.stamp, t.x, t.y, t.theta, t.state))
                elif topic == "gait/status":
                    statuses.append(GaitStatus.decode(m.payload, key=m.key))
                elif topic == "gait/command":
                    c = GaitCommand.decode(m.payload, key=m.key)
                    sequences[c.command_id if c.command_id >= 0 else max(c.seq, 0)] = c.sequence
                    commands.append(c)
            except MessageError:
                bad += 1
    except LogError as e:
        raise LearnError(str(e)) from None
    use = poses
    if poses == "auto":
        use = "camera" if cam else "truth"
    rows = cam if use == "camera" else truth
    if len(rows) < 2:
        what = "camera poses (topic pose)" if use == "camera" else "sim/truth poses"
        raise LearnError(f"{p}: the recording has no {what} to measure motion with")
    a = np.array(rows)
    # The sim's truth knows the body's state: its poses at the state changes are exact.
    pose_states = a[:, 4].astype(int) if use == "truth" else None
    kept = (GaitStatusKind.STATE, GaitStatusKind.DONE, GaitStatusKind.STOPPED, GaitStatusKind.ERROR)
    changes = [
        StateChange(
            s.stamp,
            s.gait,
            s.command_id,
            s.kind,
            s.state,
            getattr(s, "index", -1),
            sequences.get(s.command_id, False),
        )
        for s in statuses
        if s.kind in kept
    ]
    if not any(c.kind == GaitStatusKind.STATE for c in changes):
        raise LearnError(
            f"{p}: the recording has no state changes (no gait/status of kind 'state'): "
            f"nothing to segment by; record the bridge's statuses while the tour runs"
        )
    _check_holds_a_tour(p, commands, topics)
    return a[:, 0], a[:, 1:4], changes, use, bad, pose_states


def _check_holds_a_tour(path: Path, commands: list, topics: dict[str, int]) -> None:
    """Refuse a log in which no gait command is a tour (``sequence`` set, as ``gaits tour``
    and ``discover`` send one per tour): a demo's or a gait run's cycles are not the Euler
    tour whose every edge the table needs, and learning from them fills a few edges with
    samples of whatever the planner chose."""
    if any(c.sequence for c in commands):
        return
    held = ", ".join(f"{k} ({n})" for k, n in sorted(topics.items(), key=lambda kv: -kv[1]))
    if commands:
        gaits = sorted({c.gait for c in commands})
        sources = sorted({c.source for c in commands if c.source})
        what = (
            f"{len(commands)} gait command(s) that run gait cycles ({', '.join(gaits[:6])}"
            + (f" from {', '.join(sources)}" if sources else "")
            + "), none an Euler tour"
        )
    else:
        what = "no gait command"
    raise LearnError(
        f"{path} holds no Euler tour: {what}; its topics: {held or 'none'}. It looks like a "
        f"closed-loop run (`terresoro demo`, `record`, `gaits characterize`). `gaits learn` "
        f"takes a tour recorded by `terresoro gaits tour` or `terresoro gaits discover`"
    )


def learn_recordings(
    paths: Sequence[str | Path],
    *,
    poses: str = "auto",
    keep_all: bool = False,
    say: Say = _stderr,
    n_states: int = 16,
    robot: str = "terresoro4",
    surface: str = "",
) -> Primitives:
    """Primitives from recorded tours (module doc); one trial per tour (gait name), its
    pieces from several files (a resumed tour) merged; ``n_states``, ``robot`` and
    ``surface``: whose tours (the paper's robot by default)."""
    if not paths:
        raise LearnError("no recordings given")
    merged: dict[str, Trial] = {}
    for path in paths:
        t, g, changes, used, bad, pose_states = read_recording(path, poses)
        try:
            samples = edge_samples(t, g, changes, pose_states=pose_states)
        except SegmentError as e:
            raise LearnError(f"{path}: {e}") from None
        trials = trials_from_samples(samples, n_states=n_states)
        say(
            f"{path}: {len(samples)} transitions in {len(trials)} trial(s), poses from "
            f"{'the camera' if used == 'camera' else 'sim/truth'}"
            + (f"; {bad} malformed message(s) skipped" if bad else "")
        )
        for tr in trials:
            if tr.source in merged:
                old = merged[tr.source]
                fill = ~np.isfinite(old.samples).all(axis=1)
                old.samples[fill] = tr.samples[fill]
                old.notes += tr.notes + [f"continued in {path}"]
            else:
                tr.notes.insert(0, f"from {path}")
                merged[tr.source] = tr
    prov = {"source": [str(p) for p in paths], "poses": poses, "method": "state stamps"}
    return learn(list(merged.values()), keep_all=keep_all, provenance=prov, robot=robot,
                 surface=surface)  # fmt: skip


def import_reference(path: str | Path, *, keep_all: bool = False, say: Say = _stderr) -> Primitives:
    """A reference-format table (``motion_primitives.npz``: trials x 240 x 3, cm, rad,
    image axes) as learned primitives: converted to SI and y up, each trial checked
    against the others like learned trials (the reference's damaged trial 3 is left out)."""
    from common.primitives import load_reference_npz

    ref = load_reference_npz(path)
    trials = [Trial(t["source"], s) for t, s in zip(ref.trials, ref.samples, strict=True)]
    say(f"{path}: {len(trials)} trials of 240 edges (cm, image axes: converted to m, y up)")
    prov = {**ref.provenance, "method": "imported reference table"}
    return learn(trials, keep_all=keep_all, provenance=prov)


def learn_npz(
    files: Sequence[str | Path],
    state_orders: str | Path,
    mm_per_px: float,
    *,
    keep_all: bool = False,
    say: Say = _stderr,
) -> Primitives:
    """Primitives from raw tracking files and their candidate state orders (the layout of
    the reference ``euler_tours/``), with the per-run report in ``trials``."""
    from agents.gaits.raw_tours import (
        learn_raw,
        load_state_orders,
        load_tracking,
        run_from_tracking,
    )

    if not files:
        raise LearnError("no --euler-npz files given")
    candidates = load_state_orders(state_orders)
    runs = []
    for k, f in enumerate(files):
        run = run_from_tracking(load_tracking(f), mm_per_px, Path(f).name)
        say(
            f"[{k + 1}/{len(files)}] {f}: {run.frames} frames, {len(run.activity)} state slots "
            f"of {run.period / 30.0:.4f} s"
        )
        runs.append(run)
    say(f"aligning {len(runs)} run(s) against {len(candidates)} candidate state orders")
    trials, _ = learn_raw(runs, candidates)
    for tr in trials:
        i = tr.info
        say(
            f"  {tr.source}: order {i['order']}, tour from frame {i['start_frame']}, "
            f"{i['trusted']} edges trusted, {i['untrusted']} untrusted "
            f"({i['holds']} extra slot(s), {i['skips']} skipped transition(s))"
        )
    prov = {
        "source": [str(f) for f in files],
        "state_orders": str(state_orders),
        "mm_per_px": mm_per_px,
        "method": "raw tracking aligned to candidate state orders",
        "converted": "px -> m; image axes (y down) -> y up",
    }
    return learn(trials, keep_all=keep_all, provenance=prov)


def compare(p: Primitives, ref: Primitives) -> dict:
    """Per-axis correlation and spread ratio of two tables' means over their common edges
    (the kind of motion each transition causes, not its size, should agree across robots)."""
    ok = (p.n > 0) & (ref.n > 0)
    out = {"edges": int(ok.sum())}
    for ax, name in enumerate(("dx", "dy", "dtheta")):
        a, b = p.mean[ok, ax], ref.mean[ok, ax]
        out[name] = {
            "correlation": round(float(np.corrcoef(a, b)[0, 1]), 3),
            "spread_ratio": round(float(a.std() / b.std()), 3),
        }
    return out


def check_learn_inputs(args) -> None:
    """Every file argument of ``gaits learn`` is of the kind it takes (raises
    FileKindError saying what a wrong one is and which command takes it)."""
    for r in args.recordings or []:
        expect(r, ("mcap", "reference"), "RECORDING",
               "MCAP logs of Euler tours (or one reference-format .npz table)")  # fmt: skip
    for f in getattr(args, "euler_npz", None) or []:
        expect(f, ("npz",), "--euler-npz", "raw tracking files (.npz)")
    if getattr(args, "state_orders", None):
        expect(args.state_orders, ("npz",), "--state-orders", "the state orders (.npz)")
    if getattr(args, "compare", None):
        expect(args.compare, ("primitives", "reference"), "--compare",
               "a primitives file (.json) or a reference-format .npz table")  # fmt: skip


def compare_drops(args, say: Say) -> list[int]:
    """The 0-based trials of ``--compare``'s table to leave out: ``--compare-drop-trial N``
    counts from 1 like every trial number printed (``trial 3``) and ``synthesize
    --drop-trial``; the old ``--compare-drop I`` (0-based) still works, with a note."""
    drops = [n - 1 for n in getattr(args, "compare_drop_trial", None) or []]
    for i in getattr(args, "compare_drop", None) or []:
        say(
            f"note: --compare-drop {i} (counting from 0) is deprecated: say "
            f"--compare-drop-trial {i + 1} (trials count from 1, as printed)"
        )
        drops.append(i)
    if drops and not str(args.compare).endswith(".npz"):
        raise LearnError("--compare-drop-trial applies to a reference-format .npz table only")
    if drops:
        import numpy as np

        with np.load(args.compare) as z:
            t = int(z["primitives"].shape[0])
        bad = [n + 1 for n in drops if not 0 <= n < t]
        if bad:
            raise LearnError(f"--compare-drop-trial {bad[0]}: {args.compare} has trials 1..{t}")
    return sorted(set(drops))


def _learn_raw_files(args, robot, say: Say) -> Primitives:
    """``--euler-npz``: the four-limb raw format, or the marker files of another robot."""
    from agents.gaits.marker_tours import check_robot_file, learn_marker_tours

    if args.recordings:
        raise LearnError("give recordings or --euler-npz files, not both")
    check_learn_inputs(args)
    if not args.state_orders:
        raise LearnError("--euler-npz needs --state-orders FILE")
    for f in args.euler_npz:
        check_robot_file(f, robot)
    if robot.limbs == 4:
        if args.mm_per_px is None:
            raise LearnError("--euler-npz needs --mm-per-px S (the four-limb files have no scale)")
        return learn_npz(
            args.euler_npz, args.state_orders, args.mm_per_px, keep_all=args.keep_all, say=say
        )
    prim, _ = learn_marker_tours(
        args.euler_npz,
        args.state_orders,
        robot,
        mm_per_px=args.mm_per_px,
        keep_all=args.keep_all,
        say=say,
    )
    return prim


def learn_main(args, robot=None) -> int:
    """The command (``agents/gaits/cli.py`` registers it); ``robot`` the
    :class:`common.robot.Robot` of ``--limbs`` / ``--robot-kind`` (default: four limbs)."""
    from agents.gaits.marker_tours import format_report

    say = _stderr
    if robot is None:
        from common.robot import load_robot

        robot = load_robot()
    try:
        if args.euler_npz:
            prim = _learn_raw_files(args, robot, say)
        elif robot.limbs != 4:
            raise LearnError(
                f"{robot.name} ({robot.limbs} limbs) learns from --euler-npz marker files "
                "only (recordings and reference tables are the four-limb robot's)"
            )
        else:
            if not args.recordings:
                raise LearnError("give recordings (MCAP) or --euler-npz files")
            check_learn_inputs(args)
            tables = [r for r in args.recordings if str(r).endswith(".npz")]
            if tables and len(args.recordings) > 1:
                raise LearnError("a reference table (.npz) is imported alone, not with others")
            if tables:
                prim = import_reference(tables[0], keep_all=args.keep_all, say=say)
            else:
                prim = learn_recordings(
                    args.recordings, poses=args.poses, keep_all=args.keep_all, say=say
                )
        for k, t in enumerate(prim.trials):
            if not t["used"] or t.get("reason"):
                # Trials count from 1 (as --compare-drop-trial and synthesize --drop-trial).
                say(f"trial {k + 1} ({t['source']}): {t['reason']}")
        measured = int((prim.n > 0).sum())
        if prim.n_states != 16:
            say(format_report(prim))
        say(
            f"learned {measured} of {prim.n_edges} edges from "
            f"{sum(t['used'] for t in prim.trials)} trial(s); samples per edge: "
            f"min {int(prim.n.min())}, median {int(np.median(prim.n))}"
        )
        if args.compare:
            other = load_primitives(args.compare, drop_trials=compare_drops(args, say))
            if other.n_edges != prim.n_edges:
                raise LearnError(
                    f"--compare {args.compare}: a table of {other.n_edges} edges, this one "
                    f"has {prim.n_edges} (another robot)"
                )
            c = compare(prim, other)
            prim.provenance["compared_with"] = {"file": str(args.compare), **c}
            say(
                f"against {args.compare} ({c['edges']} edges): correlation "
                + ", ".join(f"{k} {c[k]['correlation']:.2f}" for k in ("dx", "dy", "dtheta"))
                + "; spread ratio "
                + ", ".join(f"{k} {c[k]['spread_ratio']:.2f}" for k in ("dx", "dy", "dtheta"))
            )
        if args.out:
            out = Path(args.out)
            if out.suffix != ".json":
                out = out.with_suffix(".json")
            out.parent.mkdir(parents=True, exist_ok=True)
            prim.save(out)
            say(f"wrote {out}")
        if args.png:
            from agents.gaits.learn_figure import learn_figure
            from common.figures import save_figure

            say(f"wrote {save_figure(learn_figure(prim), args.png)}")
        if args.json:
            sys.stdout.write(json.dumps(prim.to_dict()) + "\n")
            sys.stdout.flush()
        return 0
    except (LearnError, FileKindError) as e:
        print(f"terresoro gaits learn: error: {e}", file=sys.stderr)
        return 2
