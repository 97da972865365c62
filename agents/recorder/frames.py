"""Frame re-encoding for the recorder: raw BGR/mono frames to JPEG, to keep logs small."""

from __future__ import annotations

import cv2
import numpy as np

from common.messages import Frame, FrameEncoding

__all__ = ["to_jpeg"]


def to_jpeg(payload: bytes, quality: int = 80) -> bytes:
    """A ``camera/frame`` payload re-encoded as JPEG (``payload`` itself if already JPEG).

    Raises :class:`common.messages.MessageError` for a payload that is not a valid frame.
    """
    frame = Frame.decode(payload)
    if frame.encoding == FrameEncoding.JPEG:
        return payload
    channels = 3 if frame.encoding == FrameEncoding.BGR8 else 1
    shape = (frame.height, frame.width, channels) if channels == 3 else (frame.height, frame.width)
    img = np.frombuffer(frame.data, dtype=np.uint8).reshape(shape)
    ok, buf = cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError("OpenCV could not encode the frame as JPEG")
    frame.data = buf.tobytes()
    frame.encoding = FrameEncoding.JPEG
    return frame.encode()
