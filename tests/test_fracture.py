"""Edge fracture and crack topology: where a bar breaks, degradation (Mandal et al. 2022 eq. 18), face
separation, node splitting (no mass, momentum or tet lost), fragments and crack surfaces."""
import dataclasses

import numpy as np
import pytest
from simkit import fixed_end, pulled_end, world

from fissure.sim.fracture import topology
from fissure.sim.model.material import Material
from fissure.sim.model.mesh import validate_tets
from fissure.sim.solver import SolverSettings
from fissure.sim.terms.registry import GroundSettings
from fissure.sim.world import FractureSettings, World

GLASSY = Material(E=1e6, nu=0.3, density=1e3, strength=1e9, weibull_shape=8.0)
CRUMBLY = dataclasses.replace(GLASSY, debris=1.0)  # crumbs of one or two tets may come loose


def _midpoints(w):
    return 0.5 * (w.mesh.X[w.graph.edges[:, 0]] + w.mesh.X[w.graph.edges[:, 1]])


def test_bar_in_tension_breaks_first_where_it_is_weakest():
    size = (0.4, 0.1, 0.1)
    cons = [fixed_end(size), pulled_end(size, (0.2, 0.0, 0.0))]
    with world(size, material=GLASSY, constraints=cons, fracture=True, cg_tol=1e-6, newton_tol=1e-6) as w:
        mid = _midpoints(w)
        weak = np.abs(mid[:, 0] - 0.06) < 0.03
        strength = np.where(weak, 2.5e4, 5e4)
        w.fracture.load(w.graph, strength)
        for _ in range(60):
            w.step()
            if w.broken_edges:
                break
        broken = w.fracture.broken_mask()
        assert broken.any(), "the bar never broke"
        assert np.all(weak[broken]), f"first breaks outside the weak band at x = {mid[broken & ~weak, 0]}"
        stress = w.fracture.edge_stress()
        assert np.all(stress[broken] > strength[broken]) and np.all(stress[~broken] <= strength[~broken])
        for _ in range(100):  # keep pulling until the bar is in two big pieces
            w.step()
            sizes = np.bincount(w.frame_state().tet_fragment)
            if len(sizes) > 1 and np.sort(sizes)[-2] > 0.2 * w.mesh.n_tets:
                break
        state = w.frame_state()
        sizes = np.bincount(state.tet_fragment)
        big = np.argsort(sizes)[-2:]
        assert sizes[big[0]] > 0.2 * w.mesh.n_tets, "the bar did not come apart"
        centroid_x = w.mesh.X[w.mesh.T].mean(axis=1)[:, 0]
        left, right = (big if centroid_x[state.tet_fragment == big[0]].mean() < 0 else big[::-1])
        crack_x = w.mesh.X[w.graph.faces[w.face_separated]].mean(axis=1)[:, 0]
        assert np.all(np.abs(crack_x - 0.06) < 0.06), "the crack is not in the weak band"
        assert centroid_x[state.tet_fragment == left].max() < 0.12
        assert centroid_x[state.tet_fragment == right].min() > 0.0


def test_degradation_is_the_intact_share_of_edge_stress_and_never_grows():
    size = (0.2, 0.1, 0.1)
    with world(size, material=GLASSY, fracture=True) as w:
        F = np.diag([1.05, 0.98, 1.02]) + 0.01
        w.body.set_positions(w.mesh.X @ F.T)
        m = w.body.n_tets
        w.fracture.compute_stress(m, w.fracture.n_edges)
        slot = w.fracture.slot_stress.to_numpy()[: 6 * m].reshape(m, 6)
        rng = np.random.default_rng(0)
        first = rng.random(w.graph.n_edges) < 0.15
        w.fracture.set_broken(first)
        w.fracture.degrade(m)
        f1 = w.body.degradation_numpy()
        broken = first[w.graph.tet_edges]
        expected = np.where(broken.any(axis=1), np.sum(np.abs(slot) * ~broken, axis=1) / np.sum(np.abs(slot), axis=1), 1.0)
        assert np.allclose(f1, expected, rtol=1e-12)
        assert (f1 < 1).sum() > 10 and f1.min() >= 0
        # unload the mesh: the intact share of a (different) stress state must not raise f back
        w.body.set_positions(w.mesh.X @ np.diag([0.99, 1.06, 1.0]).T)
        w.fracture.compute_stress(m, w.fracture.n_edges)
        more = first | (rng.random(w.graph.n_edges) < 0.05)
        w.fracture.break_overloaded(w.fracture.n_edges)  # retires the first batch to BROKEN
        w.fracture.set_broken(more)
        w.fracture.degrade(m)
        f2 = w.body.degradation_numpy()
        assert np.all(f2 <= f1 + 1e-15)


