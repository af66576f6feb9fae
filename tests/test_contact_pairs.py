"""Contact pairs between pieces (sim.contact_pairs): exact closest points on triangles, and the
grid search finds what a search over all node-triangle pairs finds."""
import numpy as np

from sim.contact_pairs import closest_points, find_pairs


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
