"""The flags ``terresoro view`` and ``terresoro log export --foxglove`` share: what the view
sends. Only argparse at import; the view's modules load inside
:func:`view_settings_from_args`."""

from __future__ import annotations

import argparse

from agents.cli.flags import config_from_args

__all__ = ["add_view_settings", "view_settings_from_args"]


def add_view_settings(p: argparse.ArgumentParser) -> None:
    """The flags ``view`` and ``log export --foxglove`` share (what the view sends)."""
    p.add_argument(
        "--image-rate",
        type=float,
        metavar="HZ",
        help="camera images per second at most (view.image_rate, 5; 0 = every frame)",
    )
    p.add_argument(
        "--jpeg-quality",
        type=int,
        metavar="Q",
        help="JPEG quality of raw frames (view.jpeg_quality, 75)",
    )
    p.add_argument(
        "--calibration",
        metavar="FILE",
        help="camera calibration for the image annotations (default camera.calibration, "
        "else the simulator's camera)",
    )


def view_settings_from_args(args: argparse.Namespace):
    """(ViewSettings, FloorProjection) from the shared flags and the configuration."""
    from adapters.foxglove.model import ViewSettings
    from adapters.foxglove.projection import load_projection

    cfg = config_from_args(args)
    v = cfg.view
    settings = ViewSettings(
        image_rate=v.image_rate if args.image_rate is None else args.image_rate,
        jpeg_quality=v.jpeg_quality if args.jpeg_quality is None else args.jpeg_quality,
    )
    projection = load_projection(args.calibration or cfg.camera.calibration or None)
    return settings, projection
