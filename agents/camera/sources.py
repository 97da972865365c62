"""Frame sources: a camera device, a video file, a folder of images (bus frames are wired in
``agents/camera/agent.py``). Each frame gets its capture ``stamp`` (wall clock right after
the grab) and ``seq`` (a per-source counter) at capture.

A device that stops delivering frames is reported through ``on_event`` and reopened every
``reopen_interval`` seconds; reading simply returns None meanwhile, so the agent keeps
running. A video file or folder that ends returns None and sets ``finished``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

__all__ = [
    "SourceError",
    "Captured",
    "open_source",
    "DeviceSource",
    "VideoSource",
    "FolderSource",
    "decode_frame",
    "IMAGE_SUFFIXES",
]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov", ".webm", ".m4v", ".mjpg", ".mjpeg")


class SourceError(ValueError):
    """A frame source that cannot be opened or a frame that cannot be decoded."""


@dataclass
class Captured:
    """One captured frame: BGR image, capture stamp (s since the epoch), sequence number."""

    image: np.ndarray
    stamp: float
    seq: int


# Camera controls of [camera] passed to cv2.VideoCapture (-1 = leave the driver's value).
_PROPS = {
    "exposure": cv2.CAP_PROP_EXPOSURE,
    "gain": cv2.CAP_PROP_GAIN,
    "contrast": cv2.CAP_PROP_CONTRAST,
    "brightness": cv2.CAP_PROP_BRIGHTNESS,
    "saturation": cv2.CAP_PROP_SATURATION,
    "white_balance": cv2.CAP_PROP_WB_TEMPERATURE,
}


def apply_settings(cap: cv2.VideoCapture, cfg) -> dict[str, bool]:
    """Set resolution, fps and the segmentation-relevant controls; return which took."""
    applied = {}
    if cfg.width > 0:
        applied["width"] = bool(cap.set(cv2.CAP_PROP_FRAME_WIDTH, cfg.width))
    if cfg.height > 0:
        applied["height"] = bool(cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cfg.height))
    if cfg.fps > 0:
        applied["fps"] = bool(cap.set(cv2.CAP_PROP_FPS, cfg.fps))
    for name, prop in _PROPS.items():
        value = getattr(cfg, name, -1.0)
        if value is not None and value >= 0:
            if name == "exposure":
                cap.set(cv2.CAP_PROP_AUTO_EXPOSURE, 1)  # manual exposure (V4L2 convention)
            if name == "white_balance":
                cap.set(cv2.CAP_PROP_AUTO_WB, 0)
            applied[name] = bool(cap.set(prop, float(value)))
    return applied


def _wait_until_due(t0: float | None, index: int, fps: float) -> float:
    """Sleep until frame ``index`` of a stream started at ``t0`` (monotonic) is due; the
    stream starts when its first frame is delivered (``t0`` None): the time between opening
    and the first read (agent start-up, slow under load) is no part of the schedule, or the
    first frame would come late and the next ones closer than a frame period to it.
    Returns ``t0``."""
    now = time.monotonic()
    if t0 is None:
        return now
    delay = t0 + index / fps - now
    if delay > 0:
        time.sleep(delay)
    return t0


class _Counter:
    def __init__(self) -> None:
        self.seq = 0

    def stamp(self, image: np.ndarray) -> Captured:
        c = Captured(image, time.time(), self.seq)
        self.seq += 1
        return c


class DeviceSource:
    """A live camera (index like ``0`` or a device path like ``/dev/video2``)."""

    def __init__(
        self, device: str | int, cfg, on_event: Callable[[str, str, str], None] | None = None
    ):
        self.device = int(device) if str(device).isdigit() else str(device)
        self.cfg = cfg
        self.on_event = on_event or (lambda kind, level, message: None)
        self.reopen_interval = float(getattr(cfg, "reopen_interval", 1.0))
        self.cap: cv2.VideoCapture | None = None
        self.counter = _Counter()
        self.finished = False
        self.failures = 0
        self._next_try = 0.0
        self._lost = False
        if not self._open():
            # Like a camera unplugged later: report it and keep trying, so an agent started
            # before the camera is plugged in (or while it is busy) comes up by itself.
            self._lost = True
            self.on_event(
                "camera_lost",
                "error",
                f"cannot open camera {self.device!r}; retrying every {self.reopen_interval:g} s",
            )

    def _open(self) -> bool:
        cap = cv2.VideoCapture(self.device)
        if not cap.isOpened():
            cap.release()
            return False
        apply_settings(cap, self.cfg)
        self.cap = cap
        return True

    def read(self) -> Captured | None:
        """The next frame, or None while the camera is gone (it is reopened meanwhile)."""
        if self.cap is None:
            now = time.monotonic()
            if now < self._next_try:
                time.sleep(min(0.05, self._next_try - now))
                return None
            self._next_try = now + self.reopen_interval
            if not self._open():
                return None
            self._lost = False
            self.on_event("camera_reopened", "info", f"camera {self.device!r} reopened")
        ok, img = self.cap.read()
        if not ok or img is None:
            self.failures += 1
            self.cap.release()
            self.cap = None
            self._next_try = time.monotonic() + self.reopen_interval
            if not self._lost:
                self._lost = True
                self.on_event(
                    "camera_lost",
                    "error",
                    f"camera {self.device!r} stopped delivering frames; reopening every "
                    f"{self.reopen_interval:g} s",
                )
            return None
        return self.counter.stamp(img)

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()
            self.cap = None


class VideoSource:
    """A video file, read once at its own pace (``realtime``: at its fps)."""

    def __init__(self, path: str | Path, *, realtime: bool = False):
        self.path = Path(path)
        if not self.path.is_file():
            raise SourceError(f"video file {self.path} not found")
        self.cap = cv2.VideoCapture(str(self.path))
        ok, first = self.cap.read() if self.cap.isOpened() else (False, None)
        if not ok or first is None:
            self.cap.release()
            raise SourceError(
                f"video file {self.path} cannot be decoded (corrupt, empty or an unknown codec)"
            )
        self._first = first
        self.fps = self.cap.get(cv2.CAP_PROP_FPS) or 30.0
        self.realtime = realtime
        self.counter = _Counter()
        self.finished = False
        self.frame_index = 0
        self._t0: float | None = None  # monotonic, set when the first frame is delivered

    def read(self) -> Captured | None:
        if self._first is not None:
            img, self._first = self._first, None
        else:
            ok, img = self.cap.read()
            if not ok or img is None:
                self.finished = True
                return None
        if self.realtime:
            self._t0 = _wait_until_due(self._t0, self.frame_index, self.fps)
        self.frame_index += 1
        return self.counter.stamp(img)

    def close(self) -> None:
        self.cap.release()


class FolderSource:
    """A folder of images, in name order; unreadable files are skipped and counted.
    ``fps`` > 0 delivers them at that rate (each stamped when it is due)."""

    def __init__(self, path: str | Path, *, fps: float = 0.0):
        self.path = Path(path)
        self.fps = float(fps)
        self._t0: float | None = None  # monotonic, set when the first frame is delivered
        self._delivered = 0
        self.files = sorted(p for p in self.path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not self.files:
            raise SourceError(f"folder {self.path} holds no images ({', '.join(IMAGE_SUFFIXES)})")
        self.counter = _Counter()
        self.finished = False
        self.skipped: list[str] = []
        self._i = 0

    def read(self) -> Captured | None:
        while self._i < len(self.files):
            p = self.files[self._i]
            self._i += 1
            img = cv2.imread(str(p), cv2.IMREAD_COLOR)
            if img is None:
                self.skipped.append(p.name)
                continue
            if self.fps > 0:
                self._t0 = _wait_until_due(self._t0, self._delivered, self.fps)
            self._delivered += 1
            return self.counter.stamp(img)
        self.finished = True
        return None

    def close(self) -> None:
        pass


def open_source(spec: str, cfg, on_event=None, *, realtime: bool = False):
    """A source from ``spec``: a device index or ``/dev/video*``, a video file or a folder.
    ``realtime``: a video plays at its fps and a folder at ``cfg.fps`` (a device always
    delivers at its own pace)."""
    s = str(spec)
    p = Path(s)
    if s.isdigit() or s.startswith("/dev/"):
        return DeviceSource(s, cfg, on_event)
    if p.is_dir():
        return FolderSource(p, fps=float(getattr(cfg, "fps", 30.0)) if realtime else 0.0)
    if p.is_file():
        return VideoSource(p, realtime=realtime)
    raise SourceError(
        f"frame source {s!r} is not a device index, /dev path, video file or image folder"
    )


def decode_frame(frame) -> np.ndarray:
    """BGR image of a :class:`common.messages.Frame` (bgr8, mono8 or jpeg)."""
    if frame.encoding == "bgr8":
        return np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width, 3)
    if frame.encoding == "mono8":
        g = np.frombuffer(frame.data, np.uint8).reshape(frame.height, frame.width)
        return cv2.cvtColor(g, cv2.COLOR_GRAY2BGR)
    img = cv2.imdecode(np.frombuffer(frame.data, np.uint8), cv2.IMREAD_COLOR)
    if img is None:
        raise SourceError("JPEG frame cannot be decoded")
    if img.shape[:2] != (frame.height, frame.width):
        raise SourceError(
            f"JPEG frame is {img.shape[1]}x{img.shape[0]} but says {frame.width}x{frame.height}"
        )
    return img
