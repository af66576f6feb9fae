"""Implicit backward Euler as minimisation of the incremental potential (inexact Newton,
matrix-free PCG on the device with a two-level preconditioner, backtracking line search).

    E(x) = sum_i m_i/(2 dt^2) |x_i - x~_i|^2 + sum_t f_t V_t Psi(F_t) + E_ground(x),
    x~ = x_n + dt v_n + dt^2 g,   v_{n+1} = (x_{n+1} - x_n) / dt

The Hessian is the mass term + the per-tet PSD-projected elastic Hessian (sim.fem) + the ground
penalty; it is never assembled: products gather per-tet contributions per node over the CSR.
Fixed and kinematic nodes are Dirichlet DOFs (projected out of the CG). The whole PCG iteration is
one kernel launch; the host reads the residual only every `cg_check_every` iterations.

Preconditioner (sim.precond): block Jacobi plus a coarse correction on the rigid modes of node
aggregates; the coarse matrix is lagged (refreshed every `coarse_refresh_steps` steps and on
topology changes). Newton is inexact: solve k stops at the relative residual
eta_k = 0.9 (|g_k| / |g_k-1|)^2 (Eisenstat & Walker 1996, choice 2, with their safeguard), capped
at `forcing_max` and floored at `cg_tol`, with |g| measured in the M^-1 norm; and no solve of a
step goes below cg_tol |g_0| (its first gradient), where Newton stops as converged: the last
iterations then cost a few CG iterations instead of a full solve. Newton also stops when |g| has
stalled (round-off) within 10 cg_tol |g_0|, besides the usual max |dx| <= newton_tol * h."""

from dataclasses import dataclass

import numpy as np
import taichi as ti

from sim import contact, fem
from sim.aggregates import aggregate_grid, coarse_layout, node_aggregates
from sim.body import FIXED, FREE, KINEMATIC, Body
from sim.errors import BlowUp, SimInputError
from sim.precond import TwoLevel
from sim.reduce import BLOCK, block_bounds, n_blocks, serial_max, serial_sum

vec3 = ti.math.vec3
mat3 = ti.math.mat3

# indices into the scalar field
RZ, RZ0, ALPHA, BETA, PAP, ENERGY, MAXDX, MAXV, GRADDX, BADNODE, TARGET, ITERS = range(12)
# indices into the parameter field
DT, GX, GY, GZ, GROUND_H, GROUND_K, FRICTION, GROUND_ON, TIME, PROJECT, COARSE, SMOOTH = range(12)
PRECONDITIONERS = ("two_level", "block_jacobi")
FORCINGS = ("eisenstat_walker", "fixed")
EW_GAMMA = 0.9
# Newton has stalled at round-off (f32 gradients of a large mesh bottom out near 1e-7 of their
# terms) when |g| no longer halves while already within 10 cg_tol |g_0|
STALL, STALL_FLOOR = 0.25, 100.0
MAX_STEP_SPLITS = 2  # a stuck step is retried as 2, then 4 sub-steps
LINE_SEARCH_HALVINGS = 12
LINE_SEARCH_STUCK, NON_FINITE = -1.0, -2.0
PAIR_OF = {(0, 1): 0, (1, 0): 0, (0, 2): 1, (2, 0): 1, (1, 2): 2, (2, 1): 2}


@dataclass(frozen=True)
class SolverSettings:
    dt: float = 5e-3
    gravity: tuple = (0.0, -9.81, 0.0)
    newton_max_iters: int = 8
    newton_tol: float = 1e-3  # max |dx| below newton_tol * mean edge length -> converged
    cg_max_iters: int = 500
    cg_tol: float = 1e-4  # tightest relative (M^-1-norm) residual of a solve; Newton stops at cg_tol |g_0|
    cg_check_every: int = 8
    line_search: bool = True
    ground: bool = True
    ground_height: float = 0.0
    ground_stiffness: float = 1.0
    friction: float = 0.5
    max_speed: float = 1e3  # m/s; faster means the step blew up
    preconditioner: str = "two_level"  # or "block_jacobi"
    coarse_aggregates: int = 64  # about this many aggregates over the body's bounding box
    coarse_refresh_steps: int = 1  # recompute A_c every this many steps (and on topology change)
    coarse_weak_link: float = 0.25  # tets degraded below this do not join nodes into an aggregate
    forcing: str = "eisenstat_walker"  # or "fixed": every linear solve to cg_tol
    forcing_max: float = 1e-3  # relative residual of the first (loosest) Newton solve

    def __post_init__(self):
        if self.preconditioner not in PRECONDITIONERS:
            raise SimInputError(f"preconditioner = {self.preconditioner!r}: expected one of {PRECONDITIONERS}")
        if self.forcing not in FORCINGS:
            raise SimInputError(f"forcing = {self.forcing!r}: expected one of {FORCINGS}")
        if self.coarse_aggregates < 1 or self.coarse_refresh_steps < 1 or not 0 < self.forcing_max < 1:
            raise SimInputError("coarse_aggregates, coarse_refresh_steps must be >= 1 and forcing_max in (0, 1)")


