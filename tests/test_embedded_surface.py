"""The embedded render surface (sim.meshing.embedded): on the shape at rest, carried exactly by the
tets' affine motion, cut where the tets separate with nothing stretched across the crack and
nothing left open, and the tets' own faces for a shape they already match."""
from pathlib import Path

import numpy as np
import pytest

from fissure.sim.fracture import topology
from fissure.sim.meshing import sdf
from fissure.sim.meshing.embedded import EmbeddedSurface, SolidSurface, barycentric_grid
from fissure.sim.meshing.stuffing import SDFImplicit, stuff
from fissure.sim.model.graph import EdgeGraph
from fissure.sim.model.mesh import box_bcc

RADIUS, CELL = 0.1, 0.04


@pytest.fixture(scope="module")
def ball():
    shape = sdf.Sphere(RADIUS)
    X, T = stuff(SDFImplicit(shape), CELL, 0.15, seed=3)
    return shape, X, T.astype(np.int64)


def _surface(shape, X, T, n=3):
    closest = (lambda p: sdf.closest_on_surface(shape, p, 1e-4 * CELL)) if shape is not None else None
    return EmbeddedSurface(X, T, [SolidSurface(0, len(X), CELL, closest, n)])


def _frame(emb, x, T_cur, T_rest, graph, separated, v=None):
    surf = topology.surface(graph, T_cur, separated)
    frag = topology.fragments(graph, separated)
    return emb.frame(x, T_cur, T_rest, surf.triangles, surf.tet, surf.crack, frag[surf.tet],
                     np.zeros(len(T_rest), np.int32)[surf.tet], v), surf


def _edges_used_twice(points, faces) -> bool:
    """Closed as a surface in space: vertices merged by place, every edge in exactly two triangles."""
    _, ids = np.unique(np.round(points, 9), axis=0, return_inverse=True)
    f = ids.reshape(-1)[faces]
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, count = np.unique(e, axis=0, return_counts=True)
    return bool((count == 2).all())


def test_the_grid_tiles_the_triangle_in_its_orientation():
    for n in (1, 2, 3, 5):
        grid, tris = barycentric_grid(n)
        assert len(grid) == (n + 1) * (n + 2) // 2 and len(tris) == n * n
        p = grid / n @ np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
        a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
        area = 0.5 * ((b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0])
        assert np.allclose(area, 0.5 / n**2)  # all counter-clockwise like (a, b, c), and they add up


def test_at_rest_the_surface_lies_on_the_shape_where_the_tets_do_not(ball):
    shape, X, T = ball
    graph = EdgeGraph.from_tets(T, len(X))
    none = np.zeros(len(graph.faces), bool)
    emb = _surface(shape, X, T)
    frame, surf = _frame(emb, X, T, T, graph, none)
    assert np.abs(np.linalg.norm(frame.positions, axis=1) - RADIUS).max() < 1e-9
    tets_centres = X[surf.triangles].mean(axis=1)
    assert RADIUS - np.linalg.norm(tets_centres, axis=1).min() > 0.01 * RADIUS  # the facets sit inside it
    assert np.allclose(frame.positions, frame.rest, rtol=0, atol=1e-14)
    assert _edges_used_twice(frame.positions, frame.faces)
    assert len(frame.faces) == 9 * len(surf.triangles)


def test_it_moves_exactly_as_the_tets_under_an_affine_motion(ball):
    shape, X, T = ball
    graph = EdgeGraph.from_tets(T, len(X))
    A = np.array([[1.2, 0.3, 0.0], [-0.1, 0.9, 0.2], [0.05, 0.0, 1.1]])
    b = np.array([0.5, -0.2, 1.0])
    emb = _surface(shape, X, T)
    frame, _ = _frame(emb, X @ A.T + b, T, T, graph, np.zeros(len(graph.faces), bool))
    assert np.abs(frame.positions - (frame.rest @ A.T + b)).max() < 1e-12
    assert frame.velocities is None  # (not asked for)


def test_its_vertices_move_with_the_velocity_of_a_rigid_motion(ball):
    """Nodes spinning about a point and drifting: each drawn vertex, a weighted sum of its tet's
    nodes, has the rigid motion's velocity at its own place."""
    shape, X, T = ball
    graph = EdgeGraph.from_tets(T, len(X))
    omega, drift, pivot = np.array([0.0, 2.0, -1.0]), np.array([0.3, -0.1, 0.2]), np.array([0.05, 0.0, 0.0])
    v = drift + np.cross(omega, X - pivot)
    frame, _ = _frame(_surface(shape, X, T), X, T, T, graph, np.zeros(len(graph.faces), bool), v)
    want = drift + np.cross(omega, frame.positions - pivot)
    assert frame.velocities.shape == frame.positions.shape and np.abs(frame.velocities - want).max() < 1e-12


