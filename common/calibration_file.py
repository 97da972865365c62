"""The camera calibration file: one reader for the camera agent, the Foxglove view and the
simulator's camera model.

The file is JSON with ``"format": "terresoro-camera-calibration"`` (``docs/camera.md`` lists
the fields; ``worlds/sim_camera.json`` is the simulator's camera, :data:`DEFAULT_CALIBRATION`).
:func:`read_calibration_file` checks every field's type, shape and range, then whether the
homography can map the image to the floor (:func:`check_homography`), and returns the values
as plain Python (:class:`CalibrationFile`), or raises :class:`CalibrationError` naming the
file and the field or the reason.

The fields are read with plain Python; only :func:`check_homography` needs numpy, imported
when it runs.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

__all__ = [
    "FORMAT",
    "DEFAULT_CALIBRATION",
    "DIST_COEFFS_SIZES",
    "CalibrationError",
    "CalibrationFile",
    "check_homography",
    "read_calibration_file",
    "read_matrix",
    "read_dist_coeffs",
]

FORMAT = "terresoro-camera-calibration"
DEFAULT_CALIBRATION = Path(__file__).resolve().parent.parent / "worlds" / "sim_camera.json"
DIST_COEFFS_SIZES = (0, 4, 5, 8, 12, 14)  # the lengths OpenCV's distortion models take
IMAGE_SIZE_RANGE = (8, 16384)


class CalibrationError(ValueError):
    """A calibration that is invalid or ill-conditioned; the text gives the reason (for a
    file: the file and the field)."""


@dataclass
class CalibrationFile:
    """The fields of a valid calibration file, as plain Python values."""

    path: str
    width: int
    height: int
    homography: list[list[float]]  # 3x3, world m (x, y, 1) -> undistorted pixels (u, v, 1)
    camera_matrix: list[list[float]] | None = None
    dist_coeffs: list[float] = field(default_factory=list)  # empty without a camera_matrix
    floor: tuple[float, float] | None = None  # floor width, height (m)
    marker_layout: list[tuple[float, float]] = field(default_factory=list)
    marker_radius: float = 0.0
    method: str = "homography"
    rms_px: float = 0.0
    name: str = ""
    note: str = ""


def _is_real(v) -> bool:
    """A JSON number (bools are ints in Python, but not numbers in a calibration)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def read_matrix(data: dict, key: str, rows: int, cols: int, where: str) -> list[list[float]]:
    """Field ``key`` of ``data`` as a ``rows`` x ``cols`` matrix of finite floats; raises
    CalibrationError naming ``where`` and ``key``."""
    m = data.get(key)
    if not (
        isinstance(m, list)
        and all(isinstance(r, list) for r in m)
        and all(_is_real(v) for r in m for v in r)
    ):
        raise CalibrationError(f"{where}: '{key}' must be a {rows}x{cols} list of numbers")
    if len(m) != rows or any(len(r) != cols for r in m):
        if not m:
            got = "shape [0]"
        elif len({len(r) for r in m}) == 1:
            got = f"shape [{len(m)}, {len(m[0])}]"
        else:
            got = f"rows of {[len(r) for r in m]} values"
        raise CalibrationError(f"{where}: '{key}' must be {rows}x{cols}, got {got}")
    if not all(math.isfinite(v) for r in m for v in r):
        raise CalibrationError(f"{where}: '{key}' has non-finite values")
    return [[float(v) for v in r] for r in m]


def read_dist_coeffs(data: dict, where: str) -> list[float]:
    """Field ``dist_coeffs`` of ``data``: OpenCV's distortion coefficients as a flat list
    (``null`` or missing = none). OpenCV's own (1, n) shape, a list of one list, is
    accepted too."""
    d = data.get("dist_coeffs") or []
    if isinstance(d, list) and len(d) == 1 and isinstance(d[0], list):
        d = d[0]
    if not isinstance(d, list) or not all(_is_real(v) for v in d):
        raise CalibrationError(f"{where}: 'dist_coeffs' must be a list of numbers")
    if len(d) not in DIST_COEFFS_SIZES or not all(math.isfinite(v) for v in d):
        sizes = ", ".join(map(str, DIST_COEFFS_SIZES[1:-1])) + f" or {DIST_COEFFS_SIZES[-1]}"
        raise CalibrationError(f"{where}: 'dist_coeffs' must have {sizes} finite values")
    return [float(v) for v in d]


def _optional_size(data: dict, key: str, where: str) -> float:
    """A non-negative number that may be missing or null (= 0)."""
    v = data.get(key)
    if v is None:
        return 0.0
    if not _is_real(v) or not math.isfinite(v) or v < 0:
        raise CalibrationError(f"{where}: '{key}' must be a number >= 0, got {v!r}")
    return float(v)


