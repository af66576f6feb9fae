"""Which surface node touches which surface triangle, on the device: the pairs
sim.collision.host_pairs.find_pairs finds on the host (its reference), by the same rules (the closest
triangle the node may touch within the search radius: another piece's, or one of its twin's
crack 1-ring; exact point-triangle distance, ties to the lower triangle id, pairs in ascending
node order).

The broad phase, per step: each triangle's bounding box, grown by the radius, is listed in every cell of a uniform
grid it overlaps (cells hashed into buckets: a table sized from the surface, not from the space it
spans); one thread per surface node then looks through its own cell's bucket, and the narrow phase
(sim.collision.narrow_phase) measures the exact distance to each candidate. A triangle is a
candidate only where its box covers the node's very cell (a bucket also holds the triangles of
the other cells hashed into it), so the candidates are the host grid's whatever the table's size.
Deterministic: integer atomics only count and place (counts do not depend on the order threads
arrive in), every bucket's list is then sorted by triangle id, each node keeps the smallest
(distance, triangle id) and the nodes that found a pair are compacted by a prefix sum over the
surface nodes in ascending id. No float atomics: the same input gives bit-identical pairs.

The cell is about an element; a triangle whose grown box would cover more than MAX_CELLS cells (a
fast step, a stretched sliver) coarsens the grid for the step (the pairs do not depend on the
cell size, but for a pair at the radius to rounding). Buffers sized from the surface are ndarrays, grown when a surface or a step needs more
(kernels take them as arguments: one compiled kernel serves every size)."""

import numpy as np
import taichi as ti

from fissure.sim.collision.narrow_phase import closest_point, facing, point_triangle_distance
from fissure.sim.reduce import BLOCK, block_bounds, exclusive_scan, sort_rows

vec3 = ti.math.vec3
ivec3 = ti.math.ivec3
MAX_CELLS = 512  # cells one triangle's grown box may cover before the grid is coarsened for the step
MEAN_CELLS = 128  # ... and on average over the triangles
CELL_LIMIT = 2.0**30  # |cell index| beyond this does not fit an i32 (a blown-up position)
MIN_BUCKETS = 1024  # scanning a table this small costs next to nothing
# triangles listed per occupied cell, about (a grown box covers ~40 cells about an element wide):
# a table of listed / CELL_SHARING buckets is a fifth full and its buckets rarely shared
CELL_SHARING = 8


@ti.func
def bucket_of(cell, mask):
    """The hash bucket of an integer cell (a power-of-two table: mask = buckets - 1)."""
    # Teschner et al. 2003, Optimized Spatial Hashing for Collision Detection of Deformable Objects, sec. 4
    u = ti.cast(cell, ti.u32)
    h = (u[0] * ti.cast(73856093, ti.u32)) ^ (u[1] * ti.cast(19349663, ti.u32)) ^ (u[2] * ti.cast(83492791, ti.u32))
    return ti.cast(h & ti.cast(mask, ti.u32), ti.i32)


def _ndarray(dtype, n: int, vector: int = 0):
    n = max(1, 1 << (max(int(n), 1) - 1).bit_length())  # powers of two: few regrowths
    return ti.Vector.ndarray(vector, dtype, n) if vector else ti.ndarray(dtype, n)


