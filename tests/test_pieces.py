"""Contact between pieces (sim.terms.contact.pieces): the pair term's gradient and Hessian by finite
differences, two boxes dropped on each other come to rest stacked without a vertex of one ever
inside the other, and runs with contact are bit-for-bit repeatable (from a checkpoint too)."""
import numpy as np
from simkit import NO_GROUND

from fissure.sim.model.material import Material
from fissure.sim.model.mesh import TetMesh, box_bcc, merge
from fissure.sim.solver import SolverSettings
from fissure.sim.solver.aggregates import MODES
from fissure.sim.terms.registry import GroundSettings, PieceContactSettings
from fissure.sim.world import FractureSettings, World

JELLY = Material(E=1e6, nu=0.3, density=1e3, strength=1e12)


def _stack(top_y, cell=0.033, ground=True, **settings):
    """A 0.2 m box on the ground and a 0.1 m box above it, off-centre; two pieces from the start."""
    bottom = box_bcc((0.2, 0.1, 0.2), (0.0, 0.05, 0.0), cell, 0.15, seed=0)
    top = box_bcc((0.1, 0.1, 0.1), (0.02, top_y, 0.0), cell, 0.15, seed=1)
    defaults = dict(dt=5e-3, gravity=(0.0, -9.81, 0.0), cg_tol=1e-6, newton_tol=1e-6, newton_max_iters=20)
    defaults.update(settings)
    terms = {"ground": GroundSettings(enabled=ground, friction=0.5), "pieces": PieceContactSettings(pieces=True, friction=0.5)}
    w = World(merge([bottom, top]), [JELLY], [], SolverSettings(**defaults), FractureSettings(enabled=False),
              terms=terms)
    return w, bottom.n_vertices


def _winding_numbers(points, x, triangles):
    """Generalised winding number of each point w.r.t. a closed triangle surface (1 inside, 0
    outside; Jacobson et al. 2013, by the solid angle of each triangle, Van Oosterom & Strackee)."""
    a, b, c = (x[triangles[:, k]][None] - points[:, None] for k in range(3))
    la, lb, lc = (np.linalg.norm(v, axis=2) for v in (a, b, c))
    det = np.einsum("pkd,pkd->pk", a, np.cross(b, c))
    dots = (la * lb * lc + np.einsum("pkd,pkd->pk", a, b) * lc + np.einsum("pkd,pkd->pk", b, c) * la
            + np.einsum("pkd,pkd->pk", c, a) * lb)
    return (2.0 * np.arctan2(det, dots)).sum(axis=1) / (4.0 * np.pi)


def test_the_pair_terms_gradient_and_hessian_by_finite_differences():
    w, n_bottom = _stack(0.152, cell=0.05, gravity=(0.0, 0.0, 0.0), ground=False)
    try:
        s = w.solver
        s.begin_step(0.0)
        assert s.term("pieces").count[None] > 10
        rng = np.random.default_rng(0)
        x = w.body.x.to_numpy()[: w.n_nodes].astype(np.float64)
        x[n_bottom:] += 1e-3 * rng.normal(size=x[n_bottom:].shape)  # overlaps and slips past the static regime
        w.body.set_positions(x)
        s.exact_hessian(True)
        g = s.gradient()
        v = rng.normal(size=x.shape)
        Hv = s.hessian_product(v)
        eps = 1e-7
        w.body.set_positions(x + eps * v)
        e_plus, g_plus = s.energy(), s.gradient()
        w.body.set_positions(x - eps * v)
        e_minus, g_minus = s.energy(), s.gradient()
        assert abs((e_plus - e_minus) / (2 * eps) - (g * v).sum()) < 1e-6 * abs((g * v).sum())
        fd = (g_plus - g_minus) / (2 * eps)
        assert np.linalg.norm(fd - Hv) < 1e-6 * np.linalg.norm(fd)
        s.exact_hessian(False)
    finally:
        w.close()


