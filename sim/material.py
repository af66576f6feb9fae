"""Material parameters of the tet model and their per-tet arrays. A material picks its energy
terms (sim.energies.law) from its parameters once, when the body is built."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Material:
    E: float  # Young's modulus, Pa
    nu: float  # Poisson ratio
    density: float  # kg/m^3
    strength: float  # mean edge tensile strength, Pa
    weibull_shape: float = 8.0  # Weibull modulus of the per-edge strength factor
    strength_correlation_length: float = 0.0  # m; 0 = independent per edge

    def __post_init__(self):
        if not (self.E > 0 and -1.0 < self.nu < 0.5 and self.density > 0 and self.strength > 0 and self.weibull_shape > 0):
            raise ValueError(f"invalid material {self}")

    @property
    def lame(self) -> tuple[float, float]:
        return lame(self.E, self.nu)

    @property
    def terms(self) -> tuple[str, ...]:
        """The tet energy terms of this material (sim.energies.law registry names)."""
        return ("stable_neohookean",)


def lame(E: float, nu: float) -> tuple[float, float]:
    """(mu, lambda) from Young's modulus and Poisson ratio."""
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return mu, lam


def law_terms(materials: list[Material]) -> tuple[str, ...]:
    """The union of the materials' terms: one compiled law serves every tet of the body (a tet of
    a material without a term has that term's parameters at zero)."""
    return tuple(dict.fromkeys(name for m in materials for name in m.terms))


def per_tet(materials: list[Material], tet_material: np.ndarray) -> dict[str, np.ndarray]:
    """Arrays mu, lam, density, strength per tet from each tet's material id."""
    table = np.array([[*m.lame, m.density, m.strength] for m in materials], dtype=np.float64)
    rows = table[np.asarray(tet_material)]
    return {"mu": rows[:, 0], "lam": rows[:, 1], "density": rows[:, 2], "strength": rows[:, 3]}
