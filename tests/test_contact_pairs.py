"""Contact pairs between pieces (sim.collision.host_pairs): exact closest points on triangles, and the
grid search finds what a search over all node-triangle pairs finds."""
import numpy as np

from fissure.sim.collision.host_pairs import closest_points, find_pairs


def test_closest_points_are_on_the_triangle_and_no_point_of_it_is_closer():
    rng = np.random.default_rng(0)
    k = 2000
    a, b, c = (rng.normal(size=(k, 3)) for _ in range(3))
    p = 1.5 * rng.normal(size=(k, 3))
    bary = closest_points(p, a, b, c)
    assert np.all(bary >= -1e-12) and np.allclose(bary.sum(axis=1), 1.0)
    q = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    d = np.linalg.norm(p - q, axis=1)
    u, v = np.meshgrid(np.linspace(0, 1, 61), np.linspace(0, 1, 61))
    keep = u + v <= 1.0
    u, v = u[keep], v[keep]
    samples = a[:, None] + u[None, :, None] * (b - a)[:, None] + v[None, :, None] * (c - a)[:, None]
    sampled = np.linalg.norm(samples - p[:, None], axis=2).min(axis=1)
    assert np.all(d <= sampled + 1e-12)  # nothing on the triangle is closer
    assert np.all(sampled - d < 0.05 * np.linalg.norm(b - a, axis=1).max())  # and it is the closest


def test_the_grid_finds_the_closest_triangle_of_another_piece_like_a_search_over_all_pairs():
    rng = np.random.default_rng(1)
    k = 400  # triangles of about an element (0.1) at random places, each of one of three pieces
    x = (rng.uniform(0.0, 1.0, size=(k, 1, 3)) + 0.06 * rng.normal(size=(k, 3, 3))).reshape(-1, 3)
    triangles = np.arange(3 * k).reshape(k, 3)
    triangle_piece = rng.integers(0, 3, size=k)
    node_piece = np.repeat(triangle_piece, 3)
    radius = 0.08
    pairs = find_pairs(x, triangles, triangle_piece, node_piece, radius, cell=0.1)
    again = find_pairs(x, triangles, triangle_piece, node_piece, radius, cell=0.1)
    assert all(np.array_equal(getattr(pairs, f), getattr(again, f)) for f in ("node", "triangle", "bary"))

    expected = {}
    for i in np.unique(triangles):
        ok = (triangle_piece != node_piece[i]) & np.all(triangles != i, axis=1)
        if not ok.any():
            continue
        t = np.flatnonzero(ok)
        bary = closest_points(np.repeat(x[i][None], len(t), axis=0), *(x[triangles[t, j]] for j in range(3)))
        q = np.einsum("kj,kjd->kd", bary, x[triangles[t]])
        d = np.linalg.norm(q - x[i], axis=1)
        if d.min() <= radius:
            expected[int(i)] = (int(t[np.argmin(d)]), float(d.min()))
    got = {int(i): (int(t), float(d)) for i, t, d in zip(pairs.node, pairs.triangle, pairs.distance)}
    assert len(expected) > 50 and got.keys() == expected.keys()
    assert all(got[i][0] == expected[i][0] and abs(got[i][1] - expected[i][1]) < 1e-12 for i in got)


def _device_pairs(x, triangles, triangle_piece, node_piece, radius, cell):
    """sim.collision.pair_search.PairSearch on the same input, read back."""
    import taichi as ti

    from fissure.sim.collision.host_pairs import PieceSurface
    from fissure.sim.collision.pair_search import PairSearch

    positions = ti.Vector.field(3, float, len(x))
    positions.from_numpy(np.asarray(x, dtype=np.float64))
    search = PairSearch(len(x))
    search.set_surface(PieceSurface(triangles, triangle_piece, node_piece))
    search.radius[None] = radius
    search.run(positions, cell)
    first = search.pairs()
    search.run(positions, cell)
    return first, search.pairs()


def _same_pairs(got, expected):
    assert np.array_equal(got.node, expected.node) and np.array_equal(got.triangle, expected.triangle)
    assert np.abs(got.bary - expected.bary).max() < 1e-12 and np.abs(got.distance - expected.distance).max() < 1e-12


def _soup(seed):
    rng = np.random.default_rng(seed)
    k = 400  # triangles of about an element (0.1) at random places, each of one of three pieces
    x = (rng.uniform(0.0, 1.0, size=(k, 1, 3)) + 0.06 * rng.normal(size=(k, 3, 3))).reshape(-1, 3)
    triangle_piece = rng.integers(0, 3, size=k)
    return x, np.arange(3 * k).reshape(k, 3), triangle_piece, np.repeat(triangle_piece, 3)


def test_the_device_search_finds_the_host_searchs_pairs_bit_for_bit_on_a_triangle_soup():
    x, triangles, triangle_piece, node_piece = _soup(1)
    expected = find_pairs(x, triangles, triangle_piece, node_piece, 0.08, cell=0.1)
    got, again = _device_pairs(x, triangles, triangle_piece, node_piece, 0.08, cell=0.1)
    assert len(expected.node) > 500
    _same_pairs(got, expected)
    assert all(np.array_equal(getattr(got, f), getattr(again, f)) for f in ("node", "triangle", "bary", "distance"))
    # cells far smaller than the radius: the grid is coarsened for the step, the pairs stay
    fine, _ = _device_pairs(x, triangles, triangle_piece, node_piece, 0.08, cell=0.005)
    _same_pairs(fine, expected)


def test_the_device_search_breaks_ties_like_the_host_search():
    """Nodes above the edges and corners of a triangulated square (each at the same distance from
    two to six of its triangles): both keep the lowest triangle id."""
    g = np.linspace(0.0, 1.0, 11)
    gx, gz = np.meshgrid(g, g, indexing="ij")
    grid = np.column_stack([gx.ravel(), np.zeros(gx.size), gz.ravel()])
    ij = np.arange(121).reshape(11, 11)
    a, b, c, d = ij[:-1, :-1].ravel(), ij[1:, :-1].ravel(), ij[1:, 1:].ravel(), ij[:-1, 1:].ravel()
    floor = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    above = np.concatenate([grid, 0.5 * (grid[a] + grid[b]), 0.5 * (grid[a] + grid[c])]) + [0.0, 0.03, 0.0]
    above = above[:, None] + np.array([[0.0, 0.0, 0.0], [0.01, 0.02, 0.0], [0.0, 0.02, 0.01]])  # a small triangle on each
    x = np.concatenate([grid, above.reshape(-1, 3)])
    top = 121 + np.arange(3 * len(above)).reshape(-1, 3)
    triangles = np.concatenate([floor, top])
    triangle_piece = np.r_[np.zeros(len(floor), int), np.ones(len(top), int)]
    node_piece = np.r_[np.zeros(121, int), np.ones(3 * len(above), int)]
    expected = find_pairs(x, triangles, triangle_piece, node_piece, 0.05, cell=0.1)
    got, _ = _device_pairs(x, triangles, triangle_piece, node_piece, 0.05, cell=0.1)
    over_the_floor = (expected.node >= 121) & (np.abs(expected.distance - 0.03) < 1e-15)
    assert over_the_floor.sum() > 200  # each as far from every triangle at its vertex or edge
    _same_pairs(got, expected)
