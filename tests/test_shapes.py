"""The built-in shapes (sim.meshing.sdf), the lattice mesher (sim.meshing.stuffing) and closed surfaces
(sim.meshing.surface): geometry, quality bounds, determinism. Pure numpy, small meshes."""
import math

import numpy as np
import pytest

from fissure.sim.errors import MeshError
from fissure.sim.meshing import sdf, sdf_profiles
from fissure.sim.meshing.stuffing import SDFImplicit, cell_size_for, count_tets, placed, stuff, tets_estimate
from fissure.sim.meshing.surface import TriangleSurface, closed_surface_problem
from fissure.sim.model.quality import dihedral_angles, mesh_quality

pytestmark = pytest.mark.xdist_group("test_shapes")  # its module fixtures are built in one worker

# Labelle & Shewchuk 2007 prove these bounds for the stencils; the jittered interior (jitter
# 0.15, as box_bcc) stays inside them too (measured: 16.3..146.7 degrees on a 1M-tet box)
LS_MIN, LS_MAX = 10.7, 164.8

STEAK = ((0.0, 0.0), (0.16, -0.02), (0.25, 0.04), (0.24, 0.12), (0.12, 0.15), (0.02, 0.1))
SHAPES = {
    "sphere": sdf.Sphere(0.25),
    "rounded_box": sdf.RoundedBox((0.5, 0.2, 0.3), 0.05),
    "cylinder": sdf.Cylinder(0.15, 0.4),
    "tube": sdf.Tube(0.2, 0.1, 0.3),
    "disc": sdf.Disc(0.25, 0.08, 0.02),
    "column": sdf_profiles.Column(0.15, 0.3, 8, 0.04),
    "ingot": sdf_profiles.Ingot((0.25, 0.1), (0.2, 0.07), 0.06, 0.008),
    "extrusion": sdf_profiles.Extrusion((STEAK,), 0.08),
}


def cell_for(shape, cells: float) -> float:
    """A cell size putting `cells` cells across the shape's largest extent."""
    lo, hi = shape.bounds
    return float((hi - lo).max()) / cells


