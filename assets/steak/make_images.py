"""Paint the steak scene's two images (deterministic: run it again, get the same bytes).
`.venv/bin/python assets/steak/make_images.py`

outline.png  8-bit grey, 512 x 370: a rib-eye steak's silhouette, black on white, cropped to the
             silhouette (so the fat image, the same size, lies over the steak's bounding box,
             where an impurity layer is projected by default). A top view: columns along +x,
             rows along +z.
fat.png      8-bit grey, the same size: white where there is fat, black in the lean. A fat cap
             along the far (-z) rim, and, as in meat, the intramuscular fat between the fibre
             bundles: a seam and veins of marbling along the grain (the scene's fibres, 45 degrees
             between +x and +z), and flecks. Outside the silhouette it is black. The scene uses it twice: the impurity
             layer that weakens (and softens) the edges, and the steak look's fat (`fat_layer`)."""
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent
WIDTH = 512


def _outline_polygon(n: int = 720) -> np.ndarray:
    """The rib-eye's outline, unit-ish scale: a lumpy oval with a tail (the cap's end)."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    r = 1.0 + 0.10 * np.cos(2 * t + 0.3) + 0.05 * np.sin(3 * t + 1.0) + 0.03 * np.cos(5 * t + 2.0)
    r += 0.28 * np.exp(-((np.angle(np.exp(1j * (t - 3.6)))) / 0.35) ** 2)  # the tail, towards -x, -z
    return np.stack([1.35 * r * np.cos(t), r * np.sin(t)], axis=1)


def outline_mask() -> np.ndarray:
    p = _outline_polygon()
    p -= p.min(axis=0)
    scale = (WIDTH - 1) / p[:, 0].max()
    p *= scale
    h = int(np.ceil(p[:, 1].max())) + 1
    mask = np.zeros((h, WIDTH), np.uint8)
    cv2.fillPoly(mask, [np.round(p * 16).astype(np.int32)], 1, lineType=cv2.LINE_8, shift=4)
    return mask.astype(bool)


def _smooth_noise(shape, sigma: float, rng) -> np.ndarray:
    n = cv2.GaussianBlur(rng.standard_normal(shape), (0, 0), sigmaX=sigma)
    return n / n.std()


def _along_grain(shape, rng, along: float = 40.0, across: float = 4.0) -> np.ndarray:
    """Smooth noise stretched `along` px along the image diagonal (rows and columns growing
    together) and `across` px across it, unit standard deviation."""
    h, w = shape
    n = int(np.ceil(np.hypot(h, w))) + 8
    noise = cv2.GaussianBlur(rng.standard_normal((n, n)), (0, 0), sigmaX=along, sigmaY=across)
    turn = cv2.getRotationMatrix2D((n / 2, n / 2), -45.0, 1.0)  # its x axis onto the diagonal
    turn[:, 2] += (w - n) / 2, (h - n) / 2
    out = cv2.warpAffine(noise, turn, (w, h), flags=cv2.INTER_LINEAR)
    return out / out.std()


def fat_mask(mask: np.ndarray, seed: int = 3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    h, w = mask.shape
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
    padded = np.pad(mask.astype(np.uint8), 1)  # the image's border is outside the steak
    inside = cv2.distanceTransform(padded, cv2.DIST_L2, 5)[1:-1, 1:-1]  # px to the rim
    wobble = _smooth_noise(mask.shape, 12.0, rng)
    # the cap: a band along the rim on the far side (small rows, -z), thickest at the tail
    far = np.clip((0.55 * h - rows) / (0.35 * h), 0.0, 1.0)
    cap = (inside < (4.0 + 14.0 * far + 3.0 * wobble)) & (far > 0.05)
    # marbling: fat lies between the muscle's fibre bundles, so its veins run along the grain
    # (45 degrees in the image: +x and +z together, the scene's fibre direction): smooth noise
    # stretched along the grain, veins where it crosses zero, in patches; a seam of fat along the
    # grain through the eye; and flecks
    grain = _along_grain(mask.shape, rng)
    vein = np.abs(grain) < 0.12
    vein &= _smooth_noise(mask.shape, 18.0, rng) > -0.2
    d = (cols - 0.55 * w - (rows - 0.5 * h)) / np.sqrt(2.0)  # px across the grain from the eye's middle
    seam = np.abs(d - 6.0 * wobble) < 14.0 + 4.0 * wobble  # about 14 mm wide
    fleck = _smooth_noise(mask.shape, 2.5, rng) > 2.3
    return mask & (cap | seam | vein | fleck)


def main() -> int:
    mask = outline_mask()
    fat = fat_mask(mask)
    cv2.imwrite(str(HERE / "outline.png"), np.where(mask, 0, 255).astype(np.uint8))
    cv2.imwrite(str(HERE / "fat.png"), np.where(fat, 255, 0).astype(np.uint8))
    print(f"wrote {HERE / 'outline.png'} and {HERE / 'fat.png'} ({mask.shape[1]} x {mask.shape[0]}, "
          f"fat {fat.sum() / mask.sum():.1%} of the steak)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
