"""The rasteriser and shading: coverage, visibility, determinism, shadows, crack colour, tints."""
import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from helpers import ROOT

from fissure.render.camera import Camera, Light, camera_view
from fissure.render.errors import FrameFileError
from fissure.render.fragfile import write_fragments
from fissure.render.imageio import read_png
from fissure.render.primitives import box, merge, quad, sphere
from fissure.render.renderer import render_file, render_frame
from fissure.render.style import Style

pytestmark = pytest.mark.xdist_group("test_render")  # its module fixtures are built in one worker

BLACK = (0.0, 0.0, 0.0)
# flat look for geometry tests: no ground, black background, one sample per pixel
FLAT = Style(surface_color=(0.8, 0.8, 0.8), ground=False, background_top=BLACK, background_bottom=BLACK,
             supersample=1, shadow_map=256, specular=0.0)
FRONT = Camera(position=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0))
HEADLIGHT = Light(direction=(0.3, 0.4, 1.0), intensity=0.6, ambient=0.15, fill=0.2)  # nothing saturates


def pixel_of(camera, res, point):
    """Integer pixel (column, row) whose centre is nearest the projection of a world point."""
    sx, sy, _ = camera_view(camera, *res).project(point)[0]
    return int(math.floor(sx)), int(math.floor(sy))


def test_square_covers_its_analytic_area():
    res, half = (200, 150), 0.5
    # rotated in its plane so pixel rows do not line up with its edges (no systematic row error)
    c, s = math.cos(0.5), math.sin(0.5)
    square = quad((0, 0, 0), (half * c, half * s, 0), (-half * s, half * c, 0))
    image = render_frame(square, FRONT, HEADLIGHT, FLAT, res)
    covered = int((image.max(axis=2) > 0).sum())
    focal = 0.5 * res[1] / math.tan(math.radians(FRONT.fov_deg) / 2)
    expected = (2 * half * focal / 3.0) ** 2
    assert abs(covered - expected) < 0.01 * expected, (covered, expected)


def test_nearer_triangle_wins_in_either_order():
    style = replace(FLAT, surface_color=(0.9, 0.1, 0.1), interior_color=(0.1, 0.1, 0.9))
    near = quad((0, 0, 0.5), (0.3, 0, 0), (0, 0.3, 0), fragment=0, crack=0)
    far = quad((0, 0, 0.0), (0.8, 0, 0), (0, 0.8, 0), fragment=1, crack=1)
    res = (96, 72)
    near_first = render_frame(merge(near, far), FRONT, HEADLIGHT, style, res)
    far_first = render_frame(merge(far, near), FRONT, HEADLIGHT, style, res)
    assert np.array_equal(near_first, far_first)
    r, g, b = near_first[pixel_of(FRONT, res, (0, 0, 0.5))[::-1]].astype(int)
    assert r > 3 * b and r > 3 * g  # the near (red) quad covers the centre
    r, g, b = near_first[pixel_of(FRONT, res, (0.6, 0.6, 0.0))[::-1]].astype(int)
    assert b > 2 * r and b > 2 * g  # outside it the far (blue) one shows


def test_triangles_reaching_behind_the_near_plane_are_dropped():
    straddling = quad((0, 0, 3.0), (0.5, 0, 0), (0, 0.5, 0))  # half of it behind the camera
    image = render_frame(merge(straddling, quad((0, 0, 0), (0.1, 0, 0), (0, 0.1, 0))), FRONT, HEADLIGHT, FLAT,
                         (64, 48))
    lit = image.max(axis=2) > 0
    assert 0 < lit.sum() < 0.05 * lit.size  # only the small quad at the origin


@pytest.fixture(scope="module")
def pieces():
    """Three fragments over a ground: a sphere, a box and an all-crack box."""
    return merge(sphere((0, 0.9, 0), 0.45, 24, 32, fragment=0), box((0.7, 0.3, -0.2), (1.1, 0.7, 0.2), fragment=1),
                 box((-1.2, 0.1, -0.2), (-0.8, 0.5, 0.2), fragment=2, crack=1))


CAMERA = Camera(position=(0.8, 2.0, 4.0), target=(0.0, 0.4, 0.0))


