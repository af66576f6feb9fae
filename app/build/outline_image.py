"""The silhouette of an image as a 2D outline for an extrusion (a steak's shape): its opaque
pixels where the image has transparency, else its dark ones (luminance below one half); the
boundary traced (OpenCV contours, holes kept) and simplified to within half a pixel, scaled so
that the silhouette is `width` metres wide and centred on the object's centre."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from fissure.app.build.images import by_rows, read_image, unit_values
from fissure.app.errors import UserError

MIN_PIECE = 1e-3  # pieces (and holes) smaller than this share of the largest piece are specks: dropped
SIMPLIFY_PIXELS = 0.5
_LUMA_BGR = np.array([0.0722, 0.7152, 0.2126])


def _dark(block: np.ndarray) -> np.ndarray:
    return unit_values(block)[..., :3] @ _LUMA_BGR < 0.5


def silhouette_mask(image: np.ndarray) -> np.ndarray:
    """True where the silhouette is (a colour image is widened to float64 a block of rows at a time)."""
    if image.ndim == 3 and image.shape[2] in (2, 4):
        alpha = unit_values(image[..., -1])
        if alpha.min() < 0.5:
            return alpha >= 0.5
    if image.ndim == 2:
        return unit_values(image) < 0.5
    return by_rows(image, _dark) if image.shape[2] >= 3 else unit_values(image[..., 0]) < 0.5


def silhouette_loops(path: Path, width: float, axis, what: str) -> tuple:
    """Loops of (a, b) points in metres (sim.meshing.sdf_profiles.Extrusion), image columns along a and rows
    along b for axis y (a top view, rows along +z), rows down -b for axes x and z (a front or
    side view, rows down -y), as impurity images are projected."""
    import cv2

    mask = silhouette_mask(read_image(path, what))
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    areas = [abs(cv2.contourArea(c)) for c in contours]
    if not contours or max(areas) <= 0:
        raise UserError(f"{what}: {path.name} has no silhouette (no opaque pixels, or none darker than mid-grey)")
    loops = []
    for c, area in zip(contours, areas):
        if area < MIN_PIECE * max(areas):
            continue
        p = cv2.approxPolyDP(c, SIMPLIFY_PIXELS, True).reshape(-1, 2).astype(np.float64)
        if len(p) >= 3:
            loops.append(p)
    cols = np.concatenate([p[:, 0] for p in loops])
    rows = np.concatenate([p[:, 1] for p in loops])
    span = cols.max() - cols.min()
    if span <= 0:
        raise UserError(f"{what}: {path.name}: the silhouette has no width")
    s = width / span
    c0, r0 = (cols.max() + cols.min()) / 2, (rows.max() + rows.min()) / 2
    flip = 1.0 if axis == "y" or not isinstance(axis, str) else -1.0
    if axis == "x":  # a side view: columns along +z (b), rows down -y (a)
        out = [np.stack([-(p[:, 1] - r0) * s, (p[:, 0] - c0) * s], axis=1) for p in loops]
    else:
        out = [np.stack([(p[:, 0] - c0) * s, flip * (p[:, 1] - r0) * s], axis=1) for p in loops]
    return tuple(tuple(map(tuple, p)) for p in out)
