"""Closed triangle surfaces as solids for sim.meshing.stuffing: the checks that a surface bounds a
solid (not empty, closed, manifold, not self-intersecting), the inside test and the points
where segments cross the surface. Arrays in (vertices [n, 3], triangles [m, 3]); app reads the
files (trimesh)."""
from __future__ import annotations

import numpy as np

from fissure.sim.errors import MeshError
from fissure.sim.model.graph import component_labels

# rays of the inside test are moved off the lattice lines by this fraction of the surface's
# size (irrational multiples), so that no ray runs exactly through a triangle edge or vertex
_RAY_OFFSET = np.array([np.sqrt(2.0), np.sqrt(3.0)]) * 1e-9
_PAIR_CHUNK = 1 << 20


def _point_text(p) -> str:
    return "[" + ", ".join(f"{v:.4g}" for v in p) + "]"


# ---------------------------------------------------------------------------------------------
# broad phase: pairs of boxes that share a cell of a uniform grid


def _cells(lo, hi, cell, origin):
    """For each box, the integer cell ranges it covers: (first [k, d], count per axis [k, d])."""
    c0 = np.floor((lo - origin) / cell).astype(np.int64)
    c1 = np.floor((hi - origin) / cell).astype(np.int64)
    return c0, c1 - c0 + 1


def _expand(c0, counts):
    """(box index, cell coordinates) for every cell each box covers."""
    total = counts.prod(axis=1)
    box = np.repeat(np.arange(len(c0)), total)
    start = np.concatenate([[0], np.cumsum(total)[:-1]])
    local = np.arange(int(total.sum())) - np.repeat(start, total)
    coords = np.empty((len(box), c0.shape[1]), dtype=np.int64)
    for axis in range(c0.shape[1] - 1, -1, -1):
        n = counts[box, axis]
        coords[:, axis] = c0[box, axis] + local % n
        local //= n
    return box, coords


def box_pairs(lo_a, hi_a, lo_b, hi_b, cell: float) -> tuple[np.ndarray, np.ndarray]:
    """All (i, j) with box a_i overlapping box b_j (closed boxes), each pair once, sorted."""
    if not len(lo_a) or not len(lo_b):
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    origin = np.minimum(lo_a.min(axis=0), lo_b.min(axis=0))
    ia, ca = _expand(*_cells(lo_a, hi_a, cell, origin))
    ib, cb = _expand(*_cells(lo_b, hi_b, cell, origin))
    span = np.maximum(ca.max(axis=0), cb.max(axis=0)) + 1
    key_a = np.ravel_multi_index(ca.T, span)
    key_b = np.ravel_multi_index(cb.T, span)
    order = np.argsort(key_b, kind="stable")
    key_b, ib = key_b[order], ib[order]
    first = np.searchsorted(key_b, key_a, "left")
    count = np.searchsorted(key_b, key_a, "right") - first
    i = np.repeat(ia, count)
    start = np.repeat(first - np.concatenate([[0], np.cumsum(count)[:-1]]), count)
    j = ib[np.arange(len(i)) + start]
    pair = np.unique(i * len(lo_b) + j)
    i, j = pair // len(lo_b), pair % len(lo_b)
    overlap = np.all((lo_a[i] <= hi_b[j]) & (lo_b[j] <= hi_a[i]), axis=1)
    return i[overlap], j[overlap]


# ---------------------------------------------------------------------------------------------
# segment / triangle


