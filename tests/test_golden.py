"""Golden images: the first frames of every scene in make_golden.GOLDENS (the quick slab, each
scene's `golden` preset) against stored PNGs (the rule of docs/physics.md via render.compare.check_golden),
and proof that the comparison fails on a real change."""
import sys

import pytest
from helpers import ROOT, run_fissure

GOLDEN = ROOT / "assets" / "golden" / "slab_quick"
sys.path.insert(0, str(ROOT / "assets" / "golden"))
from make_golden import ARGS, FRAMES, GOLDENS, golden_dir  # noqa: E402  (the test runs exactly what made the goldens)


@pytest.fixture(scope="module")
def slab_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("golden") / "slab"
    done = run_fissure(*ARGS, "--out", out)
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.xdist_group("golden_slab")  # slab_run is built in one worker
def test_quick_slab_frames_match_the_goldens(slab_run, tmp_path):
    from fissure.render.compare import check_golden

    names = sorted(p.name for p in (slab_run / "frames").glob("*.png"))
    assert names == [f"{i:04d}.png" for i in range(FRAMES)]
    for name in names:
        result = check_golden(slab_run / "frames" / name, GOLDEN, name, tmp_path)
        assert result.passed, result.reason


# these scenes' physics tests (tests/test_scenes_*.py) read the same run (conftest golden_run)
SHARED_RUNS = ("steak", "loaf", "column", "tube")


@pytest.mark.parametrize("scene", [pytest.param(s, marks=pytest.mark.xdist_group(f"golden_{s}"))
                                   if s in SHARED_RUNS else s for s in GOLDENS if s != "slab"])
def test_scene_frames_match_the_goldens(scene, golden_run, tmp_path):
    from fissure.render.compare import check_golden

    out = golden_run(scene)
    names = sorted(p.name for p in (out / "frames").glob("*.png"))
    assert names == [f"{i:04d}.png" for i in range(GOLDENS[scene][1])]
    for name in names:
        result = check_golden(out / "frames" / name, golden_dir(scene), name, tmp_path)
        assert result.passed, f"{scene} {name}: {result.reason}"


@pytest.mark.xdist_group("golden_slab")
def test_comparison_fails_when_a_material_parameter_changes(slab_run, tmp_path):
    from fissure.render.compare import compare_images
    from fissure.render.imageio import read_png

    scene = tmp_path / "slab_stiffer.toml"
    text = (ROOT / "assets" / "scenes" / "slab.toml").read_text()
    assert "E = 1e8" in text
    scene.write_text(text.replace("E = 1e8", "E = 1.5e8"))
    out = tmp_path / "perturbed"
    args = [a if a != "slab" else str(scene) for a in ARGS]
    done = run_fissure(*args, "--out", out)
    assert done.returncode == 0, done.stderr
    last = f"{FRAMES - 1:04d}.png"
    changed = compare_images(read_png(out / "frames" / last), read_png(slab_run / "frames" / last))
    assert not changed.passed and not changed.identical, changed
    same_start = compare_images(read_png(out / "frames" / "0000.png"), read_png(slab_run / "frames" / "0000.png"))
    assert same_start.identical  # the rest state does not depend on E: the rule is not just noisy