def boundary_vertices(T: np.ndarray) -> np.ndarray:
    """The vertices of the faces that belong to one tet only."""
    faces = np.sort(T[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1).astype(np.int64)
    n = np.int64(T.max() + 1)
    keys, counts = np.unique((faces[:, 0] * n + faces[:, 1]) * n + faces[:, 2], return_counts=True)
    single = keys[counts == 1]
    return np.unique(np.stack([single // (n * n), single // n % n, single % n]))


@pytest.fixture(scope="module")
def meshes():
    """Each shape at 12 and 24 cells across, jitter 0.15, seed 0."""
    out = {}
    for name, shape in SHAPES.items():
        for cells in (12, 24):
            out[name, cells] = stuff(SDFImplicit(shape), cell_for(shape, cells), 0.15, 0)
    return out


@pytest.mark.parametrize("name", SHAPES)
def test_volume_approaches_the_analytic_volume(meshes, name):
    shape = SHAPES[name]
    errors = [abs(mesh_quality(*meshes[name, cells]).volume / shape.volume - 1) for cells in (12, 24)]
    assert errors[1] < errors[0] or errors[1] < 2e-3, errors
    assert errors[1] < 0.03, errors  # the sharp-rimmed extrusion is the worst: its rims are chamfered


def test_cylinder_volume_within_one_percent_at_a_modest_resolution():
    shape = sdf.Cylinder(0.1, 0.3)
    X, T = stuff(SDFImplicit(shape), 0.02, 0.15, 0)  # 10 cells across the diameter
    assert len(T) < 16_000
    assert abs(mesh_quality(X, T).volume / (math.pi * 0.1**2 * 0.3) - 1) < 0.01


def test_analytic_volumes_and_areas_by_sampling():
    """The closed-form volume of each shape against a Monte Carlo count of its SDF's inside,
    and the area against the volume of a thin shell (d/dr of the offset volume)."""
    rng = np.random.default_rng(0)
    for name, shape in SHAPES.items():
        lo, hi = shape.bounds
        p = rng.uniform(lo - 0.01, hi + 0.01, size=(400_000, 3))
        box = float(np.prod(hi - lo + 0.02))
        d = shape.sdf(p)
        assert abs(np.mean(d < 0) * box / shape.volume - 1) < 0.02, name
        shell = 0.002
        assert abs(np.mean(np.abs(d) < shell / 2) * box / shell / shape.area - 1) < 0.06, name


@pytest.mark.parametrize("name", SHAPES)
def test_boundary_nodes_lie_on_the_surface(meshes, name):
    shape = SHAPES[name]
    X, T = meshes[name, 24]
    h = cell_for(shape, 24)
    on = boundary_vertices(T)
    assert np.abs(shape.sdf(X[on])).max() < 1e-9 * h
    inner = np.setdiff1d(np.arange(len(X)), on)
    assert shape.sdf(X[inner]).max() < 0  # every other node is inside


@pytest.mark.parametrize("name", SHAPES)
def test_quality_bounds_over_resolutions_and_seeds(name):
    """Every tet positive, dihedral angles within Labelle & Shewchuk's bounds, over cell sizes
    and seeds (jitter 0.15) and without jitter."""
    shape = SHAPES[name]
    for cells, seed, jitter in ((9, 0, 0.15), (13, 1, 0.15), (17, 2, 0.15), (11, 0, 0.0), (20, 3, 0.0)):
        X, T = stuff(SDFImplicit(shape), cell_for(shape, cells), jitter, seed)
        q = mesh_quality(X, T)
        assert q.min_volume > 0
        assert LS_MIN <= q.min_dihedral and q.max_dihedral <= LS_MAX, (cells, seed, q)


class Shifted:
    """A shape moved and scaled against the lattice: the positions the stencils see change."""

    def __init__(self, shape, offset, scale):
        self.shape, self.offset, self.scale = shape, np.asarray(offset), scale
        lo, hi = shape.bounds
        self.bounds = (lo * scale + self.offset, hi * scale + self.offset)

    def sdf(self, p):
        return self.shape.sdf((p - self.offset) / self.scale) * self.scale


def test_quality_bounds_hold_wherever_the_lattice_falls():
    """The unjittered stuffing (the regime of the proof) over random placements and scales:
    measured 11.1 .. 164.2 degrees over 260 such meshes (the stencils do not depend on the
    jitter, which moves only nodes away from the surface)."""
    rng = np.random.default_rng(7)
    low, high = 180.0, 0.0
    names = list(SHAPES)
    for trial in range(24):
        shape = SHAPES[names[trial % len(names)]]
        cells = rng.uniform(5, 12)
        h = cell_for(shape, cells)
        moved = Shifted(shape, rng.uniform(-1, 1, 3) * h, rng.uniform(0.8, 1.2))
        X, T = stuff(SDFImplicit(moved), h, 0.0, 0)
        angles = dihedral_angles(X, T)
        low, high = min(low, angles.min()), max(high, angles.max())
    assert LS_MIN <= low and high <= LS_MAX, (low, high)


def test_same_seed_same_mesh_other_seed_other_interior(meshes):
    shape = SHAPES["sphere"]
    h = cell_for(shape, 12)
    X0, T0 = meshes["sphere", 12]
    X1, T1 = stuff(SDFImplicit(shape), h, 0.15, 0)
    assert np.array_equal(X0, X1) and np.array_equal(T0, T1)
    X2, T2 = stuff(SDFImplicit(shape), h, 0.15, 1)
    assert np.array_equal(T0, T2)  # the same lattice, stencils and numbering
    on = boundary_vertices(T0)
    assert np.array_equal(X0[on], X2[on])  # the surface does not move
    moved = np.any(X0 != X2, axis=1)
    deep = shape.sdf(X0) < -1.5 * h
    assert moved[deep].all() and not moved[shape.sdf(X0) > -0.5 * h].any()  # the interior does
    flat = stuff(SDFImplicit(shape), h, 0.0, 0)[0]
    assert np.array_equal(flat[on], X0[on])


@pytest.mark.parametrize("name", SHAPES)
def test_tet_count_exact_and_estimated(meshes, name):
    shape = SHAPES[name]
    h = cell_for(shape, 24)
    assert count_tets(SDFImplicit(shape), h) == len(meshes[name, 24][1])
    # the closed-form estimate: within 10 % at 24 cells across (within 5 % at the sizes of a full preset)
    assert abs(tets_estimate(shape.volume, shape.area, h) / len(meshes[name, 24][1]) - 1) < 0.12


def test_estimate_within_five_percent_at_full_preset_sizes():
    for shape in (SHAPES["cylinder"], SHAPES["rounded_box"], SHAPES["ingot"]):
        h = (12 * shape.volume / 60_000) ** (1 / 3)  # about 60k tets
        n = count_tets(SDFImplicit(shape), h)
        assert abs(tets_estimate(shape.volume, shape.area, h) / n - 1) < 0.05, (shape.name, n)


@pytest.mark.parametrize("name", ["tube", "ingot", "extrusion"])
def test_cell_size_for_a_target_count(name):
    shape = SHAPES[name]
    h = cell_size_for(SDFImplicit(shape), shape.volume, shape.area, 20_000)
    assert abs(len(stuff(SDFImplicit(shape), h, 0.15, 3)[1]) / 20_000 - 1) <= 0.05


def test_frames_place_the_shape():
    shape = SHAPES["cylinder"]
    X, T = stuff(SDFImplicit(shape), cell_for(shape, 8), 0.0, 0)
    for axis, along in (("x", 0), ("y", 1), ("z", 2), ((1.0, 1.0, 0.0), None)):
        W, TW = placed(X, T, sdf.axis_frame(axis), (1.0, 2.0, 3.0))
        assert mesh_quality(W, TW).min_volume > 0
        assert np.isclose(mesh_quality(W, TW).volume, mesh_quality(X, T).volume)
        if along is not None:
            assert np.isclose(np.ptp(W[:, along]), np.ptp(X[:, 1]))
    frame = sdf.axis_frame((1.0, 1.0, 0.0))
    assert np.allclose(frame @ frame.T, np.eye(3)) and np.allclose(frame[1], [2**-0.5, 2**-0.5, 0])


def test_the_mesher_refuses_bad_tets():
    from fissure.sim.meshing import stuffing

    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.2, 0.2, 0.2]], dtype=float)
    with pytest.raises(MeshError, match="same side"):  # two tets on one side of face 0-1-2
        stuffing._checked(X, stuffing._orient(X, np.array([[0, 1, 2, 3], [0, 1, 2, 4]])), 1.0)
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    with pytest.raises(MeshError, match="zero volume"):
        stuffing._checked(flat, np.array([[0, 1, 2, 3]]), 1.0)
    with pytest.raises(MeshError, match="holds no lattice node"):
        stuff(SDFImplicit(sdf.Tube(0.5, 0.49, 0.01)), 0.4)  # the lattice misses the thin wall


def test_shape_problems():
    assert sdf.Tube(0.1, 0.2, 1.0).problems()[0][0] == "inner_radius"
    assert sdf.RoundedBox((1.0, 0.2, 1.0), 0.15).problems()[0][0] == "corner_radius"
    assert sdf.Disc(0.5, 0.1, 0.06).problems()[0][0] == "corner_radius"
    assert sdf_profiles.Column(0.1, 1.0, 12, 0.05).problems()[0][0] == "flute_radius"
    assert sdf_profiles.Ingot((0.2, 0.1), (0.1, 0.05), 0.05, 0.03).problems()[0][0] == "corner_radius"
    bowtie = ((0, 0), (2, 2), (2, 0), (0, 1))
    assert "cross" in sdf_profiles.Extrusion((bowtie,), 0.1).problems()[0][1]
    assert "at least 3" in sdf_profiles.Extrusion((((0, 0), (1, 1)),), 0.1).problems()[0][1]
    assert all(not s.problems() for s in SHAPES.values())


def test_outline_with_a_hole():
    outer = ((-1, -1), (1, -1), (1, 1), (-1, 1))
    hole = ((-0.5, -0.5), (-0.5, 0.5), (0.5, 0.5), (0.5, -0.5))
    ring = sdf_profiles.Extrusion((outer, hole), 0.2)
    assert np.isclose(ring.volume, (4 - 1) * 0.2)
    assert ring.sdf(np.array([[0.0, 0.0, 0.0]]))[0] > 0 and ring.sdf(np.array([[0.75, 0.0, 0.0]]))[0] < 0


# ---------------------------------------------------------------------------------------------
# closed triangle surfaces


def test_surface_sphere_volume_and_surface_nodes():
    trimesh = pytest.importorskip("trimesh")
    ball = trimesh.creation.icosphere(subdivisions=3, radius=0.2)
    surface = TriangleSurface(ball.vertices, ball.faces)
    assert closed_surface_problem(ball.vertices, ball.faces) is None
    X, T = stuff(surface, 0.04, 0.15, 0)
    q = mesh_quality(X, T)
    assert abs(q.volume / ball.volume - 1) < 0.02
    assert LS_MIN <= q.min_dihedral and q.max_dihedral <= LS_MAX and q.min_volume > 0
    on = boundary_vertices(T)
    assert distance_to_triangles(X[on], ball.vertices[ball.faces]).max() < 1e-9


def test_surface_box_is_filled_exactly():
    trimesh = pytest.importorskip("trimesh")
    box = trimesh.creation.box((0.3, 0.2, 0.25))
    X, T = stuff(TriangleSurface(box.vertices, box.faces), 0.025, 0.15, 0)
    assert abs(mesh_quality(X, T).volume / 0.015 - 1) < 0.01


def test_surface_inside_test_matches_trimesh():
    trimesh = pytest.importorskip("trimesh")
    knot = trimesh.creation.torus(0.3, 0.1, major_sections=24, minor_sections=12)
    p = np.random.default_rng(1).uniform(-0.45, 0.45, size=(2000, 3))
    ours = TriangleSurface(knot.vertices, knot.faces).classify(p) > 0
    assert 0.05 < ours.mean() < 0.5
    assert np.array_equal(ours, winding_number(p, knot.vertices[knot.faces]) > 0.5)
    grid = np.stack(np.meshgrid(*[np.linspace(-0.45, 0.45, 10)] * 3, indexing="ij"), -1).reshape(-1, 3)
    on_lines = TriangleSurface(knot.vertices, knot.faces).classify(grid) > 0  # many points per ray
    assert np.array_equal(on_lines, winding_number(grid, knot.vertices[knot.faces]) > 0.5)


def winding_number(points, tris):
    """Generalised winding number (Jacobson et al. 2013) by the solid angle of each triangle
    (Van Oosterom & Strackee 1983); a reference for the ray-parity inside test."""
    a, b, c = (tris[None, :, k] - points[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
    det = np.einsum("pij,pij->pi", a, np.cross(b, c))
    den = la * lb * lc + np.einsum("pij,pij->pi", a, b) * lc + np.einsum("pij,pij->pi", b, c) * la \
        + np.einsum("pij,pij->pi", c, a) * lb
    return np.abs(np.arctan2(det, den).sum(axis=1) / (2 * np.pi))


def distance_to_triangles(points, tris):
    """Per point, the distance to the nearest triangle whose plane it projects inside (inf if
    none): enough to show that points lie on a surface."""
    a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    d = points[:, None] - a[None]
    height = np.einsum("pti,ti->pt", d, n)
    foot = points[:, None] - height[..., None] * n[None]
    inside = np.ones(height.shape, dtype=bool)
    for p, q in ((a, b), (b, c), (c, a)):
        inside &= np.einsum("pti,ti->pt", np.cross(q - p, foot - p[None]), n) >= -1e-12
    return np.where(inside, np.abs(height), np.inf).min(axis=1)


def test_bad_surfaces_are_named():
    trimesh = pytest.importorskip("trimesh")
    ball = trimesh.creation.icosphere(subdivisions=2)
    assert closed_surface_problem(np.zeros((0, 3)), np.zeros((0, 3), int)) == "is empty (no triangles)"
    assert closed_surface_problem(ball.vertices, ball.faces[1:]).startswith("is open: 3 edges")
    extra = np.concatenate([ball.faces, ball.faces[:1]])
    assert closed_surface_problem(ball.vertices, extra).startswith("is not manifold: 3 edges")
    a, b = trimesh.creation.box((1, 1, 1)), trimesh.creation.box((1, 1, 1))
    b.apply_translation((1, 1, 1))
    corner = trimesh.util.concatenate([a, b])
    corner.merge_vertices()
    assert closed_surface_problem(corner.vertices, corner.faces).startswith("is not manifold: 1 vertex")
    b.apply_translation((-0.5, -0.7, -0.8))
    overlap = trimesh.util.concatenate([a, b])
    assert closed_surface_problem(overlap.vertices, overlap.faces).startswith("intersects itself")


def test_nodes_pinched_between_tets_that_share_no_face_are_split():
    """Tets meeting only at a node or an edge get their own copies of it (the exporter needs each
    piece closed over its own vertices); tets sharing a face keep theirs."""
    from fissure.sim.model.mesh import split_pinched_nodes

    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [-1, 0, 0], [0, -1, 0], [0, 0, -1], [1, 1, 1]], float)
    at_node = split_pinched_nodes(X, np.array([[0, 1, 2, 3], [0, 4, 5, 6]]))
    assert at_node[1].tolist() == [[0, 1, 2, 3], [8, 4, 5, 6]] and np.array_equal(at_node[0][8], X[0])
    at_face = split_pinched_nodes(X, np.array([[0, 1, 2, 3], [0, 1, 2, 7]]))
    assert at_face[1].tolist() == [[0, 1, 2, 3], [0, 1, 2, 7]] and len(at_face[0]) == len(X)
    at_edge = split_pinched_nodes(X, np.array([[0, 1, 2, 3], [0, 1, 5, 6]]))
    assert at_edge[1].tolist() == [[0, 1, 2, 3], [8, 9, 5, 6]]


def test_a_wall_one_cell_thick_meshes_without_pinched_nodes():
    """A tube whose wall is about a cell thick (it pinched at cell 0.05 and crashed the export)."""
    from fissure.sim.model.mesh import split_pinched_nodes

    X, T = stuff(SDFImplicit(sdf.Tube(0.1, 0.07, 0.6)), 0.05, seed=0)
    again = split_pinched_nodes(X, T)
    assert len(again[0]) == len(X) and np.array_equal(again[1], T)


def test_tets_held_only_at_a_node_count_as_separate_pieces():
    from fissure.sim.model.mesh import face_connected_pieces

    assert face_connected_pieces(np.array([[0, 1, 2, 3], [0, 1, 2, 7]])) == 1
    assert face_connected_pieces(np.array([[0, 1, 2, 3], [0, 4, 5, 6]])) == 2
    thin = stuff(SDFImplicit(sdf.Tube(0.1, 0.07, 0.6)), 0.05, seed=0)[1]
    whole = stuff(SDFImplicit(sdf.Tube(0.1, 0.07, 0.6)), 0.02, seed=0)[1]
    assert face_connected_pieces(thin) > 10 and face_connected_pieces(whole) == 1  # (fissure run warns)
