"""Assembly of the incremental potential from its energy terms (sim.terms):

    E(x) = E_inertia(x) + sum_t f_t V_t Psi_t(F_t) + sum of the other node terms (ground, ...)
           + sum of the stencil terms (contact between pieces: sim.terms.contact.pieces)

with Psi_t the body's tet law (the sum of its tet terms) at the elastic deformation gradient F_t
and f_t the tet's degradation (Mandal et al. 2022 suppl. eq. 18; each term weights itself). The Hessian is never
assembled: products compute each tet's contribution into its four node slots, then every node
gathers its slots over the node->slot CSR in a fixed order (no float atomics), before and after
the node terms; a stencil term (one that couples a few nodes, like a contact pair) has its own
slots and node->slot list, gathered the same way. Only free nodes are degrees of freedom (Dirichlet, kinematic and rigid-chip
nodes are projected out). This is the only place that combines terms; the solver's kernels call
the ti.funcs here and never name a term."""
import numpy as np
import taichi as ti

from fissure.sim import fem
from fissure.sim.model.body import FREE, Body
from fissure.sim.reduce import BLOCK, block_bounds, n_blocks, serial_max, serial_min, serial_sum

vec3 = ti.math.vec3
mat3 = ti.math.mat3


@ti.data_oriented
class IncrementalPotential:
    def __init__(self, body: Body, law, inertia, node_terms=(), stencil_terms=()):
        self.body = body
        self.law = law
        self.inertia = inertia
        self.node_terms = list(node_terms)
        self.stencil_terms = list(stencil_terms)
        self.step_capped_terms = [t for t in self.node_terms if hasattr(t, "max_step")]
        nc, m = body.node_capacity, body.tet_capacity
        self.stencil_blocks = sum(n_blocks(t.capacity) for t in self.stencil_terms)
        self.grad = ti.Vector.field(3, float, nc)
        self.block_inv = ti.Matrix.field(3, 3, float, nc)  # inverse diagonal blocks (block Jacobi)
        self.slot_vec = ti.Vector.field(3, float, 4 * m)
        self.slot_block = ti.Matrix.field(3, 3, float, 4 * m)
        self.partial = ti.field(float, n_blocks(nc) + n_blocks(m) + self.stencil_blocks)
        self.project = ti.field(ti.i32, ())  # 1: PSD-projected tet Hessians (projected Newton)
        self.project[None] = 1

    # -- per node / per tet --------------------------------------------------------------------
    @ti.func
    def is_dof(self, i):
        return self.body.bc[i] == FREE

    @ti.func
    def tet_F(self, t):
        T = self.body.tets[t]
        x = ti.static(self.body.x)
        return fem.deformation_gradient(x[T[0]], x[T[1]], x[T[2]], x[T[3]], self.body.Binv[t])

    @ti.func
    def gather(self, i, slots: ti.template()):
        s = vec3(0.0)
        for j in range(self.body.node_offsets[i], self.body.node_offsets[i + 1]):
            s += slots[self.body.node_slots[j]]
        return s

    @ti.func
    def node_block(self, i):
        """The node terms' whole Hessian at node i (inertia first; the stencil terms reach the
        coarse matrix through their own stencils: stencil_product)."""
        K = self.inertia.block(i)
        for k in ti.static(range(len(self.node_terms))):
            K += self.node_terms[k].block(i)
        return K

    @ti.func
    def stencil_nodes(self, q):
        """The four nodes of stencil q, the stencil terms' stencils numbered term after term."""
        nodes = ti.Vector([0, 0, 0, 0])
        first = 0
        for k in ti.static(range(len(self.stencil_terms))):
            count = self.stencil_terms[k].count[None]
            if first <= q < first + count:
                nodes = self.stencil_terms[k].stencil[q - first]
            first += count
        return nodes

    @ti.func
    def stencil_product(self, q, v0, v1, v2, v3):
        """H_q (v0, v1, v2, v3) of stencil q, per node (numbered as stencil_nodes)."""
        f0, f1, f2, f3 = vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0)
        first = 0
        for k in ti.static(range(len(self.stencil_terms))):
            count = self.stencil_terms[k].count[None]
            if first <= q < first + count:
                f0, f1, f2, f3 = self.stencil_terms[k].pair_product(q - first, v0, v1, v2, v3)
            first += count
        return f0, f1, f2, f3

    def host_stencils(self):
        """The stencil terms' stencils [P, 4] in stencil_nodes order (numpy), or None."""
        if not self.stencil_terms:
            return None
        return np.concatenate([t.stencils for t in self.stencil_terms])

    @ti.func
    def tet_product(self, t, v0, v1, v2, v3):
        """H_t (v0, v1, v2, v3): the tet law's product, per vertex."""
        return fem.vertex_forces(self.law.product(t, fem.edge_matrix(v0, v1, v2, v3)))

    # -- assembly ------------------------------------------------------------------------------
    @ti.kernel
    def assemble(self, n: ti.i32, m: ti.i32):
        """Gradient of E, the tet terms' product data and the inverse diagonal blocks at the
        current x."""
        for t in range(m):
            g0, g1, g2, g3, K0, K1, K2, K3 = self.law.assemble(t, self.tet_F(t), self.project[None] != 0)
            self.slot_vec[4 * t] = g0  # dE/dx_a = sum_k w_k P_k b_a
            self.slot_vec[4 * t + 1] = g1
            self.slot_vec[4 * t + 2] = g2
            self.slot_vec[4 * t + 3] = g3
            self.slot_block[4 * t] = K0
            self.slot_block[4 * t + 1] = K1
            self.slot_block[4 * t + 2] = K2
            self.slot_block[4 * t + 3] = K3
        for k in ti.static(range(len(self.stencil_terms))):
            self.stencil_terms[k].assemble_slots()
        for i in range(n):
            g = vec3(0.0)
            Kinv = mat3(0.0)
            if self.is_dof(i):
                g = self.inertia.gradient(i)
                K = self.inertia.block(i)
                for j in range(self.body.node_offsets[i], self.body.node_offsets[i + 1]):
                    s = self.body.node_slots[j]
                    g += self.slot_vec[s]
                    K += self.slot_block[s]
                for k in ti.static(range(len(self.node_terms))):
                    g += self.node_terms[k].gradient(i)
                    K += self.node_terms[k].block(i)
                for k in ti.static(range(len(self.stencil_terms))):
                    g += self.stencil_terms[k].gather(i)
                    K += self.stencil_terms[k].block(i)
                Kinv = fem.spd_inverse3(K)
            self.grad[i] = g
            self.block_inv[i] = Kinv

    @ti.kernel
    def tet_forces(self, n: ti.i32, m: ti.i32, out: ti.types.ndarray()):
        """out[i] = the tet terms' gradient dE/dx_i at every node, held ones included (the force
        what holds a node must balance: sim.world.measures), gathered over the node->slot CSR.
        slot_vec is scratch between solves."""
        for t in range(m):
            g0, g1, g2, g3 = self.law.gradient(t, self.tet_F(t))
            self.slot_vec[4 * t] = g0
            self.slot_vec[4 * t + 1] = g1
            self.slot_vec[4 * t + 2] = g2
            self.slot_vec[4 * t + 3] = g3
        for i in range(n):
            g = self.gather(i, self.slot_vec)
            for c in ti.static(range(3)):
                out[i, c] = g[c]

    @ti.kernel
    def tet_stresses(self, m: ti.i32, out: ti.types.ndarray()):
        """out[t] = the Cauchy stress each tet carries (Pa): sum_k w_k P_k / V_t, degraded, as sigma =
        P F^T / J (exports and tests)."""
        for t in range(m):
            F = self.tet_F(t)
            sigma = fem.cauchy_stress(F, self.law.weighted_pk1(t, F) / self.body.rest_volume[t])
            for r in ti.static(range(3)):
                for c in ti.static(range(3)):
                    out[t, r, c] = sigma[r, c]

    @ti.func
    def product_slots(self, vecs: ti.template(), m):
        """slot_vec[4t + a] = (H_t v)_a, the per-tet products before gathering."""
        for t in range(m):
            T = self.body.tets[t]
            f0, f1, f2, f3 = self.tet_product(t, vecs[T[0]], vecs[T[1]], vecs[T[2]], vecs[T[3]])
            self.slot_vec[4 * t] = f0
            self.slot_vec[4 * t + 1] = f1
            self.slot_vec[4 * t + 2] = f2
            self.slot_vec[4 * t + 3] = f3
        for k in ti.static(range(len(self.stencil_terms))):
            self.stencil_terms[k].product_slots(vecs)

    @ti.func
    def product_node(self, i, vecs: ti.template()):
        """(H v)_i after product_slots: inertia, the gathered tet slots, the other node terms."""
        out = vec3(0.0)
        if self.is_dof(i):
            out = self.inertia.product(i, vecs[i]) + self.gather(i, self.slot_vec)
            for k in ti.static(range(len(self.node_terms))):
                out += self.node_terms[k].product(i, vecs[i])
            for k in ti.static(range(len(self.stencil_terms))):
                out += self.stencil_terms[k].gather(i)
        return out

    @ti.kernel
    def apply_hessian(self, n: ti.i32, m: ti.i32, vecs: ti.template(), out: ti.template()):
        """out = H vecs."""
        self.product_slots(vecs, m)
        for i in range(n):
            out[i] = self.product_node(i, vecs)

    @ti.kernel
    def energy(self, n: ti.i32, m: ti.i32) -> float:
        """E(x) at the current positions (deterministic block sums)."""
        nbt = (m + BLOCK - 1) // BLOCK
        nbn = (n + BLOCK - 1) // BLOCK
        nbs = self._stencil_block_count()
        for blk in range(nbt + nbn + nbs):
            acc = 0.0
            if blk >= nbt + nbn:
                acc = self._stencil_energy(blk - nbt - nbn)
            elif blk < nbt:
                lo, hi = block_bounds(blk, m)
                for t in range(lo, hi):
                    acc += self.law.energy(t, self.tet_F(t))
            else:
                lo, hi = block_bounds(blk - nbt, n)
                for i in range(lo, hi):
                    if self.is_dof(i):
                        acc += self.inertia.energy(i)
                        for k in ti.static(range(len(self.node_terms))):
                            acc += self.node_terms[k].energy(i)
            self.partial[blk] = acc
        return serial_sum(self.partial, nbt + nbn + nbs)

    @ti.func
    def _stencil_block_count(self):
        count = 0
        for k in ti.static(range(len(self.stencil_terms))):
            count += self.stencil_terms[k].n_blocks()
        return count

    @ti.func
    def _stencil_energy(self, blk):
        """The energy of block blk of the stencil terms' pairs, numbered term after term."""
        acc = 0.0
        first = 0
        for k in ti.static(range(len(self.stencil_terms))):
            nb = self.stencil_terms[k].n_blocks()
            if first <= blk < first + nb:
                acc = self.stencil_terms[k].energy_block(blk - first)
            first += nb
        return acc

    @ti.kernel
    def elastic_energy(self, m: ti.i32) -> float:
        """sum_t f_t V_t Psi_t(F_t), stored energy only (diagnostics and energy tests)."""
        nbt = (m + BLOCK - 1) // BLOCK
        for blk in range(nbt):
            lo, hi = block_bounds(blk, m)
            acc = 0.0
            for t in range(lo, hi):
                acc += self.law.stored_energy(t, self.tet_F(t))
            self.partial[blk] = acc
        return serial_sum(self.partial, nbt)

    @ti.func
    def energy_density(self, t):
        """f_t Psi_t(F_t) in J/m^3 (1e30 when not finite)."""
        d = self.law.stored_energy(t, self.tet_F(t)) / self.body.rest_volume[t]
        if not (d < 1e30):
            d = 1e30
        return d

    @ti.kernel
    def peak_energy_density(self, m: ti.i32) -> float:
        """max_t f_t Psi_t(F_t): what the blow-up guard watches (sim.world)."""
        nbt = (m + BLOCK - 1) // BLOCK
        for blk in range(nbt):
            lo, hi = block_bounds(blk, m)
            acc = 0.0
            for t in range(lo, hi):
                acc = ti.max(acc, self.energy_density(t))
            self.partial[blk] = acc
        return serial_max(self.partial, nbt)

    @ti.kernel
    def energy_densities(self, m: ti.i32, out: ti.types.ndarray()):
        for t in range(m):
            out[t] = self.energy_density(t)

    # -- term hooks around the step ------------------------------------------------------------
    @ti.kernel
    def max_step(self, n: ti.i32, dx: ti.template()) -> float:
        """The largest fraction of the step dx (at most 1) that every capping term allows."""
        nb = (n + BLOCK - 1) // BLOCK
        nbs = self._stencil_block_count()
        for blk in range(nb + nbs):
            acc = 1.0
            if blk < nb:
                lo, hi = block_bounds(blk, n)
                for i in range(lo, hi):
                    if self.is_dof(i):
                        for k in ti.static(range(len(self.step_capped_terms))):
                            acc = ti.min(acc, self.step_capped_terms[k].max_step(i, dx[i]))
            else:
                first = nb
                for k in ti.static(range(len(self.stencil_terms))):
                    nbk = self.stencil_terms[k].n_blocks()
                    if first <= blk < first + nbk:
                        acc = self.stencil_terms[k].max_step_block(blk - first, dx)
                    first += nbk
            self.partial[blk] = acc
        return serial_min(self.partial, nb + nbs, 1.0)

    @ti.func
    def finish_velocity(self, i, v):
        out = v
        for k in ti.static(range(len(self.node_terms))):
            if ti.static(hasattr(self.node_terms[k], "finish_velocity")):
                out = self.node_terms[k].finish_velocity(i, out)
        return out