def check_homography(H, width: int, height: int, where: str = "calibration") -> None:
    """Refuse a 3x3 homography ``H`` (world m -> pixels) that cannot map a ``width`` x
    ``height`` image to the floor: singular, ill-conditioned, or with the floor's horizon
    crossing the image. Raises CalibrationError starting with ``where``."""
    import numpy as np  # here, not at the top: reading the fields needs no numpy

    H = np.asarray(H, dtype=float)
    if abs(np.linalg.det(H)) < 1e-12 * max(1.0, np.abs(H).max() ** 3):
        raise CalibrationError(f"{where}: the homography is singular")
    # Normalise so the conditioning test does not depend on the units of the two sides.
    s = np.linalg.svd(H / np.abs(H).max(), compute_uv=False)
    if s[-1] / s[0] < 1e-9:
        raise CalibrationError(
            f"{where}: the homography is ill-conditioned (cond {s[0] / s[-1]:.2g})"
        )
    # Every image corner must map to a finite floor point on the same side of the horizon.
    corners = np.array([[0, 0, 1], [width, 0, 1], [width, height, 1], [0, height, 1]], float)
    w = corners @ np.linalg.inv(H)[2]
    if np.any(np.abs(w) < 1e-12) or not (np.all(w > 0) or np.all(w < 0)):
        raise CalibrationError(
            f"{where}: the floor's horizon crosses the image (points seen near the top "
            f"would map to infinity); the floor points are probably wrong or mislabelled"
        )


def read_calibration_file(path: str | Path | None = None) -> CalibrationFile:
    """Read and validate calibration file ``path`` (default: the simulator's camera).

    Raises CalibrationError naming the file and the wrong field, or the reason the homography
    is unusable (:func:`check_homography`, after the fields).
    """
    p = Path(path) if path else DEFAULT_CALIBRATION
    where = f"calibration file {p}"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except OSError as e:
        raise CalibrationError(f"cannot read {where}: {e.strerror or e}") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise CalibrationError(f"{where} is not valid JSON: {e}") from None
    if not isinstance(data, dict):
        raise CalibrationError(f"{where}: must be a JSON object")
    if data.get("format") != FORMAT:
        raise CalibrationError(f"{where}: 'format' must be {FORMAT!r}, got {data.get('format')!r}")
    lo, hi = IMAGE_SIZE_RANGE
    for key in ("width", "height"):
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
            raise CalibrationError(f"{where}: '{key}' must be an integer in {lo}..{hi}, got {v!r}")
    if data.get("homography") is None:
        raise CalibrationError(
            f"{where}: 'homography' is missing (an intrinsics-only file? run "
            f"`terresoro camera calibrate points --intrinsics {p.name} ...`)"
        )
    H = read_matrix(data, "homography", 3, 3, where)
    K, dist = None, []
    if data.get("camera_matrix") is not None:
        K = read_matrix(data, "camera_matrix", 3, 3, where)
        dist = read_dist_coeffs(data, where)
    floor = data.get("floor")
    if floor is not None:
        if (
            not isinstance(floor, list)
            or len(floor) != 2
            or not all(_is_real(v) and math.isfinite(v) and v > 0 for v in floor)
        ):
            raise CalibrationError(
                f"{where}: 'floor' must be [width, height] in metres, got {floor!r}"
            )
        floor = (float(floor[0]), float(floor[1]))
    layout = data.get("marker_layout") or []
    if not isinstance(layout, list) or not all(
        isinstance(q, list) and len(q) == 2 and all(_is_real(v) and math.isfinite(v) for v in q)
        for q in layout
    ):
        raise CalibrationError(f"{where}: 'marker_layout' must be a list of [x, y] in metres")
    if layout and len(layout) < 2:
        raise CalibrationError(f"{where}: 'marker_layout' needs at least 2 markers")
    marker_radius = _optional_size(data, "marker_radius", where)
    rms_px = _optional_size(data, "rms_px", where)
    check_homography(H, data["width"], data["height"], where)
    return CalibrationFile(
        path=str(p),
        width=data["width"],
        height=data["height"],
        homography=H,
        camera_matrix=K,
        dist_coeffs=dist,
        floor=floor,
        marker_layout=[(float(a), float(b)) for a, b in layout],
        marker_radius=marker_radius,
        method=str(data.get("method", "homography")),
        rms_px=rms_px,
        name=str(data.get("name", p.stem)),
        note=str(data.get("note", "")),
    )
