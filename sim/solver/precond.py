"""Device side of the two-level preconditioner for the Newton-PCG solve (layout and inverse in
sim.solver.aggregates, host policy in sim.solver.coarse):

    M^-1 r = D^-1 r + P A_c^-1 P^T r,   D = 3x3 diagonal blocks of H,   A_c = P^T H P

(additive two-level Schwarz: block Jacobi plus a Galerkin coarse correction on the rigid-body
modes of node aggregates). Both terms are symmetric positive (semi)definite and D is definite,
so M^-1 is SPD and PCG stays valid. Block Jacobi alone cannot see the slow global modes of a
stiff body (bending of a thin slab, rigid motion of a loose fragment); the coarse space holds
them exactly.

A_c is assembled on the device per coarse block (G, H) by gathering over the tets that hold
free nodes of both (fixed order, no atomics), through the incremental potential's products only
(sim.solver.system: any set of energy terms), and factorised as a sparse matrix on the host
(sim.solver.aggregates.CoarseFactor); it is lagged (refreshed when the solver asks, e.g. once per
step) since a preconditioner only has to stay fixed within one CG solve. Restriction P^T r and
prolongation P y are ti.funcs fused into the solver's kernels (they loop over each aggregate's node
list); the coarse solve A_c^-1 (P^T r) runs on the host between them (solve_coarse), on host
arrays the two kernels take as arguments."""

import numpy as np
import taichi as ti

from fissure.sim.model.body import leading
from fissure.sim.solver.aggregates import MODES, CoarseFactor, CoarseLayout, coarse_matrix, rigid_basis

vec3 = ti.math.vec3
mat3 = ti.math.mat3


def capacities(tet_capacity: int, node_capacity: int) -> dict:
    """Buffer sizes: aggregates and coarse blocks up to one per tet (a fully shattered body has
    one fragment per tet), block->tet entries 4 per tet."""
    return {
        "aggregates": int(tet_capacity),
        "blocks": int(tet_capacity),
        "block_tets": 4 * int(tet_capacity),
        "nodes": int(node_capacity),
    }


