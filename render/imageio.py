"""PNG in and out through OpenCV. Arrays in memory are RGB (OpenCV's are BGR); writes are atomic and
use one fixed compression level so the same pixels give the same bytes."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from fissure.render.atomic import write_bytes
from fissure.render.errors import ImageFileError

PNG_COMPRESSION = 3


def encode_png(rgb: np.ndarray) -> bytes:
    rgb = np.asarray(rgb)
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"write_png: image of dtype {rgb.dtype} and shape {rgb.shape}, expected uint8 [H, W, 3]")
    bgr = np.ascontiguousarray(rgb[:, :, ::-1])
    ok, data = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, PNG_COMPRESSION])
    if not ok:
        raise ValueError(f"write_png: OpenCV could not encode an image of shape {rgb.shape}")
    return data.tobytes()


def write_png(path, rgb: np.ndarray) -> None:
    write_bytes(path, encode_png(rgb))


def read_png(path) -> np.ndarray:
    """uint8 [H, W, 3] RGB. ImageFileError naming the file if it is missing or not an image."""
    path = Path(path)
    try:
        data = np.frombuffer(path.read_bytes(), np.uint8)
    except OSError as err:
        raise ImageFileError(path, f"cannot read ({err.strerror or err})") from None
    bgr = cv2.imdecode(data, cv2.IMREAD_COLOR) if len(data) else None
    if bgr is None:
        raise ImageFileError(path, "not a readable image")
    return np.ascontiguousarray(bgr[:, :, ::-1])
