"""Plastic flow (Mandal et al. 2022 suppl. Sec. 5, after Bargteil et al. 2007), applied between
steps to tets whose stress passes their yield stress.

F = F_e F_p with det F_p = 1. The body keeps the elastic rest shape Dm^-1 F_p^-1 (sim.model.body's
Binv), so every energy term sees F_e = Ds Dm^-1 F_p^-1 without knowing about plasticity, and
F_p = (Dm Binv)^-1 is never stored. After a converged step, for a tet with F_e = U Sigma V^T:

    sigma_vm = sqrt(3/2) |dev sigma|,   excess = sigma_vm - yield - K alpha - H eps_p
    gamma = clamp(flow_rate excess / sigma_vm * 3 mu / (3 mu + H), 0, 1)
    F_p <- V Sigma^^gamma V^T F_p,      Sigma^ = Sigma / det(Sigma)^(1/3)        (suppl. eq. 20-21)
    alpha += dt sigma_vm,               eps_p += gamma sqrt(2/3) |log Sigma^|

K (`hardening`) is the supplement's: it hardens by time spent flowing. H (`hardening_modulus`, Pa)
is linear isotropic strain hardening, rate-independent: eps_p is the accumulated equivalent
(von Mises) plastic strain, which in a tension test is the axial plastic strain. The factor
3 mu / (3 mu + H) is the radial return's consistency (Simo & Hughes 1998, Computational
Inelasticity, box 3.1): the flow that brings sigma_vm down to the yield stress it raises, so a bar
in tension follows sigma = yield + H eps_p (with H = 0 the factor is exactly 1).

Three choices the supplement leaves open or gets wrong, and why:
- The stress norm is von Mises' (J2) of the Cauchy stress. The flow is volume preserving, so it
  cannot relieve pressure: a pressure-sensitive norm would let a compressed tet "flow" forever
  without effect (and harden). In a tension test sigma_vm is the axial stress, so `yield_stress`
  is the handbook tensile yield stress.
- Eq. 20 as printed, F_p V det(Sigma)^(-1/3) Sigma^gamma V^T, has determinant det(Sigma)^(gamma-1),
  not 1, and multiplies F_p on the right, although V lives in the intermediate configuration
  between F_p and F_e. We normalise Sigma before the power and apply the increment on the left,
  so det F_p = 1 exactly (and is renormalised against round-off).
- The flow must not release more energy than is there, nor add any: if a term other than the
  isotropic one (the fibres) would make the stored energy rise, gamma is halved (up to three
  times) or the flow skipped, so the plastic dissipation is never negative.
With flow_rate = 1 one update returns the stress to the yield surface (to first order); smaller
values spread the return over several steps. Failed tets (debris) do not flow."""
import numpy as np
import taichi as ti

from fissure.sim import fem
from fissure.sim.fracture.edges import TET_SOUND
from fissure.sim.model.body import fill_leading, leading

vec3 = ti.math.vec3
mat3 = ti.math.mat3
HALVINGS = 3


@ti.func
def von_mises(sigma):
    dev = sigma - sigma.trace() / 3.0 * ti.Matrix.identity(float, 3)
    return ti.sqrt(1.5 * (dev * dev).sum())


