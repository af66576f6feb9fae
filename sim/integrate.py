"""Implicit backward Euler as minimisation of the incremental potential (Newton, matrix-free
block-Jacobi PCG on the device, backtracking line search).

    E(x) = sum_i m_i/(2 dt^2) |x_i - x~_i|^2 + sum_t f_t V_t Psi(F_t) + E_ground(x),
    x~ = x_n + dt v_n + dt^2 g,   v_{n+1} = (x_{n+1} - x_n) / dt

The Hessian is the mass term + the per-tet PSD-projected elastic Hessian (sim.fem) + the ground
penalty; it is never assembled: products gather per-tet contributions per node over the CSR.
Fixed and kinematic nodes are Dirichlet DOFs (projected out of the CG). The whole PCG iteration is
one kernel launch; the host reads the residual only every `cg_check_every` iterations."""

from dataclasses import dataclass

import numpy as np
import taichi as ti

from sim import contact, fem
from sim.body import FIXED, FREE, KINEMATIC, Body
from sim.errors import BlowUp
from sim.reduce import BLOCK, block_bounds, n_blocks, serial_max, serial_sum

vec3 = ti.math.vec3
mat3 = ti.math.mat3

# indices into the scalar field
RZ, RZ0, ALPHA, BETA, PAP, ENERGY, MAXDX, MAXV, GRADDX, BADNODE = range(10)
# indices into the parameter field
DT, GX, GY, GZ, GROUND_H, GROUND_K, FRICTION, GROUND_ON, TIME, PROJECT = range(10)
PAIR_OF = {(0, 1): 0, (1, 0): 0, (0, 2): 1, (2, 0): 1, (1, 2): 2, (2, 1): 2}


@dataclass(frozen=True)
class SolverSettings:
    dt: float = 5e-3
    gravity: tuple = (0.0, -9.81, 0.0)
    newton_max_iters: int = 8
    newton_tol: float = 1e-3  # max |dx| below newton_tol * mean edge length -> converged
    cg_max_iters: int = 500
    cg_tol: float = 1e-4  # relative preconditioned residual
    cg_check_every: int = 8
    line_search: bool = True
    ground: bool = True
    ground_height: float = 0.0
    ground_stiffness: float = 1.0
    friction: float = 0.5
    max_speed: float = 1e3  # m/s; faster means the step blew up


