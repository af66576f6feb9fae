"""Every term of the incremental potential (sim.terms.contract), with the scene keys it reads.

An entry names the term, its stencil, the class that implements it (imported only when a World
needs it: the registry loads no Taichi, so a scene can be checked without compiling anything),
the scene table its settings come from and the dataclass that declares them (sim.keys: each
field's rule, default, aliases and meaning), and when a scene needs it compiled in. A tet term
names the dataclass of the material keys it reads instead; Material (sim.model.material) is made
of those, so a material file sets them like any other material key. A new term is its module,
its entry here, and its row in the scene-key reference (generated from the declarations:
docs/scenes.md).

The order of the entries is the order the solver sums the terms in."""
from __future__ import annotations

import importlib
from dataclasses import dataclass
from typing import Callable

from fissure.sim.keys import Boolean, Choice, KeyProblem, Real, key
from fissure.sim.terms.contact.collider_spec import Collider
from fissure.sim.terms.contract import NODE, STENCIL, TET
from fissure.sim.terms.load_spec import Load

GROUND_RESTING = ("auto", "multiplier", "penalty")


@dataclass(frozen=True, kw_only=True)
class GroundSettings:
    """[ground]: the ground plane y = height, a penalty contact with friction (sim.terms.contact.ground)."""

    enabled: bool = key(True, Boolean(), doc="whether there is a ground plane")
    height: float = key(0.0, Real(), ("y", "level"), doc="y of the ground plane (m)")
    stiffness: float = key(1.0, Real(gt=0), ("penalty",), doc="dimensionless scale of the contact penalty")
    resting: str = key("auto", Choice(GROUND_RESTING), ("rest", "normal_force"),
                       doc="how a node resting on the ground is held up: `multiplier` carries each node's contact "
                           "force from step to step (an augmented Lagrangian), so a body at rest sinks into the "
                           "ground by a vanishing depth whatever its weight, height or mesh; `penalty` is the "
                           "penalty alone, which lets a node sink by the weight it carries over its penalty "
                           "stiffness (more for taller stacks and finer meshes); `auto` is `multiplier` with "
                           "backward Euler and `penalty` with Newmark, whose bounces the carried force spoils "
                           "([physics](physics.md#contact))")
    friction: float = key(0.5, Real(ge=0), ("mu",),
                          doc="Coulomb friction coefficient, inside the implicit solve (a friction potential, "
                              "sim.terms.contact.penalty): kinetic above 1 mm/s of slip, static below it (a node "
                              "under a tangential load below the limit creeps at most 1 mm/s)")


@dataclass(frozen=True, kw_only=True)
class PieceContactSettings:
    """[contact]: contact between the pieces a solid breaks into and between separate objects
    (sim.terms.contact.pieces)."""

    pieces: bool = key(False, Boolean(), ("fragments",),
                       doc="whether pieces (fragments, chips, separate objects) push each other apart")
    friction: float = key(0.0, Real(ge=0), ("mu",),
                          doc="Coulomb friction coefficient between pieces (kinetic above 5 cm/s of slip, static "
                              "below)")
    across_cracks: bool = key(False, Boolean(), ("self_contact", "crack_contact"),
                              doc="contact of a piece with itself across a crack that has not cut it in two: a "
                                  "node of one flank meets the crack faces around its twin on the other (the faces "
                                  "it was split from). Off by default: on the full slab it frays the torn face and "
                                  "costs about twice the time (docs/benchmarks.md)",
                              range_text="needs `pieces = true`")

    def check_keys(self, given) -> None:
        if self.across_cracks and not self.pieces:
            raise KeyProblem("across_cracks", "needs contact.pieces = true (it is contact of a piece with itself)", True)


