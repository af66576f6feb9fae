"""The golden-image rule: exact with the same Taichi version, else a tolerance rule on the worst
places (bad-pixel share, PSNR, SSIM minimum), never on means."""
import json

import cv2
import numpy as np
import pytest

from fissure.render.camera import Camera, Light
from fissure.render.compare import check_golden, compare_images, ssim_map, write_golden_manifest
from fissure.render.errors import ImageFileError
from fissure.render.fragfile import FragmentFrame
from fissure.render.imageio import read_png, write_png
from fissure.render.primitives import box, merge, sphere
from fissure.render.renderer import render_frame
from fissure.render.style import Style

pytestmark = pytest.mark.xdist_group("test_render_compare")  # its module fixtures are built in one worker

CAMERA = Camera(position=(0.8, 2.0, 4.0), target=(0.0, 0.6, 0.0))
RES = (320, 240)


@pytest.fixture(scope="module")
def renders():
    """A finely tessellated ball (30k triangles) and a box; the same with 120 triangles of the
    ball's camera-facing side removed; 1-LSB noise on the first; the first moved by one pixel."""
    scene = merge(sphere((0, 0.9, 0), 0.6, 96, 160), box((0.9, 0.0, -0.3), (1.5, 0.6, 0.3), fragment=1))
    reference = render_frame(scene, CAMERA, Light(), Style(), RES)
    facing = np.array([0, 0.9, 0]) + 0.6 * _unit(np.subtract(CAMERA.position, (0, 0.9, 0)))
    distance = np.linalg.norm(scene.positions[scene.faces].mean(axis=1) - facing, axis=1)
    kept = np.delete(np.arange(len(scene.faces)), np.argsort(distance)[:120])
    holed = FragmentFrame(scene.positions, scene.rest, scene.fragment, scene.faces[kept], scene.face_crack[kept])
    rng = np.random.default_rng(3)
    noise = np.clip(reference.astype(int) + rng.choice([-1, 1], reference.shape), 0, 255).astype(np.uint8)
    return {"reference": reference, "hole": render_frame(holed, CAMERA, Light(), Style(), RES), "noise": noise,
            "shift": np.roll(reference, 1, axis=1)}


def _unit(v):
    return np.asarray(v, float) / np.linalg.norm(v)


def test_identical_images_pass_as_identical(renders):
    result = compare_images(renders["reference"], renders["reference"].copy())
    assert result.passed and result.identical and result.frac_bad == 0 and result.psnr == float("inf")


def test_one_lsb_noise_everywhere_passes(renders):
    result = compare_images(renders["noise"], renders["reference"])
    assert result.passed and not result.identical
    assert result.frac_bad == 0 and 47 < result.psnr < 49 and result.ssim_min > 0.9


def test_a_120_triangle_hole_fails(renders):
    result = compare_images(renders["hole"], renders["reference"])
    assert not result.passed
    assert 0.001 < result.frac_bad < 0.01  # a small blob: a few tenths of a percent of the image
    assert result.ssim_min < 0.5 and "SSIM minimum" in result.reason
    # why the rule never gates on means: mean SSIM rates the hole better than 1-LSB noise
    assert ssim_map(renders["hole"], renders["reference"]).mean() > \
        ssim_map(renders["noise"], renders["reference"]).mean()


def test_a_one_pixel_shift_fails(renders):
    result = compare_images(renders["shift"], renders["reference"])
    assert not result.passed and result.frac_bad > 0.001 and result.ssim_min < 0.5


def test_a_single_broken_pixel_passes_but_a_blob_of_them_fails():
    rng = np.random.default_rng(5)
    base = cv2.GaussianBlur(rng.integers(0, 256, (120, 160, 3)).astype(np.uint8), (9, 9), 3)
    one = base.copy()
    one[60, 80] = 255 - one[60, 80]
    assert compare_images(one, base).passed  # 1 pixel of 19200 is under the 0.1% share...
    blob = base.copy()
    blob[50:56, 70:76] = 255 - blob[50:56, 70:76]
    assert not compare_images(blob, base).passed  # ...36 are not


