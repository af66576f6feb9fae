"""`--video`: a run folder's frames as one MP4 (OpenCV's MPEG-4 Part 2 encoder, `mp4v`), at the
scene's frame rate, written under a temporary name and renamed, so it is whole or absent."""
from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np

from fissure.app.errors import UserError
from fissure.app.run.outputs import SUMMARY, VIDEO, numbered_below
from fissure.render.atomic import atomic_path
from fissure.render.errors import ImageFileError
from fissure.render.imageio import read_png


def frames_of(run_dir: Path) -> list[Path]:
    """The run's frames (those its summary counts, all if it has none)."""
    try:
        written = json.loads((run_dir / SUMMARY).read_text()).get("frames_written")
    except (OSError, ValueError, AttributeError):
        written = None
    return numbered_below(run_dir / "frames", ".png", written if isinstance(written, int) else None)


def write_video(run_dir: Path, fps: float) -> Path:
    """DIR/video.mp4 from DIR/frames/NNNN.png; a frame of odd width or height is padded by one
    pixel (MPEG-4 codes even sizes), every frame must have the first one's size."""
    frames = frames_of(run_dir)
    if not frames:
        raise UserError(f"{run_dir / 'frames'}: no frames (NNNN.png) to make a video of")
    height, width = _frame(frames[0]).shape[:2]
    size = (width + width % 2, height + height % 2)
    out = run_dir / VIDEO
    with atomic_path(out) as tmp:
        writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), size)
        if not writer.isOpened():
            raise UserError(f"{out}: OpenCV cannot write an MP4 video here (no MPEG-4 encoder)")
        try:
            for path in frames:
                rgb = _frame(path)
                if rgb.shape[:2] != (height, width):
                    raise UserError(f"{path}: {rgb.shape[1]}x{rgb.shape[0]}, expected the first frame's "
                                    f"{width}x{height} (no video was written)")
                bgr = np.ascontiguousarray(rgb[:, :, ::-1])
                if size != (width, height):
                    bgr = cv2.copyMakeBorder(bgr, 0, size[1] - height, 0, size[0] - width, cv2.BORDER_REPLICATE)
                writer.write(bgr)
        finally:
            writer.release()
    return out


def _frame(path: Path) -> np.ndarray:
    try:
        return read_png(path)
    except ImageFileError as err:
        raise UserError(f"{err} (no video was written)") from None
