"""``terresoro demo``, ``terresoro eval`` and ``terresoro gaits`` (characterize, synthesize)."""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.gaits.cli import add_synthesize
from common.cliflags import config_from_args, guarded

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add the tools that compose agents."""
    p = sub.add_parser(
        "demo",
        parents=[parent],
        help="run the whole closed loop on the simulator (every agent a process)",
        description="Start a private router, the recorder, the sim, the firmware emulator, "
        "the camera, the planner and the actuator bridge as separate processes; show "
        "progress; stop them all at the end or on Ctrl-C; print a summary; write "
        "OUT/<world>-seed<N>/run.mcap and run.png (an earlier run there is kept: -2, -3...). With no arguments: world1 at 20x.",
    )
    p.add_argument("--world", default=None, help="world to run (default world1)")
    p.add_argument("--all", action="store_true", help="run worlds 1, 2 and 3 in turn")
    p.add_argument("--speed", type=float, help="sim speed-up (default [sim] demo_speed, 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated body (0)")
    p.add_argument("--out", default="runs", help="folder for the run's files (runs/)")
    p.add_argument("--timeout", type=float, help="give up after S s wall ([sim] demo_timeout)")
    p.add_argument("--frames", action="store_true", help="also record the camera frames")
    p.add_argument("--quiet", action="store_true", help="summary only, no progress lines")
    _robot_flags(p)
    p.set_defaults(func=guarded(cmd_demo))

    p = sub.add_parser(
        "eval",
        parents=[parent],
        help="Monte Carlo evaluation of the closed loop, in-process",
        description="Run seeded closed loops in-process (sim body + the planner's supervisor, "
        "no bus, no processes) and print success rate, collisions, closest approach, re-plans "
        "and gait cycles to the goal with 95% confidence intervals, closed loop beside open "
        "loop (no re-planning); or sweep planners, re-planning policies and gait noise "
        "(--planner paper,risk --replan threshold,surprise --noise 0.5,1,2,3).",
    )
    p.add_argument("--world", action="append", help="world(s) to evaluate (default world1)")
    p.add_argument("--runs", type=int, help="runs per world and mode ([sim] eval_runs, 50)")
    p.add_argument("--seed", type=int, default=0, help="first seed (runs use seed..seed+N-1)")
    p.add_argument("--vision", action="store_true", help="render and localize frames")
    p.add_argument(
        "--open-loop", action="store_true", help="evaluate open loop only (default: both)"
    )
    p.add_argument("--closed-loop", action="store_true", help="evaluate closed loop only")
    p.add_argument("--json", action="store_true", help="print one JSON object per world/mode")
    p.add_argument(
        "--planner", metavar="paper,risk", help="planner mode(s) ([planner] mode, paper)"
    )
    p.add_argument(
        "--replan",
        metavar="threshold,interval,surprise",
        help="re-planning policies ([supervisor] replan, threshold)",
    )
    p.add_argument(
        "--noise",
        metavar="0.5,1,2,3",
        help="gait noise scales: multiply every primitive's standard deviation ([sim] noise_scale)",
    )
    p.add_argument(
        "--learn",
        metavar="off,on",
        help="plan with the gait statistics measured online ([supervisor] learn_gaits)",
    )
    p.add_argument(
        "--variants",
        metavar="paper+threshold,risk+surprise+learn",
        help="exact PLANNER+REPLAN[+learn] combinations instead of the cross product",
    )
    p.add_argument("--jobs", type=int, default=1, help="worker processes (1)")
    p.add_argument("--plot", metavar="PNG", help="draw the figures against the noise to PNG")
    p.add_argument("--progress", action="store_true", help="a progress line per row on stderr")
    p.add_argument(
        "--from-json",
        metavar="FILE",
        nargs="+",
        help="no runs: print the table (and --plot) of rows saved from --json",
    )
    p.add_argument("--markdown", action="store_true", help="with --from-json: a Markdown table")
    _robot_flags(p)
    p.set_defaults(func=guarded(cmd_eval))

    p = sub.add_parser("gaits", parents=[parent], help="gait library tools")
    gsub = p.add_subparsers(
        dest="gaits_command", metavar="{characterize,tour,learn,synthesize,discover}"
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
    c.add_argument("--gait", required=True, help="gait name or label (G, T1, ...)")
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
    add_synthesize(gsub, parent)
    _register_discover(gsub, parent)

    def no_sub(args):
        p.print_help()
        return 2

    p.set_defaults(func=no_sub)


def _robot_flags(p: argparse.ArgumentParser) -> None:
    """``--robot-model`` and ``--gaits``, shared by demo and eval (see robot_overrides)."""
    p.add_argument(
        "--robot-model",
        metavar="MODEL",
        help="simulated robot: default, a model file, or a variant (variant:SEED, lopsided, "
        "slippery) ([sim] model)",
    )
    p.add_argument("--gaits", metavar="LIB", help="gait library name or file ([planner] gaits)")


def cmd_demo(args: argparse.Namespace) -> int:
    from agents.tools.demo import DemoOptions, demo_main

    args.set = list(args.set or ()) + robot_overrides(args)
    cfg = config_from_args(args)
    if args.all and args.world:
        raise ValueError("give either --world or --all, not both")
    worlds = ["world1", "world2", "world3"] if args.all else [args.world or "world1"]
    speed = args.speed if args.speed is not None else cfg.sim.demo_speed
    opts = DemoOptions(
        world=worlds[0],
        speed=speed,
        seed=args.seed,
        out=args.out,
        timeout=args.timeout if args.timeout is not None else cfg.sim.demo_timeout,
        config=args.config,
        overrides=tuple(args.set or ()),
        quiet=args.quiet,
        frames=args.frames,
    )
    return demo_main(opts, worlds, cfg)


def cmd_eval(args: argparse.Namespace) -> int:
    from agents.tools.evaluate import eval_main

    args.set = list(args.set or ()) + robot_overrides(args)
    return eval_main(args, config_from_args(args))


def robot_overrides(args: argparse.Namespace) -> list[str]:
    """``--robot-model`` and ``--gaits`` as ``--set`` overrides (the demo passes them on to
    every agent it starts)."""
    out = []
    for key, value in (("sim.model", args.robot_model), ("planner.gaits", args.gaits)):
        if value:
            # A relative file means the same file to agents started elsewhere.
            out.append(f"{key}={Path(value).resolve() if Path(value).is_file() else value}")
    return out


def cmd_characterize(args: argparse.Namespace) -> int:
    from agents.tools.characterize import characterize_main

    return characterize_main(args, config_from_args(args))


def _register_tour(gsub, parent) -> None:
    c = gsub.add_parser(
        "tour",
        parents=[parent],
        help="run Euler tours (every one of the 240 state transitions once) and record them",
        description="Run --repeats seeded Euler circuits of the 16-state digraph through the "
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
    c.add_argument("--dialect", choices=["legacy", "v1"], default="legacy",
                   help="--sim: the emulated board's firmware (legacy)")  # fmt: skip
    c.add_argument("--world", default="world1", help="--sim: the world (world1)")
    c.add_argument("--robot-model", help="--sim: motion model or robot variant (default)")
    c.add_argument("--sim-seed", type=int, default=0, help="--sim: seed of the body (0)")
    c.add_argument("--poses", choices=["camera", "truth"], default="camera",
                   help="--sim: localize rendered frames (camera) or record the sim's truth "
                   "only (faster)")  # fmt: skip
    c.set_defaults(func=guarded(cmd_tour))


def cmd_tour(args: argparse.Namespace) -> int:
    from agents.tools.tour import tour_main

    return tour_main(args, config_from_args(args))


def _register_learn(gsub, parent) -> None:
    c = gsub.add_parser(
        "learn",
        parents=[parent],
        help="learn the 240 edge weights (motion primitives) from recorded Euler tours",
        description="Segment recorded tours by the board's state changes and measure each "
        "edge's motion from rest before to rest after, in the body frame of the start "
        "state; per edge the mean, the 3x3 covariance over trials (ddof 1) and the count. "
        "Or learn from the published raw tracking (--euler-npz ... --state-orders FILE "
        "--mm-per-px S), recovering the state timing from the motion and aligning each "
        "run to its state order. SI units, world frame (y up). A trial that disagrees with "
        "the others is reported and left out (--keep-all keeps it). Messages go to stderr.",
    )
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
    c.add_argument("--mm-per-px", type=float, help="camera scale of the raw files (mm/px)")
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
        "--compare-drop",
        type=int,
        action="append",
        default=[],
        metavar="TRIAL",
        help="0-based trial of --compare's .npz to leave out (the reference's damaged: 2)",
    )
    c.set_defaults(func=guarded(cmd_learn))


def cmd_learn(args: argparse.Namespace) -> int:
    from agents.tools.gaits_learn import learn_main

    return learn_main(args)


def _register_discover(gsub, parent) -> None:
    c = gsub.add_parser(
        "discover",
        parents=[parent],
        help="from a new robot to its gait library: tours, learn, synthesize, characterize",
        description="Run --repeats Euler tours through the bridge, learn the 240 edge "
        "weights, synthesize R and T1..T4 by BILP, characterize each gait for --cycles "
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
    c.add_argument("--dialect", choices=["legacy", "v1"], default="legacy",
                   help="--sim: the emulated board's firmware (legacy)")  # fmt: skip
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
    c.set_defaults(func=guarded(cmd_discover))


def cmd_discover(args: argparse.Namespace) -> int:
    from agents.tools.discover import discover_main

    return discover_main(args, config_from_args(args))
