"""Meshing and the edge graph: exact box conformity, counts, Euler characteristic, validation."""
import numpy as np
import pytest

from fissure.sim.errors import MeshError
from fissure.sim.model.graph import LOCAL_EDGES, OUTWARD_FACES, EdgeGraph
from fissure.sim.model.mesh import box_bcc, load_tet_mesh, signed_volumes, validate_tets

TWO_TETS_X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float)
TWO_TETS_T = np.array([[0, 1, 2, 3], [1, 2, 3, 4]])


def test_box_is_filled_exactly_with_positive_tets():
    size, centre = (0.6, 0.2, 0.3), (0.1, 0.5, -0.2)
    mesh = box_bcc(size, centre, cell_size=0.1, jitter=0.2, seed=3)
    vol = mesh.volumes()
    assert vol.min() > 0
    assert vol.sum() == pytest.approx(np.prod(size), rel=1e-12)
    n = np.array([6, 2, 3])
    cube_faces = (n[0] + 1) * n[1] * n[2] + n[0] * (n[1] + 1) * n[2] + n[0] * n[1] * (n[2] + 1)
    assert mesh.n_tets == 4 * cube_faces
    lo, hi = np.subtract(centre, np.divide(size, 2)), np.add(centre, np.divide(size, 2))
    assert np.all(mesh.X >= lo - 1e-12) and np.all(mesh.X <= hi + 1e-12)


def test_box_boundary_is_the_box_surface():
    size = np.array([0.4, 0.3, 0.2])
    mesh = box_bcc(size, (0, 0, 0), cell_size=0.1, jitter=0.25, seed=1)
    g = EdgeGraph.from_tets(mesh.T, mesh.n_vertices)
    bf = g.boundary_faces()
    t = g.face_tets[bf, 0]
    local = np.argmax(g.tet_faces[t] == bf[:, None], axis=1)
    tri = mesh.X[mesh.T[t[:, None], OUTWARD_FACES[local]]]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = 0.5 * np.linalg.norm(normal, axis=1)
    assert area.sum() == pytest.approx(2 * (0.4 * 0.3 + 0.4 * 0.2 + 0.3 * 0.2), rel=1e-12)
    # every boundary triangle lies in a box face and its normal points out of the box
    unit = normal / (2 * area[:, None])
    axis = np.argmax(np.abs(unit), axis=1)
    assert np.allclose(np.abs(unit[np.arange(len(unit)), axis]), 1.0)
    on_face = tri[np.arange(len(tri)), 0, axis]
    assert np.allclose(np.abs(on_face), size[axis] / 2)
    assert np.all(np.sign(unit[np.arange(len(unit)), axis]) == np.sign(on_face))


@pytest.mark.parametrize("mesh", [
    (TWO_TETS_X, TWO_TETS_T),
    "box",
])
def test_euler_characteristic_of_a_ball_is_one(mesh):
    if mesh == "box":
        m = box_bcc((0.3, 0.2, 0.25), (0, 0, 0), 0.1, 0.1, seed=0)
        X, T = m.X, m.T
    else:
        X, T = mesh
    g = EdgeGraph.from_tets(T, len(X))
    assert g.euler_characteristic() == 1


def test_two_tet_graph_counts_and_incidence():
    g = EdgeGraph.from_tets(TWO_TETS_T, 5)
    assert (g.n_edges, g.n_faces, g.n_tets) == (9, 7, 2)
    assert len(g.boundary_faces()) == 6
    shared = np.flatnonzero(g.face_tets[:, 1] >= 0)
    assert shared.size == 1 and g.faces[shared[0]].tolist() == [1, 2, 3]
    # each tet's six edges are its vertex pairs, and every node's CSR row lists exactly its tets
    for t in range(2):
        pairs = np.sort(TWO_TETS_T[t][LOCAL_EDGES], axis=1)
        assert np.array_equal(g.edges[g.tet_edges[t]], pairs)
    for v in range(5):
        tets = sorted({s // 4 for s in g.node_tets.row(v)})
        assert tets == [t for t in range(2) if v in TWO_TETS_T[t]]
    assert sum(len(g.edge_tets.row(e)) for e in range(g.n_edges)) == 12
    assert sorted(len(g.edge_tets.row(e)) for e in range(g.n_edges)).count(2) == 3


def test_outward_faces_point_away_from_the_opposite_vertex():
    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    for f, tri in enumerate(OUTWARD_FACES):
        p = X[tri]
        n = np.cross(p[1] - p[0], p[2] - p[0])
        assert np.dot(n, X[f] - p[0]) < 0


def test_inverted_tets_are_reoriented_with_a_warning():
    T = TWO_TETS_T.copy()
    T[0, [1, 2]] = T[0, [2, 1]]
    mesh = validate_tets(TWO_TETS_X, T, "inline")
    assert signed_volumes(mesh.X, mesh.T).min() > 0
    assert mesh.warnings and "re-oriented" in mesh.warnings[0]


@pytest.mark.parametrize("X, T, message", [
    (TWO_TETS_X, np.zeros((0, 4), int), "no tets"),
    (np.where(np.arange(15).reshape(5, 3) == 4, np.nan, TWO_TETS_X), TWO_TETS_T, "non-finite"),
    (TWO_TETS_X, np.array([[0, 1, 2, 7]]), "out of range"),
    (TWO_TETS_X, np.array([[0, 1, 1, 3], [1, 2, 3, 4]]), "repeats a vertex"),
    (TWO_TETS_X, np.array([[0, 1, 2, 3]]), "used by no tet"),
    (np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1]], float), np.array([[0, 1, 2, 3], [0, 1, 2, 4]]),
     "zero volume"),
])
def test_validation_rejects_bad_meshes_with_one_line(X, T, message):
    with pytest.raises(MeshError) as err:
        validate_tets(X, T, "thing.vtu")
    text = str(err.value)
    assert text.startswith("thing.vtu: ") and message in text and "\n" not in text


def test_meshio_round_trip_and_degenerate_file(tmp_path):
    import meshio

    good = tmp_path / "two.vtu"
    meshio.write(good, meshio.Mesh(TWO_TETS_X, [("tetra", TWO_TETS_T)]))
    mesh = load_tet_mesh(good, scale=2.0, translate=(1, 0, 0))
    assert mesh.n_tets == 2 and np.allclose(mesh.X, TWO_TETS_X * 2 + [1, 0, 0])
    flat = tmp_path / "flat.vtk"
    X = TWO_TETS_X.copy()
    X[4] = X[1] + X[2] - X[0]  # in the plane of vertices 0, 1, 2: tet (1, 2, 4, 0) is flat
    meshio.write(flat, meshio.Mesh(X, [("tetra", np.array([[0, 1, 2, 3], [1, 2, 4, 0]]))]))
    with pytest.raises(MeshError, match="flat.vtk: tet 1 has \\(near-\\)zero volume"):
        load_tet_mesh(flat)
    with pytest.raises(MeshError, match="no such mesh file"):
        load_tet_mesh(tmp_path / "missing.msh")
    with pytest.raises(MeshError, match="unsupported mesh format"):
        load_tet_mesh(tmp_path / "x.obj")
