"""The flags ``terresoro view`` and ``terresoro log export --foxglove`` share: what the view
sends. Only argparse at import; the view's modules load inside
:func:`view_settings_from_args`."""

from __future__ import annotations

import argparse

from common.cliflags import config_from_args

__all__ = ["add_view_settings", "view_settings_from_args"]


def add_view_settings(p: argparse.ArgumentParser) -> None:
    """The flags ``view`` and ``log export --foxglove`` share (what the view sends)."""
    p.add_argument(
        "--image-rate",
        type=float,
        default=5.0,
        metavar="HZ",
        help="camera images per second at most (5; 0 = every frame)",
    )
    p.add_argument(
        "--jpeg-quality", type=int, default=75, metavar="Q", help="JPEG quality of raw frames (75)"
    )
    p.add_argument(
        "--calibration",
        metavar="FILE",
        help="camera calibration for the image annotations (default camera.calibration, "
        "else the simulator's camera)",
    )


def view_settings_from_args(args: argparse.Namespace):
    """(ViewSettings, FloorProjection) from the shared flags and the configuration."""
    from common.view.model import ViewSettings
    from common.view.projection import load_projection

    cfg = config_from_args(args)
    settings = ViewSettings(image_rate=args.image_rate, jpeg_quality=args.jpeg_quality)
    projection = load_projection(args.calibration or cfg.camera.calibration or None)
    return settings, projection