def _two_tet_world():
    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], dtype=float) * 0.1
    mesh = validate_tets(X, np.array([[0, 1, 2, 3], [1, 2, 3, 4]]), "two tets")
    # (two tets are all crumbs: only a material with debris lets them part)
    return World(mesh, [CRUMBLY], [], SolverSettings(gravity=(0, 0, 0)), FractureSettings(True), seed=0,
                 terms={"ground": GroundSettings(enabled=False)})


def test_two_tets_split_along_their_shared_face():
    w = _two_tet_world()
    try:
        mass0 = w.body.nodes_numpy()["mass"].sum()
        shared = np.flatnonzero(w.graph.face_tets[:, 1] >= 0)[0]
        cut = np.zeros(w.graph.n_edges, bool)
        cut[w.graph.face_edges[shared]] = True
        w.fracture.set_broken(cut)
        w.separate_faces()
        nodes = w.body.nodes_numpy()
        assert w.n_nodes == 8
        state = w.frame_state()
        assert state.n_fragments == 2
        assert nodes["mass"].sum() == pytest.approx(mass0, rel=1e-14)
        T = w.body.tets_numpy()
        assert len(set(T[0]) & set(T[1])) == 0
        assert np.allclose(nodes["rest"][T], w.mesh.X[w.mesh.T])
        assert len(state.triangles) == 8 and state.crack.sum() == 2
    finally:
        w.close()


def test_splitting_keeps_mass_momentum_and_every_tet():
    size = (0.3, 0.2, 0.2)
    with world(size, material=GLASSY, fracture=True, seed=4) as w:
        rng = np.random.default_rng(1)
        w.body.set_velocities(rng.normal(size=(w.n_nodes, 3)))
        before = w.body.nodes_numpy()
        p0 = before["mass"] @ before["v"]
        w.fracture.set_broken(rng.random(w.graph.n_edges) < 0.45)
        w.separate_faces()
        after = w.body.nodes_numpy()
        T = w.body.tets_numpy()
        assert w.face_separated.sum() > 50 and w.n_nodes > len(w.mesh.X)
        assert after["mass"].sum() == pytest.approx(before["mass"].sum(), rel=1e-13)
        assert np.allclose(after["mass"] @ after["v"], p0, rtol=1e-12, atol=1e-12)
        assert T.shape == w.mesh.T.shape and np.all(np.sort(T, axis=1)[:, 1:] != np.sort(T, axis=1)[:, :-1])
        assert np.array_equal(after["rest"][T], w.mesh.X[w.mesh.T])
        assert np.array_equal(np.unique(T), np.arange(w.n_nodes))  # every node is used
        frag = w.frame_state().tet_fragment
        # a node belongs to one fragment, and glued faces never cross fragments
        node_frag = np.full(w.n_nodes, -1)
        node_frag[T.reshape(-1)] = np.repeat(frag, 4)
        assert np.array_equal(node_frag[T], np.repeat(frag[:, None], 4, axis=1))
        glued = (w.graph.face_tets[:, 1] >= 0) & ~w.face_separated
        assert np.array_equal(frag[w.graph.face_tets[glued, 0]], frag[w.graph.face_tets[glued, 1]])
        # the corners around every vertex really are split by separated faces only
        faces_sep = w.face_separated
        t0, t1 = w.graph.face_tets[glued, 0], w.graph.face_tets[glued, 1]
        for f, a, b in zip(np.flatnonzero(glued)[:200], t0[:200], t1[:200]):
            for v in w.graph.faces[f]:
                la, lb = list(w.mesh.T[a]).index(v), list(w.mesh.T[b]).index(v)
                assert T[a, la] == T[b, lb]
        assert not faces_sep[w.graph.face_tets[:, 1] < 0].any()


