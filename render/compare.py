"""Golden-image comparison, the rule of docs/physics.md ("Determinism"). With the Taichi version the goldens were made
with, the frame must be exactly the stored one (sha256). With another version, a tolerance rule
that looks at the worst places, never at means (mean SSIM or mean FLIP rate a 120-triangle hole as
better than 1-LSB noise everywhere): fail when more than 0.1% of pixels differ by more than 0.02
in any channel, or PSNR < 40 dB, or the minimum of the SSIM map < 0.5."""
from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import cv2
import numpy as np

from fissure.render.atomic import write_json
from fissure.render.errors import ImageFileError
from fissure.render.imageio import read_png, write_png

PIXEL_TOLERANCE = 0.02  # per channel, on [0, 1]
MAX_BAD_FRACTION = 0.001
MIN_PSNR_DB = 40.0
MIN_SSIM = 0.5
SSIM_WINDOW, SSIM_SIGMA = 11, 1.5  # Wang et al. 2004
SSIM_C1, SSIM_C2 = 0.01 ** 2, 0.03 ** 2
DIFF_GAIN = 10.0
MANIFEST = "manifest.json"


@dataclass(frozen=True)
class Comparison:
    passed: bool
    identical: bool
    frac_bad: float  # share of pixels with some channel off by more than PIXEL_TOLERANCE
    psnr: float  # dB over RGB on [0, 1]; inf when identical
    ssim_min: float  # minimum of the luminance SSIM map
    reason: str


def luminance(rgb: np.ndarray) -> np.ndarray:
    """Rec. 709 luma of the encoded values, on [0, 1]."""
    return rgb.astype(np.float64) @ np.array([0.2126, 0.7152, 0.0722]) / 255.0


def ssim_map(test_rgb: np.ndarray, ref_rgb: np.ndarray) -> np.ndarray:
    """Per-pixel SSIM of the luminances, Gaussian-weighted 11x11 window (sigma 1.5)."""
    x, y = luminance(test_rgb), luminance(ref_rgb)

    def blur(img):
        return cv2.GaussianBlur(img, (SSIM_WINDOW, SSIM_WINDOW), SSIM_SIGMA, borderType=cv2.BORDER_REFLECT)

    mu_x, mu_y = blur(x), blur(y)
    var_x = blur(x * x) - mu_x ** 2
    var_y = blur(y * y) - mu_y ** 2
    cov = blur(x * y) - mu_x * mu_y
    return ((2 * mu_x * mu_y + SSIM_C1) * (2 * cov + SSIM_C2)) / (
        (mu_x ** 2 + mu_y ** 2 + SSIM_C1) * (var_x + var_y + SSIM_C2))


def compare_images(test_rgb: np.ndarray, ref_rgb: np.ndarray) -> Comparison:
    test_rgb, ref_rgb = np.asarray(test_rgb), np.asarray(ref_rgb)
    if test_rgb.shape != ref_rgb.shape:
        return Comparison(False, False, 1.0, 0.0, 0.0, f"image is {_size(test_rgb)}, reference is {_size(ref_rgb)}")
    if np.array_equal(test_rgb, ref_rgb):
        return Comparison(True, True, 0.0, math.inf, 1.0, "identical pixels")
    error = np.abs(test_rgb.astype(np.float64) - ref_rgb.astype(np.float64)) / 255.0
    bad = error.max(axis=2) > PIXEL_TOLERANCE
    frac_bad = float(bad.mean())
    psnr = float(10 * math.log10(1.0 / np.mean(error ** 2)))
    ssim = ssim_map(test_rgb, ref_rgb)
    ssim_min = float(ssim.min())
    failures = []
    if frac_bad > MAX_BAD_FRACTION:
        rows, cols = np.nonzero(bad)
        failures.append(f"{100 * frac_bad:.3g}% of pixels differ by > {PIXEL_TOLERANCE} "
                        f"(limit {100 * MAX_BAD_FRACTION:g}%) in x {cols.min()}..{cols.max()}, "
                        f"y {rows.min()}..{rows.max()}")
    if psnr < MIN_PSNR_DB:
        failures.append(f"PSNR {psnr:.1f} dB < {MIN_PSNR_DB:g} dB")
    if ssim_min < MIN_SSIM:
        y, x = np.unravel_index(int(np.argmin(ssim)), ssim.shape)
        failures.append(f"SSIM minimum {ssim_min:.3f} < {MIN_SSIM:g} at x {x}, y {y}")
    summary = f"{100 * frac_bad:.3g}% bad pixels, PSNR {psnr:.1f} dB, SSIM min {ssim_min:.3f}"
    if failures:
        return Comparison(False, False, frac_bad, psnr, ssim_min, "; ".join(failures))
    return Comparison(True, False, frac_bad, psnr, ssim_min, f"within tolerance: {summary}")


