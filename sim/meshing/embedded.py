"""The render surface embedded in the tets.

The simulation's surface is the tets' own: every outer face and both sides of every separated face
(sim.fracture.topology.surface). Drawn as it is, a curved solid shows its tet facets. Here each
surface triangle of a frame is drawn as n^2 triangles (its barycentric grid at spacing 1/n) whose
points, at rest, lie on the object's own surface wherever the face lies on it: a point of an outer
face, of an edge of one or of a corner on one is moved to the closest point of the shape (the SDF,
the surface file as given); the points of a crack face inside it stay on the face. Every point is
carried by the triangle's tet, by its barycentric coordinates in the tet at rest, so the surface
bends with the tets and is cut exactly where they separate: a crack face is a tet face, its points
on the outer rim are the outer faces' own, and nothing is stretched across a crack (no triangle
spans two tets) or left open (a separated face's two sides are drawn, as before).

Vertices are shared where the triangles that use a point share its nodes now: a corner by its node,
an edge's point by the edge's two nodes and its place on the edge, a face's inner point by nobody.
Crack faces and outer faces do not share vertices along a crack's rim, so the rim stays a sharp
edge in shading instead of a rounded one. Where two tets that share a projected point deform
differently, the point's place is taken from the first triangle that uses it (triangles come in tet
order): the two places differ by the point's offset from the faces times the tets' difference in
strain, a small fraction of the offset.

An object whose faces already lie on its shape (a box: no point moves by more than `FLAT` of a
cell) is drawn from its faces as they are (n = 1). The closest points are found once, at rest."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from fissure.sim.model.mesh import outer_faces

FLAT = 1e-4  # of the object's cell: below it an object's faces already lie on its shape
MAX_MOVE = 0.5  # of the face's longest edge: a point the shape would move farther stays on the face
__all__ = ["EmbeddedSurface", "EmbeddedFrame", "SolidSurface", "barycentric_grid"]


@dataclass(frozen=True)
class SolidSurface:
    """One object's own surface: `closest(points [P, 3], world, at rest) -> [P, 3]` (None: the tets'
    faces are its surface), its rest nodes [first, stop) in the merged mesh and its cell size."""

    first_node: int
    stop_node: int
    cell_size: float
    closest: Callable[[np.ndarray], np.ndarray] | None
    subdivisions: int
    material_at: Callable[[np.ndarray], np.ndarray] | None = None  # rest points -> material (its regions)


@dataclass
class EmbeddedFrame:
    """The frame's render surface: vertices (current and rest positions, fragment), triangles
    (vertex ids, counter-clockwise from outside) with their crack flag and material."""

    positions: np.ndarray
    rest: np.ndarray
    fragment: np.ndarray
    faces: np.ndarray
    face_crack: np.ndarray
    face_material: np.ndarray
    face_source: np.ndarray  # the surface triangle of the tets each triangle is a part of
    velocities: np.ndarray | None = None  # [V, 3] when the frame was given the node velocities


def barycentric_grid(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The points (i, j, k), i + j + k = n, of a triangle's grid at spacing 1/n (weights of the
    corners a, b, c) and its n^2 triangles in the orientation of (a, b, c)."""
    points = [(n - j - k, j, k) for k in range(n + 1) for j in range(n + 1 - k)]
    index = {p: q for q, p in enumerate(points)}
    tris = []
    for k in range(n):
        for j in range(n - k):
            i = n - j - k
            tris.append((index[(i, j, k)], index[(i - 1, j + 1, k)], index[(i - 1, j, k + 1)]))
            if j + k < n - 1:
                tris.append((index[(i - 1, j + 1, k)], index[(i - 2, j + 1, k + 1)], index[(i - 1, j, k + 1)]))
    return np.array(points, dtype=np.int64), np.array(tris, dtype=np.int64)