@ti.data_oriented
class PairSearch:
    """The pairs of a PieceSurface at positions x (a field), on the device. The found pairs, in
    ascending node order, are pair_node, pair_triangle (index into the surface), pair_corners (its
    node ids), pair_bary and pair_distance [0:count]."""

    def __init__(self, node_capacity: int):
        cap = int(node_capacity)  # at most one pair per node
        self.capacity = cap
        self.count = ti.field(ti.i32, ())
        self.radius = ti.field(float, ())  # set by the caller before run
        self.pair_node = ti.field(ti.i32, cap)
        self.pair_triangle = ti.field(ti.i32, cap)
        self.pair_corners = ti.Vector.field(3, ti.i32, cap)
        self.pair_bary = ti.Vector.field(3, float, cap)
        self.pair_distance = ti.field(float, cap)
        self.pair_within = ti.field(ti.i32, cap)  # 1: node and triangle of one piece (across a crack)
        self._cells = ti.field(ti.i32, 2)  # grid cells listed in all, and by the busiest triangle
        self.surface = None
        self.n_triangles = self.n_surface_nodes = 0
        self._triangle_buffers(1)
        self._node_buffers(1)
        self._bucket_buffers(MIN_BUCKETS, 1)
        self._crack_buffers(1)

    # -- buffers ---------------------------------------------------------------------------------
    def _triangle_buffers(self, k: int) -> None:
        self.triangles = _ndarray(ti.i32, k, 3)
        self.triangle_piece = _ndarray(ti.i32, k)
        self.triangle_site = _ndarray(ti.i32, k, 3)  # a crack triangle's corner sites, else -1
        self.cell_lo = _ndarray(ti.i32, k, 3)  # the triangle's grown box, in cells
        self.cell_hi = _ndarray(ti.i32, k, 3)
        self.cell_partial = _ndarray(ti.i32, k // BLOCK + 1, 2)

    def _node_buffers(self, s: int) -> None:
        self.surface_node = _ndarray(ti.i32, s)  # ascending node ids
        self.surface_piece = _ndarray(ti.i32, s)
        self.surface_site = _ndarray(ti.i32, s)  # the rest-mesh vertex the node was split from
        self.best_triangle = _ndarray(ti.i32, s)
        self.found = _ndarray(ti.i32, s)
        self.found_offset = _ndarray(ti.i32, s + 1)
        self.node_partial = _ndarray(ti.i32, s // BLOCK + 1)
        self.crack_offset = _ndarray(ti.i32, s + 1)  # each surface node's crack faces (PieceSurface.crack_rows)
        self.crack_normal = _ndarray(float, s, 3)  # ... and their normal at the step's x (PieceSurface.crack_normals)

    def _crack_buffers(self, m: int) -> None:
        self.crack_face = _ndarray(ti.i32, m)

    def _bucket_buffers(self, buckets: int, entries: int) -> None:
        self.bucket_count = _ndarray(ti.i32, buckets)
        self.bucket_offset = _ndarray(ti.i32, buckets + 1)
        self.bucket_partial = _ndarray(ti.i32, buckets // BLOCK + 1)
        self.bucket_triangle = _ndarray(ti.i32, entries)

    def set_surface(self, surface) -> None:
        """Upload `surface` (sim.collision.host_pairs.PieceSurface) unless it is the one already there."""
        if surface is self.surface:
            return
        tri = np.asarray(surface.triangles, dtype=np.int32).reshape(-1, 3)
        nodes = surface.nodes.astype(np.int32)
        k, s = len(tri), len(nodes)
        if s > self.capacity:
            raise ValueError(f"{s} surface nodes: at most {self.capacity}")
        if k > self.triangles.shape[0]:
            self._triangle_buffers(k)
        if s + 1 > self.found_offset.shape[0]:
            self._node_buffers(s)
        _upload(self.triangles, tri)
        _upload(self.triangle_piece, np.asarray(surface.triangle_piece, dtype=np.int32))
        _upload(self.surface_node, nodes)
        _upload(self.surface_piece, np.asarray(surface.node_piece, dtype=np.int32)[nodes])
        _upload(self.triangle_site, np.asarray(surface.triangle_site, dtype=np.int32).reshape(-1, 3))
        site = surface.node_site if surface.node_site is not None else np.full(len(surface.node_piece), -2)
        _upload(self.surface_site, np.asarray(site, dtype=np.int32)[nodes])
        crack_offset, crack_face = surface.crack_rows
        if len(crack_face) > self.crack_face.shape[0]:
            self._crack_buffers(len(crack_face))
        _upload(self.crack_offset, crack_offset.astype(np.int32))
        _upload(self.crack_face, crack_face.astype(np.int32))
        self.n_triangles, self.n_surface_nodes = k, s
        self.surface = surface

    # -- the search ------------------------------------------------------------------------------
    def run(self, x, cell: float) -> None:
        """The pairs at positions x (a vector field over the nodes) within self.radius, on a grid
        of about `cell` (the element size); their number is left in self.count."""
        k = self.n_triangles
        if k == 0 or self.n_surface_nodes == 0:
            self.count[None] = 0
            return
        for _ in range(64):  # (a finite box fits in well under 64 doublings)
            self._cell_ranges(x, cell, self.triangles, self.cell_lo, self.cell_hi, self.cell_partial, k)
            listed, busiest = (int(v) for v in self._cells.to_numpy())
            if busiest <= MAX_CELLS and listed <= MEAN_CELLS * k:
                break
            cell *= 2.0
        buckets = max(MIN_BUCKETS, 1 << max(listed // CELL_SHARING - 1, 0).bit_length())
        if buckets > self.bucket_count.shape[0] or listed > self.bucket_triangle.shape[0]:
            self._bucket_buffers(max(buckets, self.bucket_count.shape[0]), max(listed, self.bucket_triangle.shape[0]))
        self._bin(self.cell_lo, self.cell_hi, self.bucket_count, self.bucket_offset, self.bucket_partial,
                  self.bucket_triangle, k, buckets)
        self._crack_normals(x, self.triangles, self.crack_offset, self.crack_face, self.crack_normal,
                            self.n_surface_nodes)
        self._closest(x, cell, self.triangles, self.triangle_piece, self.triangle_site, self.cell_lo, self.cell_hi,
                      self.bucket_offset, self.bucket_triangle, self.surface_node, self.surface_piece,
                      self.surface_site, self.crack_normal, self.best_triangle, self.found, self.found_offset,
                      self.node_partial, self.n_surface_nodes, buckets)

    @ti.kernel
    def _cell_ranges(self, x: ti.template(), cell: float, triangles: ti.types.ndarray(dtype=ivec3, ndim=1),
                     cell_lo: ti.types.ndarray(dtype=ivec3, ndim=1), cell_hi: ti.types.ndarray(dtype=ivec3, ndim=1),
                     partial: ti.types.ndarray(dtype=ti.math.ivec2, ndim=1), k: ti.i32):
        """Each triangle's box grown by the radius, in cells (floor((min - r) / cell) ..
        floor((max + r) / cell), as the host grid); the cells listed in all and the most one
        triangle lists (MAX_CELLS + 1 for a box too big to count)."""
        r = self.radius[None]
        nb = (k + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, k)
            listed, busiest = 0, 0
            for t in range(lo, hi):
                tri = triangles[t]
                a, b, c = x[tri[0]], x[tri[1]], x[tri[2]]
                lo_f = ti.floor((ti.min(ti.min(a, b), c) - r) / cell)
                hi_f = ti.floor((ti.max(ti.max(a, b), c) + r) / cell)
                cells = 0
                cell_lo[t], cell_hi[t] = ivec3(0), ivec3(-1)  # lists nothing (a position not finite)
                if (ti.abs(lo_f) < CELL_LIMIT).all() and (ti.abs(hi_f) < CELL_LIMIT).all():
                    span = hi_f - lo_f + 1.0
                    if span[0] * span[1] * span[2] > MAX_CELLS:
                        cells = MAX_CELLS + 1
                    else:
                        cell_lo[t], cell_hi[t] = ti.cast(lo_f, ti.i32), ti.cast(hi_f, ti.i32)
                        cells = ti.cast(span[0] * span[1] * span[2], ti.i32)
                elif (ti.abs(lo_f) < 1e30).all() and (ti.abs(hi_f) < 1e30).all():
                    cells = MAX_CELLS + 1  # finite, far out: coarser cells bring it in range
                listed += cells
                busiest = ti.max(busiest, cells)
            partial[blk] = ti.math.ivec2(listed, busiest)
        listed, busiest = 0, 0
        ti.loop_config(serialize=True)
        for blk in range(nb):
            listed += partial[blk][0]
            busiest = ti.max(busiest, partial[blk][1])
        self._cells[0] = listed
        self._cells[1] = busiest

    @ti.kernel
    def _bin(self, cell_lo: ti.types.ndarray(dtype=ivec3, ndim=1), cell_hi: ti.types.ndarray(dtype=ivec3, ndim=1),
             bucket_count: ti.types.ndarray(dtype=ti.i32, ndim=1), bucket_offset: ti.types.ndarray(dtype=ti.i32, ndim=1),
             partial: ti.types.ndarray(dtype=ti.i32, ndim=1), bucket_triangle: ti.types.ndarray(dtype=ti.i32, ndim=1),
             k: ti.i32, buckets: ti.i32):
        """Every triangle in the bucket of every cell of its box (a counting sort: count, prefix
        sum, place), each bucket's list then in ascending triangle id."""
        mask = buckets - 1
        for b in range(buckets):
            bucket_count[b] = 0
        for t in range(k):
            lo, hi = cell_lo[t], cell_hi[t]
            for ci in range(lo[0], hi[0] + 1):
                for cj in range(lo[1], hi[1] + 1):
                    for ck in range(lo[2], hi[2] + 1):
                        ti.atomic_add(bucket_count[bucket_of(ivec3(ci, cj, ck), mask)], 1)
        exclusive_scan(bucket_count, bucket_offset, buckets, partial)
        for b in range(buckets):
            bucket_count[b] = 0
        for t in range(k):
            lo, hi = cell_lo[t], cell_hi[t]
            for ci in range(lo[0], hi[0] + 1):
                for cj in range(lo[1], hi[1] + 1):
                    for ck in range(lo[2], hi[2] + 1):
                        b = bucket_of(ivec3(ci, cj, ck), mask)
                        bucket_triangle[bucket_offset[b] + ti.atomic_add(bucket_count[b], 1)] = t
        sort_rows(bucket_offset, bucket_triangle, buckets)

    @ti.kernel
    def _closest(self, x: ti.template(), cell: float, triangles: ti.types.ndarray(dtype=ivec3, ndim=1),
                 triangle_piece: ti.types.ndarray(dtype=ti.i32, ndim=1), triangle_site: ti.types.ndarray(dtype=ivec3, ndim=1),
                 cell_lo: ti.types.ndarray(dtype=ivec3, ndim=1), cell_hi: ti.types.ndarray(dtype=ivec3, ndim=1), bucket_offset: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 bucket_triangle: ti.types.ndarray(dtype=ti.i32, ndim=1), surface_node: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 surface_piece: ti.types.ndarray(dtype=ti.i32, ndim=1), surface_site: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 crack_normal: ti.types.ndarray(dtype=vec3, ndim=1), best_triangle: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 found: ti.types.ndarray(dtype=ti.i32, ndim=1), found_offset: ti.types.ndarray(dtype=ti.i32, ndim=1),
                 partial: ti.types.ndarray(dtype=ti.i32, ndim=1), n_surface: ti.i32, buckets: ti.i32):
        """Each surface node's closest triangle it may touch within the radius (the smallest
        (distance, -facing, triangle id) over its cell's candidates), then the nodes that found
        one compacted in ascending order."""
        r = self.radius[None]
        for s in range(n_surface):
            i, site, n_i = surface_node[s], surface_site[s], crack_normal[s]
            p = x[i]
            best, best_d, best_facing = -1, 0.0, 0.0
            cell_f = ti.floor(p / cell)
            if (ti.abs(cell_f) < CELL_LIMIT).all():
                home = ti.cast(cell_f, ti.i32)
                b = bucket_of(home, buckets - 1)
                for j in range(bucket_offset[b], bucket_offset[b + 1]):
                    t = bucket_triangle[j]
                    tri = triangles[t]
                    listed = (home >= cell_lo[t]).all() and (home <= cell_hi[t]).all()
                    twin = (triangle_site[t] == site).any()
                    other = (triangle_piece[t] != surface_piece[s] or twin) and tri[0] != i and tri[1] != i and tri[2] != i
                    if listed and other:
                        a, bb, c = x[tri[0]], x[tri[1]], x[tri[2]]
                        d = point_triangle_distance(p, a, bb, c, closest_point(p, a, bb, c))
                        if d <= r and (best < 0 or d < best_d):
                            best, best_d, best_facing = t, d, facing(a, bb, c, n_i)
                        elif d <= r and d == best_d:  # a tie: the node's twin's 1-ring about it, say
                            f = facing(a, bb, c, n_i)
                            if f > best_facing or (f == best_facing and t < best):
                                best, best_facing = t, f
            best_triangle[s] = best
            found[s] = 1 if best >= 0 else 0
        exclusive_scan(found, found_offset, n_surface, partial)
        self.count[None] = found_offset[n_surface]
        for s in range(n_surface):
            if found[s]:
                q, i, t = found_offset[s], surface_node[s], best_triangle[s]
                tri = triangles[t]
                p, a, b, c = x[i], x[tri[0]], x[tri[1]], x[tri[2]]
                bary = closest_point(p, a, b, c)
                self.pair_node[q] = i
                self.pair_triangle[q] = t
                self.pair_corners[q] = tri
                self.pair_bary[q] = bary
                self.pair_distance[q] = point_triangle_distance(p, a, b, c, bary)
                self.pair_within[q] = 1 if triangle_piece[t] == surface_piece[s] else 0

    @ti.kernel
    def _crack_normals(self, x: ti.template(), triangles: ti.types.ndarray(dtype=ivec3, ndim=1),
                       crack_offset: ti.types.ndarray(dtype=ti.i32, ndim=1), crack_face: ti.types.ndarray(dtype=ti.i32, ndim=1),
                       crack_normal: ti.types.ndarray(dtype=vec3, ndim=1), n_surface: ti.i32):
        """Each surface node's crack normal: its crack faces' cross products gathered in row
        order, normalised and negated (PieceSurface.crack_normals, bit for bit in f64)."""
        for s in range(n_surface):
            total = vec3(0.0)
            for j in range(crack_offset[s], crack_offset[s + 1]):
                tri = triangles[crack_face[j]]
                a, b, c = x[tri[0]], x[tri[1]], x[tri[2]]
                total += (b - a).cross(c - a)
            length = total.norm()
            normal = vec3(0.0)
            if length > 0:
                normal = -(total / length)
            crack_normal[s] = normal

    # -- host views (tests, diagnostics) -----------------------------------------------------------
    def pairs(self):
        """The found pairs as sim.collision.host_pairs.Pairs (a read-back)."""
        from fissure.sim.collision.host_pairs import Pairs

        p = int(self.count[None])
        return Pairs(self.pair_node.to_numpy()[:p].astype(np.int64), self.pair_triangle.to_numpy()[:p].astype(np.int64),
                     self.pair_bary.to_numpy()[:p].astype(np.float64), self.pair_distance.to_numpy()[:p].astype(np.float64))


def _upload(buffer, values: np.ndarray) -> None:
    """values into the leading rows of an ndarray (the rest zero)."""
    out = np.zeros(buffer.shape + tuple(getattr(buffer, "element_shape", ())), dtype=values.dtype)
    out[: len(values)] = values
    buffer.from_numpy(out)
