"""Contact between pieces: a stencil term of the implicit solve (each pair couples a surface node
with the three nodes of a triangle of another piece, or of its own across a crack;
sim.solver.system gathers its slots over its own node->slot list, after the tets').

For pair p = (node i, triangle abc) found at the start of the step (on the device: sim.collision.pair_search,
whose host reference is sim.collision.host_pairs), with the triangle's outward unit normal n_p and the
barycentric coordinates beta of the closest point then (both held for the step), the gap is
linear in x,

    g_p(x) = n_p . (x_i - beta_a x_a - beta_b x_b - beta_c x_c),

and the energy a penalty on a gap below the pair's contact thickness d_p:

    E_p = k_p / 2 max(d_p - g_p, 0)^2,   k_p = max(GROUND_PENALTY m_i / dt^2, ELASTIC_PENALTY E h)

(made C2 at the kink). d_p = THICKNESS h, so a node rests a tenth of an element off the other
piece, except across a fresh crack: there the node and its closest point were one point of the
rest mesh, and d_p = the node's distance to the triangle at rest (0), so the crack's faces only may
not pass each other (a thickness would push them apart with energy the tear never had). There
the node sits on its twin, every triangle of the twin's 1-ring is at the same distance, and the
tie goes to the one that faces the node most squarely (sim.collision.host_pairs), not to an outer face
or a step of a jagged crack, whose normal would read shear along the crack as penetration. The same
holds across a crack that has not cut its piece in two (self-contact, World's
piece_self_contact: a node meets its twin's crack 1-ring, sim.collision.host_pairs). A pair found
overlapping between pieces (limp broken tets fold into the other side before the crack opens)
keeps its overlap as its d_p: it may not get deeper, and is not thrown apart (pushing limp folded
tets and chips back out made the quick slab with debris 9x slower: 266 s against 29 s). Within
one piece only an overlap deeper than the ramp is held; a shallower one keeps the nominal d_p and
is pushed back out: holding every overlap found ratchets, a pair sinking a little each step and
keeping it, and the flanks of a slit pushed shut passed each other by 0.58 of an element. Such a
pair whose node only limp tets hold (degradation 0 in all of them) gets no elastic floor on k_p:
nothing elastic holds the node, and E h against its inertia m / dt^2 (2e6 against 9 N/m on the
full slab) flung it out of a shallow overlap at 1,000 m/s.
Friction's normal force is the penalty's at the start of
the step, its overlap capped at the ramp.

(the colliders' stiffness: sim.terms.contact.colliders). Its Hessian k_p w w^T (w = (n, -beta_a n, ...)) is
PSD. The line search caps every step so that no pair's gap falls more than PASS_LIMIT h below
min(its gap, 0) along its normal (exact for the linear gap): a node cannot be carried through a
piece within a step, and the pairs are found again at the next one. Friction is the ground's lagged potential
(sim.terms.contact.ground) on the pair's relative slip over the step, u_p = P_n sum_a w_a (x_a - x_a^n), with
the normal force k_p max(d - g_p(x^n), 0) at the start of the step."""
import numpy as np
import taichi as ti

from sim.collision.host_pairs import PieceSurface
from sim.collision.pair_search import PairSearch, closest_point, exclusive_scan, point_triangle_distance, sort_rows
from sim.fracture import topology as cracks
from sim.model.body import FREE, RIGID, leading
from sim.model.graph import csr_from_pairs, padded_offsets
from sim.reduce import BLOCK, block_bounds, n_blocks, serial_max
from sim.terms.contact import penalty
from sim.terms.contact.penalty import ELASTIC_PENALTY, GROUND_PENALTY
from sim.terms.contract import Term

vec3 = ti.math.vec3
vec4 = ti.math.vec4
ivec4 = ti.math.ivec4
mat3 = ti.math.mat3
THICKNESS = 0.1  # element sizes: the gap at which pieces start to push each other apart
RAMP = 2.0  # thicknesses: the overlap over which the penalty's stiffness rises from 0 to k_p
PASS_LIMIT = 0.25  # element sizes: no line-search step takes a pair's gap below minus this
# m/s: below it friction between pieces is static (smoothed). Fifty times the ground's: a stiffer
# static regime couples node and triangle more strongly than the preconditioner (its diagonal
# blocks) can follow, and the linear solves multiply
SLIP_VELOCITY = 5e-2
SEARCH_RADIUS = 0.75  # element sizes: pairs are looked for this far beyond the motion of the step