@dataclass
class StepStats:
    newton_iters: int = 0
    cg_iters: int = 0
    converged: bool = True
    coarse_refreshed: bool = False
    substeps: int = 1  # > 1 when a failed solve was retried with smaller steps

    def add(self, other: "StepStats") -> None:
        self.newton_iters += other.newton_iters
        self.cg_iters += other.cg_iters
        self.converged = self.converged and other.converged
        self.coarse_refreshed = self.coarse_refreshed or other.coarse_refreshed


@ti.data_oriented
class ImplicitEuler:
    def __init__(self, body: Body, settings: SolverSettings = SolverSettings(), length_scale: float = 1.0):
        self.body = body
        nc, m = body.node_capacity, body.tet_capacity
        self.x_tilde = ti.Vector.field(3, float, nc)
        self.x_start = ti.Vector.field(3, float, nc)
        self.grad = ti.Vector.field(3, float, nc)
        self.dx = ti.Vector.field(3, float, nc)
        self.r = ti.Vector.field(3, float, nc)
        self.z = ti.Vector.field(3, float, nc)
        self.p = ti.Vector.field(3, float, nc)
        self.Ap = ti.Vector.field(3, float, nc)
        self.Pinv = ti.Matrix.field(3, 3, float, nc)
        # per-tet projected Hessian for the products: H_t = f_t V_t (U, V, A, pa, pb) of
        # sim.fem, stored as U, hW = Dm^-1 V and the principal blocks scaled by f_t V_t
        self.hU = ti.Matrix.field(3, 3, float, m)
        self.hW = ti.Matrix.field(3, 3, float, m)
        self.hA = ti.Matrix.field(3, 3, float, m)
        self.hpa = ti.Vector.field(3, float, m)
        self.hpb = ti.Vector.field(3, float, m)
        self.slot_vec = ti.Vector.field(3, float, 4 * m)
        self.slot_block = ti.Matrix.field(3, 3, float, 4 * m)
        self.nbt = n_blocks(m)
        self.partial = ti.field(float, n_blocks(nc) + self.nbt)
        self.scalars = ti.field(float, 16)
        self.params = ti.field(float, 16)
        self.pre = TwoLevel(m, nc)
        self.configure(settings, length_scale)

    def configure(self, settings: SolverSettings, length_scale: float) -> None:
        """Settings of the run (runtime values: no recompilation) and reset counters."""
        self.settings = settings
        self.length_scale = float(length_scale)
        g = settings.gravity
        for i, v in ((DT, settings.dt), (GX, g[0]), (GY, g[1]), (GZ, g[2]), (GROUND_H, settings.ground_height),
                     (GROUND_K, settings.ground_stiffness), (FRICTION, settings.friction),
                     (GROUND_ON, 1.0 if settings.ground else 0.0), (TIME, 0.0), (PROJECT, 1.0),
                     (COARSE, 0.0), (SMOOTH, 1.0)):
            self.params[i] = v
        self.stats = StepStats()
        self.total_cg_iters = 0
        self.total_newton_iters = 0
        self.coarse_refreshes = 0
        self.topology_changed()

    def topology_changed(self) -> None:
        """Rebuild the aggregates before the next solve. Call after changing topology or
        boundary conditions behind the solver's back; node splitting (a new node count), released
        kinematic nodes and newly weakened tets are noticed at the start of every step."""
        self._layout_nodes = -1
        self._steps_since_refresh = None

    # -------------------------------------------------------------------------------------
    # per-element helpers

    @ti.func
    def tet_F(self, t, x: ti.template()):
        T = self.body.tets[t]
        return fem.deformation_gradient(x[T[0]], x[T[1]], x[T[2]], x[T[3]], self.body.Binv[t])

    @ti.func
    def tet_weight(self, t):
        return self.body.degradation[t] * self.body.rest_volume[t]

    @ti.func
    def is_dof(self, i):
        return self.body.bc[i] == FREE

    @ti.func
    def inertia(self, i):
        dt = self.params[DT]
        return self.body.mass[i] / (dt * dt)

    @ti.func
    def ground_k(self, i):
        k = 0.0
        if self.params[GROUND_ON] > 0:
            if self.body.x[i][1] < self.params[GROUND_H]:
                k = contact.ground_stiffness(self.body.mass[i], self.params[DT], self.params[GROUND_K])
        return k

    @ti.func
    def gather_slots(self, i):
        s = vec3(0.0)
        for j in range(self.body.node_offsets[i], self.body.node_offsets[i + 1]):
            s += self.slot_vec[self.body.node_slots[j]]
        return s

    # -------------------------------------------------------------------------------------
    # kernels

    @ti.kernel
    def predict(self, n: ti.i32):
        """x~ = x + dt v + dt^2 g for free nodes; Dirichlet nodes go to their prescribed place."""
        dt = self.params[DT]
        t = self.params[TIME]
        g = vec3(self.params[GX], self.params[GY], self.params[GZ])
        for i in range(n):
            self.body.x_prev[i] = self.body.x[i]
            if self.body.bc[i] == KINEMATIC and t >= self.body.bc_until[i]:
                self.body.bc[i] = FREE
                self.body.v[i] = self.body.bc_velocity[i]
            if self.body.bc[i] == FREE:
                self.x_tilde[i] = self.body.x[i] + dt * self.body.v[i] + dt * dt * g
            elif self.body.bc[i] == KINEMATIC:
                self.x_tilde[i] = self.body.x[i] + dt * self.body.bc_velocity[i]
            else:
                self.x_tilde[i] = self.body.x[i]
            self.body.x[i] = self.x_tilde[i]

    @ti.kernel
    def assemble(self, n: ti.i32, m: ti.i32):
        """Gradient of E, Hessian frame data and the block-Jacobi blocks at the current x; PCG
        state reset to dx = 0, r = -grad (start_pcg then preconditions it)."""
        for t in range(m):
            F = self.tet_F(t, self.body.x)
            mu, lam, w = self.body.mu[t], self.body.lam[t], self.tet_weight(t)
            P = fem.snh_pk1(F, mu, lam)
            U, V, A, pa, pb = fem.snh_hessian_frame(F, mu, lam, self.params[PROJECT] > 0)
            self.hU[t], self.hW[t] = U, self.body.Binv[t] @ V
            self.hA[t], self.hpa[t], self.hpb[t] = w * A, w * pa, w * pb
            b = fem.shape_gradients(self.body.Binv[t])
            for a in ti.static(range(4)):
                self.slot_vec[4 * t + a] = w * (P @ b[a])  # dE/dx_a = V P b_a
                self.slot_block[4 * t + a] = w * self.vertex_block(U, V, A, pa, pb, b[a])
        for i in range(n):
            self.assemble_node(i)

    @ti.func
    def assemble_node(self, i):
        g = vec3(0.0)
        K = mat3(0.0)
        if self.is_dof(i):
            h = self.inertia(i)
            g = h * (self.body.x[i] - self.x_tilde[i])
            K = h * ti.Matrix.identity(float, 3)
            for j in range(self.body.node_offsets[i], self.body.node_offsets[i + 1]):
                s = self.body.node_slots[j]
                g += self.slot_vec[s]
                K += self.slot_block[s]
            k = self.ground_k(i)
            g[1] -= k * contact.ground_penetration(self.body.x[i][1], self.params[GROUND_H])
            K[1, 1] += k
        self.grad[i] = g
        Pinv = mat3(0.0)
        if self.is_dof(i):
            Pinv = K.inverse()
        self.Pinv[i] = Pinv
        self.dx[i] = vec3(0.0)
        self.r[i] = -g
        self.p[i] = vec3(0.0)
        self.Ap[i] = vec3(0.0)

    @ti.func
    def vertex_block(self, U, V, A, pa, pb, ba):
        """Diagonal 3x3 block of the projected Hessian for the vertex with shape gradient ba:
        K = U Kh U^T, Kh = diag(bh) A diag(bh) + diag(sum_j pa_ij bh_j^2) + [pb_il bh_i bh_l]."""
        bh = V.transpose() @ ba
        Kh = mat3(0.0)
        for i in ti.static(range(3)):
            for l in ti.static(range(3)):
                Kh[i, l] += A[i, l] * bh[i] * bh[l]
                if ti.static(i != l):
                    Kh[i, l] += pb[PAIR_OF[(i, l)]] * bh[i] * bh[l]
                    Kh[i, i] += pa[PAIR_OF[(i, l)]] * bh[l] * bh[l]
        return U @ Kh @ U.transpose()

    @ti.func
    def principal_gradient(self, t, v0, v1, v2, v3):
        """dF^ = U^T dF V of tet t for vertex displacements v_a (dF V = dDs Dm^-1 V = dDs W)."""
        return self.hU[t].transpose() @ fem.deformation_gradient(v0, v1, v2, v3, self.hW[t])

    @ti.func
    def hessian_slots(self, vecs: ti.template(), m):
        """slot_vec[4t + a] = (H_t v)_a, the per-tet product before gathering:
        f_a = U dP^ W^T e_a (a = 1..3), f_0 = -(f_1 + f_2 + f_3)."""
        for t in range(m):
            T = self.body.tets[t]
            dFh = self.principal_gradient(t, vecs[T[0]], vecs[T[1]], vecs[T[2]], vecs[T[3]])
            G = self.hU[t] @ fem.apply_hessian_principal(self.hA[t], self.hpa[t], self.hpb[t], dFh)
            f = G @ self.hW[t].transpose()
            f1, f2, f3 = vec3(f[0, 0], f[1, 0], f[2, 0]), vec3(f[0, 1], f[1, 1], f[2, 1]), vec3(f[0, 2], f[1, 2], f[2, 2])
            self.slot_vec[4 * t] = -(f1 + f2 + f3)
            self.slot_vec[4 * t + 1] = f1
            self.slot_vec[4 * t + 2] = f2
            self.slot_vec[4 * t + 3] = f3

    @ti.func
    def hessian_node(self, i, vecs: ti.template()):
        out = vec3(0.0)
        if self.is_dof(i):
            out = self.inertia(i) * vecs[i] + self.gather_slots(i)
            out[1] += self.ground_k(i) * vecs[i][1]
        return out

    @ti.func
    def update_and_restrict(self, G, alpha):
        """dx += alpha p, r -= alpha Ap on the nodes of aggregate G, then coarse_r_G = Q_G^T r."""
        pre = self.pre
        t = vec3(0.0)
        c = vec3(0.0)
        for j in range(pre.agg_offsets[G], pre.agg_offsets[G + 1]):
            i = pre.agg_nodes[j]
            # plain read-modify-write: `+=` on a field compiles to an atomic (a CAS loop on the CPU)
            self.dx[i] = self.dx[i] + alpha * self.p[i]
            self.r[i] = self.r[i] - alpha * self.Ap[i]
            tr, ci = pre.restrict_node(i, self.r[i])
            t += tr
            c += ci
        pre.store_restriction(G, t, c)

    @ti.func
    def precondition(self, G, smooth):
        """z = smooth * D^-1 r + P A_c^-1 P^T r on the nodes of aggregate G; returns their r . z."""
        pre = self.pre
        yt = vec3(0.0)
        omega = vec3(0.0)
        if self.params[COARSE] > 0:
            yt, omega = pre.coarse_solve(G)
        acc = 0.0
        for j in range(pre.agg_offsets[G], pre.agg_offsets[G + 1]):
            i = pre.agg_nodes[j]
            z = smooth * (self.Pinv[i] @ self.r[i]) + pre.prolong_node(i, yt, omega)
            self.z[i] = z
            acc += self.r[i].dot(z)
        return acc

    @ti.kernel
    def cg_iteration(self, n: ti.i32, m: ti.i32, n_agg: ti.i32, first: ti.i32):
        """One PCG iteration, all on the device: p = z + beta p (fused into the product), Ap,
        alpha, dx/r update with the restriction P^T r, coarse solve and z = M^-1 r, beta.
        first = 1 only preconditions the r of assemble (z0, RZ0 = r0 . z0). Once RZ is at or
        below TARGET (or p^T A p <= 0) an iteration does nothing, so the host may check rarely."""
        active = first == 1 or (self.scalars[RZ] > self.scalars[TARGET] and self.scalars[PAP] > 0)
        m_run, n_run, agg_run = m, n, n_agg
        if first == 1 or not active:
            m_run, n_run = 0, 0
        if not active:
            agg_run = 0
        beta = self.scalars[BETA]
        for i in range(n_run):
            self.p[i] = self.z[i] + beta * self.p[i]
        self.hessian_slots(self.p, m_run)
        nb = (n_run + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n_run)
            acc = 0.0
            for i in range(lo, hi):
                self.Ap[i] = self.hessian_node(i, self.p)
                acc += self.p[i].dot(self.Ap[i])
            self.partial[blk] = acc
        pAp = serial_sum(self.partial, nb)
        alpha = 0.0
        if pAp > 0:
            alpha = self.scalars[RZ] / pAp
        for G in range(agg_run):
            self.update_and_restrict(G, alpha)
        for G in range(agg_run):
            self.pre.agg_partial[G] = self.precondition(G, self.params[SMOOTH])
        rz_new = serial_sum(self.pre.agg_partial, agg_run)
        if first == 1:
            self.scalars[RZ0] = rz_new
            self.scalars[RZ] = rz_new
            self.scalars[BETA] = 0.0
            self.scalars[PAP] = 1.0
            self.scalars[ITERS] = 0.0
        elif active:
            self.scalars[PAP] = pAp
            self.scalars[BETA] = rz_new / self.scalars[RZ] if self.scalars[RZ] > 0 else 0.0
            self.scalars[RZ] = rz_new
            self.scalars[ITERS] += 1.0

    def start_pcg(self) -> float:
        """z0 = M^-1 r0 for the r0 = -grad of assemble; returns RZ0 = r0 . z0."""
        self.cg_iteration(self.body.n_nodes, self.body.n_tets, self.pre.layout.n_aggregates, 1)
        return self.scalars[RZ0]

    def apply_preconditioner(self, smooth: float = 1.0) -> None:
        """z = smooth * D^-1 r + P A_c^-1 P^T r for the r in the field (tests; smooth = 0 gives
        the coarse correction alone)."""
        self.params[SMOOTH] = smooth
        self.start_pcg()
        self.params[SMOOTH] = 1.0

    @ti.kernel
    def prolong(self, n_agg: ti.i32):
        """z = P y for the coarse vector y in pre.coarse_y (tests)."""
        pre = self.pre
        for G in range(n_agg):
            yt = vec3(pre.coarse_y[6 * G], pre.coarse_y[6 * G + 1], pre.coarse_y[6 * G + 2])
            omega = pre.agg_W[G] @ vec3(pre.coarse_y[6 * G + 3], pre.coarse_y[6 * G + 4], pre.coarse_y[6 * G + 5])
            for j in range(pre.agg_offsets[G], pre.agg_offsets[G + 1]):
                i = pre.agg_nodes[j]
                self.z[i] = pre.prolong_node(i, yt, omega)

    @ti.kernel
    def assemble_coarse(self, n_blocks: ti.i32):
        """A_c = P^T H P, one 6x6 block per coarse block (G <= H), gathered over its tets in
        order; diagonal blocks add the inertia and ground terms of their nodes."""
        pre = self.pre
        for q in range(36 * n_blocks):
            pre.block_values[q] = 0.0
        for blk in range(n_blocks):
            pre.block_from_tets(blk, self)
            G = pre.block_aggs[blk][0]
            if G == pre.block_aggs[blk][1]:
                pre.block_from_nodes(G, blk, self)

    @ti.kernel
    def apply_hessian(self, n: ti.i32, m: ti.i32, vecs: ti.template(), out: ti.template()):
        """out = H vecs (for tests and diagnostics)."""
        self.hessian_slots(vecs, m)
        for i in range(n):
            out[i] = self.hessian_node(i, vecs)

    @ti.kernel
    def energy(self, n: ti.i32, m: ti.i32) -> float:
        """Incremental potential E(x) at the current positions (deterministic block sums)."""
        nbt = (m + BLOCK - 1) // BLOCK
        nbn = (n + BLOCK - 1) // BLOCK
        for blk in range(nbt + nbn):
            acc = 0.0
            if blk < nbt:
                lo, hi = block_bounds(blk, m)
                for t in range(lo, hi):
                    F = self.tet_F(t, self.body.x)
                    acc += self.tet_weight(t) * fem.snh_energy(F, self.body.mu[t], self.body.lam[t])
            else:
                lo, hi = block_bounds(blk - nbt, n)
                for i in range(lo, hi):
                    if self.is_dof(i):
                        d = self.body.x[i] - self.x_tilde[i]
                        acc += 0.5 * self.inertia(i) * d.dot(d)
                        acc += contact.ground_energy(self.body.x[i][1], self.params[GROUND_H], self.ground_k(i))
            self.partial[blk] = acc
        e = serial_sum(self.partial, nbt + nbn)
        self.scalars[ENERGY] = e
        return e

    @ti.kernel
    def elastic_energy(self, m: ti.i32) -> float:
        """sum_t f_t V_t Psi(F_t) (diagnostics and energy tests)."""
        nbt = (m + BLOCK - 1) // BLOCK
        for blk in range(nbt):
            lo, hi = block_bounds(blk, m)
            acc = 0.0
            for t in range(lo, hi):
                acc += self.tet_weight(t) * fem.snh_energy(self.tet_F(t, self.body.x), self.body.mu[t], self.body.lam[t])
            self.partial[blk] = acc
        return serial_sum(self.partial, nbt)

    @ti.kernel
    def begin_line_search(self, n: ti.i32) -> float:
        """Remember x; return grad . dx (negative for a descent direction)."""
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                self.x_start[i] = self.body.x[i]
                acc += self.grad[i].dot(self.dx[i])
            self.partial[blk] = acc
        s = serial_sum(self.partial, nb)
        self.scalars[GRADDX] = s
        return s

    @ti.kernel
    def set_trial(self, n: ti.i32, alpha: float) -> float:
        """x = x_start + alpha dx on the DOFs; returns max_i |alpha dx_i|."""
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                if self.is_dof(i):
                    step = alpha * self.dx[i]
                    self.body.x[i] = self.x_start[i] + step
                    acc = ti.max(acc, step.norm())
            self.partial[blk] = acc
        return serial_max(self.partial, nb)

    @ti.kernel
    def restore_start(self, n: ti.i32):
        """Positions back to the start of the step (before retrying it in smaller steps)."""
        for i in range(n):
            self.body.x[i] = self.body.x_prev[i]

    @ti.kernel
    def finish_step(self, n: ti.i32) -> float:
        """v = (x - x_n)/dt, ground friction; returns max speed (inf if any is not finite)."""
        dt = self.params[DT]
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                v = (self.body.x[i] - self.body.x_prev[i]) / dt
                if self.is_dof(i):
                    k = self.ground_k(i)
                    if k > 0:
                        d = contact.ground_penetration(self.body.x[i][1], self.params[GROUND_H])
                        v = contact.coulomb_friction(v, k * d * dt / self.body.mass[i], self.params[FRICTION])
                self.body.v[i] = v
                s = v.norm()
                if not (s < 1e30):
                    s = 1e30
                acc = ti.max(acc, s)
            self.partial[blk] = acc
        return serial_max(self.partial, nb)

    # -------------------------------------------------------------------------------------
    # host orchestration

    # -- coarse space --------------------------------------------------------------------------
    def rebuild_layout(self) -> None:
        """Aggregates of the current topology and boundary conditions (host, numpy)."""
        body, s = self.body, self.settings
        n = body.n_nodes
        nodes = body.nodes_numpy()
        T = body.tets_numpy()
        free = nodes["bc"] == FREE
        self._weak = self._weak_tets()
        layout = None
        if s.preconditioner == "two_level" and free.any():
            target = s.coarse_aggregates
            for _ in range(4):  # coarser grids until the layout fits the buffers
                grid = aggregate_grid(nodes["rest"][free], self.length_scale, target)
                layout = coarse_layout(node_aggregates(nodes["rest"], T, *grid, strong=~self._weak), T, free)
                if self.pre.fits(layout):
                    break
                target = max(1, target // 4)
                layout = None
        self._coarse_available = layout is not None
        self.params[COARSE] = 0.0  # until refresh_coarse has built A_c^-1
        if layout is None:  # block Jacobi: chunks of consecutive nodes, no coarse modes
            layout = coarse_layout(np.arange(n) // BLOCK, T, np.zeros(n, dtype=bool))
        self.pre.load(layout)
        kin = nodes["bc"] == KINEMATIC
        self._next_release = float(nodes["bc_until"][kin].min()) if kin.any() else np.inf
        self._layout_nodes = n
        self._steps_since_refresh = None

    def refresh_coarse(self) -> None:
        """Rigid modes at the current positions and A_c from the current assembly, inverted."""
        self._steps_since_refresh = 0
        if not self._coarse_available:
            return
        n = self.body.n_nodes
        x = self.body.x.to_numpy()[:n].astype(np.float64)
        # a blown-up state (NaN positions) runs on block Jacobi until finish_step reports it
        ok = bool(np.isfinite(x).all())
        if ok:
            self.pre.set_basis(x, self.body.bc.to_numpy()[:n] == FREE)
            self.assemble_coarse(self.pre.layout.n_blocks)
            ok = self.pre.invert()
        self.params[COARSE] = 1.0 if ok else 0.0
        self.coarse_refreshes += 1

    def _weak_tets(self) -> np.ndarray:
        return self.body.degradation_numpy() < self.settings.coarse_weak_link

    def _layout_stale(self, time: float) -> bool:
        """Node splitting, a released kinematic node or a newly weakened tet since the last build."""
        if self._layout_nodes != self.body.n_nodes or time >= self._next_release:
            return True
        return self.settings.preconditioner == "two_level" and not np.array_equal(self._weak_tets(), self._weak)

    # -- host orchestration ----------------------------------------------------------------------
    def prepare_solve(self, n: int, refresh: bool) -> float:
        """Assemble at the current x, refresh the coarse matrix if asked, precondition the
        gradient; returns r0 . z0 (0 when there is nothing to solve)."""
        self.assemble(n, self.body.n_tets)
        if refresh:
            self.refresh_coarse()
        return self.start_pcg()

    def run_pcg(self, n: int, rel_tol: float, floor: float = 0.0) -> int:
        """PCG iterations until r.z <= max(rel_tol^2 r0.z0, floor); returns the iterations
        used. The device skips iterations past convergence, so the host reads the residual only
        every cg_check_every launches."""
        s = self.settings
        m = self.body.n_tets
        n_agg = self.pre.layout.n_aggregates
        rz0 = self.scalars[RZ0]
        if not rz0 > 0:
            return 0
        self.scalars[TARGET] = max(rel_tol**2 * rz0, floor)
        launched = 0
        while launched < s.cg_max_iters:
            for _ in range(min(s.cg_check_every, s.cg_max_iters - launched)):
                self.cg_iteration(n, m, n_agg, 0)
                launched += 1
            if self.scalars[RZ] <= self.scalars[TARGET] or self.scalars[PAP] <= 0:
                break
        return int(self.scalars[ITERS])

    def forcing_term(self, k: int, rz0: float, rz0_prev: float, eta_prev: float) -> float:
        """Relative CG tolerance of Newton solve k (module docstring)."""
        s = self.settings
        if s.forcing == "fixed":
            return s.cg_tol
        if k == 0 or not rz0_prev > 0:
            return s.forcing_max
        eta = EW_GAMMA * rz0 / rz0_prev  # |g|^2 ratio = (|g_k| / |g_k-1|)^2
        if EW_GAMMA * eta_prev**2 > 0.1:
            eta = max(eta, EW_GAMMA * eta_prev**2)
        return min(max(eta, s.cg_tol), s.forcing_max)

    def step(self, time: float, step_index: int) -> StepStats:
        """Advance one backward-Euler step from `time`. A step whose Newton solve cannot lower the
        incremental potential any more (line search found no decrease) is redone as two half
        steps, down to a quarter of dt, before it is accepted as it is."""
        s = self.settings
        stats = self._advance(time, s.dt, step_index, depth=0)
        self.params[DT] = s.dt
        self.total_cg_iters += stats.cg_iters
        self.total_newton_iters += stats.newton_iters
        self.stats = stats
        return stats

    def _advance(self, time: float, dt: float, step_index: int, depth: int) -> StepStats:
        s = self.settings
        n = self.body.n_nodes
        self.params[DT] = dt
        stats, stuck = self._solve_step(time)
        if stuck and depth < MAX_STEP_SPLITS:
            self.restore_start(n)
            half = 0.5 * dt
            first = self._advance(time, half, step_index, depth + 1)
            second = self._advance(time + half, half, step_index, depth + 1)
            first.add(stats)
            first.add(second)
            first.substeps = first.substeps + second.substeps
            return first
        vmax = self.finish_step(n)
        if not vmax <= s.max_speed:
            raise BlowUp(f"step {step_index} (t = {time + dt:.4f} s): node speed {vmax:.3g} m/s exceeds {s.max_speed:g} m/s")
        return stats

    def _solve_step(self, time: float) -> tuple[StepStats, bool]:
        """Predict and run Newton at the current params[DT]; returns the stats and whether the line
        search got stuck (no step along the Newton direction lowered the energy)."""
        s = self.settings
        n = self.body.n_nodes
        self.params[TIME] = time
        self.predict(n)  # releases kinematic nodes whose time is up
        if self._layout_stale(time):
            self.rebuild_layout()
        stats = StepStats(converged=False)
        refresh = self._steps_since_refresh is None or self._steps_since_refresh + 1 >= s.coarse_refresh_steps
        if not refresh:
            self._steps_since_refresh += 1
        stats.coarse_refreshed = refresh
        tol = s.newton_tol * self.length_scale
        rz0_prev, eta, floor = 0.0, s.forcing_max, 0.0
        for k in range(s.newton_max_iters):
            stats.newton_iters += 1
            rz0 = self.prepare_solve(n, refresh and k == 0)
            if k > 0 and (rz0 <= floor or (rz0 > STALL * rz0_prev and rz0 <= STALL_FLOOR * floor)):
                stats.converged = True  # |g_k| <= cg_tol |g_0|, or stalled at round-off near it
                break
            eta = self.forcing_term(k, rz0, rz0_prev, eta)
            if k == 0 and s.forcing != "fixed":
                floor = s.cg_tol**2 * rz0
            rz0_prev = rz0
            stats.cg_iters += self.run_pcg(n, eta, floor)
            max_dx = self.line_search(n, tol)
            if max_dx == NON_FINITE:
                return stats, False  # nothing to retry: finish_step reports the blow-up
            if max_dx == LINE_SEARCH_STUCK:
                return stats, True
            if max_dx <= tol:
                stats.converged = True
                break
        return stats, False

    def line_search(self, n: int, tol: float = 0.0) -> float:
        """Backtracking (Armijo) along dx; returns the accepted max |alpha dx|. When no step size
        lowers the energy, x goes back where it was and the result is 0 if the full step was
        within `tol` anyway (converged to round-off), else LINE_SEARCH_STUCK (an inexact or
        spoiled direction: accepting it would let energy in). NON_FINITE for a NaN/inf state."""
        if not self.settings.line_search:
            self.begin_line_search(n)
            return self.set_trial(n, 1.0)
        m = self.body.n_tets
        e0 = self.energy(n, m)
        slope = self.begin_line_search(n)
        if not (np.isfinite(e0) and np.isfinite(slope)):
            return NON_FINITE
        alpha, full = 1.0, None
        for _ in range(LINE_SEARCH_HALVINGS if slope < 0 else 1):
            max_dx = self.set_trial(n, alpha)
            full = max_dx if full is None else full
            e = self.energy(n, m)
            if slope < 0 and e <= e0 + 1e-4 * alpha * slope:
                return max_dx
            if max_dx <= 1e-9 * self.length_scale:
                break
            alpha *= 0.5
        self.set_trial(n, 0.0)
        return 0.0 if full <= tol else LINE_SEARCH_STUCK

    def _set_vector(self, field, values: np.ndarray) -> None:
        self.body._set_nodes(field, values)

    def vector_to_numpy(self, field) -> np.ndarray:
        return field.to_numpy()[: self.body.n_nodes].astype(np.float64)
