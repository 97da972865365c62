"""Commands of the camera agent: ``terresoro camera`` (the agent), ``terresoro camera
calibrate {points,scale,checkerboard}`` and ``terresoro localize VIDEO``."""

from __future__ import annotations

import argparse
import sys

from agents.cli.flags import guarded

__all__ = ["register"]


def _pair(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.replace(";", ",").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} must be numbers separated by commas") from None
    if len(vals) not in (2, 3):
        raise argparse.ArgumentTypeError(f"{text!r} must be X,Y (or X,Y,THETA)")
    return vals


def _pattern(text: str) -> tuple[int, int]:
    try:
        a, b = text.lower().split("x")
        return int(a), int(b)
    except ValueError:
        raise argparse.ArgumentTypeError(f"pattern {text!r} must be COLSxROWS, e.g. 9x6") from None


def _box(text: str) -> tuple[float, float, float, float]:
    try:
        vals = tuple(float(v) for v in text.split(","))
    except ValueError:
        vals = ()
    if len(vals) != 4:
        raise argparse.ArgumentTypeError(f"region {text!r} must be X0,Y0,X1,Y1 (pixels)")
    return vals


def _size(text: str) -> tuple[int, int]:
    try:
        a, b = text.lower().split("x")
        return int(a), int(b)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"size {text!r} must be WIDTHxHEIGHT, e.g. 640x480"
        ) from None