def test_the_coarse_matrix_couples_pieces_in_contact_exactly():
    """A_c = P^T H P with the pairs' Hessians too: the two boxes pressed together are one coarse
    component (without the pairs' blocks the coarse space would let one fall through the other)."""
    w, n_bottom = _stack(0.152, cell=0.05, gravity=(0.0, 0.0, 0.0), ground=False)
    try:
        s = w.solver
        s.begin_step(0.0)
        x = w.body.x.to_numpy()[: w.n_nodes].astype(np.float64)
        x[n_bottom:, 1] -= 0.004  # every pair of the touching faces active
        w.body.set_positions(x)
        s.prepare_solve(refresh=True)
        lay = s.pre.layout
        assert s.term("pieces").count[None] > 10 and s.coarse._coupled == s.term("pieces").count[None]
        assert len(np.unique(lay.comp_first)) == 1
        P = np.stack([s.prolong(e).reshape(-1) for e in np.eye(lay.coarse_dim)], axis=1)
        HP = np.stack([s.hessian_product(P[:, j].reshape(-1, 3)).reshape(-1) for j in range(lay.coarse_dim)], axis=1)
        A = s.pre.coarse_matrix()
        assert np.abs(A - P.T @ HP).max() < 1e-9 * np.abs(A).max()
        top = slice(MODES * lay.node_aggregate[n_bottom:].min(), None)  # the top box's modes
        bottom = slice(0, top.start)
        assert np.abs(A[bottom, top]).max() > 1e-3 * np.abs(A).max()  # the pairs couple them
    finally:
        w.close()


def test_two_boxes_dropped_on_each_other_come_to_rest_stacked_never_inside_each_other():
    w, nb = _stack(0.165)
    try:
        from fissure.sim.fracture import topology

        T = w.body.tets_numpy()
        surf = topology.surface(w.graph, T, w.face_separated)
        bottom_tri = surf.triangles[np.all(surf.triangles < nb, axis=1)]
        top_tri = surf.triangles[np.all(surf.triangles >= nb, axis=1)]
        deepest = 0.0
        for _ in range(70):
            w.step()
            x = w.body.x.to_numpy()[: w.n_nodes].astype(np.float64)
            deepest = max(deepest, _winding_numbers(x[nb:], x, bottom_tri).max(), _winding_numbers(x[:nb], x, top_tri).max())
        v = w.body.v.to_numpy()[: w.n_nodes]
        gap = x[nb:, 1].min() - x[:nb, 1].max()
    finally:
        w.close()
    assert deepest < 0.5  # no vertex of one box was ever inside the other
    assert 0.0 < gap < 0.2 * w.mean_edge_length  # it rests on the other, a contact thickness off
    assert np.linalg.norm(v[nb:].mean(axis=0)) < 0.01 and np.abs(v).max() < 0.05  # at rest
    assert abs(x[nb:, 0].mean() - 0.02) < 0.01 and abs(x[nb:, 2].mean()) < 0.01  # where it fell (creeping < 1 cm)


def test_runs_with_contact_between_pieces_repeat_bit_for_bit_also_from_a_checkpoint():
    from fissure.sim.world.checkpoint import restore_world, world_state

    def run(steps, start=None):
        w, _nb = _stack(0.152, cell=0.05)
        try:
            if start is not None:
                restore_world(w, start)
            for _ in range(steps):
                w.step()
            assert w.terms["pieces"].count[None] > 10
            return world_state(w)
        finally:
            w.close()

    straight = run(8)
    resumed = run(4, start=run(4))
    assert all(straight[k].tobytes() == resumed[k].tobytes() for k in straight)


def _loaded(pieces) -> dict:
    """PieceContact's pairs as loaded: per-pair fields, the node->slot CSR and the host stencils."""
    p = pieces.count[None]
    out = {name: getattr(pieces, name).to_numpy()[:p]
           for name in ("stencil", "weight", "normal", "stiffness", "pair_thickness", "friction_weight")}
    out["node_offsets"] = pieces.node_offsets.to_numpy()
    out["node_slots"] = pieces.node_slots.to_numpy()[: out["node_offsets"][-1]]
    out["stencils"] = pieces.stencils.copy()
    return out