@ti.data_oriented
class TwoLevel:
    def __init__(self, system):
        self.system = system
        cap = capacities(self.system.body.tet_capacity, self.system.body.node_capacity)
        self.capacity = cap
        self.layout: CoarseLayout | None = None
        na, nb = cap["aggregates"], cap["blocks"]
        self.agg_offsets = ti.field(ti.i32, na + 1)
        self.agg_nodes = ti.field(ti.i32, cap["nodes"])
        self.node_agg = ti.field(ti.i32, cap["nodes"])  # aggregate of each node
        self.node_s = ti.field(float, cap["nodes"])  # 1/sqrt(n_G) (0: not a coarse DOF)
        self.node_r = ti.Vector.field(3, float, cap["nodes"])  # x_i - c_G at the last refresh
        self.agg_W = ti.Matrix.field(3, 3, float, na)  # scaled principal rotation axes
        self.block_aggs = ti.Vector.field(2, ti.i32, nb)
        self.block_offsets = ti.field(ti.i32, nb + 1)
        self.block_tets = ti.field(ti.i32, cap["block_tets"])
        self.block_values = ti.field(float, MODES * MODES * nb)  # 6x6 per block, row-major
        # P^T r and A_c^-1 P^T r: host arrays the PCG kernels write and read as arguments (on the
        # CPU without a copy), as the coarse solve between them runs on the host
        self.coarse_r = np.zeros(MODES)
        self.coarse_y = np.zeros(MODES)
        self.agg_partial = ti.field(float, na)
        self.active = ti.field(ti.i32, ())  # 1 once A_c is factorised for the current layout
        self.factor: CoarseFactor | None = None

    # -- host -------------------------------------------------------------------------------
    def fits(self, layout: CoarseLayout, n_tets: int) -> bool:
        """Whether the layout stays within the limits of a mesh of n_tets tets (never more than
        the buffers hold). The limits follow the mesh, not the buffers, so a world gets the same
        coarse space whichever pooled buffers it runs in."""
        c = capacities(min(n_tets, self.system.body.tet_capacity), self.system.body.node_capacity)
        return (layout.n_aggregates <= c["aggregates"] and layout.n_blocks <= c["blocks"]
                and len(layout.block_tets) <= c["block_tets"])

    def load(self, layout: CoarseLayout) -> None:
        """Upload a layout (after a topology or boundary-condition change)."""
        self.layout = layout
        self.factor = None
        self.coarse_r = np.zeros(max(layout.coarse_dim, 1))
        self.coarse_y = np.zeros(max(layout.coarse_dim, 1))
        self._load_layout(layout.agg_offsets, layout.agg_nodes, layout.node_aggregate, _nonempty(layout.block_aggs),
                          layout.block_offsets, _nonempty(layout.block_tets))

    def set_basis(self, x: np.ndarray, free: np.ndarray) -> None:
        s, r, W = rigid_basis(x, free, self.layout)
        self._load_basis(s, r, W)

    # one upload kernel each (ndarray arguments): a field's from_numpy compiles per field, ~0.1 s
    # apiece on a cold kernel cache
    @ti.kernel
    def _load_layout(self, agg_offsets: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     agg_nodes: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     node_agg: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     block_aggs: ti.types.ndarray(dtype=ti.i32, ndim=2),
                     block_offsets: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     block_tets: ti.types.ndarray(dtype=ti.i32, ndim=1)):
        for G in range(agg_offsets.shape[0]):
            self.agg_offsets[G] = agg_offsets[G]
        for j in range(agg_nodes.shape[0]):
            self.agg_nodes[j] = agg_nodes[j]
            self.node_agg[j] = node_agg[j]
        for b in range(block_aggs.shape[0]):
            self.block_aggs[b] = ti.Vector([block_aggs[b, 0], block_aggs[b, 1]])
        for b in range(block_offsets.shape[0]):
            self.block_offsets[b] = block_offsets[b]
        for j in range(block_tets.shape[0]):
            self.block_tets[j] = block_tets[j]

    @ti.kernel
    def _load_basis(self, s: ti.types.ndarray(dtype=ti.f64, ndim=1), r: ti.types.ndarray(dtype=ti.f64, ndim=2),
                    W: ti.types.ndarray(dtype=ti.f64, ndim=3)):
        for i in range(s.shape[0]):
            self.node_s[i] = s[i]
            self.node_r[i] = vec3(r[i, 0], r[i, 1], r[i, 2])
        for G in range(W.shape[0]):
            for a, b in ti.static(ti.ndrange(3, 3)):
                self.agg_W[G][a, b] = W[G, a, b]

    def factorise(self) -> bool:
        """Factorise A_c from the assembled blocks (host); False (no coarse correction until the
        next refresh) if they are not finite or A_c is not positive definite (CoarseFactor.of)."""
        eps = float(np.finfo(np.float32 if self.block_values.dtype == ti.f32 else np.float64).eps)
        self.factor = CoarseFactor.of(self._coarse_sparse(), eps)
        return self.factor is not None

    def _coarse_sparse(self):
        return coarse_matrix(leading(self.block_values, MODES * MODES * self.layout.n_blocks), self.layout)

    def coarse_matrix(self) -> np.ndarray:
        """A_c as one dense matrix (tests and diagnostics; block diagonal over components)."""
        return self._coarse_sparse().toarray()

    def solve_coarse(self) -> None:
        """coarse_y = A_c^-1 coarse_r (host; the PCG iteration's middle, sim.solver.pcg)."""
        self.factor.solve(self.coarse_r, out=self.coarse_y)

    # -- modes --------------------------------------------------------------------------------
    @ti.func
    def mode(self, i, G, k):
        """Column k of Q_i (3-vector): translation s e_k for k < 3, rotation w_{k-3} x r_i."""
        q = self.node_s[i] * vec3(float(k == 0), float(k == 1), float(k == 2))
        if k >= 3:
            j = k - 3
            q = vec3(self.agg_W[G][0, j], self.agg_W[G][1, j], self.agg_W[G][2, j]).cross(self.node_r[i])
        return q

    @ti.func
    def restrict_node(self, i, v):
        """Q_i^T v as (translation part, cross part before W^T)."""
        return self.node_s[i] * v, self.node_r[i].cross(v)

    @ti.func
    def store_restriction(self, G, t, c, coarse_r: ti.template()):
        W = self.agg_W[G]
        rot = W.transpose() @ c
        for k in ti.static(range(3)):
            coarse_r[MODES * G + k] = t[k]
            coarse_r[MODES * G + 3 + k] = rot[k]

    @ti.func
    def coarse_solution(self, G, coarse_y: ti.template()):
        """Aggregate G's part of coarse_y = A_c^-1 (P^T r): translation yt and omega = W_G yr."""
        q = MODES * G
        yt = vec3(coarse_y[q], coarse_y[q + 1], coarse_y[q + 2])
        return yt, self.agg_W[G] @ vec3(coarse_y[q + 3], coarse_y[q + 4], coarse_y[q + 5])

    @ti.func
    def prolong_node(self, i, yt, omega):
        """Q_i y for y = (yt, yr), omega = W_G yr."""
        return self.node_s[i] * yt + omega.cross(self.node_r[i])

    @ti.kernel
    def prolong(self, n_agg: ti.i32, y: ti.types.ndarray(dtype=ti.f64, ndim=1), out: ti.template()):
        """out = P y for a coarse vector y (tests)."""
        for G in range(n_agg):
            yt, omega = self.coarse_solution(G, y)
            for j in range(self.agg_offsets[G], self.agg_offsets[G + 1]):
                i = self.agg_nodes[j]
                out[i] = self.prolong_node(i, yt, omega)

    # -- coarse matrix --------------------------------------------------------------------------
    @ti.kernel
    def assemble(self, n_blocks: ti.i32, m: ti.i32):
        """A_c = P^T H P, one 6x6 block per coarse block (G <= H), gathered over its tets (the
        first m entries' range) and stencils (entries m + q) in order with their products;
        diagonal blocks add the node terms of their nodes."""
        for q in range(MODES * MODES * n_blocks):
            self.block_values[q] = 0.0
        for blk in range(n_blocks):
            self.block_from_tets(blk, m)
            G = self.block_aggs[blk][0]
            if G == self.block_aggs[blk][1]:
                self.block_from_nodes(G, blk)

    @ti.func
    def add_to_block(self, blk, k, l, value):
        """blocks[blk][k, l] += value (one thread owns a block: a plain, ordered update)."""
        q = MODES * MODES * blk + MODES * k + l
        self.block_values[q] = self.block_values[q] + value

    @ti.func
    def block_from_tets(self, blk, m):
        """sum over the block's tets and stencils of (Q_G)^T H_t Q_H, from H_t's product with each
        mode of H. A translation of all four vertices of a tet does not strain it: those modes are
        skipped (the exact Galerkin value is 0, round-off would leave ~1e-7 of the entries). The
        mode loop is a runtime loop: one inlined copy of the law's product keeps the kernel small."""
        G, H = self.block_aggs[blk][0], self.block_aggs[blk][1]
        for j in range(self.block_offsets[blk], self.block_offsets[blk + 1]):
            t = self.block_tets[j]
            T = ti.Vector([0, 0, 0, 0])
            if t < m:
                T = self.system.body.tets[t]
            else:
                T = self.system.stencil_nodes(t - m)
            k0 = 3 if self.holds_tet(T, G) else 0
            l0 = 3 if self.holds_tet(T, H) else 0
            for l in range(l0, MODES):
                v0, v1, v2, v3 = (self.mode_at(T[0], H, l), self.mode_at(T[1], H, l), self.mode_at(T[2], H, l),
                                  self.mode_at(T[3], H, l))
                f0, f1, f2, f3 = vec3(0.0), vec3(0.0), vec3(0.0), vec3(0.0)
                if t < m:
                    f0, f1, f2, f3 = self.system.tet_product(t, v0, v1, v2, v3)
                else:
                    f0, f1, f2, f3 = self.system.stencil_product(t - m, v0, v1, v2, v3)
                entries = self.restrict_tet(T, G, f0, f1, f2, f3)
                for k in ti.static(range(MODES)):
                    if k >= k0:
                        self.add_to_block(blk, k, l, entries[k])

    @ti.func
    def mode_at(self, i, G, k):
        """Column k of Q_i if node i belongs to aggregate G, else 0."""
        q = vec3(0.0)
        if self.node_agg[i] == G:
            q = self.mode(i, G, k)
        return q

    @ti.func
    def restrict_tet(self, T, G, f0, f1, f2, f3):
        """Q_G^T f over the tet's vertices in G: translations s sum f_a, rotations
        W_G^T sum r_a x f_a (as (w x r) . f = w . (r x f))."""
        t = vec3(0.0)
        c = vec3(0.0)
        fs = ti.Matrix.rows([f0, f1, f2, f3])
        for a in ti.static(range(4)):
            i = T[a]
            if self.node_agg[i] == G:
                tr, ci = self.restrict_node(i, vec3(fs[a, 0], fs[a, 1], fs[a, 2]))
                t += tr
                c += ci
        rot = self.agg_W[G].transpose() @ c
        return ti.Vector([t[0], t[1], t[2], rot[0], rot[1], rot[2]])

    @ti.func
    def holds_tet(self, T, G):
        """All four vertices of the tet are coarse DOFs of aggregate G (equal translation weights)."""
        inside = True
        for a in ti.static(range(4)):
            if self.node_agg[T[a]] != G or self.node_s[T[a]] == 0:
                inside = False
        return inside

    @ti.func
    def block_from_nodes(self, G, blk):
        """sum over the free nodes of G of Q_i^T K_i Q_i with K_i the node terms' Hessian."""
        for j in range(self.agg_offsets[G], self.agg_offsets[G + 1]):
            i = self.agg_nodes[j]
            if self.system.is_dof(i):
                K = self.system.node_block(i)
                for l in range(MODES):
                    Kql = K @ self.mode(i, G, l)
                    for k in range(MODES):
                        self.add_to_block(blk, k, l, self.mode(i, G, k).dot(Kql))


def _nonempty(a: np.ndarray) -> np.ndarray:
    """Taichi cannot take a zero-length ndarray argument: pad with one unused row."""
    return a if len(a) else np.zeros((1,) + a.shape[1:], dtype=a.dtype)