@ti.data_oriented
class PieceContact(Term):
    name = "pieces"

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
        self.across_cracks = False
        self.surface = None  # sim.collision.host_pairs.PieceSurface, from topology_changed
        self.clear()

    def configure(self, settings, scale) -> None:
        """`settings`: sim.terms.registry.PieceContactSettings (friction, across_cracks); no pairs
        and no surface until the World's topology_changed."""
        length_scale = float(scale.length)
        self.length_scale = length_scale
        self.friction = float(settings.friction)
        self.across_cracks = bool(settings.across_cracks)
        self.elastic_penalty = ELASTIC_PENALTY * scale.youngs_modulus * length_scale
        self.thickness[None] = THICKNESS * length_scale
        self.pass_limit[None] = PASS_LIMIT * length_scale
        self.surface = None
        self.clear()

    def begin_step(self, time: float, dt: float, n_nodes: int) -> None:
        if self.surface is not None:
            self.find(self.surface)

    def topology_changed(self, topology) -> None:
        """The surface to look for pairs on: every piece's boundary, cracks flagged; with
        `across_cracks` each node also knows the rest-mesh node it was split from (its site), so
        that it meets the crack faces around its twin (sim.collision.host_pairs)."""
        tet_piece = cracks.fragments(topology.graph, topology.face_separated)
        surf = cracks.surface(topology.graph, topology.tets, topology.face_separated)
        node_piece = np.zeros(topology.n_nodes, dtype=np.int64)
        node_piece[topology.tets.reshape(-1)] = np.repeat(tet_piece, 4)
        if not self.across_cracks:
            self.surface = PieceSurface(surf.triangles, tet_piece[surf.tet], node_piece, triangle_crack=surf.crack)
            return
        node_site = np.zeros(topology.n_nodes, dtype=np.int64)
        node_site[topology.tets.reshape(-1)] = topology.rest_tets.reshape(-1)
        self.surface = PieceSurface(surf.triangles, tet_piece[surf.tet], node_piece, node_site, surf.crack)

    def meet_chips(self, chips) -> None:
        """The rigid chips' corners paired with a piece meet it as a moving plane (chip_corner_planes)
        with the friction between pieces."""
        chips.clear_planes()
        chips.piece_friction = self.friction
        if self.count[None]:
            self.chip_corner_planes(chips.has_plane, chips.plane_normal, chips.plane_gap, chips.plane_velocity)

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

    # -- the pair's gap ----------------------------------------------------------------------
    @ti.func
    def gap(self, p, x: ti.template()):
        s, w = self.stencil[p], self.weight[p]
        y = w[0] * x[s[0]] + w[1] * x[s[1]] + w[2] * x[s[2]] + w[3] * x[s[3]]
        return self.normal[p].dot(y)

    @ti.func
    def slip(self, p):
        """u_p: the tangential part of the pair's relative motion over the step."""
        s, w, n = self.stencil[p], self.weight[p], self.normal[p]
        x, x0 = ti.static(self.body.x, self.body.x_prev)
        d = vec3(0.0)
        for a in ti.static(range(4)):
            d += w[a] * (x[s[a]] - x0[s[a]])
        return d - d.dot(n) * n

    @ti.func
    def eps(self):
        return SLIP_VELOCITY * self.dt[None]

    @ti.func
    def friction_matrix(self, p):
        return penalty.friction_hessian(self.slip(p), self.normal[p], self.friction_weight[p], self.eps(),
                                         self.majorise[None] != 0)

    @ti.func
    def penalty(self, p):
        """(E, dE/do, d2E/do2) of the overlap o = d - g_p: k o^2 / 2 made C2 at o = 0 by a cubic
        over the first RAMP thicknesses (Newton does not stall on a kink there; a wide ramp keeps
        light contacts, where the equilibrium sits in the ramp, from switching on and off between
        Newton iterations: quick slab with pieces = true, first 60 steps, 38k CG iterations and 20
        unconverged steps at RAMP = 2 against 66k and 26 at 0.5)."""
        o = self.pair_thickness[p] - self.gap(p, self.body.x)
        r = RAMP * self.thickness[None]
        k = self.stiffness[p]
        e, f, c = 0.0, 0.0, 0.0
        if o >= r:
            e, f, c = k * (0.5 * o * o - 0.5 * r * o + r * r / 6.0), k * (o - 0.5 * r), k
        elif o > 0:
            e, f, c = k * o * o * o / (6.0 * r), k * o * o / (2.0 * r), k * o / r
        return e, f, c

    # -- stencil-term interface of sim.solver.system -------------------------------------------
    @ti.func
    def assemble_slots(self):
        """slot 4p + a = dE_p/dx_a."""
        for p in range(self.count[None]):
            _e, push, _c = self.penalty(p)
            f = -push * self.normal[p]
            f += penalty.friction_gradient(self.slip(p), self.friction_weight[p], self.eps())
            for a in ti.static(range(4)):
                self.slot_vec[4 * p + a] = self.weight[p][a] * f

    @ti.func
    def pair_product(self, p, v0, v1, v2, v3):
        """(H_p v)_a = w_a (k n n^T [active] + friction's matrix) sum_b w_b v_b, a = 0..3."""
        w = self.weight[p]
        v = w[0] * v0 + w[1] * v1 + w[2] * v2 + w[3] * v3
        _e, _f, curvature = self.penalty(p)
        f = self.friction_matrix(p) @ v + curvature * self.normal[p].dot(v) * self.normal[p]
        return w[0] * f, w[1] * f, w[2] * f, w[3] * f

    @ti.func
    def product_slots(self, vecs: ti.template()):
        """slot 4p + a = (H_p v)_a."""
        for p in range(self.count[None]):
            s = self.stencil[p]
            f0, f1, f2, f3 = self.pair_product(p, vecs[s[0]], vecs[s[1]], vecs[s[2]], vecs[s[3]])
            self.slot_vec[4 * p] = f0
            self.slot_vec[4 * p + 1] = f1
            self.slot_vec[4 * p + 2] = f2
            self.slot_vec[4 * p + 3] = f3

    @ti.func
    def gather(self, i):
        s = vec3(0.0)
        for j in range(self.node_offsets[i], self.node_offsets[i + 1]):
            s += self.slot_vec[self.node_slots[j]]
        return s

    @ti.func
    def block(self, i):
        """Node i's diagonal block: sum over its pairs of w_a^2 (k n n^T [active] + friction's)."""
        K = mat3(0.0)
        for j in range(self.node_offsets[i], self.node_offsets[i + 1]):
            slot = self.node_slots[j]
            p, a = slot // 4, slot % 4
            w = 0.0
            for b in ti.static(range(4)):  # (no dynamic index into a vector)
                if b == a:
                    w = self.weight[p][b]
            _e, _f, curvature = self.penalty(p)
            K += w * w * (self.friction_matrix(p) + curvature * self.normal[p].outer_product(self.normal[p]))
        return K

    @ti.func
    def energy_block(self, blk):
        """E of the pairs of block blk (fixed order: deterministic sums)."""
        lo, hi = block_bounds(blk, self.count[None])
        acc = 0.0
        for p in range(lo, hi):
            e, _f, _c = self.penalty(p)
            acc += e + penalty.friction_energy(self.slip(p), self.friction_weight[p], self.eps())
        return acc

    @ti.func
    def n_blocks(self):
        return (self.count[None] + BLOCK - 1) // BLOCK

    @ti.func
    def max_step_block(self, blk, dx: ti.template()):
        """The largest fraction of dx that takes no pair of block blk more than pass_limit below
        min(its gap, 0) (a pair already deep must not freeze the whole step)."""
        lo, hi = block_bounds(blk, self.count[None])
        cap = 1.0
        for p in range(lo, hi):
            g = self.gap(p, self.body.x)
            dg = self.gap(p, dx)
            floor = ti.min(g, 0.0) - self.pass_limit[None]
            if dg < 0 and g + dg < floor:
                cap = ti.min(cap, (g - floor) / (-dg))
        return cap

    # -- chips (sim.fracture.chips) ------------------------------------------------------------------------
    @ti.kernel
    def chip_corner_planes(self, has: ti.template(), normal: ti.template(), gap: ti.template(),
                           velocity: ti.template()):
        """Each paired chip corner (a RIGID node) after the solve: the pair's normal, the corner's
        gap to its closest point past the pair's thickness, and that point's velocity (the plane
        sim.fracture.chips.RigidChips meets it on)."""
        x, v, bc = ti.static(self.body.x, self.body.v, self.body.bc)
        for p in range(self.count[None]):
            s, w = self.stencil[p], self.weight[p]
            if bc[s[0]] == RIGID:
                has[s[0]] = 1
                normal[s[0]] = self.normal[p]
                gap[s[0]] = self.gap(p, x) - self.pair_thickness[p]
                velocity[s[0]] = -(w[1] * v[s[1]] + w[2] * v[s[2]] + w[3] * v[s[3]])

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
        from sim.collision.host_pairs import surface_pairs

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
    from sim.collision.host_pairs import closest_points

    p, a, b, c = (rest[stencil[:, k]] for k in range(4))
    bary = closest_points(p, a, b, c)
    return np.linalg.norm(p - (bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c), axis=1)


def _padded(values: np.ndarray, rows: int, dtype=np.float64) -> np.ndarray:
    values = np.asarray(values, dtype=dtype)
    out = np.zeros((max(rows, 1),) + values.shape[1:], dtype=dtype)
    out[: len(values)] = values
    return out
