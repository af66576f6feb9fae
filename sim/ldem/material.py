"""LDEM material: the continuum constants and what they become on Riera's cubic lattice."""
from __future__ import annotations

import math
from dataclasses import dataclass

from fissure.sim.errors import SimInputError

# Equivalent fracture area over bar area, A*/A (Kosteski et al. 2024 Sec. 3.1, refs. 18, 41, 42).
FRACTURE_AREA_RATIO = 0.3474


@dataclass(frozen=True)
class LdemMaterial:
    """Kosteski et al. 2024 Table 2 defaults (granite). SI units throughout."""

    E: float = 75e9  # Young's modulus [Pa]
    rho: float = 2700.0  # mass density [kg/m^3]
    nu: float = 0.25  # Poisson ratio; the lattice is exactly isotropic only at 0.25
    d_eq: float = 1.465  # characteristic length of the material [m]
    Gf_mean: float = 1300.0  # mean fracture energy related to the module size [N/m]
    Gf_cv: float = 0.40  # coefficient of variation of G_f
    L: float = 0.005  # module side [m]

    def __post_init__(self):
        for name in ("E", "rho", "d_eq", "Gf_mean", "L"):
            if not getattr(self, name) > 0:
                raise SimInputError(f"material {name} = {getattr(self, name)}: expected a positive number")
        if not 0.0 < self.nu < 0.5:
            raise SimInputError(f"material nu = {self.nu}: expected 0 < nu < 0.5")
        if not self.Gf_cv >= 0:
            raise SimInputError(f"material Gf_cv = {self.Gf_cv}: expected >= 0")

    @property
    def L_diag(self) -> float:
        return self.L * math.sqrt(3.0) / 2.0

    @property
    def area_long(self) -> float:
        """A_l = L^2 / (2 (1 + nu)) (Kosteski et al. 2024 eq. 10)."""
        return self.L**2 / (2.0 * (1.0 + self.nu))

    @property
    def area_diag(self) -> float:
        """A_d = (3 sqrt 3 / 2) nu / (1 - 2 nu) A_l (Kosteski et al. 2024 eq. 10)."""
        return 1.5 * math.sqrt(3.0) * self.nu / (1.0 - 2.0 * self.nu) * self.area_long

    @property
    def rho_eq(self) -> float:
        """Bar density from the centre-node mass balance rho L^3/2 = 3 rho_eq A_l L + 4 rho_eq A_d L_d
        (Kosteski et al. 2024 eq. 16)."""
        return self.rho * self.L**3 / (6.0 * self.area_long * self.L + 8.0 * self.area_diag * self.L_diag)

    def eps_p(self, Gf):
        """Critical strain eps_p = sqrt(G_f / (E d_eq)) (Kosteski et al. 2024 eq. 13); works on arrays."""
        return (Gf / (self.E * self.d_eq)) ** 0.5

    def k_r(self, bar_length: float) -> float:
        """Shape parameter k_r = d_eq (A*/A) (2 / L_i) (Kosteski et al. 2024 eq. 15); eps_r = k_r eps_p."""
        k = self.d_eq * FRACTURE_AREA_RATIO * 2.0 / bar_length
        if k < 1.0:
            raise SimInputError(f"k_r = {k:.3g} < 1 for bar length {bar_length}: d_eq too small for this module (eq. 15)")
        return k

    @property
    def c_bar(self) -> float:
        """C_L = sqrt(E / rho), the wave speed of Kosteski et al. 2024 eq. 12."""
        return math.sqrt(self.E / self.rho)

    @property
    def c_p(self) -> float:
        """3-D P-wave speed sqrt((lambda + 2 mu) / rho) of the equivalent continuum."""
        nu = self.nu
        return math.sqrt(self.E * (1 - nu) / ((1 + nu) * (1 - 2 * nu)) / self.rho)

    @property
    def dt_cfl(self) -> float:
        """Delta t_max = L_d / C_L (Kosteski et al. 2024 eq. 12)."""
        return self.L_diag / self.c_bar
