"""Camera calibration: pixels to world metres on the floor plane.

A calibration holds the homography ``H`` that maps world metres (x, y, 1) on the floor to
undistorted pixels (u, v, 1), optionally the camera's intrinsics ``K`` and lens distortion
coefficients (from a checkerboard), the image size it is valid for, and optionally the
floor's size and the body-frame marker layout of the robot it was made for.

Three ways to make one (``terresoro camera calibrate``):

- :func:`from_points`: four or more floor points with known world coordinates (least-squares
  homography), optionally with intrinsics so lens distortion is removed first;
- :func:`from_scale`: a plain mm-per-pixel scale with the pixel of the world origin (the
  paper's calibration; world y up, pixel v down);
- :func:`calibrate_intrinsics` from checkerboard views, then :func:`from_points` with the
  board's corners on the floor (:func:`board_floor_points`).

Ill-conditioned results are refused with the reason (:class:`CalibrationError`): too few or
collinear points, a horizon inside the image, a large reprojection error, a singular matrix.

The file is JSON (``docs/camera.md`` lists the fields; ``common.calibration_file`` reads and
checks it, for the view and the simulator too); :func:`load_calibration` names the field that
is wrong, or why the homography is unusable.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from common.calibration_file import (
    DEFAULT_CALIBRATION,
    FORMAT,
    CalibrationError,
    check_homography,
    read_calibration_file,
    read_dist_coeffs,
    read_matrix,
)

__all__ = [
    "CalibrationError",
    "Calibration",
    "load_calibration",
    "from_points",
    "from_scale",
    "calibrate_intrinsics",
    "board_floor_points",
    "load_intrinsics",
    "check_conditioning",
    "DEFAULT_CALIBRATION",
    "FORMAT",
]

MAX_RMS_PX = 2.0  # refuse homographies that miss their own points by more than this


def _through(H, pts) -> list[tuple[float, float]]:
    """Points (x, y) through the 3x3 homography ``H`` (nested tuples), as plain floats."""
    (a, b, c), (d, e, f), (g, h, i) = H
    out = []
    for x, y in pts:
        w = g * x + h * y + i
        out.append(((a * x + b * y + c) / w, (d * x + e * y + f) / w))
    return out


@dataclass
class Calibration:
    """Pixels <-> world metres for one camera at one resolution (see module doc)."""

    width: int
    height: int
    H: np.ndarray  # world m -> undistorted pixels
    K: np.ndarray | None = None
    dist: np.ndarray | None = None
    floor: tuple[float, float] | None = None  # floor width, height (m)
    marker_layout: list[list[float]] = field(default_factory=list)
    marker_radius: float = 0.0
    method: str = "homography"
    rms_px: float = 0.0
    name: str = ""
    note: str = ""
    path: str = ""

    def __post_init__(self) -> None:
        for key in ("width", "height"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or not 8 <= v <= 16384:
                raise CalibrationError(f"image {key} must be an integer in 8..16384, got {v!r}")
            setattr(self, key, int(v))
        self.H = np.asarray(self.H, dtype=float)
        try:
            self.H_inv = np.linalg.inv(self.H)
        except np.linalg.LinAlgError:
            raise CalibrationError("the homography is singular (not invertible)") from None
        # The same matrices as nested tuples, for the few-point float paths below.
        self._H_rows = tuple(map(tuple, self.H.tolist()))
        self._H_inv_rows = tuple(map(tuple, self.H_inv.tolist()))

    @property
    def distortion_free(self) -> bool:
        """Whether pixels and floor points are related by the homography alone."""
        return self.K is None or self.dist is None or not np.any(self.dist)

    # -- projection ------------------------------------------------------------------------
    def undistort(self, px: np.ndarray) -> np.ndarray:
        """Distorted image pixels (n, 2) -> ideal pinhole pixels (identity without K)."""
        px = np.asarray(px, dtype=np.float64).reshape(-1, 2)
        if self.distortion_free:
            return px
        out = cv2.undistortPoints(px.reshape(-1, 1, 2), self.K, self.dist, P=self.K)
        return out.reshape(-1, 2)

    def pixel_to_world(self, px) -> np.ndarray:
        """Image pixels (n, 2) -> floor points (n, 2) in world metres."""
        p = self.undistort(px)
        q = p @ self.H_inv[:, :2].T + self.H_inv[:, 2]
        return q[:, :2] / q[:, 2:3]

    def world_to_pixel(self, pts) -> np.ndarray:
        """Floor points (n, 2) in world metres -> image pixels (n, 2), distortion applied."""
        p = np.asarray(pts, dtype=np.float64).reshape(-1, 2)
        q = p @ self.H[:, :2].T + self.H[:, 2]
        px = q[:, :2] / q[:, 2:3]
        if self.distortion_free:
            return px
        n = np.column_stack([px, np.ones(len(px))]) @ np.linalg.inv(self.K).T
        out, _ = cv2.projectPoints(n, np.zeros(3), np.zeros(3), self.K, self.dist)
        return out.reshape(-1, 2)

    def pixel_to_world_list(self, px) -> list[tuple[float, float]]:
        """:meth:`pixel_to_world` of a few (u, v) points, as a list of float pairs: plain
        float arithmetic when there is no lens distortion (the localizer maps 2-8 markers
        per frame, where numpy's per-call overhead would cost more than the arithmetic)."""
        if self.distortion_free:
            return _through(self._H_inv_rows, px)
        return [(u, v) for u, v in self.pixel_to_world(px).tolist()]

    def world_to_pixel_list(self, pts) -> list[tuple[float, float]]:
        """:meth:`world_to_pixel` of a few (x, y) points, as a list of float pairs."""
        if self.distortion_free:
            return _through(self._H_rows, pts)
        return [(u, v) for u, v in self.world_to_pixel(pts).tolist()]

    def metres_per_pixel(self, at=None) -> float:
        """Local scale (m per pixel) at world point ``at`` (default: the image centre)."""
        if at is None:
            at = self.pixel_to_world([[self.width / 2, self.height / 2]])[0]
        a = self.world_to_pixel([at, [at[0] + 0.01, at[1]], [at[0], at[1] + 0.01]])
        return 0.01 / (0.5 * (np.linalg.norm(a[1] - a[0]) + np.linalg.norm(a[2] - a[0])))

    def floor_size(self) -> tuple[float, float]:
        """Floor width and height (m): the file's, else what the image covers."""
        if self.floor:
            return self.floor
        c = self.pixel_to_world(
            [[0, 0], [self.width, 0], [self.width, self.height], [0, self.height]]
        )
        return float(c[:, 0].max()), float(c[:, 1].max())

    # -- files -----------------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "format": FORMAT,
            "version": 1,
            "name": self.name,
            "method": self.method,
            "note": self.note,
            "width": self.width,
            "height": self.height,
            "homography": (self.H / self.H[2, 2]).tolist(),
            "camera_matrix": None if self.K is None else self.K.tolist(),
            "dist_coeffs": None if self.dist is None else np.ravel(self.dist).tolist(),
            "floor": list(self.floor) if self.floor else None,
            "rms_px": float(self.rms_px),
            "marker_layout": [list(map(float, p)) for p in self.marker_layout],
            "marker_radius": float(self.marker_radius),
        }

    def save(self, path: str | Path) -> Path:
        """Write the calibration file (JSON) and return its path."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(json.dumps(self.to_dict(), indent=2) + "\n", encoding="utf-8")
        return p


def load_calibration(path: str | Path | None = None) -> Calibration:
    """Read and validate a calibration file (default: the simulator's camera).

    The reader is :func:`common.calibration_file.read_calibration_file` (the view and the
    simulator read the file with it too): it checks the fields, then whether the homography
    is usable (:func:`common.calibration_file.check_homography`). Raises CalibrationError
    naming the file and the wrong field or the reason.
    """
    f = read_calibration_file(path)
    K = None if f.camera_matrix is None else np.array(f.camera_matrix)
    return Calibration(
        width=f.width,
        height=f.height,
        H=np.array(f.homography),
        K=K,
        dist=None if K is None else np.array(f.dist_coeffs),
        floor=f.floor,
        marker_layout=[[a, b] for a, b in f.marker_layout],
        marker_radius=f.marker_radius,
        method=f.method,
        rms_px=f.rms_px,
        name=f.name,
        note=f.note,
        path=f.path,
    )


def check_conditioning(cal: Calibration, where: str = "calibration") -> None:
    """Refuse a homography that cannot map this image to the floor (with the reason):
    :func:`common.calibration_file.check_homography`, which every calibration file passes
    through too."""
    check_homography(cal.H, cal.width, cal.height, where)


def _spread(pts: np.ndarray) -> tuple[float, float]:
    c = pts - pts.mean(axis=0)
    s = np.linalg.svd(c, compute_uv=False)
    return float(s[0]), float(s[-1])


def from_points(
    pixels,
    world,
    width: int,
    height: int,
    *,
    K: np.ndarray | None = None,
    dist: np.ndarray | None = None,
    max_rms_px: float = MAX_RMS_PX,
    name: str = "",
) -> Calibration:
    """Least-squares homography from four or more floor points: ``pixels`` (n, 2) in the
    image and ``world`` (n, 2) in metres. Raises CalibrationError when ill-conditioned."""
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    wd = np.asarray(world, dtype=np.float64).reshape(-1, 2)
    if len(px) != len(wd):
        raise CalibrationError(f"{len(px)} pixel points but {len(wd)} world points")
    if len(px) < 4:
        raise CalibrationError(f"a homography needs at least 4 floor points, got {len(px)}")
    if not (np.all(np.isfinite(px)) and np.all(np.isfinite(wd))):
        raise CalibrationError("the points must be finite numbers")
    for label, pts in (("world", wd), ("pixel", px)):
        big, small = _spread(pts)
        if big <= 0 or small / big < 0.02:
            raise CalibrationError(
                f"the {label} points are (nearly) collinear: spread {small:.3g} across vs "
                f"{big:.3g} along; use points around the floor, not along one line"
            )
    cal0 = Calibration(width, height, np.eye(3), K=K, dist=dist)
    upx = cal0.undistort(px)
    H, _ = cv2.findHomography(wd, upx, 0)
    if H is None:
        raise CalibrationError("no homography fits these points (degenerate configuration)")
    cal = Calibration(width, height, H, K=K, dist=dist, method="homography", name=name)
    proj = wd @ H[:, :2].T + H[:, 2]
    proj = proj[:, :2] / proj[:, 2:3]
    err = np.linalg.norm(proj - upx, axis=1)
    cal.rms_px = float(np.sqrt(np.mean(err**2)))
    if cal.rms_px > max_rms_px:
        worst, worst_rms = int(np.argmax(err)), None
        if len(px) >= 5:
            # Least squares spreads one wrong point over all: find the one whose removal
            # helps most (leave-one-out).
            best = None
            for i in range(len(px)):
                keep = np.arange(len(px)) != i
                Hi, _ = cv2.findHomography(wd[keep], upx[keep], 0)
                if Hi is None:
                    continue
                pr = wd[keep] @ Hi[:, :2].T + Hi[:, 2]
                r = float(np.sqrt(np.mean(np.sum((pr[:, :2] / pr[:, 2:3] - upx[keep]) ** 2, 1))))
                if best is None or r < best[1]:
                    best = (i, r)
            if best is not None:
                worst, worst_rms = best
        hint = (
            f"; without point #{worst + 1} it would be {worst_rms:.2f} px"
            if worst_rms is not None
            else f"; point #{worst + 1} is off by {err[worst]:.1f} px"
        )
        raise CalibrationError(
            f"the homography misses its points by {cal.rms_px:.2f} px RMS (limit {max_rms_px})"
            f"{hint}: check point #{worst + 1}'s coordinates"
        )
    check_conditioning(cal)
    return cal


def from_scale(
    mm_per_px: float, origin_px, width: int, height: int, *, floor=None, name: str = ""
) -> Calibration:
    """The paper's calibration: ``mm_per_px`` and the pixel ``origin_px`` (u, v) of the world
    origin; world x along u, world y against v (image rows run down)."""
    if not (isinstance(mm_per_px, (int, float)) and math.isfinite(mm_per_px) and mm_per_px > 0):
        raise CalibrationError(f"mm per pixel must be a positive number, got {mm_per_px!r}")
    u0, v0 = (float(v) for v in origin_px)
    s = mm_per_px / 1000.0
    H = np.array([[1 / s, 0, u0], [0, -1 / s, v0], [0, 0, 1.0]])
    cal = Calibration(width, height, H, floor=floor, method="scale", name=name)
    cal.note = f"{mm_per_px} mm per pixel, origin at pixel ({u0}, {v0})"
    check_conditioning(cal)
    return cal


def calibrate_intrinsics(
    images: list[np.ndarray], pattern: tuple[int, int], square: float, *, max_rms_px: float = 1.0
) -> tuple[np.ndarray, np.ndarray, float, int]:
    """Intrinsics and distortion from checkerboard views (``pattern`` = inner corners
    (cols, rows), ``square`` in metres). Returns (K, dist, rms_px, views used)."""
    obj = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square
    objpts, imgpts, size = [], [], None
    for img in images:
        gray = img if img.ndim == 2 else cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
        if size is None:
            size = gray.shape[::-1]
        elif gray.shape[::-1] != size:
            raise CalibrationError(
                f"checkerboard images differ in size: {gray.shape[::-1]} vs {size}"
            )
        corners = find_board(gray, pattern)
        if corners is not None:
            objpts.append(obj)
            imgpts.append(corners)
    if len(objpts) < 3:
        raise CalibrationError(
            f"the {pattern[0]}x{pattern[1]} checkerboard was found in {len(objpts)} of "
            f"{len(images)} images; at least 3 views are needed (check --pattern: inner corners)"
        )
    rms, K, dist, _, _ = cv2.calibrateCamera(objpts, imgpts, size, None, None)
    if not math.isfinite(rms) or rms > max_rms_px:
        raise CalibrationError(
            f"checkerboard reprojection error {rms:.2f} px is over {max_rms_px} px: "
            f"blurred or mis-detected views"
        )
    return K, dist.ravel(), float(rms), len(objpts)


def find_board(gray: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners (n, 1, 2) of a checkerboard, or None when not found."""
    ok, corners = cv2.findChessboardCorners(
        gray, pattern, cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not ok:
        return None
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 1e-3)
    return cv2.cornerSubPix(gray, corners, (5, 5), (-1, -1), crit)


def board_floor_points(
    image: np.ndarray, pattern: tuple[int, int], square: float, origin=(0.0, 0.0, 0.0)
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel and world points of a checkerboard lying on the floor: its first inner corner
    at world ``origin`` (x, y) with its rows along angle ``origin[2]``."""
    gray = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_BGR2GRAY)
    corners = find_board(gray, pattern)
    if corners is None:
        raise CalibrationError(
            f"no {pattern[0]}x{pattern[1]} checkerboard found in the floor image"
        )
    grid = np.mgrid[0 : pattern[0], 0 : pattern[1]].T.reshape(-1, 2) * square
    x0, y0 = origin[0], origin[1]
    th = origin[2] if len(origin) > 2 else 0.0
    c, s = math.cos(th), math.sin(th)
    world = grid @ np.array([[c, s], [-s, c]]) + [x0, y0]
    return corners.reshape(-1, 2).astype(float), world


def load_intrinsics(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """``camera_matrix`` and ``dist_coeffs`` of a calibration file (an intrinsics-only one
    from ``calibrate checkerboard`` will do)."""
    p = Path(path)
    where = f"intrinsics file {p}"
    try:
        data = json.loads(p.read_text(encoding="utf-8"))
    except (OSError, json.JSONDecodeError) as e:
        raise CalibrationError(f"cannot read {where}: {e}") from None
    if not isinstance(data, dict) or data.get("camera_matrix") is None:
        raise CalibrationError(f"{where}: 'camera_matrix' is missing")
    K = np.array(read_matrix(data, "camera_matrix", 3, 3, where))
    return K, np.array(read_dist_coeffs(data, where))