@dataclass(frozen=True, kw_only=True)
class DampingSettings:
    """[damping]: viscous damping of the solids' motion (sim.terms.damping)."""

    mass: float = key(0.0, Real(ge=0), ("alpha", "mass_proportional", "rayleigh_mass"),
                      doc="mass-proportional (Rayleigh) damping rate alpha (1/s): a force -alpha m v on every node, "
                          "taken implicitly, so a body moving freely keeps 1 / (1 + alpha dt) of its velocity per step "
                          "and one falling settles at g / alpha; it damps rigid motion too (air drag). 0 = none (the "
                          "term is not compiled in)")


@dataclass(frozen=True, kw_only=True)
class FibreKeys:
    """The fibre term's material keys (sim.terms.elastic.fibre)."""

    fibre_stiffness: float = key(0.0, Real(ge=0), ("fiber_stiffness", "anisotropy", "fibre_k", "kappa"),
                                 doc="stiffness of the fibres relative to the shear modulus: the fibre energy "
                                     "`fibre_stiffness * mu / 2 * (sqrt(I5) - sign(I4))^2` (Mandal et al. 2022 "
                                     "suppl. eq. 7; [materials](materials.md#fibres)); 0 = isotropic. A material "
                                     "with fibres needs a `fibre` table on every object made of it")


@dataclass(frozen=True, kw_only=True)
class ViscousKeys:
    """The viscous term's material keys (sim.terms.elastic.viscous)."""

    rayleigh_beta: float = key(0.0, Real(ge=0), ("stiffness_damping", "beta_damping", "viscosity_time"),
                               doc="stiffness-proportional (Rayleigh) damping time beta (s): a viscous stress "
                                   "`beta C : dE/dt` beside the elastic one (Kelvin-Voigt), which damps a vibration "
                                   "of angular frequency w by the ratio beta w / 2 and leaves rigid motion alone; "
                                   "not in the stress that breaks edges or yields "
                                   "([physics](physics.md#time-stepping)); 0 = none (the term is not compiled in)")


def _always(_settings) -> bool:
    return True


@dataclass(frozen=True)
class TermEntry:
    name: str
    kind: str  # NODE, TET or STENCIL (sim.terms.contract)
    implementation: str  # "module:Class"
    doc: str
    table: str = ""  # the scene table of its settings ("" none)
    settings: type | None = None  # the dataclass of those settings; with `many`, of one item of a [[table]]
    many: bool = False
    needed: Callable = _always  # whether a scene with these settings needs it compiled in
    material_keys: type | None = None  # tet terms: the dataclass of the material keys it reads
    used_by: Callable = _always  # tet terms: whether a material has the term
    # tet terms: material -> its moduli by name (Pa: impurities scale them with the stiffness), the
    # per-tet parameters the term loads (zero for a material without the term)
    parameters: Callable = None
    wave_modulus: Callable = None  # tet terms: per-tet parameters -> its share of the P-wave modulus (Pa)

    def load(self) -> type:
        module, _, cls = self.implementation.partition(":")
        return getattr(importlib.import_module(module), cls)

    def default_settings(self):
        if self.many:
            return ()
        return None if self.settings is None else self.settings()


