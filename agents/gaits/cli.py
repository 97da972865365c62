"""``terresoro gaits``: characterize, tour, learn, synthesize, discover (docs/gaits.md).

The offline half of the paper: Euler tours over the state digraph, learning the motion
primitives from them, gait synthesis by BILP, and measuring each gait through the bus.
Heavy imports happen inside the commands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from agents.cli.flags import config_from_args, guarded

__all__ = ["register", "synthesize_main"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add the ``terresoro gaits`` group."""
    p = sub.add_parser("gaits", parents=[parent], help="gait library tools")
    gsub = p.add_subparsers(
        dest="gaits_command", metavar="{characterize,tour,learn,synthesize,discover,identify}"
    )
    c = gsub.add_parser(
        "characterize",
        parents=[parent],
        help="measure a gait's per-cycle motion through the bus and write it to a library",
        description="Run one gait for N cycles through the bus (gait commands to the bridge, "
        "poses from the camera), on the sim or the real robot, and write the measured "
        "per-cycle motion, covariance and period into a gait library file. Needs the "
        "actuator and camera agents running; the run is recorded by a recorder process "
        "that this command starts (--no-record: not).",
    )
    c.add_argument("--gait", help="gait name or label (G, T1, ...); required without --gait-npz")
    c.add_argument(
        "--gait-npz",
        nargs="+",
        metavar="FILE",
        help="offline, no bus: cut raw gait runs (three_limb/gait_runs/<surface>/gait_X_L.npz, "
        "with --limbs 3) into their cycles: per run the cycles, per-cycle twist, mean and "
        "covariance (SI, body frame, as `gaits learn`)",
    )
    c.add_argument(
        "--json",
        action="store_true",
        help="--gait-npz: print {runs: [{source, states, cycles, mean, cov, per_cycle}]}",
    )
    _add_limbs(c)
    c.add_argument("--cycles", type=int, default=120, help="cycles to run (120, as the paper)")
    c.add_argument("--library", default="published", help="library to read (published)")
    c.add_argument("--out", help="library file to write (default: --library's file)")
    c.add_argument("--chunk", type=int, default=10, help="cycles per gait command (10)")
    c.add_argument(
        "--record",
        metavar="MCAP",
        help="record the run to this file (default runs/characterize-<gait>.mcap)",
    )
    c.add_argument("--no-record", action="store_true", help="do not record the run")
    c.add_argument("--timeout", type=float, default=0.0, help="give up after S s (0: none)")
    c.add_argument(
        "--poses",
        choices=["camera", "truth"],
        default="camera",
        help="pose source: the camera's pose topic, or the sim's ground truth (camera)",
    )
    c.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="sim speed-up, to convert wall time to robot time when the board reports none",
    )
    c.set_defaults(func=guarded(cmd_characterize))
    _register_tour(gsub, parent)
    _register_learn(gsub, parent)
    _register_synthesize(gsub, parent)
    _register_discover(gsub, parent)
    _register_identify(gsub, parent)

    def no_sub(args):
        p.print_help()
        return 2

    p.set_defaults(func=no_sub)


