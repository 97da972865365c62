"""Commands of the recorder agent: ``record``, ``replay``, ``log info|cat|recover|export``,
``plot``.

Only argparse at the top: the heavy imports happen inside each command.
"""

from __future__ import annotations

import argparse
import re

from agents.cli.flags import guarded
from agents.cli.view_flags import add_view_settings

__all__ = ["register"]


def _size(text: str) -> int:
    """``100M``, ``2G``, ``500k`` or plain bytes."""
    m = re.fullmatch(r"\s*(\d+(?:\.\d+)?)\s*([kKmMgG]?)(?:i?[bB])?\s*", text)
    if not m:
        raise argparse.ArgumentTypeError(f"{text!r} is not a size (e.g. 500M, 2G, 1048576)")
    scale = {"": 1, "k": 1024, "m": 1024**2, "g": 1024**3}[m.group(2).lower()]
    return int(float(m.group(1)) * scale)


def _nonneg(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"{text!r} must be >= 0")
    return v


def _positive_ms(text: str) -> float:
    v = _nonneg(text)
    if not 0.001 <= v <= 1000:
        raise argparse.ArgumentTypeError(f"{text!r} ms: must be within 0.001..1000 ms")
    return v


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add the recorder's subcommands."""
    _register_record(sub, parent)
    _register_replay(sub, parent)
    log = _register_log(sub, parent)
    _register_plot(sub, parent)
    # `terresoro log` alone prints its own help (it printed `plot`'s before the split).
    log.set_defaults(func=lambda args: (log.print_help(), 2)[1])


def _register_record(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "record",
        parents=[parent],
        help="record the bus into an MCAP log",
        description="Subscribe to KEYEXPR (default terresoro/**) and write every sample to an "
        "MCAP log: one channel per key, msgpack payloads as they came, a JSON schema per "
        "message type, zstd chunks, flushed at least once a second. Frames only with "
        "--frames. Stop with Ctrl-C / SIGTERM (the log is closed with its index), or over "
        "the bus: terresoro/<robot>/recorder/{start,stop,status}. Drops are counted and "
        "reported.",
    )
    p.add_argument(
        "keyexpr",
        nargs="*",
        help="topics (pose: --robot's) or key expressions to record (default terresoro/**)",
    )
    p.add_argument("-o", "--output", metavar="FILE", help="log file (default [recorder] output)")
    p.add_argument(
        "--exclude", action="append", default=[], metavar="KEYEXPR", help="skip keys, repeatable"
    )
    p.add_argument("--frames", action="store_true", help="also record camera frames")
    p.add_argument(
        "--frame-rate", type=_nonneg, metavar="HZ", help="keep at most HZ frames per second"
    )
    p.add_argument("--jpeg", action="store_true", help="re-encode raw frames as JPEG")
    p.add_argument("--jpeg-quality", type=int, metavar="Q", help="JPEG quality 1..100 (80)")
    p.add_argument(
        "--split-size", type=_size, metavar="SIZE", help="start a new file after SIZE (e.g. 500M)"
    )
    p.add_argument(
        "--split-duration", type=_nonneg, metavar="S", help="start a new file every S seconds"
    )
    p.add_argument("--flush-interval", type=_nonneg, metavar="S", help="flush period, <= 1 s (0.5)")
    p.add_argument(
        "--duration", type=_nonneg, default=0.0, metavar="S", help="stop after S seconds"
    )
    p.add_argument(
        "--idle",
        action="store_true",
        help="do not record until a start query arrives on terresoro/<robot>/recorder/start",
    )
    p.set_defaults(func=guarded(cmd_record))


