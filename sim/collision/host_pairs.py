"""Which surface node touches which surface triangle (host, numpy): the pairs of the
piece-contact term (sim.terms.contact.pieces), found once per step. The steps find them on the device
(sim.collision.pair_search, the same pairs bit for bit in f64); this is its reference.

Every surface node gets at most one pair: the closest triangle it may touch within `radius`
(exact point-triangle distance), with the barycentric coordinates of the closest point. Ties go
to the triangle that faces the node most squarely (the largest component of its unit normal along
the node's crack normal, PieceSurface.crack_normals), then to the lower triangle id: across a
fresh crack a node sits on its twin, every triangle of the twin's 1-ring is at the same distance,
and the lowest id is as often an outer face or a step of a jagged crack as the face across from
the node. A node may touch any triangle of another piece, and, given the
nodes' sites (self-contact), across a crack that has not cut its piece in two the crack triangles
of its own piece that have a corner split from the node's own rest-mesh vertex (its twin's crack
1-ring: the other flank, near the node; the rest of its own piece's surface it meets through the
elastic tets, not by contact). Candidates come from a uniform grid: each triangle is listed in
every cell its bounding box, grown by `radius`, overlaps; a node looks in its own cell. Sorted
keys and stable sorts throughout: the same input gives the same pairs in the same order."""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np


@dataclass
class PieceSurface:
    """The surface the pairs are looked for on: triangles (node ids, outward), each one's piece,
    and each node's piece; which triangles are crack faces (for the crack normals; None: none);
    for self-contact across a crack, each node's site (the rest-mesh vertex it was split from;
    None: pieces only)."""

    triangles: np.ndarray  # int [K, 3]
    triangle_piece: np.ndarray  # int [K]
    node_piece: np.ndarray  # int [n]
    node_site: np.ndarray | None = None  # int [n]
    triangle_crack: np.ndarray | None = None  # bool [K]

    @cached_property
    def nodes(self) -> np.ndarray:
        """The surface nodes, ascending."""
        return np.unique(self.triangles)

    @cached_property
    def one_piece(self) -> bool:
        return len(np.unique(self.triangle_piece)) < 2

    @cached_property
    def cracked_nodes(self) -> np.ndarray:
        """The surface nodes that share their site with another node (ascending ids)."""
        if self.node_site is None or self.triangle_crack is None:
            return np.zeros(0, np.int64)
        nodes = np.unique(self.triangles[self.triangle_crack])
        sites, count = np.unique(self.node_site, return_counts=True)
        shared = sites[count > 1]
        return nodes[np.isin(self.node_site[nodes], shared)]

    @cached_property
    def pairless(self) -> bool:
        """No node can touch anything: one piece and no node split off its site by a crack."""
        return self.one_piece and self.cracked_nodes.size == 0

    @cached_property
    def triangle_site(self) -> np.ndarray:
        """int [K, 3]: the sites of a crack triangle's corners, -1 for every other triangle."""
        out = np.full(self.triangles.shape, -1, np.int64)
        if self.node_site is not None and self.triangle_crack is not None:
            out[self.triangle_crack] = self.node_site[self.triangles[self.triangle_crack]]
        return out

    @cached_property
    def crack_rows(self) -> tuple[np.ndarray, np.ndarray]:
        """Each surface node's crack faces (surface nodes in ascending id, the faces of each in
        ascending triangle id) as a CSR list: offsets [S + 1], triangle ids."""
        nodes = self.nodes
        if self.triangle_crack is None:
            return np.zeros(len(nodes) + 1, np.int64), np.zeros(0, np.int64)
        faces = np.flatnonzero(self.triangle_crack)
        corner_node = self.triangles[faces].reshape(-1)
        corner_face = np.repeat(faces, 3)
        order = np.lexsort((corner_face, corner_node))
        rows = np.searchsorted(nodes, corner_node[order])
        offsets = np.zeros(len(nodes) + 1, np.int64)
        np.add.at(offsets, rows + 1, 1)
        return np.cumsum(offsets), corner_face[order]

    def crack_normals(self, x: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """[len(nodes), 3]: the way a node across a crack faces the other flank, the negated
        area-weighted mean of the outward normals of its own crack faces at x (0 for a node on no
        crack face). Summed face by face in the rows'
        order, as on the device (sim.collision.pair_search, bit for bit in f64)."""
        offsets, faces = self.crack_rows
        row = np.searchsorted(self.nodes, nodes)
        start, count = offsets[row], offsets[row + 1] - offsets[row]
        total = np.zeros((len(nodes), 3))
        for k in range(int(count.max()) if len(nodes) else 0):
            on = count > k
            tri = self.triangles[faces[start[on] + k]]
            a, b, c = (x[tri[:, j]] for j in range(3))
            total[on] = total[on] + np.cross(b - a, c - a)
        length = np.sqrt((total[:, 0] * total[:, 0] + total[:, 1] * total[:, 1]) + total[:, 2] * total[:, 2])
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(length[:, None] > 0, -total / length[:, None], 0.0)

    def may_touch(self, node: np.ndarray, triangle: np.ndarray) -> np.ndarray:
        """bool per (node, triangle) candidate: the module docstring's rule (never a triangle of
        the node itself)."""
        corners = self.triangles[triangle]
        other = self.triangle_piece[triangle] != self.node_piece[node]
        if self.node_site is not None:
            other |= np.any(self.triangle_site[triangle] == self.node_site[node][:, None], axis=1)
        return other & np.all(corners != node[:, None], axis=1)


@dataclass
class Pairs:
    node: np.ndarray  # int64 [P] the touching node
    triangle: np.ndarray  # int64 [P] the triangle it touches (index into the surface)
    bary: np.ndarray  # [P, 3] barycentric coordinates of the closest point
    distance: np.ndarray  # [P]


def closest_points(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Barycentric coordinates [K, 3] of the point of each triangle (a, b, c) closest to p
    (Ericson, Real-Time Collision Detection, 5.1.5: by the Voronoi region of the point)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = _dot(ab, ap), _dot(ac, ap)
    bp = p - b
    d3, d4 = _dot(ab, bp), _dot(ac, bp)
    cp = p - c
    d5, d6 = _dot(ab, cp), _dot(ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom  # inside the face
        out = np.stack([1.0 - v - w, v, w], axis=1)
        regions = [  # (where, barycentrics), the later ones win: vertex, then edge regions
            ((d4 - d3 >= 0) & (d5 - d6 >= 0) & (va <= 0), _bary_edge(1, 2, (d4 - d3) / ((d4 - d3) + (d5 - d6)))),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), _bary_edge(0, 2, d2 / (d2 - d6))),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), _bary_edge(0, 1, d1 / (d1 - d3))),
            ((d6 >= 0) & (d5 <= d6), _bary_vertex(2, len(p))),
            ((d3 >= 0) & (d4 <= d3), _bary_vertex(1, len(p))),
            ((d1 <= 0) & (d2 <= 0), _bary_vertex(0, len(p))),
        ]
    for where, bary in regions:
        out[where] = bary[where]
    return out