def segment_hits(p, q, a, b, c, eps: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Whether segment p->q crosses triangle abc, and where (t along the segment): Moller &
    Trumbore 1997, ray-triangle intersection. `eps` widens (> 0) or narrows (< 0) the triangle
    and the segment, relative to their size."""
    e1, e2, d = b - a, c - a, q - p
    pv = np.cross(d, e2)
    det = np.einsum("ij,ij->i", e1, pv)
    ok = np.abs(det) > 1e-300
    inv = np.where(ok, 1.0 / np.where(ok, det, 1.0), 0.0)
    s = p - a
    u = np.einsum("ij,ij->i", s, pv) * inv
    qv = np.cross(s, e1)
    v = np.einsum("ij,ij->i", d, qv) * inv
    t = np.einsum("ij,ij->i", e2, qv) * inv
    hit = ok & (u >= -eps) & (v >= -eps) & (u + v <= 1 + eps) & (t >= -eps) & (t <= 1 + eps)
    return hit, t


def _crossings_beyond(cross_line, cross_x, point_line, point_x) -> np.ndarray:
    """Per point, how many crossings of its line lie at x > the point's x: crossings and
    points sorted together by (line, x), points after crossings of equal x."""
    line = np.concatenate([cross_line, point_line])
    x = np.concatenate([cross_x, point_x])
    is_point = np.concatenate([np.zeros(len(cross_x), bool), np.ones(len(point_x), bool)])
    order = np.lexsort((is_point, x, line))
    line, is_point = line[order], is_point[order]
    crossings_so_far = np.cumsum(~is_point)
    line_start = np.searchsorted(line, line, "left")
    line_end = np.searchsorted(line, line, "right")
    before_line = np.where(line_start > 0, crossings_so_far[line_start - 1], 0)
    total = crossings_so_far[line_end - 1] - before_line
    upto = crossings_so_far - before_line
    out = np.empty(len(point_x), dtype=np.int64)
    out[order[is_point] - len(cross_x)] = (total - upto)[is_point]
    return out


class TriangleSurface:
    """A closed triangle surface (check it with check_closed_surface first) as an implicit for
    sim.meshing.stuffing: inside by ray parity, cut points by segment-triangle intersection."""

    def __init__(self, V: np.ndarray, F: np.ndarray):
        self.V = np.asarray(V, dtype=np.float64)
        self.F = np.asarray(F, dtype=np.int64)
        self.bounds = (self.V.min(axis=0), self.V.max(axis=0))
        P = self.V[self.F]
        self._tri_lo, self._tri_hi = P.min(axis=1), P.max(axis=1)
        self._size = float(np.linalg.norm(self.bounds[1] - self.bounds[0]))
        self._cell = max(float(np.median((self._tri_hi - self._tri_lo).max(axis=1))), 1e-9 * self._size)

    @property
    def volume(self) -> float:
        P = self.V[self.F]
        return abs(float(np.einsum("ij,ij->i", P[:, 0], np.cross(P[:, 1], P[:, 2])).sum()) / 6.0)

    @property
    def area(self) -> float:
        P = self.V[self.F]
        return float(np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1).sum() / 2.0)

    def closest(self, points: np.ndarray, radius: float) -> np.ndarray:
        """The closest point of the surface to each point within `radius` of it (the point itself
        where no triangle comes that near)."""
        from fissure.sim.collision.host_pairs import closest_points

        p = np.asarray(points, dtype=np.float64)
        out = p.copy()
        i, j = box_pairs(p - radius, p + radius, self._tri_lo, self._tri_hi, max(radius, self._cell))
        if not len(i):
            return out
        P = self.V[self.F[j]]
        bary = closest_points(p[i], P[:, 0], P[:, 1], P[:, 2])
        q = np.einsum("pk,pkd->pd", bary, P)
        d = np.linalg.norm(q - p[i], axis=1)
        order = np.lexsort((d, i))  # per point, its nearest first
        first = order[np.r_[True, i[order][1:] != i[order][:-1]]]
        near = d[first] <= radius
        out[i[first][near]] = q[first][near]
        return out

    def classify(self, points: np.ndarray) -> np.ndarray:
        """+1 inside, -1 outside (int8): the parity of the crossings of a ray along +x, points on
        one line (the lattice's) sharing its crossings."""
        points = np.asarray(points, dtype=np.float64)
        lines, line_of = np.unique(points[:, 1:], axis=0, return_inverse=True)
        line_of = line_of.reshape(-1)
        rays = lines + _RAY_OFFSET * self._size
        tri, line = box_pairs(self._tri_lo[:, 1:], self._tri_hi[:, 1:], rays, rays, self._cell)
        line_ids, xs = [], []
        for lo in range(0, len(tri), _PAIR_CHUNK):
            t, ln = tri[lo:lo + _PAIR_CHUNK], line[lo:lo + _PAIR_CHUNK]
            hit, x = self._ray_crossings(t, rays[ln])
            line_ids.append(ln[hit])
            xs.append(x[hit])
        line_ids = np.concatenate(line_ids) if line_ids else np.zeros(0, dtype=np.int64)
        xs = np.concatenate(xs) if xs else np.zeros(0)
        return np.where(_crossings_beyond(line_ids, xs, line_of, points[:, 0]) % 2 == 1, 1, -1).astype(np.int8)

    def _ray_crossings(self, tri, rays):
        """Whether rays (y, z) along +x cross triangles `tri`, and at which x."""
        P = self.V[self.F[tri]]
        y, z = P[:, :, 1], P[:, :, 2]
        det = (y[:, 1] - y[:, 0]) * (z[:, 2] - z[:, 0]) - (y[:, 2] - y[:, 0]) * (z[:, 1] - z[:, 0])
        ok = det != 0
        det = np.where(ok, det, 1.0)
        dy, dz = rays[:, 0] - y[:, 0], rays[:, 1] - z[:, 0]
        l1 = (dy * (z[:, 2] - z[:, 0]) - dz * (y[:, 2] - y[:, 0])) / det
        l2 = ((y[:, 1] - y[:, 0]) * dz - (z[:, 1] - z[:, 0]) * dy) / det
        l0 = 1.0 - l1 - l2
        hit = ok & (l0 >= 0) & (l1 >= 0) & (l2 >= 0)
        return hit, l0 * P[:, 0, 0] + l1 * P[:, 1, 0] + l2 * P[:, 2, 0]

    def cut(self, inside: np.ndarray, outside: np.ndarray) -> np.ndarray:
        """Where each segment inside -> outside first leaves the solid."""
        lo, hi = np.minimum(inside, outside), np.maximum(inside, outside)
        cell = max(self._cell, float(np.median((hi - lo).max(axis=1))) if len(lo) else self._cell)
        seg, tri = box_pairs(lo, hi, self._tri_lo, self._tri_hi, cell)
        best = np.full(len(inside), np.inf)
        for k in range(0, len(seg), _PAIR_CHUNK):
            s, t = seg[k:k + _PAIR_CHUNK], tri[k:k + _PAIR_CHUNK]
            P = self.V[self.F[t]]
            hit, where = segment_hits(inside[s], outside[s], P[:, 0], P[:, 1], P[:, 2], eps=1e-9)
            np.minimum.at(best, s[hit], np.clip(where[hit], 0.0, 1.0))
        missed = ~np.isfinite(best)
        if missed.any():  # a segment through an edge the parity test saw otherwise: bisect it
            best[missed] = self._bisect(inside[missed], outside[missed])
        return inside + best[:, None] * (outside - inside)

    def _bisect(self, inside, outside, iterations: int = 48) -> np.ndarray:
        a, b = np.zeros(len(inside)), np.ones(len(inside))
        for _ in range(iterations):
            m = (a + b) / 2
            into = self.classify(inside + m[:, None] * (outside - inside)) > 0
            a, b = np.where(into, m, a), np.where(into, b, m)
        return (a + b) / 2


# ---------------------------------------------------------------------------------------------
# checks


def check_closed_surface(V, F, source: str) -> None:
    """Refuse (MeshError, one line naming `source`) a surface that does not bound a solid."""
    problem = closed_surface_problem(V, F)
    if problem:
        raise MeshError(f"{source}: {problem}")


def closed_surface_problem(V, F) -> str | None:
    """Why triangles (V, F) do not bound a solid, or None: empty, open (an edge with one
    triangle), not manifold (an edge with three or more, or separate sheets meeting at a
    vertex), self-intersecting, or enclosing no volume."""
    V = np.asarray(V, dtype=np.float64)
    F = np.asarray(F, dtype=np.int64)
    if F.ndim != 2 or F.shape[1] != 3 or len(F) == 0 or len(V) == 0:
        return "is empty (no triangles)"
    if not np.all(np.isfinite(V)):
        return "has a vertex with a non-finite coordinate"
    if F.min() < 0 or F.max() >= len(V):
        return "has a triangle whose vertex index is out of range"
    edges = np.sort(F[:, [0, 1, 1, 2, 2, 0]].reshape(-1, 2), axis=1)
    uniq, inverse, counts = np.unique(edges, axis=0, return_inverse=True, return_counts=True)
    if np.any(counts == 1):
        k = int(np.argmax(counts == 1))
        return (f"is open: {int((counts == 1).sum())} edges belong to one triangle only (a hole near "
                f"{_point_text(V[uniq[k]].mean(axis=0))})")
    if np.any(counts > 2):
        k = int(np.argmax(counts > 2))
        return (f"is not manifold: {int((counts > 2).sum())} edges are shared by more than two triangles "
                f"(first near {_point_text(V[uniq[k]].mean(axis=0))})")
    pinched = _pinched_vertices(F, inverse.reshape(-1), len(V))
    if len(pinched):
        return (f"is not manifold: {len(pinched)} {'vertex joins' if len(pinched) == 1 else 'vertices join'} separate sheets of the surface (first at "
                f"{_point_text(V[pinched[0]])})")
    crossing = _first_self_intersection(V, F)
    if crossing is not None:
        i, j = crossing
        return (f"intersects itself: triangles {i} and {j} cross (near "
                f"{_point_text(V[F[[i, j]]].reshape(-1, 3).mean(axis=0))})")
    if TriangleSurface(V, F).volume <= 1e-12 * float(np.ptp(V, axis=0).max()) ** 3:
        return "encloses no volume"
    return None


def _pinched_vertices(F, edge_of_corner_edge, n_vertices) -> np.ndarray:
    """Vertices whose triangles form more than one fan (joined across shared edges)."""
    m = len(F)
    # corner (f, k) = 3 f + k; face edge (f, k) runs from corner k to corner k + 1
    edge = edge_of_corner_edge.reshape(m, 3)
    order = np.argsort(edge.reshape(-1), kind="stable")
    first, second = order[0::2], order[1::2]  # the two face-edges of every (manifold) edge
    fa, ka = first // 3, first % 3
    fb, kb = second // 3, second % 3
    a_start, b_start = F[fa, ka], F[fb, kb]
    same = a_start == b_start  # the two triangles run the edge the same way (inconsistent winding)
    # join the corners at each end of the edge
    b_at_a_start = np.where(same, 3 * fb + kb, 3 * fb + (kb + 1) % 3)
    b_at_a_end = np.where(same, 3 * fb + (kb + 1) % 3, 3 * fb + kb)
    left = np.concatenate([3 * fa + ka, 3 * fa + (ka + 1) % 3])
    right = np.concatenate([b_at_a_start, b_at_a_end])
    labels = component_labels(3 * m, left, right)
    vertex = F.reshape(-1)
    fans = np.unique(np.stack([vertex, labels], axis=1), axis=0)[:, 0]
    per_vertex = np.bincount(fans, minlength=n_vertices)
    return np.flatnonzero(per_vertex > 1)


def _first_self_intersection(V, F) -> tuple[int, int] | None:
    """The first pair of triangles that share no vertex and cross (an edge of one through the
    inside of the other), or None. Triangles that share a vertex, and coplanar overlaps, are not
    tested."""
    P = V[F]
    lo, hi = P.min(axis=1), P.max(axis=1)
    cell = max(float(np.median((hi - lo).max(axis=1))), 1e-12 * float(np.ptp(V, axis=0).max()))
    i, j = box_pairs(lo, hi, lo, hi, cell)
    keep = i < j
    i, j = i[keep], j[keep]
    shares = np.zeros(len(i), dtype=bool)
    for a in range(3):
        for b in range(3):
            shares |= F[i, a] == F[j, b]
    i, j = i[~shares], j[~shares]
    for k in range(0, len(i), _PAIR_CHUNK):
        ii, jj = i[k:k + _PAIR_CHUNK], j[k:k + _PAIR_CHUNK]
        crossed = np.zeros(len(ii), dtype=bool)
        for one, other in ((ii, jj), (jj, ii)):
            A, B = P[one], P[other]
            for e in range(3):
                hit, _ = segment_hits(A[:, e], A[:, (e + 1) % 3], B[:, 0], B[:, 1], B[:, 2], eps=-1e-9)
                crossed |= hit
        if crossed.any():
            first = int(np.argmax(crossed))
            return int(ii[first]), int(jj[first])
    return None
