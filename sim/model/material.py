"""Material parameters of the tet model and their per-tet arrays. A material picks its energy
terms from its parameters once, when the body is built (sim.terms.registry: a tet term says which
materials have it and declares the material keys it reads, which Material inherits)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from fissure.sim.keys import Invalid, Real, file_keys, key
from fissure.sim.terms import registry

_POSITIVE = Real(gt=0)


@dataclass(frozen=True)
class Material(*registry.material_keys()):
    """[materials.NAME]: a hyperelastic solid whose edges break; edge strengths = strength *
    Weibull factor (sim.model.strength)."""

    E: float = key(rule=_POSITIVE, aliases=("Y", "young", "youngs", "youngs_modulus", "young_modulus"),
                   doc="Young's modulus (Pa); Mandal et al. 2022 call it Y")
    nu: float = key(rule=Real(gt=-1, lt=0.5), aliases=("poisson", "poisson_ratio", "poissons_ratio"),
                    doc="Poisson's ratio (0.5, incompressible, is excluded)")
    density: float = key(rule=_POSITIVE, aliases=("rho", "mass_density"), doc="mass density (kg/m³); lumped to the nodes")
    strength: float = key(rule=_POSITIVE, aliases=("tensile_strength", "sigma_c", "sigma_max"),
                          doc="mean tensile strength of an edge (Pa): an edge breaks when the largest normal traction "
                              "on the tet faces it bounds exceeds its strength ([physics](physics.md))")
    rayleigh_alpha: float = key(0.0, Real(ge=0), ("mass_damping", "alpha_damping"),
                                doc="mass-proportional (Rayleigh) damping rate alpha (1/s) of this material: a force "
                                    "-alpha m v on its nodes, as `[damping] mass` (which adds to it) but for this "
                                    "material only; a node between materials takes their mass-weighted mean")
    weibull_shape: float = key(8.0, _POSITIVE, ("weibull_modulus", "weibull_m", "m"),
                               doc="Weibull modulus of the per-edge strength factor (mean 1); larger = more uniform")
    strength_correlation_length: float = key(0.0, Real(ge=0), ("correlation_length", "lc"),
                                             doc="correlation length of the strength field (m); 0 = independent "
                                                 "per edge")
    strength_across: float | None = key(None, _POSITIVE, ("strength_transverse", "transverse_strength", "strength_perp",
                                                          "strength_perpendicular", "across_strength"),
                                        doc="tensile strength across the fibres (Pa): of a tet face that contains the "
                                            "fibre direction; `strength` is then the strength along them (of a face "
                                            "that cuts them), with a law in between ([materials](materials.md"
                                            "#strength-by-direction)). Needs a `fibre` table on the material's objects",
                                        default_text="`strength`")
    strength_exponent: float = key(8.0, _POSITIVE, ("hankinson_exponent", "strength_n", "angle_exponent"),
                                   doc="only with `strength_across`: how fast strength rises from `strength_across` as "
                                       "a face turns away from the fibres, `s = strength_across^w * strength^(1-w)` "
                                       "with `w = sin^n` of the angle between the face normal and the fibre; the "
                                       "default makes pulls beyond ~20 degrees off-axis split along the fibres")
    yield_stress: float = key(math.inf, Real(gt=0, allow_inf=True), ("yield", "yield_strength", "sigma_y"),
                              doc="von Mises stress (Pa) above which the material flows plastically, keeping a "
                                  "permanent set ([materials](materials.md#plasticity)); `inf` = elastic. For a bar "
                                  "in tension it is the tensile yield stress")
    flow_rate: float = key(1.0, Real(gt=0, le=1), ("plastic_flow_rate", "nu_p"),
                           doc="plastic materials only: the share of the stress above yield returned per step "
                               "(Mandal et al. 2022 suppl. eq. 21's nu); 1 returns to the yield surface every step, "
                               "smaller values spread the flow over several steps (rate-dependent)")
    hardening: float = key(0.0, Real(ge=0), ("time_hardening", "K"),
                           doc="plastic materials only: K of Mandal et al. 2022 suppl. eq. 21 (1/s); the yield stress "
                               "grows by K times the accumulated `dt * sigma_vm` of the steps in which a tet flowed, "
                               "so a hardening metal needs ever more stress to flow and eventually breaks. It hardens "
                               "by time spent flowing, not by strain: the same stretch done slower hardens more "
                               "(`hardening_modulus` is the rate-independent choice)")
    hardening_modulus: float = key(0.0, Real(ge=0), ("plastic_modulus", "strain_hardening", "work_hardening", "H"),
                                   doc="plastic materials only: linear strain hardening (Pa): the yield stress grows "
                                       "by this modulus times the accumulated equivalent plastic strain, whatever the "
                                       "rate, so in a tension test the stress above yield rises by it per unit "
                                       "plastic strain ([materials](materials.md#plasticity)); adds to `hardening`")
    debris: float = key(0.0, Real(ge=0, le=1), ("chips", "chipping", "crumbs"),
                        doc="the share of would-be crumbs (pieces of at most 12 tets, about one cell of the "
                            "lattice) that come loose as debris. The mesh does not resolve such a piece (it comes "
                            "from cracks along parallel layers of faces one element apart), so by default it stays "
                            "on the largest piece it touches and the crack stays a crack; `1` lets every one of them "
                            "fly (crumbly materials: dry bread, chalk, porcelain), values in between a seeded share")

    def __post_init__(self):
        for name, f in file_keys(Material).items():
            value = getattr(self, name)
            if value is None and f.default is None:
                continue
            try:
                f.metadata["rule"].check(value)
            except Invalid as bad:
                raise ValueError(f"invalid material: {name} = {value!r}: {bad.problem}") from None

    @property
    def needs_fibres(self) -> bool:
        """Whether its tets need a fibre direction (for the fibre term or the strength law)."""
        return self.fibre_stiffness > 0 or self.direction_dependent

    @property
    def direction_dependent(self) -> bool:
        """Whether edge strength depends on the angle to the fibre (sim.model.strength)."""
        return self.strength_across is not None and self.strength_across != self.strength

    @property
    def plastic(self) -> bool:
        return math.isfinite(self.yield_stress)

    @property
    def lame(self) -> tuple[float, float]:
        return lame(self.E, self.nu)

    @property
    def terms(self) -> tuple[str, ...]:
        """The tet energy terms of this material (sim.terms.registry names)."""
        return registry.tet_terms_of(self)

    def physics(self) -> "Material":
        """This material as a plain Material (a scene's material also carries how it looks)."""
        names = [f.name for f in dataclasses.fields(Material)]
        return Material(**{n: getattr(self, n) for n in names})


def lame(E: float, nu: float) -> tuple[float, float]:
    """(mu, lambda) from Young's modulus and Poisson ratio."""
    mu = E / (2.0 * (1.0 + nu))
    lam = E * nu / ((1.0 + nu) * (1.0 - 2.0 * nu))
    return mu, lam


def law_terms(materials: list[Material]) -> tuple[str, ...]:
    """The union of the materials' terms: one compiled law serves every tet of the body (a tet of
    a material without a term has that term's parameters at zero)."""
    return tuple(dict.fromkeys(name for m in materials for name in m.terms))


_PLASTIC = ("yield_stress", "flow_rate", "hardening", "hardening_modulus")


def per_tet(materials: list[Material], tet_material: np.ndarray, tet_fibre: np.ndarray | None = None) -> dict:
    """The per-tet arrays of the energy terms and the plastic flow from each tet's material id:
    every tet term's moduli (sim.terms.registry: mu, lam of the neo-Hookean term, fibre_k =
    fibre_stiffness mu of the fibre term; zero where a material lacks the term), density,
    strength, the unit fibre directions (zero where there are none), yield_stress, flow_rate,
    hardening, hardening_modulus."""
    tet_material = np.asarray(tet_material)
    out = {}
    for e in registry.of_kind(registry.TET):
        rows = [e.parameters(m) for m in materials]
        for name in rows[0]:
            table = np.array([r[name] if e.used_by(m) else 0.0 for r, m in zip(rows, materials)], dtype=np.float64)
            out[name] = table[tet_material]
    for name in ("density", "strength") + _PLASTIC:
        out[name] = np.array([getattr(m, name) for m in materials], dtype=np.float64)[tet_material]
    out["fibre"] = (np.zeros((len(tet_material), 3)) if tet_fibre is None
                    else np.asarray(tet_fibre, dtype=np.float64))
    return out


def wave_modulus(per_tet_arrays: dict) -> np.ndarray:
    """Per tet, the P-wave modulus of its terms (lam + 2 mu, plus the fibres')."""
    total = None
    for e in registry.of_kind(registry.TET):
        share = e.wave_modulus(per_tet_arrays)
        total = share if total is None else total + share
    return total
