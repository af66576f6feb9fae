"""The two-level preconditioner of the Newton-PCG solve (sim.precond, sim.aggregates): its
block-Jacobi part is the diagonal of H, M^-1 is symmetric positive definite, the coarse correction
is exact on the coarse space, aggregates never span fragments and follow node splitting, PCG with
it needs several times fewer iterations than block Jacobi on a thin slab, results are
bit-identical run to run, and the inexact Newton solve lands where a tight solve does."""
import numpy as np
from simkit import fixed_end, world

from fissure.sim.model.body import FREE
from fissure.sim.model.graph import component_labels
from fissure.sim.model.material import Material
from fissure.sim.model.mesh import box_bcc, merge
from fissure.sim.solver import SolverSettings
from fissure.sim.solver.aggregates import aggregate_grid, coarse_layout, node_aggregates
from fissure.sim.terms.registry import GroundSettings
from fissure.sim.world import Constraint, FractureSettings, World

SLAB = Material(E=1e8, nu=0.45, density=1e3, strength=1e12)  # the slab scene's material


def _first_newton_system(w, seed=0, scale=0.02):
    """Predict, perturb the free nodes, assemble and refresh the coarse matrix (f64 session)."""
    s = w.solver
    n = w.n_nodes
    s.begin_step(0.0)
    nodes = w.body.nodes_numpy()
    free = nodes["bc"] == FREE
    rng = np.random.default_rng(seed)
    x = nodes["x"] + np.where(free[:, None], scale * w.mean_edge_length * rng.normal(size=(n, 3)), 0.0)
    w.body.set_positions(x)
    s.coarse.rebuild()
    s.prepare_solve(refresh=True)
    return free


def _random_free(w, free, rng):
    v = rng.normal(size=(w.n_nodes, 3))
    v[~free] = 0.0
    return v


def _hessian(w, v):
    return w.solver.hessian_product(v)


def _precondition(w, r, smooth=1.0):
    return w.solver.precondition(r, smooth)


def _prolong(w, y):
    return w.solver.prolong(y)


def _two_fragments_world():
    """A hinged bar and a loose block (two coarse components) of the slab material."""
    bar = box_bcc((0.4, 0.1, 0.1), (0.0, 0.0, 0.0), 0.05, 0.15, seed=0)
    block = box_bcc((0.15, 0.1, 0.1), (0.0, 0.3, 0.0), 0.05, 0.15, seed=1)
    mesh = merge([bar, block])
    hinge = Constraint("fixed", (-1.0, -1.0, -1.0), (-0.2 + 1e-6, 0.06, 1.0))
    settings = SolverSettings(gravity=(0.0, -9.81, 0.0))
    return World(mesh, [SLAB], [hinge], settings, FractureSettings(enabled=False),
                 terms={"ground": GroundSettings(enabled=False)})


def test_block_jacobi_blocks_are_the_diagonal_blocks_of_the_hessian():
    size = (0.4, 0.1, 0.1)
    with world(size, constraints=[fixed_end(size)]) as w:
        free = _first_newton_system(w, scale=0.05)
        n = w.n_nodes
        Pinv = w.solver.system.block_inv.to_numpy()[:n]
        worst = 0.0
        for i in np.flatnonzero(free)[::4]:
            block = np.stack([_hessian(w, np.eye(3 * n)[3 * i + c].reshape(n, 3))[i] for c in range(3)], axis=1)
            worst = max(worst, np.abs(Pinv[i] @ block - np.eye(3)).max())
        assert worst < 1e-10
        assert np.abs(Pinv[~free]).max() == 0.0


