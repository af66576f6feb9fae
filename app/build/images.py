"""Impurity and fibre images (OpenCV): read once, checked, turned into values in [0, 1] or into
directions. Every problem is one UserError line naming the key and the file; nothing is written.

8- and 16-bit images keep their full precision (v = raw / 255 or raw / 65535); float images (TIFF,
EXR where OpenCV reads them) are taken as they are, clamped to [0, 1]. Colour images are read as
painted (no colour management): `luminance` is the Rec. 709 weighting of the encoded values."""
from __future__ import annotations

import glob
import re
from pathlib import Path

import numpy as np

from fissure.app.errors import UserError

MAX_SIDE = 16384
CHANNELS = ("luminance", "r", "g", "b", "a")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".exr", ".webp")
_LUMA = np.array([0.2126, 0.7152, 0.0722])  # r, g, b


# what a run holds of an image once read, a byte count per pixel: the values of an impurity plane
# and the directions of a fibre image stay float64, because sim.model.impurity samples them
# bilinearly in float64 and the results (the goldens among them) depend on every bit of them; a
# silhouette is a mask of bytes. The raw pixels (uint8, uint16 or float32, as decoded) are counted
# besides, and dropped once the values are made.
HELD_BYTES = {"plane": 8, "fibre": 24, "outline": 2}
ROWS_AT_ONCE = 256  # colour images are widened to float64 this many rows at a time, not whole


def _checked_size(width: int, height: int, what: str, path: Path) -> None:
    if max(width, height) > MAX_SIDE:
        raise UserError(f"{what}: {path} is {width}x{height} pixels (at most {MAX_SIDE} on a side)")


def _decode(data: bytes):
    """cv2.imdecode with what libpng, libjpeg and OpenCV print about a broken file kept off the
    terminal (the caller says it in one line)."""
    import cv2

    from fissure.app.quiet import native_stderr_captured

    with native_stderr_captured():
        return cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED) if data else None


def read_image(path: Path, what: str) -> np.ndarray:
    """The raw pixels (H x W, or H x W x C in OpenCV's BGR(A) order) of an image file, in the
    dtype it decodes to; an image too large is refused from its header, before it is decoded."""
    from fissure.app.build.image_header import image_header

    if path.is_dir():
        raise UserError(f"{what}: {path} is a folder (expected an image file)")
    if not path.is_file():
        raise UserError(f"{what}: no such image file {path}")
    header = image_header(path)
    if header is not None:
        _checked_size(header.width, header.height, what, path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise UserError(f"{what}: cannot read {path} ({err.strerror})") from None
    image = _decode(data)
    if image is None:
        raise UserError(f"{what}: cannot read {path} as an image (not an image, or truncated or corrupt)")
    _checked_size(image.shape[1], image.shape[0], what, path)
    if image.dtype not in (np.uint8, np.uint16, np.float32):
        raise UserError(f"{what}: {path} has {image.dtype} pixels (expected 8- or 16-bit, or float)")
    return image


def unit_values(image: np.ndarray) -> np.ndarray:
    """Pixels as float64 values in [0, 1] (raw / 255, raw / 65535, or floats clamped)."""
    if image.dtype == np.uint8:
        return image.astype(np.float64) / 255.0
    if image.dtype == np.uint16:
        return image.astype(np.float64) / 65535.0
    return np.clip(image.astype(np.float64), 0.0, 1.0)


def by_rows(image: np.ndarray, values) -> np.ndarray:
    """values(block) over blocks of ROWS_AT_ONCE rows, into one array: the same numbers as
    values(image), with only a block widened at a time."""
    blocks = [values(image[r:r + ROWS_AT_ONCE]) for r in range(0, max(len(image), 1), ROWS_AT_ONCE)]
    return np.concatenate(blocks) if len(blocks) > 1 else blocks[0]


def _luminance(block: np.ndarray) -> np.ndarray:
    return unit_values(block)[..., :3][..., ::-1] @ _LUMA


def channel_values(image: np.ndarray, channel: str, invert: bool, gamma: float, what: str, path: Path) -> np.ndarray:
    """Values in [0, 1] (H x W) of one channel: `luminance`, `r`, `g`, `b` or `a`; then `invert`
    (1 - v) and `gamma` (v^gamma). The channel is picked before it is widened to float64, and
    invert and gamma work in place: one H x W float64 plane at a time, the same numbers."""
    if image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if image.ndim == 2:
        if channel != "luminance":
            raise UserError(f"{what}: channel = \"{channel}\": {path} is greyscale (use \"luminance\")")
        v = unit_values(image)
    elif channel == "a":
        if image.shape[2] < 4:
            raise UserError(f"{what}: channel = \"a\": {path} has no alpha channel")
        v = unit_values(image[..., 3])
    elif channel == "luminance":
        v = by_rows(image, _luminance)
    else:
        v = unit_values(image[..., {"b": 0, "g": 1, "r": 2}[channel]])
    if invert:
        np.subtract(1.0, v, out=v)
    if gamma != 1.0:
        v **= gamma
    return np.ascontiguousarray(v)


def direction_pixels(image: np.ndarray, what: str, path: Path) -> np.ndarray:
    """H x W x 3 directions 2 rgb - 1 (x from red, y from green, z from blue), as a normal map."""
    if image.ndim == 2 or image.shape[2] < 3:
        raise UserError(f"{what}: {path} is greyscale (a fibre image holds directions in its red, green and blue)")
    d = unit_values(image[..., 2::-1])
    d *= 2.0
    d -= 1.0
    return np.ascontiguousarray(d)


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


def scene_images(spec) -> list[tuple[Path, str, str]]:
    """(path, what, kind) of every image a run of the scene reads: impurity images and slices
    ("plane"), fibre images ("fibre") and outline images ("outline")."""
    found = []
    for i, obj in enumerate(spec.objects):
        if obj.outline_image is not None:
            found.append((obj.outline_image, f"objects[{i}].outline_image", "outline"))
        for j, layer in enumerate(obj.impurity):
            what = f"objects[{i}].impurity[{j}].{layer.source}"
            if layer.source == "image":
                found.append((layer.image, what, "plane"))
            elif layer.source == "slices":
                found.extend((p, what, "plane") for p in slice_paths(layer.slices, spec.source.parent, what))
        if obj.fibre is not None and obj.fibre.field == "image":
            found.append((obj.fibre.image, f"objects[{i}].fibre.image", "fibre"))
    return found


def scene_image_bytes(spec) -> int:
    """The bytes the scene's images take decoded and as held (HELD_BYTES), from their headers,
    before any is decoded; an image too large is refused here. One whose header is not read here
    (image_header) counts once decoded, by read_image's own size check."""
    from fissure.app.build.image_header import image_header

    total = 0
    for path, what, kind in scene_images(spec):
        header = image_header(path) if path.is_file() else None
        if header is not None:
            _checked_size(header.width, header.height, what, path)
            total += header.decoded_bytes + HELD_BYTES[kind] * header.width * header.height
    return total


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