def test_renders_are_byte_identical(pieces):
    first = render_frame(pieces, CAMERA, Light(), Style(), (160, 120))
    again = render_frame(pieces, CAMERA, Light(), Style(), (160, 120))
    assert first.dtype == np.uint8 and first.shape == (120, 160, 3)
    assert np.array_equal(first, again)


def test_image_does_not_depend_on_taichi_default_precision(tmp_path, pieces):
    """Tests run Taichi with f64 defaults; a fresh process with f32 defaults renders the same bytes."""
    ply, png = tmp_path / "pieces.ply", tmp_path / "f32.png"
    write_fragments(ply, pieces)
    script = (
        "import sys; from app.runtime import init_taichi; init_taichi('cpu', None, 'f32')\n"
        "from render.camera import Camera, Light; from render.style import Style\n"
        "from render.renderer import render_file\n"
        f"render_file(sys.argv[1], sys.argv[2], Camera({CAMERA.position}, {CAMERA.target}), Light(), Style(),"
        " (160, 120))\n")
    subprocess.run([sys.executable, "-c", script, str(ply), str(png)], cwd=ROOT, check=True, timeout=300,
                   capture_output=True)
    assert np.array_equal(read_png(png), render_frame(pieces, CAMERA, Light(), Style(), (160, 120)))


def test_box_shadows_the_ground_below_it():
    floating = box((-0.4, 1.0, -0.4), (0.4, 1.4, 0.4))
    camera, res = Camera(position=(0.0, 2.0, 5.0), target=(0.0, 0.0, 0.0)), (160, 120)
    style = Style(supersample=1, shadow_map=512)
    image = render_frame(floating, camera, Light(direction=(0.0, 1.0, 0.05)), style, res).astype(int)
    below = image[pixel_of(camera, res, (0.0, 0.0, 0.05))[::-1]]
    aside = image[pixel_of(camera, res, (1.6, 0.0, 0.05))[::-1]]
    assert below.sum() < 0.8 * aside.sum(), (below, aside)
    # and without the box the same two ground pixels are lit alike
    bare = render_frame(box((5, 1, 5), (5.1, 1.1, 5.1)), camera, Light(direction=(0.0, 1.0, 0.05)), style, res)
    assert abs(int(bare[pixel_of(camera, res, (0.0, 0.0, 0.05))[::-1]].sum())
               - int(bare[pixel_of(camera, res, (1.6, 0.0, 0.05))[::-1]].sum())) < 6


def test_crack_faces_get_the_interior_colour_and_fragments_their_own_tint():
    style = replace(FLAT, surface_color=(0.6, 0.6, 0.6), interior_color=(0.8, 0.35, 0.1))
    tiles = merge(quad((-0.6, 0.35, 0), (0.25, 0, 0), (0, 0.25, 0), fragment=0, crack=1),
                  quad((0.6, 0.35, 0), (0.25, 0, 0), (0, 0.25, 0), fragment=0),
                  quad((-0.6, -0.35, 0), (0.25, 0, 0), (0, 0.25, 0), fragment=1),
                  quad((0.6, -0.35, 0), (0.25, 0, 0), (0, 0.25, 0), fragment=2))
    res = (160, 120)
    image = render_frame(tiles, FRONT, HEADLIGHT, style, res).astype(int)
    crack, frag0, frag1, frag2 = (image[pixel_of(FRONT, res, p)[::-1]]
                                  for p in ((-0.6, 0.35, 0), (0.6, 0.35, 0), (-0.6, -0.35, 0), (0.6, -0.35, 0)))
    assert crack[0] > crack[1] > crack[2] and crack[0] > 1.5 * crack[2]  # orange interior
    for tinted in (frag0, frag1, frag2):  # grey surface, tinted but still greyish
        assert tinted.max() - tinted.min() < 0.35 * tinted.max()
    for a, b in ((frag0, frag1), (frag0, frag2), (frag1, frag2)):
        assert np.abs(a - b).max() >= 6, (a, b)


def test_supersampling_antialiases_edges():
    edge_on = quad((0.05, 0, 0), (0.5, 0.1, 0), (-0.1, 0.5, 0))  # slanted edges cross sample columns
    one = render_frame(edge_on, FRONT, HEADLIGHT, FLAT, (64, 48))
    four = render_frame(edge_on, FRONT, HEADLIGHT, replace(FLAT, supersample=2), (64, 48))
    levels = lambda img: len(np.unique(img[:, :, 0]))  # noqa: E731
    assert levels(one) <= 3 < levels(four)