TERMS = (
    TermEntry("inertia", NODE, "fissure.sim.terms.inertia:Inertia",
              "m_i / (2 dt^2) |x_i - x~_i|^2: backward Euler's inertia, with gravity in the prediction x~"),
    TermEntry("ground", NODE, "fissure.sim.terms.contact.ground:Ground",
              "penalty contact and lagged friction with the ground plane", table="ground", settings=GroundSettings),
    TermEntry("colliders", NODE, "fissure.sim.terms.contact.colliders:Colliders",
              "penalty contact and lagged friction with kinematic colliders", table="colliders", settings=Collider,
              many=True, needed=bool),
    TermEntry("mass_damping", NODE, "fissure.sim.terms.damping:MassDamping",
              "alpha m_i / (2 dt) |x_i - x_i^n|^2: mass-proportional (Rayleigh) damping", table="damping",
              settings=DampingSettings, needed=lambda s: s.mass > 0),
    TermEntry("stable_neohookean", TET, "fissure.sim.terms.elastic.neohookean:StableNeoHookean",
              "stable neo-Hookean elasticity (Smith et al. 2018)",
              parameters=lambda m: dict(zip(("mu", "lam"), m.lame)),
              wave_modulus=lambda p: p["lam"] + 2 * p["mu"]),
    TermEntry("fibre", TET, "fissure.sim.terms.elastic.fibre:Fibre",
              "anisotropic elasticity along the fibres (Mandal et al. 2022 suppl. eq. 7)", material_keys=FibreKeys,
              used_by=lambda m: m.fibre_stiffness > 0,
              parameters=lambda m: {"fibre_k": m.fibre_stiffness * m.lame[0]},
              wave_modulus=lambda p: p["fibre_k"]),
    TermEntry("viscous", TET, "fissure.sim.terms.elastic.viscous:Viscous",
              "stiffness-proportional (Rayleigh) damping, a Kelvin-Voigt viscous stress", material_keys=ViscousKeys,
              used_by=lambda m: m.rayleigh_beta > 0,
              parameters=lambda m: dict(zip(("visc_mu", "visc_lam"), (m.rayleigh_beta * m.lame[0],
                                                                      m.rayleigh_beta * m.lame[1]))),
              wave_modulus=lambda p: 0.0 * p["visc_mu"]),
    TermEntry("pieces", STENCIL, "fissure.sim.terms.contact.pieces:PieceContact",
              "penalty contact and lagged friction between pieces, node against triangle", table="contact",
              settings=PieceContactSettings, needed=lambda s: s.pieces),
    TermEntry("loads", NODE, "fissure.sim.terms.loads:Loads",
              "-f_i . x_i: external dead loads (tractions on boundary faces, point forces)", table="loads",
              settings=Load, many=True, needed=bool),
)
BY_NAME = {entry.name: entry for entry in TERMS}


def entry(name: str) -> TermEntry:
    if name not in BY_NAME:
        raise ValueError(f"unknown term {name!r}: known {', '.join(BY_NAME)}")
    return BY_NAME[name]


def of_kind(kind: str) -> tuple[TermEntry, ...]:
    return tuple(e for e in TERMS if e.kind == kind)


def material_keys() -> tuple[type, ...]:
    """The tet terms' material-key dataclasses (Material's bases)."""
    return tuple(e.material_keys for e in of_kind(TET) if e.material_keys is not None)


def tet_terms_of(material) -> tuple[str, ...]:
    """The tet terms a material has, in registry order."""
    return tuple(e.name for e in of_kind(TET) if e.used_by(material))


def tet_moduli(material) -> tuple[str, ...]:
    """The names of every tet term's per-tet moduli (what impurities scale with the stiffness)."""
    return tuple(name for e in of_kind(TET) for name in e.parameters(material))


def canonical_tet_terms(names) -> tuple[str, ...]:
    """Tet term names in registry order (one compiled law per distinct set)."""
    known = {e.name for e in of_kind(TET)}
    unknown = set(names) - known
    if unknown:
        raise ValueError(f"unknown tet terms {sorted(unknown)}: known {sorted(known)}")
    return tuple(e.name for e in of_kind(TET) if e.name in set(names))


def scene_terms(settings: dict | None = None) -> dict[str, object]:
    """The node and stencil terms (but inertia) a scene needs, each with its settings (`settings`
    by term name; a term not given has its defaults), in registry order."""
    settings = dict(settings or {})
    unknown = set(settings) - {e.name for e in TERMS}
    if unknown:
        raise ValueError(f"unknown terms {sorted(unknown)}: known {', '.join(BY_NAME)}")
    out = {}
    for e in TERMS:
        if e.kind == TET or e.name == "inertia":
            continue
        given = settings.get(e.name, e.default_settings())
        if e.needed(given):
            out[e.name] = given
    return out