def test_the_device_pair_search_loads_what_the_host_search_loads_and_repeats_bit_for_bit():
    """PieceContact.find (sim.collision.pair_search) against find_on_host (sim.collision.host_pairs.find_pairs,
    then load) on the falling box: the same pairs, terms and node->slot lists bit for bit (f64),
    and again the same bit for bit."""
    from fissure.sim.collision.host_pairs import find_pairs
    from fissure.sim.model.body import FREE, leading
    from fissure.sim.terms.contact.pieces import SEARCH_RADIUS

    w, _nb = _stack(0.152, cell=0.05)
    try:
        s, pieces, body = w.solver, w.terms["pieces"], w.body
        for _ in range(4):
            s.begin_step(w.time)  # the prediction, then find
            device = _loaded(pieces)
            pairs = pieces.search.pairs()
            x0, x = leading(body.x_prev, body.n_nodes), leading(body.x, body.n_nodes)
            free = leading(body.bc, body.n_nodes) == FREE
            radius = SEARCH_RADIUS * w.mean_edge_length + 2.0 * np.linalg.norm(x - x0, axis=1)[free].max()
            assert pieces.search.radius[None] == radius
            surf = pieces.surface
            expected = find_pairs(x0, surf.triangles, surf.triangle_piece, surf.node_piece, radius, w.mean_edge_length)
            assert np.array_equal(pairs.node, expected.node) and np.array_equal(pairs.triangle, expected.triangle)
            assert np.array_equal(pairs.bary, expected.bary) and np.array_equal(pairs.distance, expected.distance)

            assert pieces.find_on_host(surf) == len(device["stencil"]) > 10
            host = _loaded(pieces)
            assert all(np.array_equal(device[k], host[k]) for k in device)

            assert pieces.find(surf) == len(device["stencil"])
            again = _loaded(pieces)
            assert all(again[k].tobytes() == device[k].tobytes() for k in device)
            w.step()
    finally:
        w.close()


def _kuhn_box(size, cell) -> "TetMesh":
    """A box of cubes, each cut into the six tets about its main diagonal (Kuhn): the grid's
    planes are planes of faces, so a slit can be cut along one."""
    from itertools import permutations

    from fissure.sim.model.mesh import TetMesh

    n = np.rint(np.asarray(size) / cell).astype(int)
    axes = [np.linspace(-s / 2, s / 2, k + 1) for s, k in zip(size, n)]
    X = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
    index = np.arange(len(X)).reshape(n + 1)
    corner = np.stack(np.meshgrid(*(np.arange(k) for k in n), indexing="ij"), axis=-1).reshape(-1, 3)
    tets = []
    for order in permutations(range(3)):
        path = [corner.copy()]
        for axis in order:
            step = path[-1].copy()
            step[:, axis] += 1
            path.append(step)
        tets.append(np.stack([index[tuple(p.T)] for p in path], axis=1))
    T = np.concatenate(tets).astype(np.int32)
    a, b, c, d = (X[T[:, k]] for k in range(4))
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), d - a) < 0
    T[flip, 2], T[flip, 3] = T[flip, 3], T[flip, 2].copy()
    return TetMesh(X, T, np.zeros(len(T), np.int32))