def _size(rgb: np.ndarray) -> str:
    return "x".join(map(str, rgb.shape[1::-1])) if rgb.ndim >= 2 else str(rgb.shape)


def write_diff(path, test_rgb: np.ndarray, ref_rgb: np.ndarray) -> None:
    """|test - ref| per channel, times DIFF_GAIN: a pixel at the tolerance shows as 51/255."""
    error = np.abs(np.asarray(test_rgb, np.float64) - np.asarray(ref_rgb, np.float64))
    write_png(path, np.clip(error * DIFF_GAIN, 0, 255).astype(np.uint8))


def taichi_version() -> str:
    return metadata.version("taichi")


def sha256_file(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def write_golden_manifest(golden_dir) -> dict:
    """Record the current Taichi version and the sha256 of every PNG in `golden_dir`."""
    golden_dir = Path(golden_dir)
    manifest = {"taichi": taichi_version(),
                "files": {p.name: sha256_file(p) for p in sorted(golden_dir.glob("*.png"))}}
    write_json(golden_dir / MANIFEST, manifest)
    return manifest


def read_manifest(golden_dir) -> dict:
    path = Path(golden_dir) / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise ImageFileError(path, f"cannot read the golden manifest ({err})") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("files"), dict) or "taichi" not in manifest:
        raise ImageFileError(path, 'expected {"taichi": "<version>", "files": {"<name>.png": "<sha256>"}}')
    return manifest


def check_golden(test_png, golden_dir, name: str, diff_dir, exact: bool = True) -> Comparison:
    """Compare `test_png` with golden `golden_dir/name` (".png" added if `name` has no suffix).
    Same Taichi version as the manifest (and `exact`: the caller knows of no other difference,
    such as another backend): the sha256 decides (identical pixels written by another PNG encoder
    also pass). Otherwise compare_images decides. On failure the amplified difference goes to
    `diff_dir/<stem>.diff.png` and `reason` says so."""
    golden_dir, diff_dir = Path(golden_dir), Path(diff_dir)
    file_name = name if Path(name).suffix else f"{name}.png"
    golden_png = golden_dir / file_name
    manifest = read_manifest(golden_dir)
    test_rgb, ref_rgb = read_png(test_png), read_png(golden_png)
    recorded = manifest["files"].get(file_name)
    same_taichi = manifest["taichi"] == taichi_version()
    if same_taichi and exact and recorded is not None:
        result = _exact(test_png, golden_png, recorded, test_rgb, ref_rgb)
    else:
        why = (f"{file_name} not in the manifest" if recorded is None
               else f"Taichi {taichi_version()} here, goldens made with {manifest['taichi']}" if not same_taichi
               else "another backend than the goldens'")
        base = compare_images(test_rgb, ref_rgb)
        result = Comparison(base.passed, base.identical, base.frac_bad, base.psnr, base.ssim_min,
                            f"{why}: tolerance rule: {base.reason}")
    if result.passed:
        return result
    note = "no diff image (sizes differ)"
    if test_rgb.shape == ref_rgb.shape:
        diff_png = diff_dir / f"{Path(file_name).stem}.diff.png"
        write_diff(diff_png, test_rgb, ref_rgb)
        note = f"diff image: {diff_png}"
    return Comparison(False, result.identical, result.frac_bad, result.psnr, result.ssim_min,
                      f"{test_png} vs golden {golden_png}: {result.reason}; {note}")


def _exact(test_png, golden_png, recorded, test_rgb, ref_rgb) -> Comparison:
    """Same Taichi version: bit-identical frames are expected, so anything else is a failure."""
    metrics = compare_images(test_rgb, ref_rgb)
    if sha256_file(golden_png) != recorded:
        return Comparison(False, metrics.identical, metrics.frac_bad, metrics.psnr, metrics.ssim_min,
                          "golden file does not match its manifest hash (re-run write_golden_manifest)")
    if sha256_file(test_png) == recorded:
        return Comparison(True, True, 0.0, math.inf, 1.0, "sha256 matches the golden (same Taichi version)")
    if metrics.identical:
        return Comparison(True, True, 0.0, math.inf, 1.0, "identical pixels, PNG bytes differ (another encoder)")
    return Comparison(False, False, metrics.frac_bad, metrics.psnr, metrics.ssim_min,
                      f"sha256 differs with the same Taichi version (tolerance rule: {metrics.reason})")