def _register_replay(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "replay",
        parents=[parent],
        help="publish an MCAP log back onto the bus with its recorded timing",
        description="Publish every recorded sample on its key at its recorded time (scaled "
        "by --rate). Control over the bus: terresoro/<robot>/replay/{pause,resume,seek,status} "
        "(seek takes {'offset': seconds}). Prints the publish lateness (p50/p99/max) at the end.",
    )
    p.add_argument("file", help="the MCAP log")
    p.add_argument(
        "--rate", type=_nonneg, default=1.0, help="speed factor (1.0; 0 = as fast as possible)"
    )
    p.add_argument("--loop", action="store_true", help="start again at the end, until stopped")
    p.add_argument(
        "--start-offset", type=_nonneg, default=0.0, metavar="S", help="skip the first S seconds"
    )
    p.add_argument(
        "--duration", type=_nonneg, default=0.0, metavar="S", help="replay S seconds of the log"
    )
    p.add_argument(
        "--topics",
        nargs="+",
        default=[],
        metavar="TOPIC",
        help="replay only these topics (pose: any robot's, or --robot's) or key expressions",
    )
    p.add_argument(
        "--exclude", action="append", default=[], metavar="KEYEXPR", help="skip keys, repeatable"
    )
    p.add_argument("--remap-robot", metavar="OLD=NEW", help="publish robot OLD's keys as NEW's")
    p.add_argument("--paused", action="store_true", help="start paused (resume over the bus)")
    p.add_argument(
        "--wait-subscribers",
        type=_nonneg,
        default=1.0,
        metavar="S",
        help="wait up to S s for a subscriber before the first message (1.0)",
    )
    p.add_argument(
        "--no-realtime",
        action="store_true",
        help="at rate > 0, do not ask for a real-time policy for the schedule's thread and "
        "Zenoh's tx threads (asked by default; granted to root, CAP_SYS_NICE or an rtprio "
        "limit; also [bus] priority = false)",
    )
    p.add_argument(
        "--switch-interval",
        type=_positive_ms,
        default=0.5,
        metavar="MS",
        help="Python's GIL switch interval while replaying (0.5 ms; CPython's own is 5 ms): "
        "how long the schedule's thread may wait for another thread to hand the GIL over",
    )
    p.add_argument(
        "--timing-file",
        metavar="JSON",
        help="write the lateness figures and what the late messages were made of (a GC "
        "pause, a blocking put, a late wake-up, a preempted spin) to this file",
    )
    p.set_defaults(func=guarded(cmd_replay))


def _register_log(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser):
    """``log {info,cat,recover,export}``; returns the ``log`` parser."""
    p = sub.add_parser("log", parents=[parent], help="inspect, print or recover MCAP logs")
    lsub = p.add_subparsers(dest="log_command", metavar="{info,cat,recover,export}")
    info = lsub.add_parser(
        "info",
        parents=[parent],
        help="channels, message counts, rates, duration, drops, size",
        description="Summarize a log: its channels with message counts and rates, duration, "
        "size, and the drops the recorder reported plus sequence gaps found in the log.",
    )
    info.add_argument("file")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.set_defaults(func=guarded(cmd_log_info))
    cat = lsub.add_parser(
        "cat",
        parents=[parent],
        help="print the messages as decoded JSON lines",
        description="Print every message (in log-time order) as one JSON line with its key, "
        "log_time and decoded fields; large byte fields are summarized.",
    )
    cat.add_argument("file")
    cat.add_argument(
        "--topics",
        nargs="+",
        default=[],
        metavar="TOPIC",
        help="topics (pose: any robot's, or --robot's) or key expressions",
    )
    cat.set_defaults(func=guarded(cmd_log_cat))
    rec = lsub.add_parser(
        "recover",
        parents=[parent],
        help="turn a cut-short log into a complete indexed one",
        description="Read a log cut short (recorder killed, disk full) up to its last "
        "complete chunk and write a complete, indexed copy; say how many messages it kept.",
    )
    rec.add_argument("file")
    rec.add_argument(
        "-o", "--output", metavar="FILE", help="the copy (default <file>.recovered.mcap)"
    )
    rec.set_defaults(func=guarded(cmd_log_recover))
    exp = lsub.add_parser(
        "export",
        parents=[parent],
        help="write a log Foxglove opens (--foxglove)",
        description="Convert a log to an MCAP file with Foxglove's well-known schemas: the "
        "same channels as the live `terresoro view` (3D scene, camera image with its "
        "annotations when the log has frames, pose, supervisor and gait status, plans, "
        "events). Drop the output on Foxglove, with the layout docs/foxglove-layout.json.",
    )
    exp.add_argument("file", help="the MCAP log")
    exp.add_argument(
        "--foxglove", action="store_true", required=True, help="Foxglove's schemas (required)"
    )
    exp.add_argument(
        "-o", "--output", metavar="FILE", help="the export (default <file>.foxglove.mcap)"
    )
    exp.add_argument("--force", action="store_true", help="overwrite the output if it exists")
    add_view_settings(exp)
    exp.set_defaults(func=guarded(cmd_log_export))
    return p