def _codes(rows: np.ndarray, base: int) -> np.ndarray:
    code = np.zeros(len(rows), dtype=np.int64)
    for c in range(rows.shape[1]):
        code = code * base + rows[:, c]
    return code


class EmbeddedSurface:
    """The closest points of every object's outer faces at rest, and the frame's render surface
    from them (module docstring)."""

    def __init__(self, X: np.ndarray, T: np.ndarray, solids: list[SolidSurface]):
        self.X = np.asarray(X, dtype=np.float64)
        self.n_rest = len(self.X)
        self.node_solid = np.zeros(self.n_rest, dtype=np.int64)
        for s, solid in enumerate(solids):
            self.node_solid[solid.first_node:solid.stop_node] = s
        faces = outer_faces(np.asarray(T, dtype=np.int64))
        self.n = np.ones(len(solids), dtype=np.int64)
        self.material_at = [s.material_at for s in solids]
        self._bound = None  # (nodes, weights, frame) of the last topology (frame)
        self._bound_for: tuple = ()
        self.node_place = self.X.copy()  # rest nodes on the outer surface: on the shape
        self._edges = np.zeros(0, np.int64)  # codes lo * n_rest + hi of the outer edges, sorted
        self._edge_place = np.zeros((0, 1, 3))  # [edge, step - 1]: their points on the shape
        self._faces = np.zeros(0, np.int64)  # codes of the outer faces' sorted rest nodes, sorted
        self._face_place = np.zeros((0, 1, 3))  # [face, grid point]: their inner points on the shape
        self._place(faces, solids)

    @property
    def subdivisions(self) -> np.ndarray:
        """n per object (1: drawn from its faces as they are)."""
        return self.n

    # -- at rest ------------------------------------------------------------------------------
    def _place(self, faces: np.ndarray, solids: list[SolidSurface]) -> None:
        n_max = max([s.subdivisions for s in solids] + [1])
        lo = np.sort(faces, axis=1)
        edges = np.unique(np.concatenate([lo[:, [0, 1]], lo[:, [0, 2]], lo[:, [1, 2]]]), axis=0)
        self._edges = _codes(edges, self.n_rest)
        self._faces = np.sort(_codes(lo, self.n_rest))
        lo = lo[np.argsort(_codes(lo, self.n_rest))]
        self._edge_place = np.repeat(self.X[edges[:, :1]], max(n_max - 1, 1), axis=1)
        self._face_place = np.zeros((len(lo), len(barycentric_grid(n_max)[0]), 3))
        for s, solid in enumerate(solids):
            if solid.closest is None or solid.subdivisions <= 1:
                continue
            mine_e = self.node_solid[edges[:, 0]] == s
            mine_f = self.node_solid[lo[:, 0]] == s
            nodes = np.unique(edges[mine_e])
            moved = self._project(solid, self.X[nodes], np.full(len(nodes), solid.cell_size))
            flat = FLAT * solid.cell_size
            if np.abs(moved - self.X[nodes]).max(initial=0.0) <= flat:
                probe = self._edge_points(edges[mine_e], 2)[:, 0]  # the edges' midpoints
                off = self._project(solid, probe, np.full(len(probe), solid.cell_size)) - probe
                if np.abs(off).max(initial=0.0) <= flat:
                    continue  # its faces lie on its shape: drawn as they are
            self.node_place[nodes] = moved
            n = solid.subdivisions
            self.n[s] = n
            if n > 1:
                pts = self._edge_points(edges[mine_e], n)
                span = np.linalg.norm(self.X[edges[mine_e, 1]] - self.X[edges[mine_e, 0]], axis=1)
                self._edge_place[mine_e, :n - 1] = self._project(solid, pts.reshape(-1, 3),
                                                                 np.repeat(span, n - 1)).reshape(-1, n - 1, 3)
                grid, _ = barycentric_grid(n)
                inner = (grid > 0).all(axis=1)
                corners = self.X[lo[mine_f]]
                pts = np.einsum("gk,fkd->fgd", grid[inner] / n, corners)
                span = np.linalg.norm(corners - np.roll(corners, 1, axis=1), axis=2).max(axis=1)
                placed = self._project(solid, pts.reshape(-1, 3), np.repeat(span, inner.sum()))
                self._face_place[np.flatnonzero(mine_f)[:, None], np.flatnonzero(inner)[None, :]] = placed.reshape(
                    mine_f.sum(), inner.sum(), 3)

    def _edge_points(self, edges: np.ndarray, n: int) -> np.ndarray:
        """[E, n - 1, 3]: the points s / n of each edge from its lower rest node (one order for
        every triangle that has the edge, so that they meet it bit for bit)."""
        s = np.arange(1, n)[None, :, None] / n
        a, b = self.X[edges[:, 0]][:, None, :], self.X[edges[:, 1]][:, None, :]
        return a + s * (b - a)

    @staticmethod
    def _project(solid: SolidSurface, points: np.ndarray, span: np.ndarray) -> np.ndarray:
        if not len(points):
            return points
        moved = np.asarray(solid.closest(points), dtype=np.float64)
        far = ~(np.linalg.norm(moved - points, axis=1) <= MAX_MOVE * span)  # (NaN: stays too)
        moved[far] = points[far]
        return moved

    # -- a frame ------------------------------------------------------------------------------
    def frame(self, x: np.ndarray, T_cur: np.ndarray, T_rest: np.ndarray, triangles: np.ndarray,
              triangle_tet: np.ndarray, crack: np.ndarray, triangle_fragment: np.ndarray,
              triangle_material: np.ndarray, v: np.ndarray | None = None) -> EmbeddedFrame:
        """The render surface of the surface triangles (current node ids, outward), each carried by
        its tet (current nodes T_cur, rest nodes T_rest) at positions x. What depends on the
        topology only (the vertices, their tets' nodes and weights, the triangles) is made again
        only when it has changed since the last call; then a frame costs one weighted gather (two
        with the node velocities `v`: a vertex moves as the same combination of its tet's nodes)."""
        topology = (triangles, triangle_tet, crack, T_cur[triangle_tet], triangle_fragment, triangle_material)
        if self._bound is None or not all(np.array_equal(a, b) for a, b in zip(topology, self._bound_for)):
            self._bound = self._bind(T_cur, T_rest, triangles, triangle_tet, crack, triangle_fragment,
                                     triangle_material, len(x))
            self._bound_for = tuple(np.array(a, copy=True) for a in topology)
        nodes, weights, out = self._bound
        positions = np.einsum("vk,vkd->vd", weights, np.asarray(x, dtype=np.float64)[nodes])
        velocities = None if v is None else np.einsum("vk,vkd->vd", weights, np.asarray(v, dtype=np.float64)[nodes])
        return EmbeddedFrame(positions, out.rest, out.fragment, out.faces, out.face_crack, out.face_material,
                             out.face_source, velocities)

    def _bind(self, T_cur, T_rest, triangles, triangle_tet, crack, triangle_fragment, triangle_material, n_nodes):
        """(nodes [V, 4], weights [V, 4], the frame but its positions) of the surface triangles."""
        parts = []
        solid_of = self.node_solid[T_rest[triangle_tet, 0]]
        for n in np.unique(self.n[solid_of]) if len(triangles) else []:
            pick = np.flatnonzero(self.n[solid_of] == n)
            parts.append(self._triangles(int(n), T_cur, T_rest, triangles[pick], triangle_tet[pick], crack[pick], pick))
        nodes, weights, out = self._joined(parts, crack, triangle_fragment, triangle_material,
                                           n_nodes + len(triangles) + 1)
        self._regions(out, solid_of)
        return nodes, weights, out

    def _regions(self, out: EmbeddedFrame, solid_of: np.ndarray) -> None:
        """Each triangle of an object of material regions takes the region's material at its rest
        centre, so that the regions' borders follow their shapes at the surface's resolution, not
        the tets' (a triangle of a subdivided face only: a face drawn as it is keeps its tet's)."""
        for s, material_at in enumerate(self.material_at):
            if material_at is None or self.n[s] < 2:
                continue
            mine = np.flatnonzero(solid_of[out.face_source] == s)
            if len(mine):
                out.face_material[mine] = material_at(out.rest[out.faces[mine]].mean(axis=1))

    def _triangles(self, n, T_cur, T_rest, tri, tet, crack, index):
        """Points (keys, rest places, their tets' nodes now and weights) and sub-triangles of the
        triangles of one n."""
        k = len(tri)
        local = np.argmax(T_cur[tet][:, None, :] == tri[:, :, None], axis=2)  # [K, 3] corner in its tet
        rest_corner = T_rest[tet[:, None], local]
        grid, subs = barycentric_grid(n)
        g = len(grid)
        rest = np.einsum("gk,tkd->tgd", grid / n, self.X[rest_corner])
        nonzero = grid > 0
        kind = 3 - nonzero.sum(axis=1)  # 2: corner, 1: edge point, 0: inner point
        keys = np.zeros((k, g, 5), dtype=np.int64)  # kind, node or edge end, edge end or point, step, crack
        keys[:, :, 4] = crack[:, None] if n > 1 else 0  # (n = 1: the tets' own vertices, rims shared)
        for q in range(g):
            if kind[q] == 2:
                c = int(np.argmax(grid[q]))
                keys[:, q, 0] = 0
                keys[:, q, 1] = tri[:, c]
                rest[:, q] = self.node_place[rest_corner[:, c]]
            elif kind[q] == 1:
                u, v = np.flatnonzero(nonzero[q])
                ru, rv = rest_corner[:, u], rest_corner[:, v]
                flip = ru > rv
                lo_end = np.where(flip, tri[:, v], tri[:, u])
                hi_end = np.where(flip, tri[:, u], tri[:, v])
                s = np.where(flip, grid[q, u], grid[q, v])  # steps from the lower rest node
                keys[:, q, 0], keys[:, q, 1], keys[:, q, 2], keys[:, q, 3] = 1, lo_end, hi_end, s
                rest[:, q] = self._on_edge(np.minimum(ru, rv), np.maximum(ru, rv), s, n)
            else:
                keys[:, q, 0], keys[:, q, 1], keys[:, q, 2] = 2, index, q
        inner = np.flatnonzero(kind == 0)
        outer = np.flatnonzero(~crack)
        if len(inner) and len(outer):
            rest[outer[:, None], inner[None, :]] = self._in_face(rest_corner[outer], grid[inner], n)
        weights = _weights(rest, self.X[T_rest[tet]])
        nodes = np.repeat(T_cur[tet][:, None, :], g, axis=1)
        for q in np.flatnonzero(kind == 2):  # a corner the shape did not move is its node, exactly
            c = int(np.argmax(grid[q]))
            still = (self.node_place[rest_corner[:, c]] == self.X[rest_corner[:, c]]).all(axis=1)
            weights[still, q] = (1.0, 0.0, 0.0, 0.0)
            nodes[still, q, 0] = tri[still, c]
        faces = (np.arange(k)[:, None, None] * g + subs[None, :, :]).reshape(-1, 3)
        return (keys.reshape(-1, 5), rest.reshape(-1, 3), nodes.reshape(-1, 4), weights.reshape(-1, 4), faces,
                np.repeat(index, len(subs)))

    def _on_edge(self, lo, hi, s, n):
        """Rest places of the points s / n along edges (lo, hi): on the shape where the edge is an
        outer one, else on the edge."""
        out = self.X[lo] + (s / n)[:, None] * (self.X[hi] - self.X[lo])
        if not len(self._edges) or n < 2:
            return out
        code = lo * self.n_rest + hi
        at = np.minimum(np.searchsorted(self._edges, code), len(self._edges) - 1)
        known = self._edges[at] == code
        out[known] = self._edge_place[at[known], s[known] - 1]
        return out

    def _in_face(self, corners, grid, n):
        """Rest places of the inner grid points of outer triangles (rest corner ids [F, 3] in the
        triangle's order), looked up by the face's sorted corners."""
        order = np.argsort(corners, axis=1, kind="stable")
        code = _codes(np.take_along_axis(corners, order, axis=1), self.n_rest)
        at = np.minimum(np.searchsorted(self._faces, code), max(len(self._faces) - 1, 0))
        full, _ = barycentric_grid(n)
        lookup = {tuple(p): q for q, p in enumerate(full)}
        out = np.zeros((len(corners), len(grid), 3))
        for perm in np.unique(order, axis=0):
            these = (order == perm).all(axis=1)
            cols = [lookup[tuple(p[perm])] for p in grid]  # the same point in the sorted corners' grid
            out[these] = self._face_place[at[these][:, None], np.array(cols)[None, :]]
        bad = self._faces[at] != code  # (an outer face always has its rest face; guard anyway)
        if bad.any():
            out[bad] = np.einsum("gk,tkd->tgd", grid / n, self.X[corners[bad]])
        return out

    @staticmethod
    def _joined(parts, crack, triangle_fragment, triangle_material, base: int):
        """(nodes, weights, frame but its positions) of the parts' points, each point shared by
        the triangles whose key it is (module docstring), taken from its first use."""
        if not parts:
            z = np.zeros((0, 3))
            return (np.zeros((0, 4), np.int64), np.zeros((0, 4)),
                    EmbeddedFrame(z, z, np.zeros(0, np.int32), np.zeros((0, 3), np.int32), np.zeros(0, np.uint8),
                                  np.zeros(0, np.uint16), np.zeros(0, np.int64)))
        offsets = np.cumsum([0] + [len(p[0]) for p in parts])
        keys, rest, nodes, weights = (np.concatenate([p[i] for p in parts]) for i in range(4))
        faces = np.concatenate([p[4] + o for p, o in zip(parts, offsets)])
        source = np.concatenate([p[5] for p in parts])
        order = np.argsort(source, kind="stable")  # the triangles' own order, whatever their n
        faces, source = faces[order], source[order]
        code = (((keys[:, 0] * base + keys[:, 1]) * base + keys[:, 2]) * 16 + keys[:, 3]) * 2 + keys[:, 4]
        _, first, inverse = np.unique(code, return_index=True, return_inverse=True)
        inverse = inverse.reshape(-1)
        fragment = np.zeros(len(first), dtype=np.int32)
        fragment[inverse[faces.reshape(-1)]] = np.repeat(triangle_fragment[source], 3)
        frame = EmbeddedFrame(positions=np.zeros((len(first), 3)), rest=rest[first], fragment=fragment,
                              faces=inverse[faces].astype(np.int32), face_crack=crack[source].astype(np.uint8),
                              face_material=triangle_material[source].astype(np.uint16), face_source=source)
        return nodes[first], weights[first], frame


def _weights(rest: np.ndarray, rest_tet: np.ndarray) -> np.ndarray:
    """Barycentric coordinates [K, G, 4] of rest points [K, G, 3] in their tets (rest corners
    [K, 4, 3]): they carry a point as its tet moves, exactly for an affine motion."""
    D = np.transpose(rest_tet[:, 1:] - rest_tet[:, :1], (0, 2, 1))  # columns: edges from corner 0
    w = np.transpose(np.linalg.solve(D, np.transpose(rest - rest_tet[:, :1], (0, 2, 1))), (0, 2, 1))
    return np.concatenate([1.0 - w.sum(axis=2, keepdims=True), w], axis=2)
