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

from fissure.sim.collision.host_pairs import PieceSurface
from fissure.sim.fracture import topology as cracks
from fissure.sim.model.body import RIGID
from fissure.sim.reduce import BLOCK, block_bounds
from fissure.sim.terms.contact import penalty
from fissure.sim.terms.contact.penalty import ELASTIC_PENALTY
from fissure.sim.terms.contact.piece_pairs import RAMP, SEARCH_RADIUS, THICKNESS, PiecePairs
from fissure.sim.terms.contract import Term

vec3 = ti.math.vec3
vec4 = ti.math.vec4
mat3 = ti.math.mat3
PASS_LIMIT = 0.25  # element sizes: no line-search step takes a pair's gap below minus this
# m/s: below it friction between pieces is static (smoothed). Fifty times the ground's: a stiffer
# static regime couples node and triangle more strongly than the preconditioner (its diagonal
# blocks) can follow, and the linear solves multiply
SLIP_VELOCITY = 5e-2
__all__ = ["PASS_LIMIT", "RAMP", "SEARCH_RADIUS", "SLIP_VELOCITY", "THICKNESS", "PieceContact"]


@ti.data_oriented
class PieceContact(PiecePairs, Term):
    """The stencil term over the pairs of PiecePairs (sim.terms.contact.piece_pairs)."""

    name = "pieces"

    def __init__(self, body, inertia):
        super().__init__(body, inertia)
        self.across_cracks = False
        self.surface = None  # sim.collision.host_pairs.PieceSurface, from topology_changed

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