def _register_plot(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser):
    """``plot``; returns its parser."""
    p = sub.add_parser(
        "plot",
        parents=[parent],
        help="draw a run's figure (scene, paths, errors) from its log",
        description="Draw the paper's Fig. 5 panels from a log alone: the scene with "
        "obstacles, start and end pose, goal and acceptance circle; the measured path against "
        "the planned paths with gait switches, re-plans and abandoned plans; position and "
        "heading error against time.",
    )
    p.add_argument("file", help="the MCAP log")
    p.add_argument(
        "-o",
        "--output",
        default="run.png",
        metavar="FILE",
        help="the figure; its extension picks the format: .png, .pdf or .svg (run.png)",
    )
    p.add_argument("--title", default="", help="figure title (default: the file name)")
    p.set_defaults(func=guarded(cmd_plot))
    return p


def _recorder_settings(args):
    from agents.cli.flags import config_from_args
    from agents.recorder.recorder import RecorderSettings
    from common.keys import resolve_topic

    cfg = config_from_args(args)
    sec = cfg.recorder

    def keys(names):  # short topic names are the configured robot's
        return [resolve_topic(n, cfg.bus.robot) for n in names]

    s = RecorderSettings(
        output=args.output or sec.output,
        topics=keys(args.keyexpr) or list(sec.topics),
        exclude=list(sec.exclude) + keys(args.exclude),
        frames=bool(args.frames or sec.frames),
        frame_rate=sec.frame_rate if args.frame_rate is None else args.frame_rate,
        jpeg=bool(args.jpeg or getattr(sec, "jpeg", False)),
        jpeg_quality=sec.jpeg_quality if args.jpeg_quality is None else args.jpeg_quality,
        flush_interval=sec.flush_interval if args.flush_interval is None else args.flush_interval,
        split_size=sec.split_size if args.split_size is None else args.split_size,
        split_duration=sec.split_duration if args.split_duration is None else args.split_duration,
    )
    if not 0 < s.flush_interval <= 1.0:
        raise ValueError(
            f"flush interval {s.flush_interval} s: must be in (0, 1] (a kill -9 loses at most "
            f"one flush interval)"
        )
    if not 1 <= s.jpeg_quality <= 100:
        raise ValueError(f"--jpeg-quality {s.jpeg_quality}: must be in 1..100")
    return cfg, s


def cmd_record(args: argparse.Namespace) -> int:
    """Record until SIGINT/SIGTERM (or --duration)."""
    import sys

    from agents.recorder.agent import RecorderAgent, RecordOptions
    from common.agent_shell import run_agent
    from common.lifecycle import install_stop_handlers

    cfg, s = _recorder_settings(args)
    options = RecordOptions(settings=s, start=not args.idle, duration=args.duration or 0.0)
    stop = install_stop_handlers()
    agent = RecorderAgent(cfg, options)  # checks the output is writable before connecting

    def ready(agent):
        state = f"recording to {agent.status()['file']}" if not args.idle else "idle"
        print(f"terresoro record: {state}; keys {' '.join(s.topics)}", flush=True)

    run_agent(agent, stop, on_ready=ready)
    status = agent.status()
    drops = status["queue_drops"]
    gaps = status["seq_gaps"]
    print(
        f"terresoro record: {status['messages']} messages in {', '.join(status['files']) or '-'}"
        f"; drops: {drops} queue overflow, {gaps} seq gaps"
        + (
            f", {status['write_errors']} write errors ({status['last_error']})"
            if status["write_errors"]
            else ""
        ),
        flush=True,
    )
    for publisher, numbers in status["missed"].items():
        print(f"terresoro record: missed {publisher}: seq {numbers}", flush=True)
    if drops or gaps or status["write_errors"]:
        print("terresoro record: warning: messages were lost (see counts above)", file=sys.stderr)
    return 0


