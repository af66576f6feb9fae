"""The pairs of contact between pieces (sim.terms.contact.pieces, whose docstring gives the
physics): each pair's stencil (a surface node and a triangle of another piece, or of its own
across a crack), weights, normal, thickness, stiffness and friction's lagged force, found at the
start of every step on the device (sim.collision.pair_search) or, as the reference, on the host
(sim.collision.host_pairs), and the node->slot list the solver gathers the pairs' slots over."""
import numpy as np
import taichi as ti

from fissure.sim.collision.narrow_phase import closest_point, point_triangle_distance
from fissure.sim.collision.pair_search import PairSearch
from fissure.sim.model.body import FREE, RIGID, leading
from fissure.sim.model.graph import csr_from_pairs, padded_offsets
from fissure.sim.reduce import BLOCK, block_bounds, exclusive_scan, n_blocks, serial_max, sort_rows
from fissure.sim.terms.contact.penalty import GROUND_PENALTY

vec3 = ti.math.vec3
vec4 = ti.math.vec4
ivec4 = ti.math.ivec4
THICKNESS = 0.1  # element sizes: the gap at which pieces start to push each other apart
RAMP = 2.0  # thicknesses: the overlap over which the penalty's stiffness rises from 0 to k_p
SEARCH_RADIUS = 0.75  # element sizes: pairs are looked for this far beyond the motion of the step


