"""`fissure preview`: the strength map follows the painted image (and changes when the image is
saved again), the section plane shows the inside, the histogram line, bad flags, and --watch
rendering again on a save."""
import os
import signal
import subprocess
import sys
import time

import cv2
import numpy as np
import pytest
from helpers import interruptible, run_fissure

SCENE = """
[materials.m]
E = 1e6
nu = 0.3
density = 1e3
strength = 1e6
weibull_shape = 30

[[objects]]
material = "m"
size = [0.8, 0.1, 0.4]
cell_size = 0.05

[[objects.impurity]]
image = "flaws.png"
strength_scale = 0.1

[fracture]
random_graph = false

[ground]
enabled = false

[camera]
position = [0.0, 2.0, 0.001]
target = [0.0, 0.0, 0.0]
up = [0.0, 0.0, -1.0]
fov = 30.0
"""


def _flaws(path, left_weak: bool):
    """A top-view image: the left (or right) half white (weak), the other black."""
    image = np.zeros((64, 128), np.uint8)
    image[:, :64] = 255 if left_weak else 0
    image[:, 64:] = 0 if left_weak else 255
    cv2.imwrite(str(path), image)


def _halves(image):
    """Mean brightness of the object's left and right halves in the top-down picture."""
    h, w = image.shape[:2]
    grey = image.astype(float).mean(axis=2)
    band = grey[int(0.4 * h):int(0.6 * h)]
    return band[:, int(0.25 * w):int(0.45 * w)].mean(), band[:, int(0.55 * w):int(0.75 * w)].mean()


def test_the_preview_follows_the_painted_image_and_the_cut_shows_the_inside(tmp_path):
    from fissure.app.cli.preview import watched_files
    from fissure.app.run.preview import Cut, render_preview
    from fissure.app.scene.load import load_scene

    (tmp_path / "s.toml").write_text(SCENE)
    _flaws(tmp_path / "flaws.png", left_weak=True)
    spec = load_scene(str(tmp_path / "s.toml"))
    assert [p.name for p in watched_files(spec)] == ["s.toml", "flaws.png"]
    image, histogram, counts = render_preview(spec, (320, 240))
    left, right = _halves(image)
    assert left < 0.7 * right  # weak = dark end of the colour scale
    assert histogram.startswith("edge strength ") and "|" in histogram and f"of {counts['edges']} edges" in histogram
    _flaws(tmp_path / "flaws.png", left_weak=False)  # the artist paints the other half and saves
    again, _, _ = render_preview(load_scene(str(tmp_path / "s.toml")), (320, 240))
    left2, right2 = _halves(again)
    assert right2 < 0.7 * left2
    cut, _, cut_counts = render_preview(spec, (320, 240), Cut.parse("x=0.0"))
    assert cut_counts["faces"] < counts["faces"] and not np.array_equal(cut, again)
    from fissure.app.errors import UserError

    with pytest.raises(UserError, match=r"^--cut x=-5: no tet lies below the plane \(the objects span -0.4 .. 0.4\)$"):
        render_preview(spec, (320, 240), Cut.parse("x=-5"))


def test_bad_preview_flags_are_one_line_exit_2(tmp_path):
    (tmp_path / "afile").write_text("mine")
    (tmp_path / "folder.png").mkdir()
    for args, message in ((["--cut", "w=1"], "--cut w=1: expected AXIS=VALUE with AXIS x, y or z, e.g. --cut x=0.1"),
                          (["--out", str(tmp_path / "afile" / "p.png")],
                           f"--out {tmp_path / 'afile'}: {tmp_path / 'afile'} is a file, expected a folder"),
                          (["--out", str(tmp_path / "folder.png")],
                           f"--out {tmp_path / 'folder.png'}: is a folder, expected a .png file"),
                          (["--cut", "x=big"], "--cut x=big: 'big' is not a number"),
                          (["--out", str(tmp_path / "p.jpg")], f"--out {tmp_path / 'p.jpg'}: expected a .png file")):
        done = run_fissure("preview", "slab", *args)
        assert done.returncode == 2 and done.stderr.strip() == f"fissure: error: {message}", done.stderr
    assert not (tmp_path / "p.jpg").exists()


def test_a_small_preview_is_drawn_without_its_legend(tmp_path):
    import cv2

    for res in ("32x24", "160x120"):
        done = run_fissure("preview", "slab", "--res", res, "--out", tmp_path / f"{res}.png")
        assert done.returncode == 0, done.stderr
        assert cv2.imread(str(tmp_path / f"{res}.png")).shape[:2] == tuple(int(v) for v in res.split("x"))[::-1]


def test_watch_renders_again_when_an_image_is_saved(tmp_path):
    (tmp_path / "s.toml").write_text(SCENE)
    _flaws(tmp_path / "flaws.png", left_weak=True)
    out = tmp_path / "p.png"
    env = dict(os.environ)
    proc = subprocess.Popen([sys.executable, "-m", "fissure.app", "preview", "s.toml", "--watch", "--out", str(out),
                             "--res", "160x120"], cwd=tmp_path, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, preexec_fn=interruptible)
    try:
        deadline = time.time() + 300
        while not out.exists() and time.time() < deadline and proc.poll() is None:
            time.sleep(0.2)
        assert out.exists(), proc.stderr.read() if proc.poll() is not None else "no first preview"
        first = out.read_bytes()
        time.sleep(0.5)
        _flaws(tmp_path / "flaws.png", left_weak=False)
        deadline = time.time() + 60
        while out.read_bytes() == first and time.time() < deadline:
            time.sleep(0.2)
        assert out.read_bytes() != first, "the preview did not change after the image was saved"
        (tmp_path / "s.toml").write_text(SCENE.replace("nu = 0.3", "nu = 0.7"))  # a bad save: say so, keep going
        time.sleep(2.0)
        assert proc.poll() is None
    finally:
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 0, stderr
    assert "materials.m.nu = 0.7: must be in (-1, 0.5) (still watching)" in stderr
    assert "stopped watching" in stderr and stdout.count("edge strength") >= 2