def _slit_bar(piece_contact: bool) -> float:
    """A bar slit across its upper 60% (faces in the plane x = 0 cut: one piece, a crack in it),
    its -x end held, its +x end pushed 0.02 m (an element) towards it in 30 steps; returns the
    worst overlap of the crack's flanks (how far a node of the +x flank has passed its twin on
    the -x flank along x) in elements. With contact, the device pairs are checked against the
    host reference on the way."""
    from fissure.sim.model.body import leading
    from fissure.sim.world import Constraint

    cell, speed, steps = 0.02, 0.02 / 0.03, 30
    mesh = _kuhn_box((0.28, 0.1, 0.1), cell)
    held = [Constraint("fixed", (-0.15, -1.0, -1.0), (-0.135, 1.0, 1.0)),
            Constraint("kinematic", (0.135, -1.0, -1.0), (0.15, 1.0, 1.0), velocity=(-speed, 0.0, 0.0), until=0.03)]
    settings = SolverSettings(dt=1e-3, gravity=(0.0, 0.0, 0.0), cg_tol=1e-6, newton_tol=1e-6,
                              newton_max_iters=20)
    w = World(mesh, [JELLY], held, settings, FractureSettings(enabled=False),
              terms={"ground": NO_GROUND, "pieces": PieceContactSettings(pieces=piece_contact, across_cracks=piece_contact)})
    try:
        X, edges = mesh.X, w.graph.edges
        in_slit = (np.abs(X[:, 0]) < 1e-9) & (X[:, 1] > -0.021)
        w.cut(in_slit[edges].all(axis=1))
        T = w.body.tets_numpy()
        site = np.zeros(w.body.n_nodes, np.int64)
        site[T.reshape(-1)] = mesh.T.reshape(-1)
        side = np.zeros((2, w.body.n_nodes), bool)  # a node of a -x tet, of a +x tet
        for k, tets in enumerate((mesh.centroids()[:, 0] < 0, mesh.centroids()[:, 0] > 0)):
            side[k, T[tets].reshape(-1)] = True
        left = np.flatnonzero(side[0] & ~side[1] & in_slit[site])  # (the slit's front stays whole)
        right = np.flatnonzero(side[1] & ~side[0] & in_slit[site])
        order = np.argsort(site[right])
        twin = right[order][np.searchsorted(site[right][order], site[left])]
        assert np.array_equal(site[twin], site[left]) and len(left) == 18  # the slit's nodes are split in two
        worst = 0.0
        for k in range(steps):
            if piece_contact and k in (0, 15):
                _check_device_pairs_against_host(w)
            w.step()
            x = leading(w.body.x, w.body.n_nodes)
            worst = max(worst, float((x[left, 0] - x[twin, 0]).max()) / cell)
        if piece_contact:
            assert w.terms["pieces"].count[None] >= 18
        return worst
    finally:
        w.close()


def _check_device_pairs_against_host(w) -> None:
    s, pieces = w.solver, w.terms["pieces"]
    s.begin_step(w.time)
    device = _loaded(pieces)
    assert pieces.find_on_host(pieces.surface) == len(device["stencil"]) > 0
    host = _loaded(pieces)
    assert all(np.array_equal(device[k], host[k]) for k in device)
    pieces.find(pieces.surface)


def test_the_flanks_of_a_crack_inside_one_piece_do_not_pass_each_other():
    """Self-contact: pushed together, the two faces of a slit that leaves its bar in one piece
    stay apart (a node meets its twin's crack 1-ring); without contact they pass each other by
    most of the push."""
    assert _slit_bar(piece_contact=True) < 0.06  # 0.033 when written
    assert _slit_bar(piece_contact=False) > 0.5  # 1.11