def test_different_sizes_fail():
    result = compare_images(np.zeros((10, 12, 3), np.uint8), np.zeros((12, 10, 3), np.uint8))
    assert not result.passed and "12x10" in result.reason and "10x12" in result.reason


@pytest.fixture
def golden(tmp_path, renders):
    golden_dir = tmp_path / "golden"
    write_png(golden_dir / "0000.png", renders["reference"])
    manifest = write_golden_manifest(golden_dir)
    assert set(manifest["files"]) == {"0000.png"}
    return golden_dir


def _test_png(tmp_path, rgb, name="test.png"):
    write_png(tmp_path / "out" / name, rgb)
    return tmp_path / "out" / name


def test_same_taichi_version_hash_decides(tmp_path, golden, renders):
    diff_dir = tmp_path / "diff"
    same = check_golden(_test_png(tmp_path, renders["reference"]), golden, "0000.png", diff_dir)
    assert same.passed and same.identical and "sha256" in same.reason
    noisy = check_golden(_test_png(tmp_path, renders["noise"]), golden, "0000", diff_dir)
    assert not noisy.passed and "sha256 differs" in noisy.reason  # fine for the tolerance rule, not here
    assert (diff_dir / "0000.diff.png").exists()


def test_identical_pixels_from_another_encoder_pass(tmp_path, golden, renders):
    path = tmp_path / "recompressed.png"
    cv2.imwrite(str(path), renders["reference"][:, :, ::-1], [cv2.IMWRITE_PNG_COMPRESSION, 9])
    result = check_golden(path, golden, "0000.png", tmp_path / "diff")
    assert result.passed and result.identical and "identical pixels" in result.reason


def test_failing_check_writes_the_diff_image_and_says_where(tmp_path, golden, renders):
    diff_dir = tmp_path / "diff"
    result = check_golden(_test_png(tmp_path, renders["hole"]), golden, "0000.png", diff_dir)
    diff_png = diff_dir / "0000.diff.png"
    assert not result.passed and str(diff_png) in result.reason
    diff = read_png(diff_png)
    hot = np.argwhere(diff.max(axis=2) > 50)
    assert len(hot) > 0 and 140 < hot[:, 1].mean() < 180 and 80 < hot[:, 0].mean() < 115  # where the hole is


def test_other_taichi_version_uses_the_tolerance_rule(tmp_path, golden, renders):
    manifest_path = golden / "manifest.json"
    manifest = json.loads(manifest_path.read_text())
    manifest_path.write_text(json.dumps({**manifest, "taichi": "0.0.1"}))
    diff_dir = tmp_path / "diff"
    noisy = check_golden(_test_png(tmp_path, renders["noise"]), golden, "0000.png", diff_dir)
    assert noisy.passed and not noisy.identical and "tolerance rule" in noisy.reason
    assert not diff_dir.exists()
    holed = check_golden(_test_png(tmp_path, renders["hole"]), golden, "0000.png", diff_dir)
    assert not holed.passed and "0.0.1" in holed.reason and (diff_dir / "0000.diff.png").exists()


def test_stale_manifest_fails(tmp_path, golden, renders):
    write_png(golden / "0000.png", renders["noise"])  # golden replaced, manifest not rewritten
    result = check_golden(_test_png(tmp_path, renders["noise"]), golden, "0000.png", tmp_path / "diff")
    assert not result.passed and "manifest" in result.reason


def test_missing_golden_or_manifest_names_the_file(tmp_path, golden, renders):
    test_png = _test_png(tmp_path, renders["reference"])
    with pytest.raises(ImageFileError, match="0001.png: cannot read"):
        check_golden(test_png, golden, "0001.png", tmp_path / "diff")
    (golden / "manifest.json").unlink()
    with pytest.raises(ImageFileError, match="manifest.json: cannot read the golden manifest"):
        check_golden(test_png, golden, "0000.png", tmp_path / "diff")
