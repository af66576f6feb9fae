"""A labelled contact sheet: frames side by side in rows, each with its label drawn on it (the
gallery, `fissure sweep`)."""
from __future__ import annotations

import cv2
import numpy as np

from fissure.render.imageio import read_png, write_png

INK, HALO = (250, 250, 250), (20, 20, 20)


def contact_sheet(pngs, labels, target, tile: tuple[int, int] | None = None, columns: int = 4,
                  min_width: int = 0) -> None:
    """Write the frames `pngs` labelled `labels` as rows of `columns` tiles of size `tile` (width,
    height; default the first frame's, enlarged to `min_width` if narrower) into `target`; missing
    places are white."""
    images = [read_png(p) for p in pngs]
    if not images:
        raise ValueError("contact_sheet: no frames")
    if tile is None:
        h, w = images[0].shape[:2]
        scale = max(1.0, min_width / w)
        tile = (round(w * scale), round(h * scale))
    width, height = tile
    scale = max(height / 480.0, 0.4)  # the label's size follows the tile's
    tiles = []
    for rgb, label in zip(images, labels):
        shrink = width < rgb.shape[1]
        img = np.ascontiguousarray(cv2.resize(rgb, (width, height),
                                              interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR))
        origin = (max(int(12 * scale), 3), max(int(34 * scale), 10))
        small = scale < 0.6
        for color, thick in ((HALO, 2 if small else 3), (INK, 1 if small else 2)):
            cv2.putText(img, str(label), origin, cv2.FONT_HERSHEY_SIMPLEX, 1.0 * scale, color, thick, cv2.LINE_AA)
        tiles.append(img)
    columns = max(1, min(columns, len(tiles)))
    tiles += [np.full_like(tiles[0], 255)] * (-len(tiles) % columns)
    rows = [np.hstack(tiles[i:i + columns]) for i in range(0, len(tiles), columns)]
    write_png(target, np.vstack(rows))