def test_preconditioner_is_symmetric_positive_definite():
    w = _two_fragments_world()
    try:
        free = _first_newton_system(w)
        lay = w.solver.pre.layout
        assert len(np.unique(lay.comp_first)) >= 2  # bar and block are separate coarse components
        rng = np.random.default_rng(1)
        for _ in range(4):
            u, v = _random_free(w, free, rng), _random_free(w, free, rng)
            Mu, Mv = _precondition(w, u), _precondition(w, v)
            scale = np.linalg.norm(u) * np.linalg.norm(Mv) + np.linalg.norm(v) * np.linalg.norm(Mu)
            assert abs(np.sum(u * Mv) - np.sum(v * Mu)) < 1e-13 * scale
            assert np.sum(u * Mu) > 0 and np.sum(v * Mv) > 0
            coarse = _precondition(w, u, smooth=0.0)
            assert np.sum(u * coarse) >= -1e-12 * np.sum(u * Mu)  # P A_c^-1 P^T is PSD
        assert np.abs(_precondition(w, _random_free(w, free, rng))[~free]).max() == 0.0
    finally:
        w.close()


def test_coarse_correction_is_exact_on_the_coarse_space():
    w = _two_fragments_world()
    try:
        _first_newton_system(w)
        lay = w.solver.pre.layout
        rng = np.random.default_rng(2)
        y = rng.normal(size=lay.coarse_dim)
        Py = _prolong(w, y)
        assert np.abs(Py).max() > 0.1
        back = _precondition(w, _hessian(w, Py), smooth=0.0)  # P A_c^-1 P^T H P y
        assert np.abs(back - Py).max() < 1e-9 * np.abs(Py).max()
        # the modes of each aggregate are orthonormal (or dropped): P^T P is a 0/1 diagonal
        P = np.stack([_prolong(w, np.eye(lay.coarse_dim)[j]).reshape(-1) for j in range(lay.coarse_dim)], axis=1)
        G = P.T @ P
        assert np.allclose(G, np.diag(np.round(np.diag(G))), atol=1e-12)
        assert np.allclose(w.solver.pre.coarse_matrix(), P.T @ np.stack(
            [_hessian(w, P[:, j].reshape(-1, 3)).reshape(-1) for j in range(lay.coarse_dim)], axis=1), rtol=0,
            atol=1e-9 * np.abs(w.solver.pre.coarse_matrix()).max())
    finally:
        w.close()


def test_aggregates_never_span_separate_pieces():
    # two tets side by side that share no node, inside one grid cube, plus a third touching the first
    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [2, 0, 0], [3, 0, 0], [2, 1, 0], [2, 0, 1],
                  [1, 1, 1]], dtype=float) * 0.1
    T = np.array([[0, 1, 2, 3], [4, 5, 6, 7], [1, 2, 3, 8]])
    one_cube = (X.min(axis=0), np.full(3, 1.0), np.ones(3, dtype=np.int64))
    labels = node_aggregates(X, T, *one_cube, small_fragment=0)
    assert len(np.unique(labels)) == 2
    assert len(np.unique(labels[[0, 1, 2, 3, 8]])) == 1 and labels[4] != labels[0]
    # a weak (damaged) tet does not join nodes
    weak_split = node_aggregates(X, T, *one_cube, strong=np.array([True, True, False]), small_fragment=0)
    assert weak_split[8] != weak_split[0]
    # a small fragment is one aggregate even where grid cubes or weak tets cut through it
    tiny_cubes = (X.min(axis=0), np.full(3, 0.05), np.full(3, 7, dtype=np.int64))
    assert len(np.unique(node_aggregates(X, T, *tiny_cubes, small_fragment=0))) > 2
    whole = node_aggregates(X, T, *tiny_cubes, strong=np.array([True, True, False]), small_fragment=5)
    assert np.array_equal(whole, [0, 0, 0, 0, 4, 4, 4, 4, 0])
    layout = coarse_layout(labels, T, np.ones(len(X), dtype=bool))
    assert len(np.unique(layout.comp_first)) == 2  # two coarse components: A_c is block diagonal
    assert np.array_equal(component_labels(4, np.array([0, 2]), np.array([1, 3])), [0, 0, 2, 2])


def test_aggregate_grid_targets_a_count_but_keeps_a_minimum_size():
    rest = np.random.default_rng(0).uniform(size=(500, 3)) * [1.0, 0.125, 0.5]
    extent = rest.max(axis=0) - rest.min(axis=0)
    _, cube, counts = aggregate_grid(rest, 0.02, 128)
    assert 64 <= np.prod(counts) <= 256 and np.allclose(cube * counts, extent)
    _, cube, counts = aggregate_grid(rest, 0.1, 128)  # coarse mesh: cubes of about >= 2.2 edge lengths
    assert np.all(cube >= np.minimum(0.6 * 0.22, extent)) and np.prod(counts) < 32