def register(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    """Add ``camera`` (with ``calibrate {points,scale,checkerboard}`` and ``pick``) and
    ``localize``."""
    csub = _register_camera(sub, parent)
    ksub = _register_calibrate(csub, parent)
    _register_calibrate_points(ksub, parent)
    _register_calibrate_scale(ksub, parent)
    _register_calibrate_checkerboard(ksub, parent)
    _register_pick(csub, parent)
    _register_localize(sub, parent)


def _register_camera(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser):
    """``camera``; returns its subcommands."""
    p = sub.add_parser(
        "camera",
        parents=[parent],
        help="run the camera agent (frames -> pose, world), or calibrate a camera",
        description="Run the camera agent: read frames from a camera, a video file, an image "
        "folder or the bus (terresoro/<robot>/camera/frame), localize the robot hub's four "
        "markers and publish `pose` on every frame, `events` on lost tracking or a lost "
        "camera, and `world` (obstacles and goal) on start and on request "
        "(query terresoro/<robot>/camera/world).",
    )
    p.add_argument(
        "--source",
        help="bus | device index (0) | /dev/videoN | video file | image folder "
        "(default: camera.source, 'bus')",
    )
    p.add_argument("--calibration", metavar="FILE", help="calibration file (camera.calibration)")
    p.add_argument(
        "--realtime",
        action="store_true",
        help="play a video file at its fps (a folder at camera.fps), stamped as a camera "
        "would; default: as fast as frames decode (camera.realtime)",
    )
    p.add_argument("--world", metavar="FILE", help="publish this world file instead of detecting")
    p.add_argument(
        "--publish-world",
        action="store_true",
        help="detect and publish the world from the first frame",
    )
    p.add_argument("--hd-source", help="second camera recording HD video (camera.hd_source)")
    p.add_argument("--hd-record", metavar="FILE", help="HD video file to write (camera.hd_record)")
    p.add_argument(
        "--no-priority",
        action="store_true",
        help="do not ask for a real-time policy for the thread that localizes and publishes "
        "the pose (asked by default; granted to root, CAP_SYS_NICE or an rtprio limit; "
        "also [bus] priority = false)",
    )
    p.add_argument(
        "--timing-file",
        metavar="JSON",
        help="at exit, write each pose's capture stamp, step start and end and put end",
    )
    p.set_defaults(func=guarded(cmd_camera))
    csub = p.add_subparsers(dest="camera_command", metavar="{calibrate,pick}")
    return csub


def _register_calibrate(csub: argparse._SubParsersAction, parent: argparse.ArgumentParser):
    """``camera calibrate``; returns its methods."""
    c = csub.add_parser(
        "calibrate",
        parents=[parent],
        help="make a calibration file (pixels -> world metres)",
        description="Make the calibration file the camera agent loads: from floor points with "
        "known world coordinates (homography), a plain mm-per-pixel scale with an origin, or "
        "checkerboard views (intrinsics and lens distortion). Ill-conditioned results are "
        "refused with the reason.",
    )
    ksub = c.add_subparsers(dest="calibrate_method", metavar="{points,scale,checkerboard}")
    c.set_defaults(func=guarded(_calibrate_help(c)))
    return ksub


def _register_calibrate_points(
    ksub: argparse._SubParsersAction, parent: argparse.ArgumentParser
) -> None:
    k = ksub.add_parser(
        "points",
        parents=[parent],
        help="homography from >= 4 floor points",
        description="Fit the floor homography to four or more points: each --point gives "
        "pixel U,V and world X,Y (metres) as U,V=X,Y; or --points FILE with lines 'u v x y'.",
    )
    k.add_argument("--point", action="append", default=[], metavar="U,V=X,Y")
    k.add_argument("--points", metavar="FILE", help="text file, one 'u v x y' per line")
    k.add_argument("--size", type=_size, required=True, help="image size WIDTHxHEIGHT")
    k.add_argument("--intrinsics", metavar="FILE", help="calibration file with camera_matrix")
    k.add_argument("--floor", type=_pair, help="floor size W,H in metres")
    k.add_argument("--max-rms", type=float, default=2.0, help="refuse above this px RMS (2)")
    k.add_argument("--out", required=True, metavar="FILE")
    k.set_defaults(func=guarded(cmd_calibrate_points))


def _register_calibrate_scale(
    ksub: argparse._SubParsersAction, parent: argparse.ArgumentParser
) -> None:
    k = ksub.add_parser(
        "scale",
        parents=[parent],
        help="plain mm-per-pixel scale with an origin (the paper's)",
        description="World x along image columns, world y up (against image rows), "
        "MM_PER_PX millimetres per pixel, world origin at pixel --origin U,V.",
    )
    k.add_argument("--mm-per-px", type=float, required=True)
    k.add_argument("--origin", type=_pair, required=True, metavar="U,V")
    k.add_argument("--size", type=_size, required=True, help="image size WIDTHxHEIGHT")
    k.add_argument("--floor", type=_pair, help="floor size W,H in metres")
    k.add_argument("--out", required=True, metavar="FILE")
    k.set_defaults(func=guarded(cmd_calibrate_scale))


def _register_calibrate_checkerboard(
    ksub: argparse._SubParsersAction, parent: argparse.ArgumentParser
) -> None:
    k = ksub.add_parser(
        "checkerboard",
        parents=[parent],
        help="intrinsics and lens distortion from checkerboard images",
        description="Calibrate intrinsics and distortion from views of a checkerboard. With "
        "--floor-image (the board lying on the floor, first inner corner at --board-origin) "
        "the floor homography is fitted too; otherwise an intrinsics-only file is written "
        "for `calibrate points --intrinsics`.",
    )
    k.add_argument("images", nargs="+", help="checkerboard images")
    k.add_argument("--pattern", type=_pattern, required=True, help="inner corners COLSxROWS")
    k.add_argument("--square", type=float, required=True, help="square size in metres")
    k.add_argument("--floor-image", help="an image with the board flat on the floor")
    k.add_argument("--board-origin", type=_pair, default=(0.0, 0.0), metavar="X,Y[,THETA]")
    k.add_argument("--out", required=True, metavar="FILE")
    k.set_defaults(func=guarded(cmd_calibrate_checkerboard))


def _register_pick(csub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    k = csub.add_parser(
        "pick",
        parents=[parent],
        help="HSV at pixels of a frame, and bounds suggested for [camera]",
        description="Print BGR and HSV (OpenCV's scale: hue 0-179 = degrees / 2, saturation "
        "and value 0-255) at the --at pixels of FRAME (an image, a video's frame --frame, or one "
        "frame of a camera, which --save keeps), "
        "suggest camera.<key>_hsv_low / _hsv_high from them or from the dominant colour of "
        "--region boxes, and list the blobs those bounds find in the whole frame.",
    )
    k.add_argument(
        "frame", metavar="FRAME", help="image file, video file (see --frame), or camera (0)"
    )
    k.add_argument(
        "--at",
        type=_pair,
        action="append",
        default=[],
        metavar="U,V",
        help="a pixel on the colour (repeat: one on each marker is best)",
    )
    k.add_argument("--radius", type=int, default=1, help="also sample this many px around --at")
    k.add_argument(
        "--region",
        type=_box,
        action="append",
        default=[],
        metavar="X0,Y0,X1,Y1",
        help="a box tight around a marker (or an obstacle, the goal): its dominant colour",
    )
    k.add_argument(
        "--frame",
        dest="index",
        type=int,
        default=0,
        help="video frame index (0); for a camera, frames to skip first (30)",
    )
    k.add_argument("--save", metavar="FILE", help="also write the frame (e.g. from a camera)")
    k.add_argument(
        "--key",
        choices=("marker", "obstacle", "goal"),
        default="marker",
        help="which camera.<key>_hsv_low/_high to suggest (marker)",
    )
    k.set_defaults(func=guarded(cmd_pick))


def _register_localize(sub: argparse._SubParsersAction, parent: argparse.ArgumentParser) -> None:
    p = sub.add_parser(
        "localize",
        parents=[parent],
        help="localize the robot in a video or image folder offline (poses as JSON lines)",
        description="Run the localizer over VIDEO (a video file or an image folder) and write "
        "one JSON line per frame: stamp, seq, x, y, theta, markers_seen, reconstructed, "
        'quality; frames without a pose have "lost": true. No bus needed. Warns when most '
        "frames give no pose; exit status 1 when none does, 2 on bad input.",
    )
    p.add_argument("video")
    p.add_argument("--calibration", metavar="FILE", help="default: camera.calibration / sim camera")
    p.add_argument("--out", required=True, metavar="poses.jsonl")
    p.add_argument("--fps", type=float, default=0.0, help="stamp = frame index / fps (video fps)")
    p.set_defaults(func=guarded(cmd_localize))


def _calibrate_help(parser):
    def show(args) -> int:
        parser.print_help()
        return 2

    return show


def cmd_camera(args: argparse.Namespace) -> int:
    """Run the camera agent until SIGINT/SIGTERM (or until a file source ends)."""
    from agents.camera.agent import CameraAgent
    from agents.camera.pose_rate import few_poses_message
    from agents.cli.flags import config_from_args
    from common.agent_shell import run_agent
    from common.lifecycle import install_stop_handlers, keep_large_buffers

    keep_large_buffers()  # frames: reuse megabyte buffers instead of faulting in new ones
    cfg = config_from_args(args)
    if args.source:
        cfg.camera.source = args.source
    if args.calibration:
        cfg.camera.calibration = args.calibration
    if args.world:
        cfg.camera.world_file = args.world
    if args.publish_world:
        cfg.camera.publish_world = True
    if args.realtime:
        cfg.camera.realtime = True
    if args.hd_source:
        cfg.camera.hd_source = args.hd_source
    if args.hd_record:
        cfg.camera.hd_record = args.hd_record
    stop = install_stop_handlers()
    priority = not args.no_priority and cfg.bus.priority  # [bus] priority = false: off too
    agent = CameraAgent(cfg, priority=priority, timing=bool(args.timing_file))
    print(
        f"terresoro camera: source {agent.source_spec}, calibration "
        f"{agent.cal.path or agent.cal.name}, robot {cfg.bus.robot}",
        flush=True,
    )
    try:
        return run_agent(agent, stop)
    finally:
        st = agent.status()
        print(
            f"terresoro camera: {st['frames']} frames, {st['poses']} poses, "
            f"{st['lost_frames']} lost, {st['bad_frames']} bad, {st['malformed']} malformed",
            flush=True,
        )
        if args.timing_file:
            import json
            from pathlib import Path

            Path(args.timing_file).write_text(
                json.dumps(
                    {
                        "pose_thread": agent.priority_got,
                        "poses": agent.timing,
                        "blocks": agent.blocks,  # the pose thread's, per pose: the GIL test
                        "threads": agent.threads_ran(),
                    }
                )
            )
        msg = few_poses_message(st["frames"], st["poses"])
        if msg:
            print(f"terresoro camera: warning: {msg}", file=sys.stderr, flush=True)


def _write(cal, out: str) -> int:
    path = cal.save(out)
    print(f"wrote {path} ({cal.method}, {cal.width}x{cal.height}, rms {cal.rms_px:.3f} px)")
    return 0


def _parse_points(args) -> tuple[list, list]:
    from pathlib import Path

    px, wd = [], []
    for item in args.point:
        left, sep, right = item.partition("=")
        try:
            u, v = (float(s) for s in left.split(","))
            x, y = (float(s) for s in right.split(","))
        except ValueError:
            raise ValueError(f"--point {item!r} must be U,V=X,Y (pixels = metres)") from None
        if not sep:
            raise ValueError(f"--point {item!r} must be U,V=X,Y")
        px.append((u, v))
        wd.append((x, y))
    if args.points:
        for n, line in enumerate(Path(args.points).read_text().splitlines(), 1):
            line = line.split("#")[0].strip()
            if not line:
                continue
            try:
                u, v, x, y = (float(s) for s in line.replace(",", " ").split())
            except ValueError:
                raise ValueError(
                    f"{args.points} line {n}: expected 'u v x y', got {line!r}"
                ) from None
            px.append((u, v))
            wd.append((x, y))
    return px, wd


def cmd_calibrate_points(args: argparse.Namespace) -> int:
    from agents.camera.calibration import from_points, load_intrinsics

    px, wd = _parse_points(args)
    K = dist = None
    if args.intrinsics:
        K, dist = load_intrinsics(args.intrinsics)
    w, h = args.size
    cal = from_points(px, wd, w, h, K=K, dist=dist, max_rms_px=args.max_rms)
    if args.floor:
        cal.floor = tuple(args.floor[:2])
    return _write(cal, args.out)


def cmd_calibrate_scale(args: argparse.Namespace) -> int:
    from agents.camera.calibration import from_scale

    w, h = args.size
    cal = from_scale(
        args.mm_per_px, args.origin[:2], w, h, floor=tuple(args.floor[:2]) if args.floor else None
    )
    return _write(cal, args.out)


def cmd_calibrate_checkerboard(args: argparse.Namespace) -> int:
    import json

    import cv2

    from agents.camera.calibration import (
        FORMAT,
        board_floor_points,
        calibrate_intrinsics,
        from_points,
    )

    images = []
    for f in args.images:
        img = cv2.imread(f)
        if img is None:
            raise ValueError(f"cannot read image {f}")
        images.append(img)
    K, dist, rms, used = calibrate_intrinsics(images, args.pattern, args.square)
    h, w = images[0].shape[:2]
    print(f"intrinsics from {used} of {len(images)} views: rms {rms:.3f} px")
    if args.floor_image:
        floor = cv2.imread(args.floor_image)
        if floor is None:
            raise ValueError(f"cannot read image {args.floor_image}")
        px, wd = board_floor_points(floor, args.pattern, args.square, args.board_origin)
        cal = from_points(px, wd, w, h, K=K, dist=dist)
        cal.method = "checkerboard+homography"
        return _write(cal, args.out)
    data = {
        "format": FORMAT,
        "version": 1,
        "method": "checkerboard",
        "width": w,
        "height": h,
        "homography": None,
        "camera_matrix": K.tolist(),
        "dist_coeffs": list(map(float, dist)),
        "rms_px": rms,
        "note": "intrinsics only: add floor points with `terresoro camera calibrate points "
        "--intrinsics THIS_FILE`",
    }
    with open(args.out, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2)
    print(f"wrote {args.out} (intrinsics only, {w}x{h}, rms {rms:.3f} px)")
    return 0


def _read_frame(spec: str, index: int, cfg):
    """Frame ``index`` of an image, a video, or a camera (the camera's settings from
    ``cfg``; its first ``index`` frames, 30 by default, let the exposure settle)."""
    from pathlib import Path

    import cv2

    from agents.camera.sources import DeviceSource

    if spec.isdigit() or spec.startswith("/dev/"):
        src = DeviceSource(spec, cfg)
        if src.cap is None:
            raise ValueError(f"cannot open camera {spec!r} (in use, or no such device?)")
        try:
            img = None
            for _ in range(max(index, 30) + 1):
                cap = src.read()
                img = cap.image if cap is not None else img
        finally:
            src.close()
        if img is None:
            raise ValueError(f"camera {spec!r} delivered no frame")
        return img
    if not Path(spec).is_file():
        raise ValueError(f"no such file: {spec}")
    img = cv2.imread(spec)
    if img is None:  # not an image: a video
        cap = cv2.VideoCapture(spec)
        cap.set(cv2.CAP_PROP_POS_FRAMES, index)
        ok, img = cap.read()
        cap.release()
        if not ok:
            raise ValueError(f"{spec}: not an image, and no video frame {index} could be read")
    return img


def cmd_pick(args: argparse.Namespace) -> int:
    """HSV at pixels; bounds suggested from them or from regions; the blobs they find."""
    import numpy as np

    from agents.camera.colour_pick import sample_points, sample_region, suggest_bounds
    from agents.camera.markers import find_blobs
    from agents.cli.flags import config_from_args

    cfg = config_from_args(args).camera
    img = _read_frame(args.frame, args.index, cfg)
    h, w = img.shape[:2]
    if args.save:
        import cv2

        if not cv2.imwrite(args.save, img):
            raise ValueError(f"cannot write {args.save}")
        print(f"saved the frame to {args.save}")
    print(f"{args.frame}: {w}x{h}; HSV on OpenCV's scale (hue 0-179 = degrees / 2)")
    samples = []
    for p in sample_points(img, [a[:2] for a in args.at], max(0, args.radius)):
        b, g, r = p["bgr"]
        hh, ss, vv = p["hsv"]
        print(f"  pixel ({p['u']}, {p['v']}): BGR ({b}, {g}, {r})  HSV ({hh}, {ss}, {vv})")
        samples.append(p["pixels"])
    for box in args.region:
        px = sample_region(img, box)
        med = np.median(px, axis=0).astype(int).tolist()
        print(
            f"  region {tuple(int(c) for c in box)}: {len(px)} pixels of hue ~{med[0]}, HSV median {med}"
        )
        samples.append(px)
    key = args.key
    if not samples:
        low, high = getattr(cfg, f"{key}_hsv_low"), getattr(cfg, f"{key}_hsv_high")
        print(f"no --at or --region given: the configured camera.{key} bounds {low} .. {high}")
    else:
        low, high = suggest_bounds(np.vstack(samples))
        print(
            f"suggested bounds for [camera] in terresoro.toml:\n  {key}_hsv_low = {low}\n  {key}_hsv_high = {high}"
        )
    blobs = find_blobs(img, low, high, min_area=cfg.marker_min_area, max_area=cfg.marker_max_area)
    print(
        f"with these bounds the frame has {len(blobs)} blob(s) of "
        f"{cfg.marker_min_area:g}-{cfg.marker_max_area:g} px^2"
        + (" (the robot has four markers)" if key == "marker" else "")
        + ":"
    )
    for bl in blobs[:12]:
        print(f"  ({bl.u:.1f}, {bl.v:.1f}) area {bl.area:.0f} px^2")
    return 0


def cmd_localize(args: argparse.Namespace) -> int:
    """Localize every frame of a video or folder; one JSON line per frame."""
    import json
    from pathlib import Path

    import cv2

    from agents.camera.calibration import load_calibration
    from agents.camera.localizer import LocalizeError, Localizer
    from agents.camera.pose_rate import HINT, few_poses_message
    from agents.camera.sources import FolderSource, VideoSource
    from agents.cli.flags import config_from_args

    cv2.setNumThreads(1)
    cfg = config_from_args(args)
    cal = load_calibration(args.calibration or cfg.camera.calibration or None)
    loc = Localizer(cal, cfg.camera, source="localize", robot=cfg.robot.description())
    src = FolderSource(args.video) if Path(args.video).is_dir() else VideoSource(args.video)
    fps = args.fps or getattr(src, "fps", 0.0) or 30.0
    n = lost = bad = 0
    warned = False
    with open(args.out, "w", encoding="utf-8") as out:
        while True:
            cap = src.read()
            if cap is None:
                break
            stamp = cap.seq / fps
            try:
                est = loc.step(cap.image, stamp)
            except LocalizeError as e:
                bad += 1
                line = {"stamp": stamp, "seq": cap.seq, "lost": True, "error": str(e)}
            else:
                if est is None:
                    lost += 1
                    line = {"stamp": stamp, "seq": cap.seq, "lost": True}
                else:
                    est.seq = cap.seq
                    line = est.to_dict()
            out.write(json.dumps(line) + "\n")
            n += 1
            if n == 100 and not warned:  # say so early rather than after a long video
                msg = few_poses_message(n, n - lost - bad, "first frames")
                if msg:
                    print(f"terresoro localize: warning: {msg}", file=sys.stderr, flush=True)
                    warned = True
    src.close()
    poses = n - lost - bad
    degraded = loc.stats.degraded_frames
    print(
        f"terresoro localize: {n} frames, {poses} poses ({degraded} from one marker), "
        f"{lost} lost, {bad} bad -> {args.out}"
    )
    if n == 0:
        print("terresoro localize: error: no frames could be read", file=sys.stderr)
        return 2
    if poses == 0:
        print(f"terresoro localize: error: no frame gave a pose: {HINT}", file=sys.stderr)
        return 1
    msg = few_poses_message(n, poses)
    if msg:
        print(f"terresoro localize: warning: {msg}", file=sys.stderr)
    return 0