@ti.data_oriented
class PiecePairs:
    def __init__(self, body, inertia):
        self.body = body
        self.dt = inertia.dt
        self.majorise = inertia.majorise_friction
        cap = body.node_capacity  # at most one pair per node
        self.capacity = cap
        self.count = ti.field(ti.i32, ())
        self.stencil = ti.Vector.field(4, ti.i32, cap)  # node, triangle's a, b, c
        self.weight = ti.Vector.field(4, float, cap)  # 1, -beta_a, -beta_b, -beta_c
        self.normal = ti.Vector.field(3, float, cap)
        self.stiffness = ti.field(float, cap)
        self.pair_thickness = ti.field(float, cap)  # d_p (module docstring)
        self.friction_weight = ti.field(float, cap)  # friction * lambda_p
        self.thickness = ti.field(float, ())
        self.pass_limit = ti.field(float, ())
        self.slot_vec = ti.Vector.field(3, float, 4 * cap)
        self.node_offsets = ti.field(ti.i32, cap + 1)
        self.node_slots = ti.field(ti.i32, 4 * cap)
        self.search = PairSearch(cap)
        self._kept = ti.field(ti.i32, cap)  # found pair q has a free node or a chip's corner
        self._kept_offset = ti.field(ti.i32, cap + 1)  # its slot among the kept ones
        self._node_fill = ti.field(ti.i32, cap)  # slots per node, then the row's fill
        self._partial = ti.field(ti.i32, n_blocks(cap + 1))
        self._reach_partial = ti.field(float, n_blocks(cap))
        self.elastic_penalty = 0.0
        self.length_scale = 1.0
        self.friction = 0.0
        self.clear()


    def clear(self) -> None:
        """No pairs (their slots are no longer gathered either)."""
        self.count[None] = 0
        self.node_offsets.fill(0)
        self._loaded = 0
        self.stencils = np.zeros((0, 4), np.int32)  # the pairs' node ids on the host (coarse layout)

    def load(self, stencil: np.ndarray, weight: np.ndarray, normal: np.ndarray, start_gap: np.ndarray,
             thickness: np.ndarray, mass: np.ndarray, n_nodes: int, limp: np.ndarray) -> None:
        """The step's pairs (stencil [P, 4] node ids, weight [P, 4], normal [P, 3], their gaps at
        the start of the step and their thickness d_p; `limp`: pairs whose node only limp tets
        hold, which get no elastic floor on their stiffness)."""
        p = len(stencil)
        if p > self.capacity:
            raise ValueError(f"{p} contact pairs: at most {self.capacity}")
        self.count[None] = p
        self._loaded = p
        self.stencils = np.ascontiguousarray(stencil, dtype=np.int32)
        dt = float(self.dt[None])
        stiffness = np.maximum(GROUND_PENALTY * mass[stencil[:, 0]] / dt**2, np.where(limp, 0.0, self.elastic_penalty))
        ramp = RAMP * THICKNESS * self.length_scale
        overlap = np.clip(np.maximum(thickness, 0.0) - start_gap, 0.0, ramp)
        lagged = self.friction * stiffness * overlap**2 / (2.0 * ramp)  # the penalty's force (ramp capped)
        csr = csr_from_pairs(stencil.reshape(-1), np.arange(4 * p, dtype=np.int32), n_nodes)
        offsets = padded_offsets(csr, self.capacity)
        self._upload(_padded(stencil, self.capacity, np.int32), _padded(weight, self.capacity),
                     _padded(normal, self.capacity), _padded(stiffness, self.capacity),
                     _padded(lagged, self.capacity), _padded(thickness, self.capacity), offsets,
                     _padded(csr.items, 4 * self.capacity, np.int32))

    @ti.kernel
    def _upload(self, stencil: ti.types.ndarray(dtype=ti.i32, ndim=2), weight: ti.types.ndarray(dtype=ti.f64, ndim=2),
                normal: ti.types.ndarray(dtype=ti.f64, ndim=2), stiffness: ti.types.ndarray(dtype=ti.f64, ndim=1),
                lagged: ti.types.ndarray(dtype=ti.f64, ndim=1), thickness: ti.types.ndarray(dtype=ti.f64, ndim=1), offsets: ti.types.ndarray(dtype=ti.i32, ndim=1), slots: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        for p in range(stencil.shape[0]):
            for a in ti.static(range(4)):
                self.stencil[p][a] = stencil[p, a]
                self.weight[p][a] = weight[p, a]
            self.normal[p] = vec3(normal[p, 0], normal[p, 1], normal[p, 2])
            self.stiffness[p] = stiffness[p]
            self.friction_weight[p] = lagged[p]
            self.pair_thickness[p] = thickness[p]
        for i in range(offsets.shape[0]):
            self.node_offsets[i] = offsets[i]
        for j in range(slots.shape[0]):
            self.node_slots[j] = slots[j]

    # -- pairs of the step -------------------------------------------------------------------
    def find(self, surface) -> int:
        """Pairs for the step from the body's x_prev (its x is the prediction) on `surface`
        (sim.collision.host_pairs.PieceSurface), on the device; returns their number. Pairs whose four
        nodes are all held (not free) are left out, but for a chip's corner (RIGID: it meets a
        held piece or another chip as a moving plane, chip_corner_planes); a pairless surface (one piece, no crack in
        it) has none. Read back: the grid's size, the pairs' number and their stencils
        (sim.solver.coarse lays its blocks out over them); a new surface object is uploaded
        first."""
        if surface.pairless:
            if self._loaded:
                self.clear()
            return 0
        body, h = self.body, self.length_scale
        self.search.set_surface(surface)
        self._search_radius(body.n_nodes, SEARCH_RADIUS * h)
        self.search.run(body.x_prev, cell=h)
        self._take_pairs(THICKNESS * h, RAMP * THICKNESS * h, self.elastic_penalty, self.friction)
        self._node_slots(body.n_nodes)
        p = int(self.count[None])
        stencils = np.zeros((p, 4), np.int32)
        if p:
            self._copy_stencils(stencils)
        self.stencils = stencils
        self._loaded = p
        return p

    @ti.kernel
    def _search_radius(self, n: ti.i32, base: float):
        """base + twice the farthest a free node moves from x_prev to the prediction x, or a
        chip's corner (RIGID) at its speed over the step (a pair may close from both sides)."""
        x0, x, v, bc = ti.static(self.body.x_prev, self.body.x, self.body.v, self.body.bc)
        dt = self.dt[None]
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            reach = 0.0
            for i in range(lo, hi):
                if bc[i] == FREE:
                    reach = ti.max(reach, (x[i] - x0[i]).norm())
                elif bc[i] == RIGID:  # a chip, which moves after the solve (sim.fracture.chips)
                    reach = ti.max(reach, v[i].norm() * dt)
            self._reach_partial[blk] = reach
        self.search.radius[None] = base + 2.0 * serial_max(self._reach_partial, nb)

    @ti.kernel
    def _take_pairs(self, nominal: float, ramp: float, elastic_penalty: float, friction: float):
        """The found pairs with a free node or a chip's corner, compacted in their order, and
        their terms."""
        bc = ti.static(self.body.bc)
        n_found = self.search.count[None]
        for q in range(n_found):
            tri = self.search.pair_corners[q]
            node_bc = bc[self.search.pair_node[q]]
            free = node_bc == FREE or bc[tri[0]] == FREE or bc[tri[1]] == FREE or bc[tri[2]] == FREE
            self._kept[q] = 1 if free or node_bc == RIGID else 0
        exclusive_scan(self._kept, self._kept_offset, n_found, self._partial)
        self.count[None] = self._kept_offset[n_found]
        for q in range(n_found):
            if self._kept[q]:
                self._load_pair(self._kept_offset[q], q, nominal, ramp, elastic_penalty, friction)

    @ti.func
    def _load_pair(self, p, q, nominal, ramp, elastic_penalty, friction):
        """Pair p from found pair q: the module docstring's n_p, beta, d_p, k_p and friction's
        lagged normal force (the arithmetic of load and find_on_host, bit for bit in f64)."""
        x0, rest, mass = ti.static(self.body.x_prev, self.body.rest, self.body.mass)
        i, tri, beta = self.search.pair_node[q], self.search.pair_corners[q], self.search.pair_bary[q]
        s = ivec4(i, tri[0], tri[1], tri[2])
        a, b, c = x0[tri[0]], x0[tri[1]], x0[tri[2]]
        normal = (b - a).cross(c - a)
        length = normal.norm()
        if length > 0:
            normal = normal / length
        ra, rb, rc = rest[tri[0]], rest[tri[1]], rest[tri[2]]
        rest_distance = point_triangle_distance(rest[i], ra, rb, rc, closest_point(rest[i], ra, rb, rc))
        w = vec4(1.0, -beta[0], -beta[1], -beta[2])
        start_gap = normal.dot(w[0] * x0[s[0]] + w[1] * x0[s[1]] + w[2] * x0[s[2]] + w[3] * x0[s[3]])
        thickness = ti.min(nominal, rest_distance)
        deepest_pushed = 0.0 if self.search.pair_within[q] == 0 else thickness - ramp
        if start_gap < deepest_pushed:
            thickness = start_gap  # an overlap found is held, not undone (module docstring)
        dt = self.dt[None]
        floor = elastic_penalty
        if self.search.pair_within[q] != 0 and self._stiffness_share(i) <= 0:
            floor = 0.0  # a node of limp tets only: nothing elastic holds it (module docstring)
        k = ti.max(GROUND_PENALTY * mass[i] / (dt * dt), floor)
        overlap = ti.min(ti.max(ti.max(thickness, 0.0) - start_gap, 0.0), ramp)
        self.stencil[p] = s
        self.weight[p] = w
        self.normal[p] = normal
        self.stiffness[p] = k
        self.pair_thickness[p] = thickness
        self.friction_weight[p] = friction * k * (overlap * overlap) / (2.0 * ramp)  # the penalty's force (ramp capped)

    @ti.func
    def _stiffness_share(self, i):
        """The largest degradation over node i's tets (0: only limp tets hold it)."""
        out = 0.0
        for j in range(self.body.node_offsets[i], self.body.node_offsets[i + 1]):
            out = ti.max(out, self.body.degradation[self.body.node_slots[j] // 4])
        return out

    @ti.kernel
    def _node_slots(self, n: ti.i32):
        """The node->slot CSR of the pairs (slot 4p + a is node a of pair p): counts, prefix sum,
        fill, each row then ascending (sim.model.graph.csr_from_pairs's order)."""
        p = self.count[None]
        for i in range(n):
            self._node_fill[i] = 0
        for q in range(p):
            for a in ti.static(range(4)):
                ti.atomic_add(self._node_fill[self.stencil[q][a]], 1)
        exclusive_scan(self._node_fill, self.node_offsets, n, self._partial)
        for i in range(n + 1, self.capacity + 1):
            self.node_offsets[i] = self.node_offsets[n]
        for i in range(n):
            self._node_fill[i] = 0
        for q in range(p):
            for a in ti.static(range(4)):
                node = self.stencil[q][a]
                self.node_slots[self.node_offsets[node] + ti.atomic_add(self._node_fill[node], 1)] = 4 * q + a
        sort_rows(self.node_offsets, self.node_slots, n)

    @ti.kernel
    def _copy_stencils(self, out: ti.types.ndarray(dtype=ti.i32, ndim=2)):
        for p in range(out.shape[0]):
            for a in ti.static(range(4)):
                out[p, a] = self.stencil[p][a]

    def find_on_host(self, surface) -> int:
        """find on the host (numpy: sim.collision.host_pairs.surface_pairs, then load): the reference the
        device path is tested against."""
        if surface.pairless:
            if self._loaded:
                self.clear()
            return 0
        from fissure.sim.collision.host_pairs import surface_pairs

        n, body = self.body.n_nodes, self.body
        x_start, x_predicted, rest, mass = (leading(f, n).astype(np.float64)
                                            for f in (body.x_prev, body.x, body.rest, body.mass))
        bc = leading(body.bc, n)
        free = bc == FREE
        moves = np.concatenate([np.linalg.norm(x_predicted - x_start, axis=1)[free],
                                np.linalg.norm(leading(body.v, n).astype(np.float64), axis=1)[bc == RIGID] * float(self.dt[None])])
        reach = float(moves.max()) if moves.size else 0.0
        h = self.length_scale
        pairs = surface_pairs(x_start, surface, SEARCH_RADIUS * h + 2.0 * reach, cell=h)
        tri = surface.triangles[pairs.triangle]
        stencil = np.column_stack([pairs.node, tri]).astype(np.int32)
        moving = free[stencil].any(axis=1) | (bc[stencil[:, 0]] == RIGID)
        stencil, bary, tri = stencil[moving], pairs.bary[moving], tri[moving]
        a, b, c = (x_start[tri[:, k]] for k in range(3))
        normal = np.cross(b - a, c - a)
        normal /= np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-300)
        rest_distance = _rest_distance(rest, stencil)
        weight = np.column_stack([np.ones(len(stencil)), -bary])
        moved = weight[:, :1] * x_start[stencil[:, 0]]  # summed node after node, as on the device
        for k in range(1, 4):
            moved = moved + weight[:, k : k + 1] * x_start[stencil[:, k]]
        start_gap = (normal[:, 0] * moved[:, 0] + normal[:, 1] * moved[:, 1]) + normal[:, 2] * moved[:, 2]
        nominal = np.minimum(THICKNESS * h, rest_distance)
        within = surface.triangle_piece[pairs.triangle] == surface.node_piece[pairs.node]
        deepest_pushed = np.where(within[moving], nominal - RAMP * THICKNESS * h, 0.0)
        thickness = np.where(start_gap < deepest_pushed, start_gap, nominal)  # an overlap found is held
        limp = within[moving] & (_stiffness_share(body, n)[stencil[:, 0]] <= 0)
        self.load(stencil, weight, normal, start_gap, thickness, mass, n, limp)
        return len(stencil)


def _stiffness_share(body, n: int) -> np.ndarray:
    """PieceContact._stiffness_share of every node (host)."""
    T = body.tets_numpy()
    degradation = leading(body.degradation, len(T))
    out = np.zeros(n)
    np.maximum.at(out, T.reshape(-1), np.repeat(degradation, 4))
    return out


def _rest_distance(rest: np.ndarray, stencil: np.ndarray) -> np.ndarray:
    """Each pair's point-triangle distance in the rest mesh (0 across a crack: they were one)."""
    from fissure.sim.collision.host_pairs import closest_points

    p, a, b, c = (rest[stencil[:, k]] for k in range(4))
    bary = closest_points(p, a, b, c)
    return np.linalg.norm(p - (bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c), axis=1)


def _padded(values: np.ndarray, rows: int, dtype=np.float64) -> np.ndarray:
    values = np.asarray(values, dtype=dtype)
    out = np.zeros((max(rows, 1),) + values.shape[1:], dtype=dtype)
    out[: len(values)] = values
    return out
