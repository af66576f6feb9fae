"""Kinematic colliders (sim.terms.contact.colliders): exact distances of the shapes, a box on an incline slides
or holds as Coulomb says, a fast ball never lets a plate through, a wedge splits a block."""
import numpy as np
import pytest
import taichi as ti

from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.contact.collider_spec import Collider
from fissure.sim.terms.contact.colliders import PENETRATION_LIMIT
from fissure.sim.terms.registry import GroundSettings
from fissure.sim.world import FractureSettings, World

G = 9.81


def _world(mesh, material, colliders, fracture=False, ground=False, **settings):
    defaults = dict(dt=5e-3, gravity=(0.0, -G, 0.0), cg_tol=1e-6, newton_tol=1e-6)
    defaults.update(settings)
    return World(mesh, [material], [], SolverSettings(**defaults), FractureSettings(enabled=fracture),
                 terms={"ground": GroundSettings(enabled=ground), "colliders": tuple(colliders)})


@ti.kernel
def _distance_kernel(col: ti.template(), points: ti.types.ndarray(dtype=ti.math.vec3, ndim=1),
                     out: ti.types.ndarray(dtype=ti.f64, ndim=1), normal: ti.types.ndarray(dtype=ti.math.vec3, ndim=1)):
    for i in range(points.shape[0]):
        d, n = col.distance(0, points[i])
        out[i] = d
        normal[i] = n


def _distances(w, points):
    """Signed distance and normal to collider 0 at each point, from the device's function."""
    points = np.ascontiguousarray(points, dtype=np.float64)
    out, normal = np.zeros(len(points)), np.zeros_like(points)
    _distance_kernel(w.terms["colliders"], points, out, normal)
    return out, normal


@pytest.mark.parametrize("shape, size, inside, outside", [
    ("sphere", (0.1, 0, 0), [(0.0, 0.05, 0.0)], [(0.0, 0.3, 0.0)]),
    ("box", (0.2, 0.1, 0.4), [(0.09, 0.0, 0.0)], [(0.0, 0.0, 0.3)]),
    ("cylinder", (0.1, 0.4, 0), [(0.0, 0.15, 0.05)], [(0.2, 0.0, 0.0)]),
    ("wedge", (0.2, 0.1, 0.04), [(0.0, 0.0, 0.0)], [(0.0, -0.1, 0.0)]),
])
def test_distances_are_exact_and_their_normals_are_their_gradients(shape, size, inside, outside):
    mesh = box_bcc((0.1, 0.1, 0.1), (2.0, 2.0, 2.0), 0.05, 0.0)  # far away: only the function is used
    w = _world(mesh, Material(E=1e6, nu=0.3, density=1e3, strength=1e9),
               [Collider(shape, center=(0.0, 0.0, 0.0), size=size, rotation=(10.0, 20.0, 30.0))])
    try:
        R = w.terms["colliders"].colliders[0].rotation_matrix()
        local = np.array(inside + outside)
        d, _n = _distances(w, local @ R.T)
        assert d[0] < 0 < d[1]
        rng = np.random.default_rng(3)
        p = rng.uniform(-0.3, 0.3, (200, 3))
        d, n = _distances(w, p)
        h = 1e-6
        grad = np.stack([(_distances(w, p + h * e)[0] - _distances(w, p - h * e)[0]) / (2 * h) for e in np.eye(3)], axis=1)
        smooth = np.abs(d) > 1e-3
        assert np.allclose(grad[smooth], n[smooth], atol=1e-5)  # a distance: its gradient is the unit normal
        assert np.allclose(np.linalg.norm(n, axis=1), 1.0)
        if shape == "sphere":
            assert np.allclose(d, np.linalg.norm(p, axis=1) - 0.1)
    finally:
        w.close()