def test_a_cut_splits_the_surface_on_the_crack_without_stretch_or_holes(ball):
    shape, X, T = ball
    n = len(X)
    graph = EdgeGraph.from_tets(T, n)
    right = X[T].mean(axis=1)[:, 0] > 0.0
    ft = graph.face_tets
    separated = (ft[:, 1] >= 0) & (right[ft[:, 0]] != right[np.maximum(ft[:, 1], 0)])
    shared = np.intersect1d(T[right].reshape(-1), T[~right].reshape(-1))
    twin = np.arange(n)
    twin[shared] = n + np.arange(len(shared))
    T_cur = T.copy()
    T_cur[right] = twin[T[right]]
    x = np.concatenate([X, X[shared]])
    moved = np.zeros(len(x), bool)
    moved[np.unique(T_cur[right])] = True
    x[moved] += [0.05, 0.0, 0.0]
    emb = _surface(shape, X, T)
    frame, _ = _frame(emb, x, T_cur, T, graph, separated)
    f = frame.faces
    assert (frame.fragment[f] == frame.fragment[f[:, :1]]).all()  # no triangle spans the crack
    rest_frame, _ = _frame(emb, X, T, T, graph, np.zeros(len(graph.faces), bool))
    longest = lambda p, faces: np.linalg.norm(p[faces] - np.roll(p[faces], 1, axis=1), axis=2).max()
    assert longest(frame.positions, f) <= longest(rest_frame.positions, rest_frame.faces) * (1 + 1e-9)
    for piece in range(2):  # each half is closed: its outer shell and its crack face meet
        mine = frame.fragment[f[:, 0]] == piece
        assert _edges_used_twice(frame.positions, f[mine])
    outer = frame.face_crack == 0
    on_ball = np.linalg.norm(frame.rest[f[outer].reshape(-1)], axis=1)
    assert np.abs(on_ball - RADIUS).max() < 1e-9  # the outer shell is still the sphere's, at rest


def test_an_object_its_faces_already_match_is_drawn_from_them():
    box = box_bcc((0.2, 0.1, 0.1), (0.0, 0.0, 0.0), CELL, 0.15, seed=1)
    X, T = box.X, box.T.astype(np.int64)
    graph = EdgeGraph.from_tets(T, len(X))
    emb = _surface(sdf.Box((0.2, 0.1, 0.1)), X, T)
    assert emb.subdivisions.tolist() == [1]
    frame, surf = _frame(emb, X, T, T, graph, np.zeros(len(graph.faces), bool))
    used = np.unique(surf.triangles)
    assert np.array_equal(frame.positions, X[used])
    assert np.array_equal(used[frame.faces], surf.triangles)


CYLINDER_BAR = """
[[objects]]
name = "bar"
material = "bar"
shape = "cylinder"
axis = "x"
radius = 0.05
height = 0.4
center = [0.0, 0.2, 0.0]
cell_size = 0.05
"""


def test_a_run_writes_the_embedded_surface_nearer_the_shape_than_the_tets(tmp_path):
    """The cylinder bar through `fissure run`: its fragment file's side lies on the cylinder at rest
    at its vertices, and far nearer to it between them than the tets' own faces (of the same mesh)."""
    from fissure.app.build.inputs import build_mesh
    from fissure.app.scene.load import load_scene
    from fissure.render.fragfile import read_fragments
    from tests.helpers import run_fissure

    text = (Path(__file__).parent / "data" / "tiny.toml").read_text()
    text = text[:text.index("[[objects]]")] + CYLINDER_BAR + "\n" + text[text.index("[[constraints]]"):]
    scene = tmp_path / "bar.toml"
    scene.write_text(text)
    done = run_fissure("run", scene, "--frames", "2", "--quiet", "--out", tmp_path / "out")
    assert done.returncode == 0, done.stderr
    frame = read_fragments(tmp_path / "out" / "fragments" / "0001.ply")
    assert len(frame.faces) % 9 == 0  # each face of the tets drawn as 3^2
    mesh, _ = build_mesh(load_scene(str(scene)))
    graph = EdgeGraph.from_tets(mesh.T.astype(np.int64), mesh.n_vertices)
    tets = topology.surface(graph, mesh.T, np.zeros(len(graph.faces), bool)).triangles
    radius = lambda p: np.hypot(p[..., 1] - 0.2, p[..., 2])
    sag = {}
    for what, points, faces in (("embedded", frame.rest.astype(np.float64), frame.faces[frame.face_crack == 0]),
                                ("tets", mesh.X, tets)):
        on_side = np.abs(points[faces][:, :, 0]).max(axis=1) < 0.2 - 1e-4  # (not the end caps)
        corners = points[faces[on_side]]
        assert np.abs(radius(corners) - 0.05).max() < 1e-6
        sag[what] = (0.05 - radius(corners.mean(axis=1))).max()
    assert sag["embedded"] < 0.25 * sag["tets"], sag