def facings(corners: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """[K]: each triangle's (corners [K, 3, 3]) unit normal's component along `normal` [K, 3] (0
    for a degenerate triangle; sim.collision.pair_search.facing, bit for bit in f64)."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    cross = np.cross(b - a, c - a)
    length = np.sqrt(_dot(cross, cross))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(length > 0, _dot(cross / length[:, None], normal), 0.0)


def _dot(u, v):
    # summed x, y, z in turn, as a device dot product does (sim.collision.pair_search agrees bit for bit)
    return (u[:, 0] * v[:, 0] + u[:, 1] * v[:, 1]) + u[:, 2] * v[:, 2]


def _bary_edge(i: int, j: int, t: np.ndarray) -> np.ndarray:
    out = np.zeros((len(t), 3))
    out[:, i] = 1.0 - t
    out[:, j] = t
    return out


def _bary_vertex(i: int, k: int) -> np.ndarray:
    out = np.zeros((k, 3))
    out[:, i] = 1.0
    return out


def _near_other_pieces(x, triangles, triangle_piece, node_piece, radius):
    """The surface nodes within `radius` of another piece's bounding box, and the triangles within
    `radius` of the bounding box of another piece's surface nodes (ascending ids): no other node or
    triangle can be within `radius` of one of another piece."""
    nodes = np.unique(triangles)
    pieces, piece_of_node = np.unique(node_piece[nodes], return_inverse=True)
    lo = np.full((len(pieces), 3), np.inf)
    hi = np.full((len(pieces), 3), -np.inf)
    np.minimum.at(lo, piece_of_node, x[nodes])
    np.maximum.at(hi, piece_of_node, x[nodes])
    inside = np.all((x[nodes][:, None] >= lo[None] - radius) & (x[nodes][:, None] <= hi[None] + radius), axis=2)
    inside[np.arange(len(nodes)), piece_of_node] = False
    near_nodes = nodes[inside.any(axis=1)]
    corners = x[triangles]
    t_lo, t_hi = corners.min(axis=1), corners.max(axis=1)
    overlap = np.all((t_lo[:, None] <= hi[None] + radius) & (t_hi[:, None] >= lo[None] - radius), axis=2)
    overlap[np.arange(len(triangles)), np.searchsorted(pieces, triangle_piece)] = False
    return near_nodes, np.flatnonzero(overlap.any(axis=1))


def find_pairs(x: np.ndarray, triangles: np.ndarray, triangle_piece: np.ndarray, node_piece: np.ndarray,
               radius: float, cell: float, node_site: np.ndarray | None = None,
               triangle_crack: np.ndarray | None = None) -> Pairs:
    """The closest triangle each surface node may touch within `radius` (module docstring);
    `cell` is the grid's cell size (about an element); node_site and triangle_crack as in
    PieceSurface (None: pieces only)."""
    surface = PieceSurface(np.asarray(triangles), np.asarray(triangle_piece), np.asarray(node_piece), node_site,
                           triangle_crack)
    return surface_pairs(x, surface, radius, cell)


def surface_pairs(x: np.ndarray, surface: PieceSurface, radius: float, cell: float) -> Pairs:
    """find_pairs on a PieceSurface (its cached rule arrays reused from step to step)."""
    triangles, triangle_piece, node_piece = surface.triangles, surface.triangle_piece, surface.node_piece
    node_site = surface.node_site
    empty = Pairs(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0))
    if len(triangles) == 0 or surface.pairless:
        return empty  # (callers with a PieceSurface ask pairless first)
    nodes, triangles_kept = _near_other_pieces(x, triangles, triangle_piece, node_piece, radius)
    cracked = surface.cracked_nodes
    if cracked.size:  # self-contact: the split nodes and the crack triangles they may touch
        nodes = np.union1d(nodes, cracked)
        twin_ring = np.flatnonzero(np.isin(surface.triangle_site, node_site[cracked]).any(axis=1))
        triangles_kept = np.union1d(triangles_kept, twin_ring)
    if nodes.size == 0 or triangles_kept.size == 0:
        return empty
    corners = x[triangles[triangles_kept]]
    lo = np.floor((corners.min(axis=1) - radius) / cell).astype(np.int64)
    hi = np.floor((corners.max(axis=1) + radius) / cell).astype(np.int64)
    node_cell = np.floor(x[nodes] / cell).astype(np.int64)
    origin = np.minimum(lo.min(axis=0), node_cell.min(axis=0))
    dims = np.maximum(hi.max(axis=0), node_cell.max(axis=0)) - origin + 1

    def key(ijk):
        q = ijk - origin
        return (q[:, 0] * dims[1] + q[:, 1]) * dims[2] + q[:, 2]

    span = hi - lo + 1
    listed_tri, listed_key = [], []
    for dx in range(int(span[:, 0].max())):
        for dy in range(int(span[:, 1].max())):
            for dz in range(int(span[:, 2].max())):
                off = np.array([dx, dy, dz])
                inside = np.all(off < span, axis=1)
                listed_tri.append(triangles_kept[inside])
                listed_key.append(key(lo[inside] + off))
    tri_ids = np.concatenate(listed_tri)
    keys = np.concatenate(listed_key)
    order = np.lexsort((tri_ids, keys))
    tri_ids, keys = tri_ids[order], keys[order]

    own = key(node_cell)
    start, stop = np.searchsorted(keys, own, "left"), np.searchsorted(keys, own, "right")
    count = stop - start
    cand_node = np.repeat(nodes, count)
    first = np.repeat(start - np.concatenate([[0], np.cumsum(count)[:-1]]), count)
    cand_tri = tri_ids[first + np.arange(count.sum())]
    allowed = surface.may_touch(cand_node, cand_tri)
    cand_node, cand_tri = cand_node[allowed], cand_tri[allowed]
    if cand_node.size == 0:
        return empty
    a, b, c = (x[triangles[cand_tri, k]] for k in range(3))
    bary = closest_points(x[cand_node], a, b, c)
    closest = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    dist = np.linalg.norm(x[cand_node] - closest, axis=1)
    near = dist <= radius
    cand_node, cand_tri, bary, dist = cand_node[near], cand_tri[near], bary[near], dist[near]
    if cand_node.size == 0:
        return empty
    crack_normal = surface.crack_normals(x, nodes)[np.searchsorted(nodes, cand_node)]
    facing = facings(x[triangles[cand_tri]], crack_normal)
    best = np.lexsort((cand_tri, -facing, dist, cand_node))
    first_of_node = np.r_[True, cand_node[best][1:] != cand_node[best][:-1]]
    pick = best[first_of_node]
    return Pairs(cand_node[pick], cand_tri[pick], bary[pick], dist[pick])
