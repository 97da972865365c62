"""``terresoro sim``: the simulated robot body and overhead camera."""

from __future__ import annotations

import argparse

from agents.cli.flags import config_from_args, guarded

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``terresoro sim``."""
    p = sub.add_parser(
        "sim",
        parents=[parent],
        help="run the simulated robot body and overhead camera",
        description="Simulate TerreSoRo's body and the overhead camera. The body follows the "
        "limb states the firmware emulator publishes on sim/limbs (run `terresoro actuator "
        "emulate ... --publish-limbs`); ground truth goes to sim/truth, rendered frames to "
        "camera/frame, collisions to events. Settings: the [sim] section of the config.",
    )
    p.add_argument("--world", help="shipped world name or world file (default [sim] world)")
    p.add_argument("--speed", type=float, help="sim seconds per wall second (default 1)")
    p.add_argument("--seed", type=int, help="random seed of the body and the renderer")
    p.add_argument(
        "--model",
        "--robot-model",
        dest="model",
        help="motion model: default, a file, or a robot variant (variant:SEED, lopsided, "
        "slippery; docs/simulator.md)",
    )
    p.add_argument(
        "--surface",
        help="floor the robot runs on: its motion model models/<robot>_<surface>.json "
        "(default [sim] surface, else the robot's first shipped surface)",
    )
    p.add_argument(
        "--broken-limb",
        type=int,
        metavar="K",
        help="limb K (1..N) no longer curls: the body ignores its bit ([sim] broken_limb)",
    )
    p.add_argument("--noise-scale", type=float, help="multiplies every primitive's spread")
    p.add_argument("--no-frames", action="store_true", help="publish truth only, no frames")
    p.add_argument("--max-wall-fps", type=float, help="frames per wall second at most")
    p.add_argument("--publish-world", action="store_true", help="publish the world once on start")
    p.set_defaults(func=guarded(cmd_sim))


def cmd_sim(args: argparse.Namespace) -> int:
    from agents.sim.agent import SimAgent, SimOptions
    from common.agent_shell import run_agent
    from common.lifecycle import install_stop_handlers, keep_large_buffers

    cfg = config_from_args(args)
    sc = cfg.sim
    if args.world:
        sc.world = args.world
    if args.speed is not None:
        if not args.speed > 0:
            raise ValueError(f"--speed must be > 0, got {args.speed}")
        sc.speed = args.speed
    if args.seed is not None:
        sc.seed = args.seed
    if args.model:
        sc.model = args.model
    if args.surface:
        sc.surface = args.surface
    if args.broken_limb is not None:
        sc.broken_limb = args.broken_limb
    if args.noise_scale is not None:
        sc.noise_scale = args.noise_scale
    if args.max_wall_fps is not None:
        sc.max_wall_fps = args.max_wall_fps
    if args.no_frames:
        sc.frames = False
    stop = install_stop_handlers()  # a signal while it connects stops it once started
    keep_large_buffers()  # it renders and sends ~1 MB frames: reuse their buffers
    agent = SimAgent(cfg, SimOptions(publish_world=args.publish_world))

    def ready(agent: SimAgent) -> None:
        fps = f"{agent.pacer.target_wall_fps:.1f} fps wall" if agent.camera else "off"
        print(
            f"terresoro sim: robot {agent.robot.name}, model {agent.sim.body.model.name}, world "
            f"{agent.world.name}, speed {sc.speed:g}x, seed {sc.seed}, frames {fps}",
            flush=True,
        )

    code = run_agent(agent, stop, on_ready=ready)
    st = agent.status()
    print(
        f"terresoro sim: stopped after {st['sim_time']:.1f} s of sim time, "
        f"{st['limb_changes']} limb changes, {st['frames']} frames "
        f"({st['achieved_wall_fps']:.1f} fps wall), {st['collisions']} collisions, "
        f"{st['malformed']} malformed limb states dropped",
        flush=True,
    )
    return code