def test_aggregates_follow_node_splitting():
    size = (0.2, 0.1, 0.1)
    glassy = Material(E=1e6, nu=0.3, density=1e3, strength=1e9)
    with world(size, material=glassy, fracture=True) as w:
        w.step()
        n0 = w.n_nodes
        faces = np.flatnonzero((w.graph.face_tets[:, 1] >= 0))[:40]
        broken = np.zeros(w.graph.n_edges, dtype=np.int32)
        broken[np.unique(w.graph.face_edges[faces])] = 1
        w.fracture.state.from_numpy(np.pad(broken, (0, w.fracture.edge_capacity - len(broken))))
        w.separate_faces()
        assert w.n_nodes > n0
        w.step()
        lay = w.solver.pre.layout
        assert len(lay.node_aggregate) == w.n_nodes
        T = w.body.tets_numpy()
        pieces = component_labels(w.n_nodes, np.repeat(T[:, 0], 3), T[:, 1:].reshape(-1))
        for G in range(lay.n_aggregates):  # an aggregate lies inside one connected piece
            assert len(np.unique(pieces[lay.node_aggregate == G])) == 1


def test_two_level_pcg_needs_far_fewer_iterations_than_block_jacobi_on_a_thin_slab():
    size = (0.8, 0.05, 0.3)  # one cell thick: bending is the slow mode
    iters = {}
    for name in ("block_jacobi", "two_level"):
        with world(size, cell=0.05, material=SLAB, constraints=[fixed_end(size)], gravity=(0.0, -9.81, 0.0),
                   preconditioner=name, forcing="fixed", cg_tol=1e-6, newton_max_iters=1, cg_check_every=1) as w:
            assert w.body.n_tets <= 2048  # stays in a device bundle the other tests compiled
            iters[name] = w.step().cg_iters
    assert iters["two_level"] * 4 < iters["block_jacobi"], iters


def _run(steps, **settings):
    size = (0.4, 0.1, 0.1)
    with world(size, material=SLAB, constraints=[fixed_end(size)], gravity=(0.0, -9.81, 0.0),
               **settings) as w:
        w.body.set_velocities(np.where((w.body.nodes_numpy()["bc"] == FREE)[:, None], [0.0, 0.0, 0.5], 0.0))
        for _ in range(steps):
            w.step()
        return w.body.nodes_numpy()["x"], w.solver.total_cg_iters, w.mean_edge_length


def test_solves_are_bit_identical_run_to_run():
    a, _, _ = _run(3)
    b, _, _ = _run(3)
    assert a.tobytes() == b.tobytes()


def test_inexact_newton_lands_where_a_tight_solve_does():
    tight, cg_tight, h = _run(6, forcing="fixed", cg_tol=1e-9, newton_tol=1e-8, newton_max_iters=20)
    fast, cg_fast, _ = _run(6, cg_tol=1e-4, newton_tol=1e-3)
    assert cg_fast < cg_tight
    assert np.abs(fast - tight).max() < 1e-3 * h  # the Newton tolerance of the scene


def test_a_finer_mesh_gets_more_aggregates_one_per_so_many_free_nodes():
    size = (0.4, 0.1, 0.1)
    counts = {}
    for per in (10, 10**6):  # a large count per aggregate leaves the floor, coarse_aggregates
        with world(size, cell=0.025, material=SLAB, constraints=[fixed_end(size)], gravity=(0.0, -9.81, 0.0),
                   coarse_aggregates=4, coarse_nodes_per_aggregate=per) as w:
            free = int((w.body.nodes_numpy()["bc"] == FREE).sum())
            assert w.solver.coarse.target_aggregates == max(4, free // per)
            w.step()
            counts[per] = w.solver.pre.layout.n_aggregates
    assert counts[10] > 2 * counts[10**6], counts