def test_surface_has_outer_faces_and_both_sides_of_every_crack():
    size = (0.3, 0.1, 0.1)
    with world(size, material=GLASSY, fracture=True) as w:
        X = w.mesh.X
        layer = np.abs(X[:, 0]) < 0.03
        cut = layer[w.graph.edges[:, 0]] | layer[w.graph.edges[:, 1]]
        w.fracture.set_broken(cut)
        w.separate_faces()
        state = w.frame_state()
        sizes = np.sort(np.bincount(state.tet_fragment))[::-1]
        assert state.n_fragments >= 2 and sizes[1] > 0.25 * w.mesh.n_tets  # two big halves (+ debris)
        outer = (w.graph.face_tets[:, 1] < 0).sum()
        assert (~state.crack).sum() == outer
        assert state.crack.sum() == 2 * w.face_separated.sum()
        # every triangle is oriented away from its own tet's interior
        pos = state.positions
        tri = pos[state.triangles]
        n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
        surf = topology.surface(w.graph, w.body.tets_numpy(), w.face_separated)
        centre = pos[w.body.tets_numpy()[surf.tet]].mean(axis=1)
        assert np.all(np.einsum("ki,ki->k", n, tri[:, 0] - centre) > 0)


def _fail_an_inner_tet(w) -> int:
    m = w.body.n_tets
    inner = np.flatnonzero((w.graph.face_tets[w.graph.tet_faces].min(axis=2) >= 0).all(axis=1))
    t = int(inner[0])  # a tet with no boundary face
    f = np.ones(m)
    f[t] = 0.04  # degraded below fail_below = 0.05, but every edge still intact
    w.body.set_degradation(f)
    assert not topology.separated_faces(w.graph, w.fracture.broken_mask()).any()
    assert w.fracture.mark_failures(m, 0.05, 1.5) == 1
    w.separate_faces()
    return t


def test_a_failed_tet_comes_loose_as_debris_when_its_material_chips():
    size = (0.3, 0.1, 0.1)
    with world(size, material=CRUMBLY, fracture=True) as w:
        t = _fail_an_inner_tet(w)
        state = w.frame_state()
        assert state.n_fragments == 2 and np.bincount(state.tet_fragment).min() == 1
        assert state.tet_fragment[t] != state.tet_fragment[(t + 1) % w.body.n_tets]
        assert state.crack.sum() == 8  # its four faces, seen from both sides


def test_a_failed_tet_stays_on_its_piece_by_one_face_and_that_face_never_separates():
    size = (0.3, 0.1, 0.1)
    with world(size, material=GLASSY, fracture=True) as w:
        t = _fail_an_inner_tet(w)
        state = w.frame_state()
        assert state.n_fragments == 1
        assert state.crack.sum() == 6  # three of its faces open, seen from both sides
        kept = np.flatnonzero(w.face_kept)
        assert len(kept) == 1 and kept[0] in w.graph.tet_faces[t]
        cut = np.zeros(w.graph.n_edges, bool)
        cut[w.graph.face_edges[kept[0]]] = True  # its edges break too: the face stays, a crumb is not cut off
        w.cut(cut)
        assert w.frame_state().n_fragments == 1 and not w.face_separated[kept[0]]


