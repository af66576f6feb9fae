"""The stencils of isosurface stuffing (Labelle & Shewchuk 2007, Fig. 3): the output tets of one
lattice tet by the signs of its four corners (inside, on the surface, outside), the cut points
numbered after the lattice nodes (sim.meshing.stuffing builds the lattice, the signs and the cut
points). Where a stencil splits a quadrilateral face, both tets that share the face split it the
same way (_through_first), so the mesh is conforming."""
from __future__ import annotations

import numpy as np

from fissure.sim.errors import MeshError


def _through_first(lattice, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Which diagonal splits the quadrilateral a, b, cut(b, .), cut(a, .) on a lattice face
    whose inside corners are a and b: True for the one from a. It depends on a and b alone, so
    both tets that share the face split it alike: of two nodes of one colour (a long edge) the
    one of even parity, of a black and a red node the red one."""
    same = lattice.red[a] == lattice.red[b]
    return np.where(same, lattice.parity[a] == 0, lattice.red[a])


def lattice_tet_stencils(implicit, lattice, X, sign, tets, cuts) -> np.ndarray:
    """The output tets of every lattice tet, by the signs of its corners. Cut points are
    numbered after the lattice nodes."""
    n = len(X)
    s = sign[tets]
    order = np.argsort(-s, axis=1, kind="stable")
    V = np.take_along_axis(tets, order, axis=1)  # inside corners first, then surface, then outside
    S = np.take_along_axis(s, order, axis=1)
    pos, zero, neg = (S > 0).sum(axis=1), (S == 0).sum(axis=1), (S < 0).sum(axis=1)

    def cut(u, v):
        return n + cuts.lookup(u, v, n)

    out = [V[(neg == 0) & (pos > 0)]]
    all_zero = V[zero == 4]
    if len(all_zero):  # a lattice tet with every corner on the surface: keep it if it is inside
        out.append(all_zero[implicit.classify(X[all_zero].mean(axis=1)) > 0])
    t = V[(pos == 1) & (neg == 3)]
    out.append(np.stack([t[:, 0], cut(t[:, 0], t[:, 1]), cut(t[:, 0], t[:, 2]), cut(t[:, 0], t[:, 3])], axis=1))
    t = V[(pos == 1) & (zero == 1) & (neg == 2)]
    out.append(np.stack([t[:, 0], t[:, 1], cut(t[:, 0], t[:, 2]), cut(t[:, 0], t[:, 3])], axis=1))
    t = V[(pos == 1) & (zero == 2) & (neg == 1)]
    out.append(np.stack([t[:, 0], t[:, 1], t[:, 2], cut(t[:, 0], t[:, 3])], axis=1))
    out.append(_pyramids(lattice, V[(pos == 2) & (zero == 1) & (neg == 1)], cut))
    P = np.concatenate([X, cuts.points])
    out.append(_two_inside(lattice, P, V[(pos == 2) & (neg == 2)], cut))
    out.append(_three_inside(lattice, V[(pos == 3) & (neg == 1)], cut))
    return np.concatenate(out).astype(np.int64)


def _pyramids(lattice, t, cut) -> np.ndarray:
    """Corners a, b inside, z on the surface, m outside: the pyramid over the quadrilateral
    a, b, cb, ca with apex z, as two tets."""
    a, b, z, m = t.T
    ca, cb = cut(a, m), cut(b, m)
    first = _through_first(lattice, a, b)[:, None]
    one = np.where(first, np.stack([z, a, b, cb], 1), np.stack([z, a, b, ca], 1))
    two = np.where(first, np.stack([z, a, cb, ca], 1), np.stack([z, b, cb, ca], 1))
    return np.concatenate([one, two])


def _two_inside(lattice, P, t, cut) -> np.ndarray:
    """Corners a, b inside, m1, m2 outside: the prism (a, a1, a2) - (b, b1, b2). P: the
    positions of the nodes and then the cut points."""
    a, b, m1, m2 = t.T
    a1, a2, b1, b2 = cut(a, m1), cut(a, m2), cut(b, m1), cut(b, m2)
    first = _through_first(lattice, a, b)
    # the quad on the surface is split by its shorter diagonal (it has no neighbour)
    shorter = np.linalg.norm(P[a1] - P[b2], axis=1) <= np.linalg.norm(P[a2] - P[b1], axis=1)
    choice = np.stack([np.where(first, 0, 1), np.where(shorter, 0, 1), np.where(first, 1, 0)], axis=1)
    return _prisms(np.stack([a, a1, a2], 1), np.stack([b, b1, b2], 1), choice)


def _three_inside(lattice, t, cut) -> np.ndarray:
    """Corners a, b, c inside, m outside: the prism (a, b, c) - (ca, cb, cc)."""
    a, b, c, m = t.T
    top = np.stack([a, b, c], 1)
    bottom = np.stack([cut(a, m), cut(b, m), cut(c, m)], 1)
    choice = np.stack([np.where(_through_first(lattice, a, b), 0, 1), np.where(_through_first(lattice, b, c), 0, 1),
                       np.where(_through_first(lattice, c, a), 0, 1)], axis=1)
    return _prisms(top, bottom, choice)


def _prisms(top: np.ndarray, bottom: np.ndarray, choice: np.ndarray) -> np.ndarray:
    """Three tets of each prism top[i] - bottom[i] (top k over bottom k). choice[:, q] says how
    the side quad between top q and top q+1 is split: 0 by the diagonal from top q, 1 from top
    q+1. Some top corner must be where two of those diagonals meet (no cycle)."""
    if not len(top):
        return np.zeros((0, 4), dtype=np.int64)
    meets = np.stack([(choice[:, k] == 0) & (choice[:, (k - 1) % 3] == 1) for k in range(3)], axis=1)
    if not meets.any(axis=1).all():
        raise MeshError("stuffing: a prism's side diagonals form a cycle (no split into three tets)")
    r = np.argmax(meets, axis=1)
    idx = (r[:, None] + np.arange(3)[None, :]) % 3
    t, bt = np.take_along_axis(top, idx, 1), np.take_along_axis(bottom, idx, 1)
    c1 = np.take_along_axis(choice, idx, 1)[:, 1]
    first = np.stack([t[:, 0], bt[:, 0], bt[:, 1], bt[:, 2]], 1)
    from_t1 = (c1 == 0)[:, None]
    second = np.where(from_t1, np.stack([t[:, 0], t[:, 1], t[:, 2], bt[:, 2]], 1),
                      np.stack([t[:, 0], t[:, 1], t[:, 2], bt[:, 1]], 1))
    third = np.where(from_t1, np.stack([t[:, 0], t[:, 1], bt[:, 2], bt[:, 1]], 1),
                     np.stack([t[:, 0], t[:, 2], bt[:, 2], bt[:, 1]], 1))
    return np.concatenate([first, second, third])
