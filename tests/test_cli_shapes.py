"""Shapes and surfaces in scene files: their keys, `fissure check` (text and --json), bad
surface files refused in one line, the mesh cache, silhouettes of images."""
import json
import math

import numpy as np
import pytest
from helpers import run_fissure

from fissure.app.errors import UserError

MATERIAL = """
[materials.gold]
E = 7.9e10
nu = 0.42
density = 19300
strength = 1.2e8

[materials.wax]
E = 2e8
nu = 0.4
density = 900
strength = 2e6
"""


@pytest.fixture(autouse=True)
def mesh_cache(tmp_path, monkeypatch):
    """Meshes cached in the test's own folder (FISSURE_CACHE_DIR, inherited by subprocesses)."""
    monkeypatch.setenv("FISSURE_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache" / "meshes"


def scene(tmp_path, objects: str, name="shapes.toml"):
    path = tmp_path / name
    path.write_text("[scene]\nframes = 2\n" + MATERIAL + objects)
    return path


def check(path, *flags):
    """`fissure check` in this process: (exit status, stdout, stderr)."""
    import contextlib
    import io

    from fissure.app.cli.main import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(["check", str(path), *flags])
    return rc, out.getvalue(), err.getvalue()


def write_surfaces(folder):
    trimesh = pytest.importorskip("trimesh")
    trimesh.creation.icosphere(subdivisions=3, radius=0.1).export(folder / "ball.obj")
    trimesh.creation.box((0.2, 0.1, 0.15)).export(folder / "brick.stl")
    ball = trimesh.creation.icosphere(subdivisions=2, radius=0.1)
    trimesh.Trimesh(ball.vertices, ball.faces[1:], process=False).export(folder / "open.obj")
    (folder / "empty.obj").write_text("")
    a, b = trimesh.creation.box((1, 1, 1)), trimesh.creation.box((1, 1, 1))
    b.apply_translation((0.5, 0.3, 0.2))
    trimesh.util.concatenate([a, b]).export(folder / "crossing.ply")
    fin = np.concatenate([ball.faces, ball.faces[:1]])
    trimesh.Trimesh(ball.vertices, fin, process=False).export(folder / "fin.obj")
    a, b = trimesh.creation.box((1, 1, 1)), trimesh.creation.box((1, 1, 1))
    b.apply_translation((1, 1, 1))
    trimesh.util.concatenate([a, b]).export(folder / "pinched.glb")
    return ball


SHAPES_SCENE = """
[[objects]]
name = "bar"
material = "gold"
shape = "ingot"
cell_size = 0.01
center = [0.0, 0.05, 0.0]

[[objects]]
name = "pipe"
material = "wax"
shape = "tube"
radius = 0.1
inner_radius = 0.06
height = 0.3
axis = "x"
cell_size = 0.025
center = [0.0, 0.4, 0.0]

[[objects]]
name = "ball"
material = "wax"
surface = "ball.obj"
cell_size = 0.03
center = [0.5, 0.2, 0.0]
"""


def test_check_json_says_what_the_scene_will_do(tmp_path):
    write_surfaces(tmp_path)
    path = scene(tmp_path, SHAPES_SCENE)
    result = run_fissure("check", path, "--json")
    assert result.returncode == 0, result.stderr
    report = json.loads(result.stdout)
    assert report["dt"] == 5e-3 and report["frames"] == 2
    assert report["materials"] == [
        {"name": "gold", "E": 7.9e10, "nu": 0.42, "density": 19300.0, "strength": 1.2e8},
        {"name": "wax", "E": 2e8, "nu": 0.4, "density": 900.0, "strength": 2e6}]
    objects = {o["name"]: o for o in report["objects"]}
    assert [o["kind"] for o in report["objects"]] == ["ingot", "tube", "surface"]
    for key in ("n_tets", "n_vertices", "n_edges"):
        assert report[key] == sum(o[key] for o in objects.values()) > 0
    pipe = objects["pipe"]["bounds"]  # along x, 0.3 long, radius 0.1 about (0, 0.4, 0)
    assert np.allclose(pipe["min"], [-0.15, 0.3, -0.1], atol=1e-9) and np.allclose(pipe["max"], [0.15, 0.5, 0.1], atol=1e-9)
    assert abs(objects["pipe"]["volume"] / (math.pi * (0.1**2 - 0.06**2) * 0.3) - 1) < 0.03
    ball = objects["ball"]
    assert np.allclose(np.add(ball["bounds"]["min"], ball["bounds"]["max"]) / 2, [0.5, 0.2, 0.0], atol=1e-3)
    bar = objects["bar"]["bounds"]  # the default gold bar: a 0.25 x 0.045 x 0.08 m frustum, rounded
    extent = np.subtract(bar["max"], bar["min"])
    assert np.isclose(extent[1], 0.045) and np.all(extent[[0, 2]] <= [0.25, 0.08]) and np.all(extent[[0, 2]] > [0.24, 0.075])
    assert 10.7 <= report["min_dihedral"] and report["max_dihedral"] <= 164.8
    assert report["shortest_edge"] > 0
    assert np.allclose(report["bounds"]["min"], np.min([o["bounds"]["min"] for o in objects.values()], axis=0))


def test_check_text_reports_each_mesh(tmp_path):
    write_surfaces(tmp_path)
    rc, out, err = check(scene(tmp_path, SHAPES_SCENE))
    assert rc == 0, err
    lines = out.splitlines()
    assert any(line.startswith("object       pipe: tube radius 0.1 m, inner radius 0.06 m, height 0.3 m, axis x, "
                               "cell 0.025 m") for line in lines)
    assert any(line.startswith("object       ball: surface ") for line in lines)
    mesh = [line for line in lines if line.startswith("  mesh ")]
    assert len(mesh) == 3
    for line in mesh:
        assert " tets, " in line and " vertices, " in line and "dihedral angles " in line and "shortest edge" in line
    total = sum(int(line.split()[1]) for line in mesh)
    assert f"resources    {total} tets" in out


@pytest.mark.parametrize("name, problem", [
    ("empty.obj", "empty.obj is empty (no triangles)"),
    ("open.obj", "open.obj is open: 3 edges belong to one triangle only"),
    ("crossing.ply", "crossing.ply intersects itself: triangles"),
    ("fin.obj", "fin.obj is not manifold: 3 edges are shared by more than two triangles"),
    ("pinched.glb", "pinched.glb is not manifold: 1 vertex joins separate sheets of the surface"),
    # trimesh fails to decode it, or (with charset-normalizer installed, as Ray's requests brings) reads no face
    ("garbage.obj", ("cannot read garbage.obj as a surface (", "garbage.obj is empty (no triangles)")),
])
def test_bad_surfaces_are_refused_in_one_line(tmp_path, name, problem):
    write_surfaces(tmp_path)
    (tmp_path / "garbage.obj").write_bytes(b"\x00\xff\xfegarbage\x01")
    path = scene(tmp_path, f'[[objects]]\nmaterial = "wax"\nsurface = "{name}"\ncell_size = 0.05\n')
    rc, out, err = check(path)
    assert rc == 2 and out == ""
    problems = problem if isinstance(problem, tuple) else (problem,)
    assert err.startswith(tuple(f"fissure: error: objects[0].surface: {p}" for p in problems)), err
    assert err.count("\n") == 1


def test_a_bad_surface_as_the_user_sees_it(tmp_path):
    write_surfaces(tmp_path)
    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nsurface = "open.obj"\n')
    result = run_fissure("check", path)
    assert result.returncode == 2 and result.stdout == "" and "Traceback" not in result.stderr
    assert result.stderr.startswith("fissure: error: objects[0].surface: open.obj is open") and result.stderr.count("\n") == 1


def test_surface_volume_matches(tmp_path):
    from fissure.app.build.inputs import build_parts
    from fissure.app.scene.load import load_scene

    ball = write_surfaces(tmp_path)
    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nsurface = "brick.stl"\ncell_size = 0.02\n'
                 '[[objects]]\nmaterial = "wax"\nsurface = "ball.obj"\nscale = 2.0\ncell_size = 0.04\n')
    brick, big = build_parts(load_scene(str(path)))
    assert abs(brick.volumes().sum() / (0.2 * 0.1 * 0.15) - 1) < 0.03  # its sharp edges are chamfered
    assert abs(big.volumes().sum() / (8 * 1.0264 * ball.volume) - 1) < 0.03  # icosphere(3) / icosphere(2) volume ratio
    assert big.volumes().min() > 0