def cmd_replay(args: argparse.Namespace) -> int:
    """Replay a log on the bus."""
    from agents.cli.flags import config_from_args
    from agents.recorder.agent import ReplayAgent, ReplayOptions
    from agents.recorder.replay import Replayer, ReplaySettings, parse_remap
    from common.agent_shell import run_agent
    from common.keys import resolve_topic
    from common.lifecycle import install_stop_handlers

    cfg = config_from_args(args)
    settings = ReplaySettings(
        rate=args.rate,
        loop=args.loop,
        start_offset=args.start_offset,
        duration=args.duration,
        include=[resolve_topic(t, log_robot(args)) for t in args.topics],
        exclude=[resolve_topic(t, log_robot(args)) for t in args.exclude],
        remap=parse_remap(args.remap_robot) if args.remap_robot else None,
        paused=args.paused,
        timing_detail=bool(args.timing_file),
        realtime=not args.no_realtime and cfg.bus.priority,  # [bus] priority = false too
    )
    import sys

    # Hand the GIL over within 0.5 ms (default 5 ms) so that the replay thread is never
    # kept waiting behind another thread of this process past its due time.
    sys.setswitchinterval(args.switch_interval * 1e-3)
    # The log and the filters are checked before any session opens.
    replayer = Replayer(args.file, lambda key, payload: None, settings)
    stop = install_stop_handlers()
    agent = ReplayAgent(cfg, ReplayOptions(replayer, wait_subscribers=args.wait_subscribers))

    def ready(agent):
        r = agent.replay.replayer
        print(
            f"terresoro replay: {args.file}: {len(r.keys)} keys, "
            f"{r.t_end - r.t_begin:.3f} s at rate {settings.rate:g}"
            + (" (paused)" if settings.paused else ""),
            flush=True,
        )

    code = run_agent(agent, stop, on_ready=ready)
    report = agent.report
    rate = report.published / report.elapsed if report.elapsed > 0 else 0.0
    late = report.lateness
    timing = (
        f"; lateness p50 {late.p50 * 1e3:.3f} ms, p99 {late.p99 * 1e3:.3f} ms, "
        f"max {late.max * 1e3:.3f} ms"
        if late.count
        else ""
    )
    print(
        f"terresoro replay: published {report.published} messages in {report.elapsed:.3f} s "
        f"({rate:.0f} msg/s), {report.loops} passes, {report.errors} errors{timing}",
        flush=True,
    )
    if args.timing_file:
        from agents.recorder.replay_timing import write_timing_file

        r = agent.replay.replayer
        write_timing_file(
            args.timing_file,
            r.detail,
            r.gc_pauses,
            {"setup": r.timing_setup},
            sched=r.sched,
            switches=r.switches,
        )
    return code


def cmd_log_info(args: argparse.Namespace) -> int:
    import json

    from agents.recorder.inspect_log import format_info, log_info

    info = log_info(args.file)
    try:
        print(json.dumps(info.as_dict()) if args.json else format_info(info))
    except BrokenPipeError:  # `| head`
        pass
    return 0


def log_robot(args: argparse.Namespace) -> str:
    """The robot a short topic name means in a log: ``--robot``, else any robot the log
    holds (a log is not the live bus of the configured robot)."""
    return getattr(args, "robot", None) or "*"


def cmd_log_cat(args: argparse.Namespace) -> int:
    import sys

    from agents.recorder.inspect_log import cat_lines

    out = sys.stdout
    try:
        for line in cat_lines(args.file, args.topics, log_robot(args)):
            out.write(line + "\n")
    except BrokenPipeError:  # `| head`
        return 0
    return 0


def cmd_log_recover(args: argparse.Namespace) -> int:
    from agents.recorder.recover import recover

    report = recover(args.file, args.output)
    print(f"terresoro log recover: {report.summary()}")
    return 0


def cmd_log_export(args: argparse.Namespace) -> int:
    import sys
    from pathlib import Path

    from agents.cli.view_flags import view_settings_from_args
    from agents.recorder.export import export_foxglove

    src = Path(args.file)
    out = args.output or str(src.with_suffix("")) + ".foxglove.mcap"
    settings, projection = view_settings_from_args(args)

    def progress(done: int, total: int) -> None:
        print(f"terresoro log export: {done}/{total or '?'} messages", file=sys.stderr, flush=True)

    report = export_foxglove(
        src, out, projection=projection, settings=settings, overwrite=args.force, progress=progress,
        robot_kind=getattr(args, "robot_kind", None),
    )  # fmt: skip
    print(f"terresoro log export: {report.summary()}")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    from agents.recorder.plot import plot_file
    from common.figures import figure_format, save_figure

    figure_format(args.output)  # an unusable output name is refused before the log is read
    fig = plot_file(
        args.file, title=args.title or None, robot_kind=getattr(args, "robot_kind", None)
    )
    path = save_figure(fig, args.output)
    w, h = fig.get_size_inches()
    size = (
        f"{round(w * fig.dpi)}x{round(h * fig.dpi)} px at {fig.dpi:g} dpi"
        if path.suffix.lower() == ".png"
        else f"{w:g} x {h:g} in"
    )
    print(f"terresoro plot: wrote {path} ({size})")
    return 0
