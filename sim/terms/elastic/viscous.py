"""The viscous tet term: stiffness-proportional (Rayleigh) damping as a material's own, in the
incremental potential of the step (a Kelvin-Voigt dashpot beside the elastic spring):

    D(F) = beta / (2 dt) [2 mu |dE|^2 + lam tr(dE)^2],   dE = (F^T F - F_n^T F_n) / 2

with F_n the tet's deformation gradient at the step's start (from the nodes' x_n and the same
rest shape), mu and lam the material's Lame parameters and beta = rayleigh_beta (s). Its stress
P = dD/dF = (beta / dt) F S, S = 2 mu dE + lam tr(dE) I, is the viscous stress beta C : dE/dt of a
strain rate dE/dt; at small strain the damping matrix is beta K, Rayleigh's C = beta K, which damps
a mode of angular frequency w by the ratio beta w / 2. dE is zero for any rigid motion between
x_n and x, so a body that turns or flies is not damped.

Hessian: dP = (beta / dt) [F C : sym(F^T dF) + dF S]. The first part is positive semi-definite
(dF : dP = beta/dt dE : C : dE); the second is kept only where S is (projection drops it where S
has a negative eigenvalue, a compressing tet, as Gauss-Newton does). Per vertex a with shape
gradient b: K_a = (beta / dt) (F [mu |b|^2 I + (mu + lam) b b^T] F^T + (b^T S b) I).

It is dissipation, not stored energy: the law's stored energy and elastic stress leave it out
(what the measures call elastic, what breaks edges, what yields)."""
import taichi as ti

from fissure.sim import fem
from fissure.sim.model.body import fill_leading

mat3 = ti.math.mat3


@ti.data_oriented
class Viscous:
    """Tet term (sim.terms.elastic.law): per-tet beta mu and beta lam (zero where a material has
    no rayleigh_beta). `dt` is the inertia's step field (set by sim.world.pool: sub-steps too)."""

    name = "viscous"
    parameters = ("visc_mu", "visc_lam")
    dissipative = True

    def __init__(self, body):
        m = body.tet_capacity
        self.body = body
        self.mu = ti.field(float, m)  # beta mu (Pa s)
        self.lam = ti.field(float, m)  # beta lam (Pa s)
        self.dt = None  # the inertia's dt field ()
        self.hF = ti.Matrix.field(3, 3, float, m)  # F at the last assembly
        self.hS = ti.Matrix.field(3, 3, float, m)  # S (projected: its PSD part, or 0) times w / dt
        self.hC = ti.Vector.field(2, float, m)  # (mu, lam) w / dt

    def load(self, per_tet: dict) -> None:
        fill_leading(self.mu, per_tet["visc_mu"])
        fill_leading(self.lam, per_tet["visc_lam"])

    @ti.func
    def weight(self, t):
        return self.body.degradation[t] * self.body.rest_volume[t]

    @ti.func
    def start_gradient(self, t):
        """F_n: the tet's deformation gradient at the step's start."""
        v = self.body.tets[t]
        return fem.deformation_gradient(self.body.x_prev[v[0]], self.body.x_prev[v[1]], self.body.x_prev[v[2]],
                                        self.body.x_prev[v[3]], self.body.Binv[t])

    @ti.func
    def strain_step(self, t, F):
        Fn = self.start_gradient(t)
        return 0.5 * (F.transpose() @ F - Fn.transpose() @ Fn)

    @ti.func
    def stress_S(self, t, dE):
        return 2.0 * self.mu[t] * dE + self.lam[t] * dE.trace() * ti.Matrix.identity(float, 3)

    @ti.func
    def energy(self, t, F):
        dE = self.strain_step(t, F)
        return (self.mu[t] * (dE * dE).sum() + 0.5 * self.lam[t] * dE.trace() ** 2) / self.dt[None]

    @ti.func
    def pk1(self, t, F):
        return F @ self.stress_S(t, self.strain_step(t, F)) / self.dt[None]

    @ti.func
    def assemble(self, t, F, w, project):
        inv_dt = 1.0 / self.dt[None]
        mu, lam = self.mu[t], self.lam[t]
        S = self.stress_S(t, self.strain_step(t, F))
        P = F @ S * inv_dt
        Sg = S
        if project:
            eig, _vectors = ti.sym_eig(S)
            if ti.min(eig[0], ti.min(eig[1], eig[2])) < 0:
                Sg = mat3(0.0)
        self.hF[t] = F
        self.hS[t] = w * inv_dt * Sg
        self.hC[t] = ti.Vector([mu, lam]) * (w * inv_dt)
        b = fem.shape_gradients(self.body.Binv[t])
        K0 = self.vertex_block(F, Sg, mu, lam, b[0]) * inv_dt
        K1 = self.vertex_block(F, Sg, mu, lam, b[1]) * inv_dt
        K2 = self.vertex_block(F, Sg, mu, lam, b[2]) * inv_dt
        K3 = self.vertex_block(F, Sg, mu, lam, b[3]) * inv_dt
        return P, K0, K1, K2, K3

    @ti.func
    def vertex_block(self, F, S, mu, lam, b):
        inner = mu * b.dot(b) * ti.Matrix.identity(float, 3) + (mu + lam) * b.outer_product(b)
        return F @ inner @ F.transpose() + b.dot(S @ b) * ti.Matrix.identity(float, 3)

    @ti.func
    def product(self, t, dDs):
        """(H_t v) for vertices 1..3 as columns: dP Dm^-T, dF = dDs Dm^-1."""
        Binv = self.body.Binv[t]
        dF = dDs @ Binv
        F = self.hF[t]
        dE = 0.5 * (F.transpose() @ dF + dF.transpose() @ F)
        c = self.hC[t]
        dP = F @ (2.0 * c[0] * dE + c[1] * dE.trace() * ti.Matrix.identity(float, 3)) + dF @ self.hS[t]
        return dP @ Binv.transpose()
