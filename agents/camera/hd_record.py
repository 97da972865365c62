"""The second camera: records HD video to a file in its own process (the paper's second
webcam), so encoding and writing never slow localization down.

:func:`start_hd_recorder` starts a ``multiprocessing`` process that opens ``source`` (device
index, /dev path or a video file), applies the resolution and fps asked for and writes every
frame to ``path`` (codec from the suffix: ``.avi`` MJPG, else ``mp4v``) until stopped.
"""

from __future__ import annotations

import multiprocessing as mp
import time
from pathlib import Path

__all__ = ["start_hd_recorder", "HDRecorder"]


def _fourcc(path: str) -> str:
    return "MJPG" if path.lower().endswith(".avi") else "mp4v"


def _run(source: str, path: str, width: int, height: int, fps: float, stop, done) -> None:
    import cv2

    cv2.setNumThreads(1)
    dev = int(source) if str(source).isdigit() else source
    cap = cv2.VideoCapture(dev)
    if width > 0:
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
    if fps > 0:
        cap.set(cv2.CAP_PROP_FPS, fps)
    writer = None
    frames = 0
    try:
        while not stop.is_set():
            ok, img = cap.read()
            if not ok or img is None:
                if isinstance(dev, str) and not dev.startswith("/dev/"):
                    break  # a video file ended
                time.sleep(0.1)  # a device hiccup: try again
                continue
            if writer is None:
                h, w = img.shape[:2]
                writer = cv2.VideoWriter(
                    path, cv2.VideoWriter_fourcc(*_fourcc(path)), fps or 30.0, (w, h)
                )
            writer.write(img)
            frames += 1
    finally:
        cap.release()
        if writer is not None:
            writer.release()
        done.value = frames


class HDRecorder:
    """Handle of the recording process: :meth:`stop` ends it and returns the frame count."""

    def __init__(self, proc, stop, done, path: str):
        self.proc, self._stop, self._done, self.path = proc, stop, done, path

    def alive(self) -> bool:
        return self.proc.is_alive()

    def stop(self, timeout: float = 10.0) -> int:
        self._stop.set()
        self.proc.join(timeout)
        if self.proc.is_alive():
            self.proc.terminate()
            self.proc.join(timeout)
        return int(self._done.value)


def start_hd_recorder(
    source: str, path: str | Path, *, width: int = 1920, height: int = 1080, fps: float = 30.0
) -> HDRecorder:
    """Start recording ``source`` to ``path`` in a separate process."""
    ctx = mp.get_context("spawn")  # no inherited Zenoh threads or locks
    stop = ctx.Event()
    done = ctx.Value("i", -1)
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    proc = ctx.Process(
        target=_run,
        args=(str(source), str(path), width, height, fps, stop, done),
        name="terresoro-hd-record",
        daemon=True,
    )
    proc.start()
    return HDRecorder(proc, stop, done, str(path))