@pytest.mark.parametrize("mu", [0.3, 0.7])
def test_a_box_on_an_incline_slides_or_holds_as_coulomb_says(mu):
    theta = 30.0
    board = Collider("plane", rotation=(0.0, 0.0, theta), friction=mu)
    mesh = box_bcc((0.1, 0.05, 0.1), (0.0, 0.025, 0.0), 0.025, 0.0, seed=0)
    mesh.X = mesh.X @ board.rotation_matrix().T  # resting on the board
    w = _world(mesh, Material(E=1e7, nu=0.3, density=1e3, strength=1e9), [board])
    down = -np.array([np.cos(np.radians(theta)), np.sin(np.radians(theta)), 0.0])
    try:
        speeds = []
        for k in range(60):
            w.step()
            nodes = w.body.nodes_numpy()
            speeds.append(np.average(nodes["v"] @ down, weights=nodes["mass"]))
        moved = np.average((nodes["x"] - mesh.X) @ down, weights=nodes["mass"])
    finally:
        w.close()
    t = np.radians(theta)
    a = G * (np.sin(t) - mu * np.cos(t))
    if a > 0:  # tan 30 = 0.58 > 0.3: it slides at g (sin - mu cos), measured after it has settled
        measured = (speeds[59] - speeds[19]) / (40 * 5e-3)
        assert measured == pytest.approx(a, rel=0.03)
    else:  # 0.7 > tan 30: it holds (static friction creeps at most 1 mm/s)
        assert abs(moved) < 1e-3 and abs(speeds[-1]) < 1e-3


@pytest.mark.slow
def test_a_fast_ball_never_lets_a_plate_through():
    """10 m/s, 5 cm a step against a plate one 2.5 cm cell thick: the collider's motion is cut
    into sub-steps and every line-search step is checked, so no node is ever past the ball."""
    mesh = box_bcc((0.3, 0.025, 0.3), (0.0, 0.0, 0.0), 0.025, 0.0, seed=0)
    ball = Collider("sphere", center=(0.0, 0.08, 0.0), size=(0.04, 0, 0), velocity=(0.0, -10.0, 0.0))
    w = _world(mesh, Material(E=1e6, nu=0.3, density=1e3, strength=1e9), [ball], gravity=(0.0, 0.0, 0.0))
    try:
        limit = PENETRATION_LIMIT * w.mean_edge_length
        for _ in range(12):
            w.step()
            x = w.body.nodes_numpy()["x"]
            c = ball.center_at(w.time)
            assert (np.linalg.norm(x - c, axis=1) - 0.04).min() > -limit
        assert x[:, 1].max() < c[1] - 0.04  # the plate ends up ahead of the ball, all of it
    finally:
        w.close()


@pytest.mark.slow
def test_a_wedge_splits_a_block():
    mesh = box_bcc((0.2, 0.1, 0.1), (0.0, 0.05, 0.0), 0.025, 0.15, seed=0)
    wedge = Collider("wedge", center=(0.0, 0.14, 0.0), size=(0.16, 0.06, 0.04), rotation=(0.0, 90.0, 0.0),
                     velocity=(0.0, -0.5, 0.0), friction=0.2)  # its edge along z, over the middle
    # the scenes' tolerances: while the wedge grinds into the split, friction on its flanks keeps
    # Newton from a tighter one (then every step is redone in parts, 1.5 s a step)
    w = _world(mesh, Material(E=1e7, nu=0.3, density=1e3, strength=3e5, weibull_shape=6), [wedge], fracture=True,
               dt=2e-3, ground=True, newton_tol=1e-3, cg_tol=1e-4)
    try:
        # split by step 99 into halves of 706 and 619 tets (by step 89 into 1,096 and 735 before the
        # Cholesky block inverse changed the numerics)
        for _ in range(100):
            w.step()
        state = w.frame_state()
    finally:
        w.close()
    sizes = np.bincount(state.tet_fragment)
    big = np.argsort(sizes)[::-1][:2]
    assert sizes[big].sum() > 0.6 * mesh.n_tets
    centre_x = [mesh.centroids()[state.tet_fragment == f, 0].mean() for f in big]
    assert min(centre_x) < -0.02 and max(centre_x) > 0.02  # one half on each side of the edge
