"""Make the impurity images the built-in scenes use (deterministic: run it again, get the same
bytes). `.venv/bin/python assets/impurities/make_images.py`

slab_band.png   512 x 256, 16-bit grey: a top view of the slab (columns along +x over its 1 m,
                rows along +z over its 0.5 m) with a band of Gaussian noise across its middle:
                exp(-x^2 / (2 w^2)) with w = 5 cm, times smooth noise (white noise blurred over
                ~1 cm), the band of Fig. 4 of the Mandal et al. 2022 supplement."""
from pathlib import Path

import cv2
import numpy as np

HERE = Path(__file__).resolve().parent


def slab_band(width_px: int = 512, height_px: int = 256, band_m: float = 0.05, seed: int = 4) -> np.ndarray:
    x = (np.arange(width_px) + 0.5) / width_px - 0.5  # m, the slab spans x in [-0.5, 0.5]
    band = np.exp(-0.5 * (x / band_m) ** 2)[None, :]
    rng = np.random.default_rng(seed)
    noise = cv2.GaussianBlur(rng.standard_normal((height_px, width_px)), (0, 0), sigmaX=5.0)
    noise = np.clip(0.5 + 0.5 * noise / noise.std(), 0.0, 1.0)
    return np.round(65535 * band * noise).astype(np.uint16)


def main() -> int:
    cv2.imwrite(str(HERE / "slab_band.png"), slab_band())
    print(f"wrote {HERE / 'slab_band.png'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