def test_a_node_across_a_fresh_cut_meets_the_face_across_from_it_not_a_tied_side_face():
    """A bar cut clean through at x = 0 (two pieces): every node of the cut sits on its twin, at
    distance 0 from every triangle of the twin's 1-ring, which holds faces of the bar's sides too
    (the lowest id among them often one). Each node meets a crack face across from it, so its
    pair's normal is +-x; and the device's terms are the host's."""
    from fissure.sim.world import Constraint

    mesh = _kuhn_box((0.12, 0.06, 0.06), 0.02)
    settings = SolverSettings(dt=1e-3, gravity=(0.0, 0.0, 0.0), cg_tol=1e-6, newton_tol=1e-6)
    held = [Constraint("fixed", (-0.07, -1.0, -1.0), (-0.055, 1.0, 1.0))]
    w = World(mesh, [JELLY], held, settings, FractureSettings(enabled=False),
              terms={"ground": NO_GROUND, "pieces": PieceContactSettings(pieces=True)})
    try:
        X, edges = mesh.X, w.graph.edges
        w.cut((np.abs(X[:, 0]) < 1e-9)[edges].all(axis=1))
        _check_device_pairs_against_host(w)
        pieces, surf = w.terms["pieces"], w.terms["pieces"].surface
        loaded = _loaded(pieces)
        stencil, weight, normal = loaded["stencil"], loaded["weight"], loaded["normal"]
        rest = w.body.rest.to_numpy()[: w.body.n_nodes]
        on_cut = np.flatnonzero(np.abs(rest[stencil[:, 0], 0]) < 1e-9)
        twin = stencil[on_cut, 1 + np.argmin(weight[on_cut, 1:], axis=1)]  # the corner at the closest point
        assert len(on_cut) == 32 and np.array_equal(rest[twin], rest[stencil[on_cut, 0]])  # 4 x 4 sites, split in two
        minus_x = surf.node_piece[stencil[on_cut, 0]] == surf.node_piece[np.argmin(rest[:, 0])]
        assert np.array_equal(normal[on_cut], np.where(minus_x, -1.0, 1.0)[:, None] * np.array([[1.0, 0.0, 0.0]]))
        lowest = np.array([np.flatnonzero((surf.triangles == j).any(axis=1)).min() for j in twin])
        assert (~surf.triangle_crack[lowest]).sum() >= 8  # the lowest id of the 1-ring: a side face
    finally:
        w.close()


def test_a_node_that_only_limp_tets_hold_gets_no_elastic_floor_across_a_crack():
    """Within one piece (self-contact), a pair whose node only limp tets hold (degradation 0)
    gets the inertia's penalty alone, GROUND_PENALTY m / dt^2, not the elastic floor E h that flung
    such nodes at 1,000 m/s; the others keep it; device and host agree bit for bit."""
    from fissure.sim.terms.contact.penalty import GROUND_PENALTY
    from fissure.sim.world import Constraint

    mesh = _kuhn_box((0.12, 0.06, 0.06), 0.02)
    settings = SolverSettings(dt=5e-3, gravity=(0.0, 0.0, 0.0), cg_tol=1e-6, newton_tol=1e-6)
    held = [Constraint("fixed", (-0.07, -1.0, -1.0), (-0.055, 1.0, 1.0))]
    stiff = Material(E=1e8, nu=0.3, density=1e3, strength=1e12)  # the elastic floor binds: E h >> m / dt^2
    w = World(mesh, [stiff], held, settings, FractureSettings(enabled=False),
              terms={"ground": NO_GROUND, "pieces": PieceContactSettings(pieces=True, across_cracks=True)})
    try:
        X, edges = mesh.X, w.graph.edges
        w.cut(((np.abs(X[:, 0]) < 1e-9) & (X[:, 1] > -0.011))[edges].all(axis=1))  # a slit: one piece
        T = w.body.tets_numpy()
        w.solver.begin_step(w.time)
        stencil = w.terms["pieces"].stencils
        node = int(stencil[0, 0])
        degradation = w.body.degradation.to_numpy()
        degradation[np.flatnonzero((T == node).any(axis=1))] = 0.0
        w.body.degradation.from_numpy(degradation)
        _check_device_pairs_against_host(w)
        loaded = _loaded(w.terms["pieces"])
        mass = w.body.mass.to_numpy()
        limp = loaded["stencil"][:, 0] == node
        assert limp.sum() == 1 and len(limp) > 4
        assert loaded["stiffness"][limp][0] == GROUND_PENALTY * mass[node] / settings.dt**2
        assert np.all(loaded["stiffness"][~limp] >= w.terms["pieces"].elastic_penalty)
        assert w.terms["pieces"].elastic_penalty > 100 * loaded["stiffness"][limp][0]
    finally:
        w.close()
