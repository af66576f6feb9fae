"""Material parameters of the tet model (isotropic for now) and their per-tet arrays."""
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


def lame(E: float, nu: float) -> tuple[float, float]:
    """(mu, lambda) from Young's modulus and Poisson ratio."""
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return mu, lam


def per_tet(materials: list[Material], tet_material: np.ndarray) -> dict[str, np.ndarray]:
    """Arrays mu, lam, density, strength per tet from each tet's material id."""
    table = np.array([[*m.lame, m.density, m.strength] for m in materials], dtype=np.float64)
    rows = table[np.asarray(tet_material)]
    return {"mu": rows[:, 0], "lam": rows[:, 1], "density": rows[:, 2], "strength": rows[:, 3]}