def test_a_crumb_of_two_tets_stays_on_the_larger_neighbouring_piece():
    from fissure.sim.fracture.topology import keep_attached

    size = (0.3, 0.1, 0.1)
    with world(size, material=GLASSY, fracture=True) as w:
        g = w.graph
        inner = np.flatnonzero((g.face_tets[g.tet_faces].min(axis=2) >= 0).all(axis=1))
        t = int(inner[0])
        shared = next(f for f in g.tet_faces[t] if g.face_tets[f, 1] >= 0)
        u = int(g.face_tets[shared, 0] if g.face_tets[shared, 1] == t else g.face_tets[shared, 1])
        sep = np.zeros(g.n_faces, bool)
        sep[g.tet_faces[[t, u]].ravel()] = True
        sep[shared] = False  # the pair t, u cut off from the rest
        sep &= g.face_tets[:, 1] >= 0
        before = np.zeros(g.n_faces, bool)
        keep, _ = keep_attached(g, sep, before, np.zeros(g.n_tets, bool))
        assert keep.sum() == 1 and not keep[shared]
        assert topology.fragments(g, sep & ~keep).max() == 0  # one piece again
        assert not keep_attached(g, sep, before, np.ones(g.n_tets, bool))[0].any()  # debris 1: it may go
        assert not keep_attached(g, sep, sep, np.zeros(g.n_tets, bool))[0].any()  # cut off earlier: faces never re-glue


def test_a_damaged_tet_stretched_past_the_limit_fails_and_an_intact_one_does_not():
    size = (0.2, 0.1, 0.1)
    with world(size, material=GLASSY, fracture=True) as w:
        m = w.body.n_tets
        X = w.mesh.X
        w.body.set_positions(X @ np.diag([1.7, 1.0, 1.0]).T)  # 70 % stretch everywhere
        w.fracture.compute_stress(m, w.fracture.n_edges)
        assert np.allclose(w.fracture.tet_stretch.to_numpy()[:m], 1.7, rtol=1e-9)
        assert w.fracture.mark_failures(m, 0.05, 1.5) == 0  # undamaged rubber may stretch
        f = np.ones(m)
        f[:5] = 0.9
        w.body.set_degradation(f)
        assert w.fracture.mark_failures(m, 0.05, 1.5) == 5
        assert w.fracture.mark_failures(m, 0.05, 1.5) == 0  # each failure counts once
        assert np.array_equal(np.flatnonzero(w.fracture.failed_mask()), np.arange(5))


def test_a_crumb_a_constraint_holds_by_a_corner_is_let_go_and_joins_its_piece():
    """A tet cut off along a clamp's edge that the clamp holds (a node of it in the clamp) but no
    neighbouring piece held by the clamp: the clamp lets go of it and it stays on its largest
    neighbour; with a neighbour held by the same clamp it joins that one and stays held."""
    from fissure.sim.fracture.topology import keep_attached

    with world((0.3, 0.1, 0.1), material=GLASSY, fracture=True) as w:
        g = w.graph
        inner = np.flatnonzero((g.face_tets[g.tet_faces].min(axis=2) >= 0).all(axis=1))
        t = int(inner[0])
        sep = np.zeros(g.n_faces, bool)
        sep[g.tet_faces[t]] = True  # t cut off on all four faces
        before = np.zeros(g.n_faces, bool)
        loose = np.zeros(g.n_tets, bool)
        anchor = np.full(g.n_tets, -1)
        anchor[t] = 0  # held by constraint 0, its neighbours are not
        keep, released = keep_attached(g, sep, before, loose, anchor)
        assert keep.sum() == 1 and keep[g.tet_faces[t]].any()
        assert np.flatnonzero(released).tolist() == [t]
        assert topology.fragments(g, sep & ~keep).max() == 0
        neighbours = np.setdiff1d(g.face_tets[g.tet_faces[t]].ravel(), [t])
        anchor[neighbours[0]] = 0  # the piece around it held by the same clamp: t joins it, still held
        keep, released = keep_attached(g, sep, before, loose, anchor)
        assert not released.any() and keep.sum() == 1 and keep[g.tet_faces[t]].any()