def _register_synthesize(gsub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    c = gsub.add_parser(
        "synthesize",
        parents=[parent],
        help="synthesize a gait library (R, T1..TN) from learned motion primitives",
        description="Solve the gait BILP (docs/gaits.md, 'Synthesis') on a primitives file: a "
        "translation gait for every direction of [synthesis] directions_deg and a rotation "
        "gait for both senses, to proven optimality; T1 = the best translation, T2..TN = T1 "
        "with limb bits rotated right by 1..N-1 (N limbs: its direction turned by 360/N "
        "each), R = the rotation that turns more. Writes a gait library of the primitives' "
        "robot and surface, loadable by `terresoro demo --gaits FILE` and the planner. "
        "Weights: --set synthesis.alpha_t=2 etc.",
    )
    c.add_argument(
        "--primitives",
        required=True,
        metavar="FILE",
        help="learned primitives (.json from `gaits learn`) or a reference-format .npz "
        "(trials x 240 x 3, cm, rad, image axes)",
    )
    c.add_argument("-o", "--out", default="library.toml", help="library file (library.toml)")
    c.add_argument("--name", help="library name (default: the file's stem)")
    c.add_argument(
        "--drop-trial",
        type=int,
        action="append",
        default=[],
        metavar="N",
        help="leave out trial N (1-based) of an .npz file, repeatable",
    )
    c.add_argument(
        "--drop-outliers",
        action="store_true",
        help="leave out the .npz trials that disagree with the others (agents/gaits/outliers.py)",
    )
    c.add_argument(
        "--png",
        metavar="FILE",
        help="draw the learned edges and every gait's predicted path (.png, .pdf or .svg)",
    )
    c.add_argument(
        "--surface",
        metavar="NAME",
        help="the library's surface (default: the primitives file's; a different one is refused)",
    )
    c.add_argument(
        "--broken-limb",
        type=int,
        metavar="K",
        help="limb K (1..N) no longer curls: use only the states that keep it relaxed, and "
        "solve every direction T2..TN from the data (no limb rotation)",
    )
    c.add_argument(
        "--compare-authors",
        metavar="GAITS_JSON",
        help="predict the authors' gaits (three_limb/gaits.json) on the same primitives and "
        "print them beside the synthesized ones, per cycle and per second",
    )
    c.add_argument(
        "--check-symmetry",
        action="store_true",
        help="check each gait derived by rotating T1's limbs against the best cycle for its "
        "direction, and solve it from the data where it falls short (as discover does)",
    )
    c.add_argument(
        "--cross-validate",
        action="store_true",
        help="predict R, T1.. from tours the selection did not see (leave one tour out; "
        "with --check-symmetry each fold checks too), as discover does",
    )
    c.add_argument("--json", action="store_true", help="print the solved gaits as JSON only")
    c.set_defaults(func=guarded(cmd_synthesize))


def cmd_synthesize(args: argparse.Namespace) -> int:
    return synthesize_main(args, config_from_args(args))


def _load(args, say):
    from agents.gaits.file_kinds import expect
    from agents.gaits.outliers import disagreeing_trials, trial_agreement
    from common.primitives import load_primitives, load_reference_npz

    path = Path(args.primitives)
    expect(path, ("primitives", "reference"), "--primitives",
           "a primitives file (.json from `gaits learn`) or a reference-format .npz table")  # fmt: skip
    if getattr(args, "compare_authors", None):
        expect(args.compare_authors, ("json",), "--compare-authors",
               "the authors' gaits (three_limb/gaits.json)")  # fmt: skip
    drop = [n - 1 for n in args.drop_trial]
    if path.suffix != ".npz":
        if drop or args.drop_outliers:
            raise ValueError("--drop-trial and --drop-outliers apply to .npz files only")
        return load_primitives(path)
    everything = load_reference_npz(path)
    t = len(everything.trials)
    bad = [n + 1 for n in drop if not 0 <= n < t]
    if bad:
        raise ValueError(f"--drop-trial {bad[0]}: {path} has trials 1..{t}")
    if args.drop_outliers:
        score = trial_agreement(everything.samples)
        out = disagreeing_trials(everything.samples)
        for k in out:
            say(
                f"trial {k + 1} of {path.name} disagrees with the others (agreement {score[k]:.2f}): left out"
            )
        drop = sorted(set(drop) | set(out))
    return load_reference_npz(path, drop) if drop else everything


def synthesize_main(args, cfg) -> int:
    """The command: load, synthesize, write the library, print a table or the JSON."""
    from agents.gaits.library_file import save_library
    from agents.gaits.synthesis import synthesize

    def say(text: str) -> None:
        print(text, file=sys.stderr, flush=True)

    prims = _load(args, say)
    robot, surface = _robot_and_surface(args, cfg, prims)
    used = [t["source"] for t in prims.trials if t.get("used", True)]
    say(f"primitives: {args.primitives}" + (f" ({len(used)} trials used)" if used else ""))
    broken = getattr(args, "broken_limb", None)
    _check_cross_validate(args, prims)
    result = synthesize(prims, cfg.synthesis, log=say, robot=robot, surface=surface,
                        broken_limb=broken)  # fmt: skip
    checks = _selection_checks(args, prims, result, say)  # after _check_cross_validate
    out = Path(args.out)
    made_by = "terresoro gaits synthesize --primitives " + str(args.primitives)
    made_by += f" --surface {surface}" if surface else ""
    made_by += f" --broken-limb {broken}" if broken is not None else ""
    save_library(result, out, name=args.name or out.stem, made_by=made_by)
    say(f"wrote {out} ({', '.join(result.labels)})")
    if args.png:
        from agents.gaits.figure import synthesis_figure
        from common.figures import save_figure

        save_figure(synthesis_figure(result, prims), args.png)
        say(f"wrote {args.png}")
    rows = _compare_authors(args, prims, result)
    if args.json:
        doc = result.to_json()
        doc.update(checks)
        if rows is not None:
            doc["authors"] = [r.to_json() for r in rows]
        print(json.dumps(doc))
        return 0
    print(format_gaits(result))
    if checks.get("cross_validation"):
        from agents.gaits.selection_checks import format_cross_validation

        print()
        print(format_cross_validation(checks["cross_validation"]))
    if rows is not None:
        from agents.gaits.authors import format_comparison

        print()
        print(format_comparison(rows, result.surface))
    return 0


def _check_cross_validate(args, prims) -> None:
    """``--cross-validate`` needs every tour's sample: refused before any solving."""
    if not getattr(args, "cross_validate", False):
        return
    trials = 0 if prims.samples is None else prims.samples.shape[0]
    from agents.gaits.holdout import MIN_TRIALS

    if prims.samples is None:
        raise ValueError(
            f"--cross-validate: {args.primitives} holds no per-tour samples (a learned "
            ".json keeps each edge's mean and covariance): give a reference-format .npz "
            "(trials x edges), or run `gaits discover`, which learns them from its tours"
        )
    if trials < MIN_TRIALS:
        raise ValueError(
            f"--cross-validate: {args.primitives} holds the per-tour samples of {trials} "
            f"tours; leaving one out needs at least {MIN_TRIALS}"
        )


def _selection_checks(args, prims, result, say) -> dict:
    """``--check-symmetry`` and ``--cross-validate`` on ``result`` (in place, as discover
    does them); the JSON keys they add: ``symmetry`` and ``cross_validation``."""
    from agents.gaits.selection_checks import check_symmetry, cross_validate

    doc: dict = {}
    if getattr(args, "check_symmetry", False):
        doc["symmetry"] = check_symmetry(prims, result, say)
    if getattr(args, "cross_validate", False):
        doc["cross_validation"] = cross_validate(
            prims, result, say, symmetry=bool(getattr(args, "check_symmetry", False))
        )
    return doc


def _robot_and_surface(args, cfg, prims):
    """The robot (a description, or None: the table's) and the surface of the library:
    ``--robot-kind``/``[robot] kind`` and ``--surface`` where given, else the primitives
    file's; a robot or surface the file contradicts is refused."""
    from common.gaits import DEFAULT_ROBOT

    kind = getattr(args, "robot_kind", None)
    if not kind and cfg.robot.kind != DEFAULT_ROBOT:
        kind = cfg.robot.kind
    robot = None
    if kind:
        robot = cfg.robot.description()  # config_from_args put --robot-kind there
        named = prims.robot != DEFAULT_ROBOT  # a four-limb file names no robot
        if robot.n_states != prims.n_states or (named and prims.robot not in (kind, robot.name)):
            raise ValueError(
                f"--robot-kind {kind}: {args.primitives} holds the primitives of robot "
                f"{prims.robot!r} ({prims.n_states} states), not of {robot.name!r} "
                f"({robot.n_states} states)"
            )
    surface = getattr(args, "surface", None)
    if surface is not None:
        if not surface.strip() or surface != surface.strip():
            raise ValueError(f"--surface {surface!r}: a surface's name, without blanks around")
        if prims.surface and surface != prims.surface:
            raise ValueError(
                f"--surface {surface}: {args.primitives} holds the primitives of surface "
                f"{prims.surface!r}"
            )
    return robot, surface if surface is not None else prims.surface


def _compare_authors(args, prims, result):
    """The rows of ``--compare-authors`` (None without it)."""
    path = getattr(args, "compare_authors", None)
    if not path:
        return None
    from agents.gaits.authors import compare_with_authors, load_authors_gaits

    return compare_with_authors(prims, load_authors_gaits(path, prims.n_states), result)


def format_gaits(result) -> str:
    """A table of every solved gait (cm, deg per cycle)."""
    head = f"{'gait':<9} {'label':<5} {'states':<24} {'objective':>9} {'dx cm':>7} {'dy cm':>7} {'dth deg':>8} {'cuts':>5}"
    lines = [head, "-" * len(head)]
    for g in result.gaits:
        m = g.mean
        lines.append(
            f"{g.name:<9} {g.label:<5} {' '.join(map(str, g.states)):<24} {g.objective:>9.3f} "
            f"{m[0] * 100:>7.2f} {m[1] * 100:>7.2f} {math.degrees(m[2]):>8.2f} {g.cuts:>5}"
        )
    lines.append("motion per cycle: SE(2) product of the mean edge poses (body frame, y up)")
    if any(g.in_sample is not None for g in result.gaits):
        lines.append("(a cross-validated gait's motion: its prediction from held-out tours, below)")
    return "\n".join(lines)


def cmd_characterize(args: argparse.Namespace) -> int:
    from agents.gaits.file_kinds import expect

    for f in args.gait_npz or []:
        expect(f, ("npz",), "--gait-npz", "raw gait runs (gait_X_L.npz)")
    if Path(args.library).suffix in (".toml", ".json") or Path(args.library).exists():
        expect(args.library, ("library", "json"), "--library", "a gait library (TOML) or its name")
    if args.gait_npz:
        from agents.gaits.characterize_runs import characterize_runs_main

        return characterize_runs_main(args, robot_from_args(args))
    if not args.gait:
        raise ValueError("gaits characterize: --gait NAME is required (or --gait-npz FILE...)")
    from agents.gaits.characterize import characterize_main

    return characterize_main(args, config_from_args(args))


def _register_tour(gsub, parent) -> None:
    c = gsub.add_parser(
        "tour",
        parents=[parent],
        help="run Euler tours (every one of the 240 state transitions once) and record them",
        description="Run --repeats seeded Euler circuits of the robot's state digraph (16 "
        "states, 240 transitions; --robot-kind terresoro3: 8 and 56) through the "
        "actuator bridge (one sequence command per tour, split by the bridge to fit its "
        "board) and record them with the poses and the board's state changes (a recorder "
        "process). Needs the actuator and the camera (or, on the sim, sim/truth); no "
        "supervisor. With --sim it starts a simulated robot itself. Ctrl-C or a lost bridge "
        "leaves a resumable recording: --resume FILE goes on from the last completed edge.",
    )
    c.add_argument("--repeats", type=int, default=5, help="tours to run (5, as the paper)")
    c.add_argument("--seed", type=int, default=0, help="seed of the tours (0)")
    c.add_argument("-o", "--out", help="recording (tours.mcap; with --resume <stem>-resumeN.mcap)")
    c.add_argument("--resume", metavar="MCAP", help="go on with the tours of this recording")
    c.add_argument("--sim", action="store_true", help="start a simulated robot (router, sim, "
                   "emulator, bridge; camera with --poses camera)")  # fmt: skip
    c.add_argument("--speed", type=float, default=1.0, help="sim speed-up (--sim; 1)")
    c.add_argument("--dialect", choices=["legacy", "v1"],
                   help="--sim: the emulated board's firmware (legacy when the robot speaks "
                   "it, else v1)")  # fmt: skip
    c.add_argument("--world", default="world1", help="--sim: the world (world1)")
    c.add_argument("--robot-model", help="--sim: motion model or robot variant (default)")
    c.add_argument("--sim-seed", type=int, default=0, help="--sim: seed of the body (0)")
    c.add_argument("--poses", choices=["camera", "truth"], default="camera",
                   help="--sim: localize rendered frames (camera) or record the sim's truth "
                   "only (faster)")  # fmt: skip
    c.set_defaults(func=guarded(cmd_tour))


def cmd_tour(args: argparse.Namespace) -> int:
    from agents.gaits.file_kinds import expect
    from agents.gaits.tour import tour_main

    if args.resume:
        expect(args.resume, ("mcap",), "--resume", "the MCAP log of an interrupted tour")

    return tour_main(args, config_from_args(args))


def _register_learn(gsub, parent) -> None:
    c = gsub.add_parser(
        "learn",
        parents=[parent],
        help="learn the edge weights (motion primitives: 240, or 56 for three limbs) from "
        "Euler tours",
        description="Segment recorded tours by the board's state changes and measure each "
        "edge's motion from rest before to rest after, in the body frame of the start "
        "state; per edge the mean, the 3x3 covariance over trials (ddof 1) and the count. "
        "Or learn from the published raw tracking (--euler-npz ... --state-orders FILE "
        "--mm-per-px S), recovering the state timing from the motion and aligning each "
        "run to its state order. SI units, world frame (y up). A trial that disagrees with "
        "the others is reported and left out (--keep-all keeps it). Messages go to stderr. "
        "Three limbs (--limbs 3 or --robot-kind terresoro3): --euler-npz takes the marker "
        "files of one surface (three_limb/euler_tours/<surface>/euler_N.npz; the scale from "
        "their meta unless --mm-per-px) and prints per surface the edges trusted, the "
        "agreement between trials per axis and the outlier trials (also in --json, "
        "provenance.agreement).",
    )
    _add_limbs(c)
    c.add_argument(
        "recordings",
        nargs="*",
        metavar="RECORDING",
        help="MCAP logs of tours, or one reference-format table (motion_primitives.npz: "
        "imported, converted to y up, its trials checked)",
    )
    c.add_argument("-o", "--out", help="write the primitives file (.json)")
    c.add_argument("--json", action="store_true", help="print the primitives JSON on stdout")
    c.add_argument("--euler-npz", nargs="+", metavar="FILE", help="raw tracking files")
    c.add_argument("--state-orders", metavar="FILE", help="candidate state orders (.npz)")
    c.add_argument(
        "--mm-per-px",
        type=float,
        help="camera scale of the raw files (mm/px; three limbs: overrides meta.mm_per_px)",
    )
    c.add_argument(
        "--poses",
        choices=["auto", "camera", "truth"],
        default="auto",
        help="pose topic of the recordings: camera (pose), truth (sim/truth), auto (camera "
        "when recorded)",
    )
    c.add_argument("--keep-all", action="store_true", help="keep trials that disagree")
    c.add_argument(
        "--png",
        metavar="FIG",
        help="draw the learned edges and every trial against the others (.png, .pdf, .svg)",
    )
    c.add_argument(
        "--compare",
        metavar="PRIMITIVES",
        help="report the agreement with another table (e.g. the reference "
        "motion_primitives.npz: another robot, so only the kind should agree)",
    )
    c.add_argument(
        "--compare-drop-trial",
        type=int,
        action="append",
        default=[],
        metavar="N",
        help="leave out trial N (1-based, as printed) of --compare's .npz, repeatable (the "
        "reference's damaged trial: 3)",
    )
    c.add_argument(
        "--compare-drop",
        type=int,
        action="append",
        default=[],
        metavar="I",
        help="deprecated: trial I counted from 0 (--compare-drop 2 = --compare-drop-trial 3)",
    )
    c.set_defaults(func=guarded(cmd_learn))


def cmd_learn(args: argparse.Namespace) -> int:
    from agents.gaits.learn_command import learn_main

    return learn_main(args, robot_from_args(args))


def _add_limbs(c: argparse.ArgumentParser) -> None:
    c.add_argument(
        "--limbs",
        type=int,
        metavar="N",
        help="the robot's limb count: 4 (terresoro4, default) or 3 (terresoro3); the same as "
        "--robot-kind NAME",
    )


def robot_from_args(args: argparse.Namespace):
    """The :class:`common.robot.Robot` of ``--limbs`` and ``--robot-kind`` / ``[robot] kind``
    (they must agree when both are given)."""
    from common.robot import load_robot

    robot = config_from_args(args).robot.description()
    limbs = getattr(args, "limbs", None)
    if limbs is None:
        return robot
    if getattr(args, "robot_kind", None):
        if robot.limbs != limbs:
            raise ValueError(
                f"--limbs {limbs} but --robot-kind {args.robot_kind} has {robot.limbs} limbs"
            )
        return robot
    shipped = {3: "terresoro3", 4: "terresoro4"}
    if limbs not in shipped:
        raise ValueError(
            f"--limbs {limbs}: no shipped robot has {limbs} limbs (3 or 4; --robot-kind FILE "
            "for another)"
        )
    return load_robot(shipped[limbs])


def _register_discover(gsub, parent) -> None:
    c = gsub.add_parser(
        "discover",
        parents=[parent],
        help="from a new robot to its gait library: tours, learn, synthesize, characterize",
        description="Run --repeats Euler tours through the bridge, learn the N_s (N_s - 1) "
        "edge weights (240 for the paper's robot, 56 for --robot-kind terresoro3), synthesize "
        "R and T1..TN by BILP, characterize each gait for --cycles "
        "cycles, and write OUT/library.toml (measured motion, for `terresoro demo --gaits` "
        "and `terresoro eval --gaits`) and OUT/discover.png. With --sim it starts a "
        "simulated robot (router, sim, emulated board, bridge) on an open floor; without "
        "it, it drives the agents already on the bus (a real robot: actuator and camera). "
        "Interrupted, the same command with the same --out goes on where it stopped.",
    )
    c.add_argument("--out", default="discover", help="folder of the stages' files (discover/)")
    c.add_argument("--sim", action="store_true", help="start a simulated robot here")
    c.add_argument("--robot-model", metavar="MODEL",
                   help="--sim: default, a model file, or a variant (variant:SEED, lopsided, "
                   "slippery)")  # fmt: skip
    c.add_argument("--speed", type=float, default=1.0, help="--sim: speed-up (1; 20 is fine)")
    c.add_argument("--sim-seed", type=int, default=0, help="--sim: seed of the body (0)")
    c.add_argument("--dialect", choices=["legacy", "v1"],
                   help="--sim: the emulated board's firmware (legacy; v1 for a robot whose "
                   "firmware has no legacy dialect, e.g. terresoro3)")  # fmt: skip
    c.add_argument("--repeats", type=int, default=5, help="Euler tours (5, as the paper)")
    c.add_argument("--seed", type=int, default=0, help="seed of the tours (0)")
    c.add_argument("--cycles", type=int, default=120, help="cycles per gait (120, as the paper)")
    c.add_argument("--chunk", type=int, default=10, help="cycles per characterize command (10)")
    c.add_argument("--redo", choices=["learn", "synthesize", "characterize", "figure"],
                   help="run this stage and the later ones again (e.g. synthesize with other "
                   "--set synthesis.* weights; the tours are kept)")  # fmt: skip
    c.add_argument("--poses", choices=["camera", "truth"],
                   help="pose source: the camera's poses, or the sim's truth (default and only "
                   "choice with --sim: truth; without: camera)")  # fmt: skip
    c.add_argument("--surface", metavar="NAME",
                   help="the library's surface; --sim: the three-limb robot's motion model of "
                   "that floor (black_mat, whiteboard, carpet); on the four-limb sim a motion model "
                   "named as a synthetic surface (default, lopsided, variant:SEED)")  # fmt: skip
    c.add_argument("--broken-limb", type=int, metavar="K", default=0,
                   help="limb K no longer curls: --sim breaks it in the body; the synthesis "
                   "keeps it relaxed (gaits synthesize --broken-limb)")  # fmt: skip
    c.set_defaults(func=guarded(cmd_discover))


def cmd_discover(args: argparse.Namespace) -> int:
    from agents.gaits.discover import discover_main

    return discover_main(args, config_from_args(args))


def _register_identify(gsub, parent) -> None:
    c = gsub.add_parser(
        "identify",
        parents=[parent],
        help="which surface each completed cycle of a run was walked on (offline)",
        description="Offline, no bus: the surface filter (change-point detection with "
        "drifting models, docs/surfaces.md 'Identification') over the completed cycles of "
        "RUN, with one model per surface. Prints the surface per cycle and the change "
        "points; --json: {cycles: [{cycle, gait, surface, p}], changes: [{cycle, from, to}]}.",
    )
    c.add_argument(
        "run",
        metavar="RUN",
        help="a recorded MCAP run (poses, gait commands and status), a raw gait run .npz "
        "(three_limb/gait_runs, --limbs 3) or `gaits characterize --gait-npz ... --json` "
        "output (its runs taken end to end)",
    )
    c.add_argument(
        "--models",
        action="append",
        metavar="SURFACE=FILE",
        required=True,
        help="a surface's models: a gait library (TOML; its section for SURFACE) or the "
        "--json output of `gaits characterize --gait-npz` on that surface; repeat per surface",
    )
    _add_limbs(c)
    c.add_argument("--json", action="store_true", help="print the JSON document")
    c.add_argument("--start", metavar="SURFACE", help="the surface the run starts on")
    c.add_argument(
        "--threshold",
        type=float,
        help="probability a surface needs to become the confident one (0.9)",
    )
    c.set_defaults(func=guarded(cmd_identify))


def cmd_identify(args: argparse.Namespace) -> int:
    from agents.gaits.identify_command import identify_main

    return identify_main(args, robot_from_args(args))
