"""``terresoro demo``: the whole closed loop on the simulator, every agent a process."""

from __future__ import annotations

import argparse
from pathlib import Path

from agents.cli.flags import config_from_args, guarded, robot_flags, robot_overrides

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``demo``."""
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
    robot_flags(p)
    p.add_argument(
        "--surface",
        help="floor the simulated robot runs on: its model <robot>_<surface>.json ([sim] surface)",
    )
    p.set_defaults(func=guarded(cmd_demo))


def cmd_demo(args: argparse.Namespace) -> int:
    from agents.actuator.robot_fit import check_dialect
    from agents.demo.demo import DemoOptions, demo_main, preflight

    args.set = list(args.set or ()) + robot_overrides(args)
    if args.surface:
        args.set.append(f"sim.surface={args.surface}")
    if args.robot_kind:  # every agent the demo starts runs the same robot
        kind = Path(args.robot_kind)
        args.set.append(f"robot.kind={kind.resolve() if kind.is_file() else args.robot_kind}")
    cfg = config_from_args(args)
    robot = cfg.robot.description()
    # Before anything starts: the robot's model and library on its surface, and a dialect
    # its firmware speaks ([actuator] dialect, default the robot's), or a clear refusal.
    setup = preflight(cfg)
    if args.robot_kind:  # the emulated board's time per state is the robot's
        args.set.append(f"actuator.state_duration={robot.transition_time:g}")
    if args.all and args.world:
        raise ValueError("give either --world or --all, not both")
    worlds = ["world1", "world2", "world3"] if args.all else [args.world or "world1"]
    from agents.demo.demo import surfaces_label
    from agents.sim.floor import world_floor
    from common.world import load_world

    label = ""
    for w in worlds:  # the sim walks on each surface a world names: it must have its model
        world = load_world(w)
        world_floor(world, robot)
        if world.has_surfaces and w == worlds[0]:
            label = surfaces_label(world, setup.gaits)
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
        dialect=check_dialect(robot, cfg.actuator.dialect or None, "actuator dialect"),
        setup=setup.text,
        gaits=setup.gaits,
        model=setup.model,
        label=label,
    )
    return demo_main(opts, worlds, cfg)