def test_nonlocal_loads_keep_a_uniform_load_spread_a_peak_and_skip_broken_edges():
    """EdgeFracture.smooth_loads (the [fracture] nonlocal_length average): a uniform load is left
    as it is, a single edge's peak is spread to its neighbours without exceeding the range it
    started in, and a broken edge neither takes part nor changes; the number of passes keeps the
    reach about the length at any resolution."""
    from fissure.sim.fracture.edges import BROKEN, INTACT
    from fissure.sim.model.body import fill_leading

    with world((0.3, 0.1, 0.1), material=GLASSY, fracture=True) as w:
        f, g = w.fracture, w.graph
        m, k = w.body.n_tets, g.n_edges

        def smoothed(load, state):
            fill_leading(f.stress, load)
            fill_leading(f.state, state, np.int32)
            f.smooth_loads(m, k)
            return f.stress.to_numpy()[:k]

        intact = np.full(k, INTACT)
        assert np.allclose(smoothed(np.full(k, 3e5), intact), 3e5, rtol=1e-6)
        peak = np.zeros(k)
        e = int(np.argmax(np.bincount(g.tet_edges.ravel(), minlength=k)))  # an edge inside
        peak[e] = 1e6
        out = smoothed(peak, intact)
        assert 0 < out[e] < 1e6 and out.max() <= 1e6 and out.min() >= 0.0
        near = np.unique(g.tet_edges[np.any(g.tet_edges == e, axis=1)])
        assert np.all(out[near] > 0) and np.count_nonzero(out) == len(near)  # one ring per pass
        state = intact.copy()
        state[e] = BROKEN
        out = smoothed(peak, state)
        assert out[e] == 1e6 and np.count_nonzero(out) == 1  # the broken edge is left out
    f.set_nonlocal_length(0.04, 0.02)
    assert f.smoothing_passes == 4
    f.set_nonlocal_length(0.04, 0.08)
    assert f.smoothing_passes == 0  # coarser than the length: the edge's own load
    f.set_nonlocal_length(0.0, 0.02)
    assert f.smoothing_passes == 0


PULLS = {"x": (1, 0, 0), "y": (0, 1, 0), "xy": (1, 1, 0), "xyz": (1, 1, 1), "a": (0.3, 0.8, 0.2), "b": (0.9, 0.1, 0.4)}


def _first_break_stress(w, direction) -> float:
    """The uniaxial stress along `direction` at which the body's first edge inside it (more than a
    cell from its faces, where a crack across it must pass) breaks, over the edges' (uniform)
    strength: every node at a small affine uniaxial stretch, the stress read from the tets."""
    d = np.asarray(direction, dtype=np.float64) / np.linalg.norm(direction)
    eps = 1e-4
    F = np.eye(3) + eps * np.outer(d, d) - 0.3 * eps * (np.eye(3) - np.outer(d, d))
    w.body.set_positions(w.mesh.X @ F.T)
    w.fracture.compute_stress(w.body.n_tets, w.fracture.n_edges)
    mid = _midpoints(w)
    inside = (np.abs(mid) < np.abs(w.mesh.X).max(axis=0) - 1.2 * w.mean_edge_length).all(axis=1)
    load = w.fracture.edge_stress()[: w.fracture.n_edges][inside].max()
    pull = np.einsum("i,mij,j->m", d, w.tet_stresses(), d).mean()
    return pull / load


def test_the_principal_load_rule_breaks_a_lattice_at_its_strength_whichever_way_it_is_pulled():
    """`faces` loads an edge by the normal traction on its tets' faces, and inside a lattice no
    face lies across a pull along its axes or its body diagonal: the first break comes at 2 and
    1.5 times the strength there. `principal` scales a tet's tractions so that its best face
    carries its largest principal stress: the first break at the strength in every direction, on
    an unjittered and a jittered lattice."""
    uniform = Material(E=1e6, nu=0.3, density=1e3, strength=1e4, weibull_shape=1e3)
    for jitter in (0.0, 0.15):
        ratios = {}
        for rule in ("faces", "principal"):
            with world((0.3, 0.3, 0.3), cell=0.05, material=uniform, jitter=jitter, fracture=True,
                       load_rule=rule) as w:
                ratios[rule] = {name: _first_break_stress(w, d) for name, d in PULLS.items()}
        assert all(abs(r - 1.0) < 0.01 for r in ratios["principal"].values()), ratios
        assert all(r >= 1.0 - 1e-6 for r in ratios["faces"].values()), ratios
        if jitter == 0.0:
            assert abs(ratios["faces"]["x"] - 2.0) < 0.01 and abs(ratios["faces"]["xyz"] - 1.5) < 0.01, ratios
        else:
            assert ratios["faces"]["x"] > 1.05, ratios