@dataclass
class StepStats:
    newton_iters: int = 0
    cg_iters: int = 0
    converged: bool = True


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
        self.hU = ti.Matrix.field(3, 3, float, m)
        self.hV = ti.Matrix.field(3, 3, float, m)
        self.hA = ti.Matrix.field(3, 3, float, m)
        self.hpa = ti.Vector.field(3, float, m)
        self.hpb = ti.Vector.field(3, float, m)
        self.slot_vec = ti.Vector.field(3, float, 4 * m)
        self.slot_block = ti.Matrix.field(3, 3, float, 4 * m)
        self.nbt = n_blocks(m)
        self.partial = ti.field(float, n_blocks(nc) + self.nbt)
        self.scalars = ti.field(float, 16)
        self.params = ti.field(float, 16)
        self.configure(settings, length_scale)

    def configure(self, settings: SolverSettings, length_scale: float) -> None:
        """Settings of the run (runtime values: no recompilation) and reset counters."""
        self.settings = settings
        self.length_scale = float(length_scale)
        g = settings.gravity
        for i, v in ((DT, settings.dt), (GX, g[0]), (GY, g[1]), (GZ, g[2]), (GROUND_H, settings.ground_height),
                     (GROUND_K, settings.ground_stiffness), (FRICTION, settings.friction),
                     (GROUND_ON, 1.0 if settings.ground else 0.0), (TIME, 0.0), (PROJECT, 1.0)):
            self.params[i] = v
        self.stats = StepStats()
        self.total_cg_iters = 0
        self.total_newton_iters = 0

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
        """Gradient of E, Hessian frame data and block-Jacobi preconditioner at the current x; then
        start PCG for H dx = -grad from dx = 0."""
        for t in range(m):
            F = self.tet_F(t, self.body.x)
            mu, lam, w = self.body.mu[t], self.body.lam[t], self.tet_weight(t)
            P = fem.snh_pk1(F, mu, lam)
            U, V, A, pa, pb = fem.snh_hessian_frame(F, mu, lam, self.params[PROJECT] > 0)
            self.hU[t], self.hV[t], self.hA[t], self.hpa[t], self.hpb[t] = U, V, A, pa, pb
            b = fem.shape_gradients(self.body.Binv[t])
            for a in ti.static(range(4)):
                self.slot_vec[4 * t + a] = w * (P @ b[a])  # seed-free: dE/dx_a = V P b_a
                self.slot_block[4 * t + a] = w * self.vertex_block(U, V, A, pa, pb, b[a])
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                self.assemble_node(i)
                acc += self.r[i].dot(self.z[i])
            self.partial[blk] = acc
        rz = serial_sum(self.partial, nb)
        self.scalars[RZ] = rz
        self.scalars[RZ0] = rz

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
        self.z[i] = Pinv @ (-g)
        self.p[i] = self.z[i]

    @ti.func
    def vertex_block(self, U, V, A, pa, pb, ba):
        """Diagonal 3x3 block of the projected Hessian for the vertex with shape gradient ba:
        K = U Kh U^T, Kh = diag(bh) A diag(bh) + diag(sum_j pa_ij bh_j^2) + [pb_il bh_i bh_l]."""
        bh = V.transpose() @ ba
        Kh = mat3(0.0)
        for i in ti.static(range(3)):
            for l in ti.static(range(3)):
                Kh[i, l] = A[i, l] * bh[i] * bh[l]
                if ti.static(i != l):
                    Kh[i, l] += pb[PAIR_OF[(i, l)]] * bh[i] * bh[l]
                    Kh[i, i] += pa[PAIR_OF[(i, l)]] * bh[l] * bh[l]
        return U @ Kh @ U.transpose()

    @ti.func
    def hessian_slots(self, vecs: ti.template(), m):
        """slot_vec[4t + a] = (H_t vecs)_a, the per-tet Hessian product before gathering."""
        for t in range(m):
            T = self.body.tets[t]
            dF = fem.deformation_gradient(vecs[T[0]], vecs[T[1]], vecs[T[2]], vecs[T[3]], self.body.Binv[t])
            dP = fem.apply_hessian_frame(self.hU[t], self.hV[t], self.hA[t], self.hpa[t], self.hpb[t], dF)
            dP *= self.tet_weight(t)
            b = fem.shape_gradients(self.body.Binv[t])
            for a in ti.static(range(4)):
                self.slot_vec[4 * t + a] = dP @ b[a]

    @ti.func
    def hessian_node(self, i, vecs: ti.template()):
        out = vec3(0.0)
        if self.is_dof(i):
            out = self.inertia(i) * vecs[i] + self.gather_slots(i)
            out[1] += self.ground_k(i) * vecs[i][1]
        return out

    @ti.kernel
    def cg_iteration(self, n: ti.i32, m: ti.i32):
        """One PCG iteration: Ap, alpha, dx/r/z update, beta, p update - all on the device."""
        self.hessian_slots(self.p, m)
        nb = (n + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                self.Ap[i] = self.hessian_node(i, self.p)
                acc += self.p[i].dot(self.Ap[i])
            self.partial[blk] = acc
        pAp = serial_sum(self.partial, nb)
        alpha = 0.0
        if pAp > 0:
            alpha = self.scalars[RZ] / pAp
        self.scalars[PAP] = pAp
        self.scalars[ALPHA] = alpha
        for blk in range(nb):
            lo, hi = block_bounds(blk, n)
            acc = 0.0
            for i in range(lo, hi):
                self.dx[i] += alpha * self.p[i]
                self.r[i] -= alpha * self.Ap[i]
                self.z[i] = self.Pinv[i] @ self.r[i]
                acc += self.r[i].dot(self.z[i])
            self.partial[blk] = acc
        rz_new = serial_sum(self.partial, nb)
        beta = 0.0
        if self.scalars[RZ] > 0:
            beta = rz_new / self.scalars[RZ]
        self.scalars[RZ] = rz_new
        self.scalars[BETA] = beta
        for i in range(n):
            self.p[i] = self.z[i] + beta * self.p[i]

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

    def solve_linear(self, n: int) -> int:
        """PCG on the current assembly; returns the iterations used."""
        s = self.settings
        m = self.body.n_tets
        self.assemble(n, m)
        rz0 = self.scalars[RZ0]
        if not rz0 > 0:
            return 0
        it = 0
        while it < s.cg_max_iters:
            for _ in range(min(s.cg_check_every, s.cg_max_iters - it)):
                self.cg_iteration(n, m)
                it += 1
            rz = self.scalars[RZ]
            if rz <= s.cg_tol**2 * rz0 or self.scalars[PAP] <= 0:
                break
        return it

    def step(self, time: float, step_index: int) -> StepStats:
        """Advance one backward-Euler step from `time`."""
        s = self.settings
        n = self.body.n_nodes
        self.params[TIME] = time
        self.predict(n)
        stats = StepStats(converged=False)
        tol = s.newton_tol * self.length_scale
        for k in range(s.newton_max_iters):
            stats.newton_iters += 1
            stats.cg_iters += self.solve_linear(n)
            max_dx = self.line_search(n)
            if max_dx <= tol:
                stats.converged = True
                break
        vmax = self.finish_step(n)
        if not vmax <= s.max_speed:
            raise BlowUp(f"step {step_index} (t = {time + s.dt:.4f} s): node speed {vmax:.3g} m/s exceeds {s.max_speed:g} m/s")
        self.total_cg_iters += stats.cg_iters
        self.total_newton_iters += stats.newton_iters
        self.stats = stats
        return stats

    def line_search(self, n: int) -> float:
        """Backtracking (Armijo) along dx; returns the accepted max |alpha dx|."""
        if not self.settings.line_search:
            self.begin_line_search(n)
            return self.set_trial(n, 1.0)
        m = self.body.n_tets
        e0 = self.energy(n, m)
        slope = self.begin_line_search(n)
        alpha = 1.0
        for _ in range(12):
            max_dx = self.set_trial(n, alpha)
            e = self.energy(n, m)
            if e <= e0 + 1e-4 * alpha * slope or max_dx <= 1e-9 * self.length_scale:
                return max_dx
            alpha *= 0.5
        return max_dx

    def _set_vector(self, field, values: np.ndarray) -> None:
        self.body._set_nodes(field, values)

    def vector_to_numpy(self, field) -> np.ndarray:
        return field.to_numpy()[: self.body.n_nodes].astype(np.float64)