BAD_KEYS = {
    "foreign key": ('shape = "cylinder"\nsize = [1, 1, 1]',
                    'objects[0].size = [1, 1, 1]: only for shape = "box" or "rounded_box" (this object is shape = "cylinder")'),
    "bore": ('shape = "tube"\nradius = 0.1\ninner_radius = 0.2', "objects[0].inner_radius = 0.2: must be < radius (0.1)"),
    "crossing outline": ('shape = "extrusion"\noutline = [[0, 0], [1, 1], [1, 0], [0, 1.5]]',
                         "objects[0].outline = [[0, 0], [1, 1], [1, 0], [0, 1.5]]: edges 0 and 2 cross or touch"),
    "short outline": ('shape = "extrusion"\noutline = [[0, 0], [1, 1]]',
                      "objects[0].outline = [[0, 0], [1, 1]]: expected a list of at least 3 [x, y] points"),
    "no outline": ('shape = "extrusion"', "objects[0]: an extrusion needs exactly one of outline"),
    "no width": ('shape = "extrusion"\noutline_image = "steak.png"',
                 "objects[0].width: missing (an outline_image needs the width of its silhouette, in m)"),
    "shape and surface": ('shape = "box"\nsurface = "ball.obj"',
                          'objects[0].surface = "ball.obj": not with objects[0].shape (give exactly one of shape / mesh / surface)'),
    "surface with a size": ('surface = "ball.obj"\nradius = 1',
                            "objects[0].radius = 1: only for built-in shapes (this object is a surface)"),
    "surface suffix": ('surface = "ball.xyz"', 'objects[0].surface = "ball.xyz": expected a .obj, .ply, .stl, .glb surface file'),
    "rim": ('shape = "disc"\ncorner_radius = 0.2', "objects[0].corner_radius = 0.2: must be <= the smaller of radius and "
                                                      "height / 2 (0.05)"),
    "bar": ('shape = "ingot"\ncorner_radius = 0.05', "objects[0].corner_radius = 0.05: is too large for the bar"),
    "grooves": ('shape = "column"\nflutes = 4\nflute_radius = 0.2', "objects[0].flute_radius = 0.2: must be < radius * "
                                                                      "sin(pi / flutes)"),
    "misspelt": ('shape = "rounded_box"\ncorner_rad = 0.1', "objects[0].corner_rad = 0.1: unknown key (did you mean "
                                                             "'corner_radius'?)"),
    "jitter": ('shape = "sphere"\njitter = 0.27', "objects[0].jitter = 0.27: must be < 0.25 for a sphere (more can "
                                                  "fold its jittered tets)"),
    "unknown shape": ('shape = "cone"', 'objects[0].shape = "cone": must be one of "box", "rounded_box"'),
}