def test_empty_frame_is_ground_and_sky():
    empty = merge(box((0, 0, 0), (1, 1, 1)))
    empty.faces = empty.faces[:0]
    image = render_frame(empty, CAMERA, Light(), Style(supersample=1), (80, 60)).astype(int)
    top, bottom = image[0].mean(axis=0), image[-1].mean(axis=0)
    sky = np.array(Style().background_top)
    assert top[2] > top[0] and np.argmax(top) == np.argmax(sky)  # blue sky on top
    assert not np.array_equal(top, bottom)


def test_render_file_writes_png_and_names_bad_input(tmp_path, pieces):
    ply, png = tmp_path / "0000.ply", tmp_path / "frames" / "0000.png"
    write_fragments(ply, pieces)
    render_file(ply, png, CAMERA, Light(), Style(supersample=1), (80, 60))
    assert read_png(png).shape == (60, 80, 3)
    assert sorted(p.name for p in png.parent.iterdir()) == ["0000.png"]
    ply.write_bytes(ply.read_bytes()[:-7])
    with pytest.raises(FrameFileError, match="0000.ply: truncated"):
        render_file(ply, tmp_path / "frames" / "0001.png", CAMERA, Light(), Style(), (80, 60))
    assert not (tmp_path / "frames" / "0001.png").exists()


def test_new_sizes_do_not_recompile_kernels(pieces):
    """Kernels take ndarrays: other triangle counts, resolutions and sampling reuse one compiled
    instance each (CI starts with a cold kernel cache; every instance costs compile time)."""
    from fissure.render import normals, raster, shade

    kernels = (raster.project, raster.fill_i64, raster.rasterise, normals.accumulate, normals.finish, shade.shade)
    render_frame(pieces, CAMERA, Light(), Style(), (64, 48))
    before = {k.__name__: len(k._primal.compiled_kernels) for k in kernels}
    render_frame(merge(pieces, box((2, 0, 2), (2.5, 0.5, 2.5), fragment=3)), CAMERA, Light(),
                 Style(supersample=3, shadow_map=128), (50, 70))
    for kernel in kernels:
        count = len(kernel._primal.compiled_kernels)
        # shade has two instances at most: with and without the look code (render.shade)
        assert count == before[kernel.__name__] <= (2 if kernel is shade.shade else 1), kernel.__name__


def test_a_camera_on_a_path_takes_each_frame_where_it_is_at_the_frame_time():
    """Eye and target displacements [t, dx, dy, dz], linear between keyframes, zero before the
    first (here at t = 0.5), held after the last: a frame at t = 1.5 is the picture of the static
    camera moved halfway, and one at t = 9 of the camera at the last keyframe."""
    moving = Camera(position=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0),
                    path=((0.5, 0.0, 0.0, 0.0), (2.5, 0.0, 1.0, 3.0)), target_path=((2.5, 0.0, 0.5, 0.0),))
    assert moving.at(0.25).position == (0.0, 0.0, 3.0) and moving.at(0.25).target == (0.0, 0.05, 0.0)
    assert moving.at(1.5).position == (0.0, 0.5, 4.5) and moving.at(9.0).position == (0.0, 1.0, 6.0)
    assert moving.at(9.0).target == (0.0, 0.5, 0.0) and not moving.at(1.5).path
    res = (96, 72)
    scene = box((0.0, 0.0, 0.0), (0.6, 0.4, 0.5))
    for t in (1.5, 9.0):
        framed = replace(scene, time=t)
        assert np.array_equal(render_frame(framed, moving, HEADLIGHT, FLAT, res),
                              render_frame(framed, moving.at(t), HEADLIGHT, FLAT, res))
    assert not np.array_equal(render_frame(replace(scene, time=1.5), moving, HEADLIGHT, FLAT, res),
                              render_frame(replace(scene, time=9.0), moving, HEADLIGHT, FLAT, res))
    with pytest.raises(ValueError, match="path times"):
        Camera(position=(0, 0, 3), target=(0, 0, 0), path=((1.0, 0, 0, 0), (0.5, 0, 0, 1)))
