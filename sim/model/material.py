"""Material parameters of the tet model and their per-tet arrays. A material picks its energy
terms (sim.terms.elastic.law) from its parameters once, when the body is built."""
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
    fibre_stiffness: float = 0.0  # k / mu of the fibre term (Mandal et al. 2022 suppl. eq. 7); 0 = isotropic
    strength_across: float | None = None  # Pa, edge strength across the fibres (None: = strength)
    strength_exponent: float = 8.0  # n of the angle law of sim.model.strength
    yield_stress: float = float("inf")  # Pa, von Mises yield stress of the plastic flow (sim.plasticity); inf = elastic
    flow_rate: float = 1.0  # nu of Mandal et al. 2022 suppl. eq. 21
    hardening: float = 0.0  # K of suppl. eq. 21, 1/s
    debris: float = 0.0  # share of the would-be crumbs that come loose (sim.fracture.topology.keep_attached)

    def __post_init__(self):
        if not (self.E > 0 and -1.0 < self.nu < 0.5 and self.density > 0 and self.strength > 0 and self.weibull_shape > 0
                and self.fibre_stiffness >= 0 and (self.strength_across is None or self.strength_across > 0)
                and self.strength_exponent > 0 and self.yield_stress > 0 and 0 < self.flow_rate <= 1
                and self.hardening >= 0 and 0 <= self.debris <= 1):
            raise ValueError(f"invalid material {self}")

    @property
    def needs_fibres(self) -> bool:
        """Whether its tets need a fibre direction (for the fibre term or the strength law)."""
        return self.fibre_stiffness > 0 or self.direction_dependent

    @property
    def direction_dependent(self) -> bool:
        """Whether edge strength depends on the angle to the fibre (sim.model.strength)."""
        return self.strength_across is not None and self.strength_across != self.strength

    @property
    def lame(self) -> tuple[float, float]:
        return lame(self.E, self.nu)

    @property
    def terms(self) -> tuple[str, ...]:
        """The tet energy terms of this material (sim.terms.elastic.law registry names)."""
        return ("stable_neohookean",) + (("fibre",) if self.fibre_stiffness > 0 else ())


def lame(E: float, nu: float) -> tuple[float, float]:
    """(mu, lambda) from Young's modulus and Poisson ratio."""
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return mu, lam


def law_terms(materials: list[Material]) -> tuple[str, ...]:
    """The union of the materials' terms: one compiled law serves every tet of the body (a tet of
    a material without a term has that term's parameters at zero)."""
    return tuple(dict.fromkeys(name for m in materials for name in m.terms))


def per_tet(materials: list[Material], tet_material: np.ndarray, tet_fibre: np.ndarray | None = None) -> dict:
    """The per-tet arrays of the energy terms and the plastic flow from each tet's material id:
    mu, lam, density, strength, fibre_k (= fibre_stiffness mu), the unit fibre directions (zero
    where there are none), yield_stress, flow_rate, hardening."""
    table = np.array([[*m.lame, m.density, m.strength, m.fibre_stiffness * m.lame[0], m.yield_stress, m.flow_rate,
                       m.hardening] for m in materials], dtype=np.float64)
    rows = table[np.asarray(tet_material)]
    fibre = np.zeros((len(rows), 3)) if tet_fibre is None else np.asarray(tet_fibre, dtype=np.float64)
    return {"mu": rows[:, 0], "lam": rows[:, 1], "density": rows[:, 2], "strength": rows[:, 3], "fibre_k": rows[:, 4],
            "fibre": fibre, "yield_stress": rows[:, 5], "flow_rate": rows[:, 6], "hardening": rows[:, 7]}