@pytest.mark.parametrize("case", BAD_KEYS)
def test_bad_shape_keys_are_one_line(tmp_path, case):
    from fissure.app.scene.load import load_scene

    (tmp_path / "steak.png").write_bytes(b"")
    (tmp_path / "ball.obj").write_text("")
    body, message = BAD_KEYS[case]
    path = scene(tmp_path, f'[[objects]]\nmaterial = "wax"\n{body}\n', name="bad.toml")
    with pytest.raises(UserError) as err:
        load_scene(str(path))
    assert f"bad.toml: {message}" in str(err.value)


def test_shape_defaults_are_filled_in(tmp_path):
    from fissure.app.scene.load import load_scene

    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nshape = "tube"\nradius = 0.2\n'
                 '[[objects]]\nmaterial = "wax"\nshape = "column"\n')
    tube, column = load_scene(str(path)).objects
    assert (tube.radius, tube.inner_radius, tube.height, tube.axis) == (0.2, 0.1, 1.0, "y")
    assert tube.size == (1.0, 1.0, 1.0) and tube.corner_radius is None  # not a tube's keys: untouched
    assert column.flutes == 16 and math.isclose(column.flute_radius, 0.125 * math.sin(math.pi / 16))


def test_the_mesh_cache(tmp_path, mesh_cache, monkeypatch):
    from fissure.app.build.inputs import build_parts
    from fissure.app.scene.load import load_scene

    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nshape = "cylinder"\nradius = 0.1\nheight = 0.2\n'
                 'cell_size = 0.04\n')
    first = build_parts(load_scene(str(path)))[0]
    assert len(list(mesh_cache.glob("*.npz"))) == 1
    monkeypatch.setattr("fissure.sim.meshing.stuffing.stuff", lambda *a, **k: pytest.fail("meshed again instead of reading the cache"))
    again = build_parts(load_scene(str(path)))[0]
    assert np.array_equal(first.X, again.X) and np.array_equal(first.T, again.T)
    monkeypatch.undo()
    monkeypatch.setenv("FISSURE_CACHE_DIR", str(mesh_cache.parent))
    other_seed = build_parts(load_scene(str(path)).with_overrides(seed=5))[0]
    assert len(list(mesh_cache.glob("*.npz"))) == 2 and not np.array_equal(first.X, other_seed.X)
    entry = next(p for p in mesh_cache.glob("*.npz") if np.array_equal(np.load(p)["X"], first.X))
    good = entry.read_bytes()
    bad_indices = mesh_cache / "bad.npz"
    np.savez(bad_indices, X=first.X, T=first.T + len(first.X))
    for broken in (b"not an npz", good[: len(good) // 2], bad_indices.read_bytes()):  # garbled, cut short
        entry.write_bytes(broken)  # a broken entry is made again
        again = build_parts(load_scene(str(path)))[0]
        assert np.array_equal(again.T, first.T) and entry.read_bytes() == good
    bad_indices.unlink()
    assert not list(mesh_cache.glob(".*"))  # no temporary files left


def test_box_is_still_box_bcc(tmp_path):
    """`shape = "box"` keeps its exact output (the slab goldens) and makes no cache entry."""
    from fissure.app.build.inputs import build_parts
    from fissure.app.scene.load import load_scene
    from fissure.sim.model.mesh import box_bcc

    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nsize = [0.4, 0.1, 0.2]\ncell_size = 0.05\n'
                 'center = [0, 0.1, 0]\n')
    (part,) = build_parts(load_scene(str(path)))
    ref = box_bcc((0.4, 0.1, 0.2), (0, 0.1, 0), 0.05, 0.15, seed=0, material=1)
    assert part.X.tobytes() == ref.X.tobytes() and part.T.tobytes() == ref.T.tobytes()
    assert not (tmp_path / "cache").exists()


def steak_image(path, hole=True):
    cv2 = pytest.importorskip("cv2")
    img = np.full((240, 400), 255, np.uint8)
    cv2.ellipse(img, (200, 120), (160, 90), 0, 0, 360, 0, -1)
    if hole:
        cv2.circle(img, (260, 110), 25, 255, -1)  # the bone
    cv2.imwrite(str(path), img)


def test_outline_image_silhouette(tmp_path):
    from fissure.app.build.inputs import build_parts
    from fissure.app.scene.load import load_scene

    steak_image(tmp_path / "steak.png")
    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nshape = "extrusion"\noutline_image = "steak.png"\n'
                 'width = 0.32\nthickness = 0.03\ncell_size = 0.006\ncenter = [0, 0.1, 0]\n'
                 '[[objects]]\nmaterial = "wax"\nshape = "extrusion"\noutline_image = "steak.png"\n'
                 'width = 0.32\nthickness = 0.03\naxis = "z"\ncell_size = 0.01\n')
    flat, upright = build_parts(load_scene(str(path)))
    # the ellipse is 321 x 181 pixels (OpenCV draws both ends): 0.32 m wide
    mpp = 0.32 / 320
    area = (math.pi * 160.5 * 90.5 - math.pi * 25.5**2) * mpp**2
    assert abs(flat.volumes().sum() / (area * 0.03) - 1) < 0.04
    lo, hi = flat.X.min(axis=0), flat.X.max(axis=0)
    assert np.allclose(hi - lo, [0.32, 0.03, 0.18], atol=0.004) and np.allclose((lo + hi) / 2, [0, 0.1, 0], atol=1e-3)
    # the hole: no tet centroid near the bone's centre, 60 px right of and 10 px above the ellipse's
    bone = np.array([60 * mpp, 0.1, -10 * mpp])
    assert np.linalg.norm(flat.centroids() - bone, axis=1).min() > 15 * mpp
    # a front view (axis z): image rows run down -y, so the bone is above the centre
    lo, hi = upright.X.min(axis=0), upright.X.max(axis=0)
    assert np.allclose(hi - lo, [0.32, 0.18, 0.03], atol=0.01)
    bone_up = np.array([60 * mpp, 10 * mpp, 0.0])
    assert np.linalg.norm(upright.centroids() - bone_up, axis=1).min() > 10 * mpp


