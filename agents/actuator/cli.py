"""``terresoro actuator``: the serial bridge to the board, and ``actuator emulate``."""

from __future__ import annotations

import argparse

from agents.cli.flags import config_from_args, guarded, shared_flags

__all__ = ["register"]


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``terresoro actuator`` and ``terresoro actuator emulate``."""
    p = sub.add_parser(
        "actuator",
        parents=[parent],
        help="bridge gait commands to the robot's board over serial",
        description="Run gait commands (gait/command) on the board over a serial port and "
        "publish their progress (gait/status) and faults (events). estop and the "
        "supervisor's disappearance stop the robot. PORT is anything pyserial opens: "
        "/dev/ttyACM0, a pty path, socket://127.0.0.1:7600. Settings: [actuator].",
        epilog="Try it without hardware: `terresoro actuator emulate --dialect v1 --listen "
        "127.0.0.1:7600` in one shell, `terresoro actuator --port socket://127.0.0.1:7600 "
        "--dialect v1` in another.",
    )
    p.add_argument("--port", help="serial port or URL (default [actuator] port)")
    p.add_argument(
        "--dialect",
        choices=["legacy", "v1"],
        help="legacy: the published firmware; v1: firmware/terresoro (default [actuator] "
        "dialect, else the robot's: legacy for terresoro4, v1 for terresoro3)",
    )
    p.add_argument("--baud", type=int, help="baud rate (default 9600)")
    p.add_argument("--reply-timeout", type=float, help="s to wait for the board (default 8)")
    p.set_defaults(func=guarded(cmd_actuator))
    asub = p.add_subparsers(dest="actuator_command", metavar="{emulate}")

    # A fresh copy of the shared flags: "resolve" below rewrites the --listen action it is
    # given, and the top-level parser's own must stay as it is.
    e = asub.add_parser(
        "emulate",
        parents=[shared_flags()],
        conflict_handler="resolve",
        help="serve an emulated board on a TCP port or a pty",
        description="Emulate the robot's board byte for byte (legacy: the published "
        "firmware; v1: firmware/terresoro) on a loopback TCP port (pyserial URL "
        "socket://HOST:PORT) or a pty. With --publish-limbs every limb-state change is "
        "published on sim/limbs (agent 'emulator'); the simulator's body follows it. "
        "Note: here --listen is the serial TCP address, not a Zenoh endpoint.",
    )
    e.add_argument(
        "--dialect",
        choices=["legacy", "v1"],
        help="board dialect (legacy when the robot speaks it, else v1: --robot-kind "
        "terresoro3 emulates a three-limb v1 board)",
    )
    e.add_argument(
        "--listen",
        dest="serial_listen",
        default="127.0.0.1:7600",
        metavar="HOST:PORT",
        help="loopback address to serve on (default 127.0.0.1:7600)",
    )
    e.add_argument("--pty", action="store_true", help="serve on a pty instead (prints its path)")
    e.add_argument(
        "--speed", type=float, default=1.0, help="board clock speed factor (default 1, real time)"
    )
    e.add_argument("--baud", type=int, default=9600, help="paces the output (default 9600)")
    e.add_argument("--publish-limbs", action="store_true", help="publish limb states on sim/limbs")
    e.add_argument(
        "--no-reset",
        action="store_true",
        help="do not reset the board when a TCP client connects (a USB Arduino does reset)",
    )
    e.add_argument("--log-limbs", action="store_true", help="print every limb-state change")
    e.set_defaults(func=guarded(cmd_emulate))


def cmd_actuator(args: argparse.Namespace) -> int:
    from agents.actuator.agent import ActuatorAgent
    from common.agent_shell import run_agent
    from common.lifecycle import install_stop_handlers

    cfg = config_from_args(args)
    a = cfg.actuator
    if args.port:
        a.port = args.port
    if args.dialect:
        a.dialect = args.dialect
    if args.baud is not None:
        a.baud = args.baud
    if args.reply_timeout is not None:
        a.reply_timeout = args.reply_timeout
    if not a.port:
        raise ValueError("no serial port: pass --port PORT or set [actuator] port")
    stop = install_stop_handlers()
    agent = ActuatorAgent(cfg)

    def ready(agent: ActuatorAgent) -> None:
        b = agent.bcfg
        print(f"terresoro actuator: {b.dialect} board on {b.port} at {b.baud} baud", flush=True)

    return run_agent(agent, stop, on_ready=ready)


def cmd_emulate(args: argparse.Namespace) -> int:
    from agents.actuator.agent import EmulatorAgent, EmulatorOptions
    from agents.actuator.robot_fit import check_dialect
    from common.agent_shell import run_agent
    from common.lifecycle import install_stop_handlers

    if not args.speed > 0:
        raise ValueError(f"--speed must be > 0, got {args.speed}")
    if args.baud <= 0:
        raise ValueError(f"--baud must be > 0, got {args.baud}")
    cfg = config_from_args(args)
    robot = cfg.robot.description()
    options = EmulatorOptions(
        dialect=check_dialect(robot, args.dialect),
        limbs=robot.limbs,
        speed=args.speed,
        baud=args.baud,
        listen=args.serial_listen,
        pty=args.pty,
        publish_limbs=args.publish_limbs,
        reset_on_connect=not args.no_reset,
        log_limbs=args.log_limbs,
    )
    stop = install_stop_handlers()
    agent = EmulatorAgent(cfg, options)

    def ready(agent: EmulatorAgent) -> None:
        o = agent.options
        agent.say(
            f"terresoro actuator emulate: {o.dialect} board"
            + (f" with {o.limbs} limbs" if o.limbs != 4 else "")
            + f" at {o.speed:g}x on {agent.where}"
            + (" (publishing sim/limbs)" if agent.bus is not None else "")
        )

    return run_agent(agent, stop, on_ready=ready)
