"""Matrix-free preconditioned CG on the device for the Newton system H dx = -grad E.

An iteration is two kernel launches with the coarse solve on the host between them (when the
coarse space is active): `advance` does p = z + beta p, the product H p (sim.solver.system),
p^T H p and the dx / r update fused with the restriction P^T r of the coarse space; `precondition_r`
does z = M^-1 r with the coarse solution (sim.solver.precond), r^T z and beta. Once r^T z is at or
below the target (or p^T H p <= 0) an iteration does nothing, so without a coarse solve the host
reads the residual only every few launches. Sums are deterministic (fixed blocks, sim.reduce)."""
import taichi as ti

from fissure.sim.phases import clock
from fissure.sim.reduce import BLOCK, block_bounds, n_blocks, serial_sum

vec3 = ti.math.vec3


@ti.data_oriented
class PCG:
    def __init__(self, system, pre):
        self.system = system
        self.pre = pre
        nc = system.body.node_capacity
        self.dx = ti.Vector.field(3, float, nc)
        self.r = ti.Vector.field(3, float, nc)
        self.z = ti.Vector.field(3, float, nc)
        self.p = ti.Vector.field(3, float, nc)
        self.Ap = ti.Vector.field(3, float, nc)
        self.partial = ti.field(float, n_blocks(nc))
        self.rz = ti.field(float, ())  # r . z of the current iterate
        self.rz0 = ti.field(float, ())  # r0 . z0 of the solve
        self.beta = ti.field(float, ())
        self.pAp = ti.field(float, ())  # p . H p of the last iteration (<= 0: H not SPD along p)
        self.target = ti.field(float, ())  # stop once rz <= target
        self.iterations = ti.field(ti.i32, ())
        self.smooth = ti.field(float, ())  # weight of the block-Jacobi part of M^-1 (tests: 0)
        self.smooth[None] = 1.0
        self.live = ti.field(ti.i32, ())  # 1 while the current iteration does work
        self.pAp_new = ti.field(float, ())  # p . H p of the current iteration

    @ti.kernel
    def reset(self, n: ti.i32):
        """dx = 0, r = -grad (of the last assembly), p = Ap = 0."""
        for i in range(n):
            self.dx[i] = vec3(0.0)
            self.r[i] = -self.system.grad[i]
            self.p[i] = vec3(0.0)
            self.Ap[i] = vec3(0.0)

    @ti.func
    def update_and_restrict(self, G, alpha, coarse_r: ti.template()):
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
        pre.store_restriction(G, t, c, coarse_r)

    @ti.func
    def precondition(self, G, smooth, coarse_y: ti.template()):
        """z = smooth * D^-1 r + P A_c^-1 P^T r on the nodes of aggregate G; returns their r . z."""
        pre = self.pre
        yt = vec3(0.0)
        omega = vec3(0.0)
        if pre.active[None] != 0:
            yt, omega = pre.coarse_solution(G, coarse_y)
        acc = 0.0
        for j in range(pre.agg_offsets[G], pre.agg_offsets[G + 1]):
            i = pre.agg_nodes[j]
            z = smooth * (self.system.block_inv[i] @ self.r[i]) + pre.prolong_node(i, yt, omega)
            self.z[i] = z
            acc += self.r[i].dot(z)
        return acc

    @ti.kernel
    def advance(self, n: ti.i32, m: ti.i32, n_agg: ti.i32, first: ti.i32,
                coarse_r: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        """The first half of a PCG iteration (module docstring), up to coarse_r = P^T r; first = 1
        only restricts r0."""
        active = first == 1 or (self.rz[None] > self.target[None] and self.pAp[None] > 0)
        self.live[None] = 1 if active else 0
        m_run, n_run, agg_run = m, n, n_agg
        if first == 1 or not active:
            m_run, n_run = 0, 0
        if not active:
            agg_run = 0
        beta = self.beta[None]
        for i in range(n_run):
            self.p[i] = self.z[i] + beta * self.p[i]
        self.system.product_slots(self.p, m_run)
        nb = (n_run + BLOCK - 1) // BLOCK
        for blk in range(nb):
            lo, hi = block_bounds(blk, n_run)
            acc = 0.0
            for i in range(lo, hi):
                self.Ap[i] = self.system.product_node(i, self.p)
                acc += self.p[i].dot(self.Ap[i])
            self.partial[blk] = acc
        pAp = serial_sum(self.partial, nb)
        self.pAp_new[None] = pAp
        alpha = 0.0
        if pAp > 0:
            alpha = self.rz[None] / pAp
        for G in range(agg_run):
            self.update_and_restrict(G, alpha, coarse_r)

    @ti.kernel
    def precondition_r(self, n_agg: ti.i32, first: ti.i32, coarse_y: ti.types.ndarray(dtype=ti.f64, ndim=1)):
        """The second half: z = M^-1 r (with coarse_y solved from coarse_r), r . z and beta."""
        active = self.live[None] == 1
        agg_run = n_agg if active else 0
        for G in range(agg_run):
            self.pre.agg_partial[G] = self.precondition(G, self.smooth[None], coarse_y)
        rz_new = serial_sum(self.pre.agg_partial, agg_run)
        if first == 1:
            self.rz0[None] = rz_new
            self.rz[None] = rz_new
            self.beta[None] = 0.0
            self.pAp[None] = 1.0
            self.iterations[None] = 0
        elif active:
            self.pAp[None] = self.pAp_new[None]
            self.beta[None] = rz_new / self.rz[None] if self.rz[None] > 0 else 0.0
            self.rz[None] = rz_new
            self.iterations[None] += 1

    def iteration(self, n: int, m: int, n_agg: int, first: int, coarse: bool | None = None) -> bool:
        """One PCG iteration; returns False if it had nothing left to do (converged). With the
        coarse space active (`coarse`, read from the device if not given) the coarse solve
        between the halves reads the device, a sync per iteration."""
        pre = self.pre
        self.advance(n, m, n_agg, first, pre.coarse_r)
        if not (pre.active[None] != 0 if coarse is None else coarse):
            self.precondition_r(n_agg, first, pre.coarse_y)
            return True
        if self.live[None] == 0:
            return False
        clock.start("pcg_coarse_solve", sync=False)  # (reading `live` waited for the device)
        pre.solve_coarse()
        clock.stop(sync=False)
        self.precondition_r(n_agg, first, pre.coarse_y)
        return True

    # -- host ----------------------------------------------------------------------------------
    def start(self, n: int, m: int) -> float:
        """r0 = -grad of the last assembly, z0 = M^-1 r0; returns r0 . z0."""
        self.reset(n)
        self.iteration(n, m, self.pre.layout.n_aggregates, 1)
        return self.rz0[None]

    def run(self, n: int, m: int, rel_tol: float, floor: float, max_iters: int, check_every: int) -> int:
        """Iterations until r.z <= max(rel_tol^2 r0.z0, floor); returns the iterations used. The
        device skips iterations past convergence, so without the coarse solve the host reads the
        residual only every `check_every` launches."""
        rz0 = self.rz0[None]
        if not rz0 > 0:
            return 0
        self.target[None] = max(rel_tol**2 * rz0, floor)
        n_agg = self.pre.layout.n_aggregates
        coarse = self.pre.active[None] != 0
        launched = 0
        while launched < max_iters:
            for _ in range(min(check_every, max_iters - launched)):
                launched += 1
                if not self.iteration(n, m, n_agg, 0, coarse):
                    break
            if self.rz[None] <= self.target[None] or self.pAp[None] <= 0:
                break
        return int(self.iterations[None])

    def keep_iterating(self) -> None:
        """Make every following iteration active (benchmarks time full iterations)."""
        self.target[None] = -1.0
        self.pAp[None] = 1.0