def test_blank_outline_image_is_refused(tmp_path):
    cv2 = pytest.importorskip("cv2")
    cv2.imwrite(str(tmp_path / "blank.png"), np.full((20, 20), 255, np.uint8))
    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nshape = "extrusion"\noutline_image = "blank.png"\n'
                 'width = 0.1\n')
    rc, out, err = check(path)
    assert rc == 2 and err.startswith("fissure: error: objects[0].outline_image: blank.png has no silhouette")


def test_estimated_tets_for_the_memory_guard(tmp_path):
    from fissure.app.build.inputs import build_parts
    from fissure.app.run.guards import estimated_tets
    from fissure.app.scene.load import load_scene

    write_surfaces(tmp_path)
    spec = load_scene(str(scene(tmp_path, SHAPES_SCENE)))
    made = sum(p.n_tets for p in build_parts(spec))
    # a closed form, before anything is meshed: these shapes are only 2..5 cells thick, where it
    # is worst (within 5 % once a shape is well resolved: tests/test_shapes.py)
    assert abs(estimated_tets(spec) / made - 1) < 0.2


def test_a_huge_shape_is_refused_before_it_is_meshed(tmp_path):
    path = scene(tmp_path, '[[objects]]\nmaterial = "wax"\nshape = "cylinder"\nradius = 0.2\nheight = 1.0\n'
                 'cell_size = 0.0002\n')
    rc, out, err = check(path, "--max-memory", "8G")
    assert rc == 2 and out == "" and "a run needs about" in err and "the scene makes about 1.89e+11 tets" in err
