"""Impurity and fibre images (OpenCV): read once, checked, turned into values in [0, 1] or into
directions. Every problem is one UserError line naming the key and the file; nothing is written.

8- and 16-bit images keep their full precision (v = raw / 255 or raw / 65535); float images (TIFF,
EXR where OpenCV reads them) are taken as they are, clamped to [0, 1]. Colour images are read as
painted (no colour management): `luminance` is the Rec. 709 weighting of the encoded values."""
from __future__ import annotations

import glob
import re
import struct
from pathlib import Path

import numpy as np

from app.errors import UserError

MAX_SIDE = 16384
CHANNELS = ("luminance", "r", "g", "b", "a")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".exr", ".webp")
_LUMA = np.array([0.2126, 0.7152, 0.0722])  # r, g, b


def _png_size(data: bytes) -> tuple[int, int] | None:
    """(width, height) from a PNG's IHDR, before decoding (a huge image is refused unread)."""
    if data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) >= 24 and data[12:16] == b"IHDR":
        return struct.unpack(">II", data[16:24])
    return None


def read_image(path: Path, what: str) -> np.ndarray:
    """The raw pixels (H x W, or H x W x C in OpenCV's BGR(A) order) of an image file."""
    import cv2

    if path.is_dir():
        raise UserError(f"{what}: {path} is a folder (expected an image file)")
    if not path.is_file():
        raise UserError(f"{what}: no such image file {path}")
    try:
        data = path.read_bytes()
    except OSError as err:
        raise UserError(f"{what}: cannot read {path} ({err.strerror})") from None
    size = _png_size(data)
    if size and max(size) > MAX_SIDE:
        raise UserError(f"{what}: {path} is {size[0]}x{size[1]} pixels (at most {MAX_SIDE} on a side)")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None
    if image is None:
        raise UserError(f"{what}: cannot read {path} as an image (not an image, or truncated or corrupt)")
    if max(image.shape[:2]) > MAX_SIDE:
        raise UserError(f"{what}: {path} is {image.shape[1]}x{image.shape[0]} pixels (at most {MAX_SIDE} on a side)")
    if image.dtype not in (np.uint8, np.uint16, np.float32):
        raise UserError(f"{what}: {path} has {image.dtype} pixels (expected 8- or 16-bit, or float)")
    return image


def _unit(image: np.ndarray) -> np.ndarray:
    if image.dtype == np.uint8:
        return image.astype(np.float64) / 255.0
    if image.dtype == np.uint16:
        return image.astype(np.float64) / 65535.0
    return np.clip(image.astype(np.float64), 0.0, 1.0)


def channel_values(image: np.ndarray, channel: str, invert: bool, gamma: float, what: str, path: Path) -> np.ndarray:
    """Values in [0, 1] (H x W) of one channel: `luminance`, `r`, `g`, `b` or `a`; then `invert`
    (1 - v) and `gamma` (v^gamma)."""
    v = _unit(image)
    if v.ndim == 2 or v.shape[2] == 1:
        if channel != "luminance":
            raise UserError(f"{what}: channel = \"{channel}\": {path} is greyscale (use \"luminance\")")
        v = v.reshape(v.shape[0], v.shape[1])
    else:
        bgr = v[..., :3]
        if channel == "a":
            if v.shape[2] < 4:
                raise UserError(f"{what}: channel = \"a\": {path} has no alpha channel")
            v = v[..., 3]
        elif channel == "luminance":
            v = bgr[..., ::-1] @ _LUMA
        else:
            v = bgr[..., {"b": 0, "g": 1, "r": 2}[channel]]
    if invert:
        v = 1.0 - v
    if gamma != 1.0:
        v = v ** gamma
    return np.ascontiguousarray(v)


def direction_pixels(image: np.ndarray, what: str, path: Path) -> np.ndarray:
    """H x W x 3 directions 2 rgb - 1 (x from red, y from green, z from blue), as a normal map."""
    v = _unit(image)
    if v.ndim == 2 or v.shape[2] < 3:
        raise UserError(f"{what}: {path} is greyscale (a fibre image holds directions in its red, green and blue)")
    return np.ascontiguousarray(2.0 * v[..., 2::-1][..., :3] - 1.0)


def _natural_key(path: Path):
    return [int(part) if part.isdigit() else part for part in re.split(r"(\d+)", path.name)]


def slice_paths(text: str, base_dir: Path, what: str) -> list[Path]:
    """The slice images of a volume: every image in a folder, or the files a glob matches, in
    natural order of their names (slice_2 before slice_10)."""
    target = (base_dir / text)
    if target.is_dir():
        found = [p for p in target.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES]
    else:
        found = [Path(p) for p in glob.glob(str(target))]
        found = [p for p in found if p.is_file()]
    if not found:
        raise UserError(f"{what} = \"{text}\": no slice images there ({target})")
    return sorted(found, key=_natural_key)


def read_volume(text: str, base_dir: Path, channel: str, invert: bool, gamma: float, what: str) -> np.ndarray:
    """D x H x W values from the slices, all of one size."""
    planes, first = [], None
    for path in slice_paths(text, base_dir, what):
        plane = channel_values(read_image(path, what), channel, invert, gamma, what, path)
        if first is None:
            first = (path, plane.shape)
        elif plane.shape != first[1]:
            raise UserError(f"{what}: slice {path.name} is {plane.shape[1]}x{plane.shape[0]} pixels, but "
                            f"{first[0].name} is {first[1][1]}x{first[1][0]} (slices must be of one size)")
        planes.append(plane)
    return np.stack(planes)


def check_images(spec) -> int:
    """Read and check every image a scene uses (impurity layers, slices, fibre images), as a run
    would; returns how many were read. For `fissure check`, which does not mesh."""
    count = 0
    for i, obj in enumerate(spec.objects):
        for j, layer in enumerate(obj.impurity):
            what = f"objects[{i}].impurity[{j}].{layer.source}"
            if layer.source == "image":
                channel_values(read_image(layer.image, what), layer.channel, layer.invert, layer.gamma, what,
                               layer.image)
                count += 1
            elif layer.source == "slices":
                count += len(read_volume(layer.slices, spec.source.parent, layer.channel, layer.invert, layer.gamma,
                                         what))
        if obj.fibre is not None and obj.fibre.field == "image":
            what = f"objects[{i}].fibre.image"
            direction_pixels(read_image(obj.fibre.image, what), what, obj.fibre.image)
            count += 1
    return count