@ti.data_oriented
class PlasticFlow:
    def __init__(self, body, law, tet_failed):
        m = body.tet_capacity
        self.body = body
        self.law = law
        self.tet_failed = tet_failed
        self.rest_Binv = ti.Matrix.field(3, 3, float, m)  # Dm^-1 of the rest shape
        self.yield_stress = ti.field(float, m)  # Pa; inf = elastic
        self.flow_rate = ti.field(float, m)
        self.hardening = ti.field(float, m)  # K, 1/s
        self.alpha = ti.field(float, m)  # accumulated dt sigma_vm of the flowing steps, Pa s
        self.hardening_modulus = ti.field(float, m)  # H, Pa
        self.return_share = ti.field(float, m)  # 3 mu / (3 mu + H)
        self.plastic_strain = ti.field(float, m)  # eps_p, accumulated equivalent plastic strain
        self.partial = ti.field(ti.i32, max(1, (m + 255) // 256))
        self.active = False

    def load(self, per_tet: dict) -> None:
        """Per-tet parameters; the current Binv is the rest shape (a fresh mesh)."""
        fill_leading(self.yield_stress, per_tet["yield_stress"])
        fill_leading(self.flow_rate, per_tet["flow_rate"])
        fill_leading(self.hardening, per_tet["hardening"])
        modulus = per_tet["hardening_modulus"]
        fill_leading(self.hardening_modulus, modulus)
        three_mu = 3.0 * per_tet["mu"]
        fill_leading(self.return_share, np.where(modulus > 0, three_mu / (three_mu + modulus), 1.0))
        fill_leading(self.alpha, np.zeros(len(per_tet["yield_stress"])))
        fill_leading(self.plastic_strain, np.zeros(len(per_tet["yield_stress"])))
        self.active = bool(np.isfinite(per_tet["yield_stress"]).any())
        if self.active:
            self._remember_rest(len(per_tet["yield_stress"]))

    def snapshot(self) -> dict:
        """The accumulated flow (sim.world.checkpoint); the flowed rest shape is the body's Binv."""
        return {"alpha": leading(self.alpha, self.body.n_tets),
                "plastic_strain": leading(self.plastic_strain, self.body.n_tets)}

    def restore(self, state: dict) -> None:
        fill_leading(self.alpha, state["alpha"], state["alpha"].dtype)
        # (a checkpoint from before strain hardening has none: nothing had hardened by strain)
        strain = state.get("plastic_strain", np.zeros_like(state["alpha"]))
        fill_leading(self.plastic_strain, strain, strain.dtype)

    @ti.kernel
    def _remember_rest(self, m: ti.i32):
        for t in range(m):
            self.rest_Binv[t] = self.body.Binv[t]

    @ti.func
    def tet_F(self, t, Binv):
        T = self.body.tets[t]
        x = ti.static(self.body.x)
        return fem.deformation_gradient(x[T[0]], x[T[1]], x[T[2]], x[T[3]], Binv)

    @ti.kernel
    def flow(self, m: ti.i32, dt: float) -> ti.i32:
        """One plastic update of every tet past its yield stress (module docstring); returns how
        many flowed."""
        nb = (m + 255) // 256
        for blk in range(nb):
            count = 0
            for t in range(blk * 256, ti.min(blk * 256 + 256, m)):
                if self.tet_failed[t] == TET_SOUND and self.flow_tet(t, dt):
                    count += 1
            self.partial[blk] = count
        total = 0
        ti.loop_config(serialize=True)
        for blk in range(nb):
            total += self.partial[blk]
        return total

    @ti.func
    def flow_tet(self, t, dt):
        flowed = False
        Binv = self.body.Binv[t]
        F = self.tet_F(t, Binv)
        J = F.determinant()
        sigma_vm = von_mises(fem.cauchy_stress(F, self.law.pk1(t, F)))
        excess = sigma_vm - self.yield_stress[t] - self.hardening[t] * self.alpha[t]
        excess -= self.hardening_modulus[t] * self.plastic_strain[t]
        if J > 0 and excess > 0:
            gamma = ti.min(ti.max(self.flow_rate[t] * excess / sigma_vm * self.return_share[t], 0.0), 1.0)
            U, S, V = fem.svd3(F)
            scale = J ** (-1.0 / 3.0)
            e0 = self.law.stored_energy(t, F)
            for _ in range(HALVINGS + 1):
                if not flowed and gamma > 0:
                    inv_step = mat3(0.0)
                    for k in ti.static(range(3)):
                        inv_step[k, k] = (scale * S[k, k]) ** (-gamma)
                    trial = Binv @ (V @ inv_step @ V.transpose())
                    # det F_p = 1: det(trial) must stay det(rest Binv)
                    trial *= (self.rest_Binv[t].determinant() / trial.determinant()) ** (1.0 / 3.0)
                    if self.law.stored_energy(t, self.tet_F(t, trial)) <= e0:
                        self.body.Binv[t] = trial
                        self.alpha[t] += dt * sigma_vm
                        log_stretch = vec3(0.0)
                        for k in ti.static(range(3)):
                            log_stretch[k] = ti.log(scale * S[k, k])
                        self.plastic_strain[t] += gamma * ti.sqrt(2.0 / 3.0) * log_stretch.norm()
                        flowed = True
                    gamma *= 0.5
        return flowed

    # -- host views ---------------------------------------------------------------------------
    def plastic_tets(self, m: int) -> int:
        """Tets that have flowed at least once."""
        return int((self.alpha.to_numpy()[:m] > 0).sum()) if self.active else 0

    def plastic_deformation(self, m: int) -> np.ndarray:
        """F_p = (Dm Binv)^-1 per tet [m, 3, 3] (identity for tets that never flowed)."""
        Binv = self.body.Binv.to_numpy()[:m].astype(np.float64)
        if not self.active:
            return np.tile(np.eye(3), (m, 1, 1))
        rest = self.rest_Binv.to_numpy()[:m].astype(np.float64)
        return np.linalg.inv(np.linalg.inv(rest) @ Binv)
