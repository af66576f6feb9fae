"""Test rigs of Kosteski et al. 2024 Sec. 5: a lattice, its boundary conditions, the driven displacement rate
and how support reactions and the driven displacement become the reported stress and strain.

The load is the mean of the reaction on the driven face and the opposite reaction on the
supports: their difference is the specimen's inertia and damping drag, which the mean cancels to
first order, so the mean is the force carried through the specimen's middle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fissure.sim.errors import SimInputError
from fissure.sim.ldem.lattice import Lattice, build_lattice
from fissure.sim.ldem.material import LdemMaterial
from fissure.sim.ldem.solver import Constraints

TESTS = ("tension", "bending", "compression")
# Kosteski et al. 2024 Table 3 (tension plate sides, mm) and Table 4 (beams: length, span S, depth b, thickness t, mm).
TENSION_SIZES_MM = (50, 75, 100, 150, 200, 250, 300, 400, 500, 750)
BEAMS_MM = {"small": (200, 150, 25, 15), "medium": (400, 300, 50, 30), "large": (800, 600, 100, 60)}
COMPRESSION_SIZES_MM = (50, 100, 200)
PLATENS = ("constrained", "free")
GRIPS = ("free", "held")  # x of the pulled face in tension
# Nominal strain rates [1/s]. Tension: Kosteski et al. 2024 Sec. 5.1. Bending: the same rate at the extreme
# fibre. Compression: not stated; 1/s keeps the loading time > 20 fundamental periods of the 200 mm
# cube, the margin the tension plates have at 0.1/s (docs/ldem.md shows the rate's effect).
DEFAULT_RATES = {"tension": 0.1, "bending": 0.1, "compression": 1.0}


@dataclass(frozen=True)
class Rig:
    test: str
    size_label: str  # "200" (mm) or "small" for beams
    size_mm: float  # the characteristic size b of the scaling laws [mm]
    lattice: Lattice
    constraints: Constraints
    rate: float  # driven displacement rate lambda_dot [m/s]
    strain_rate: float  # the nominal strain rate it gives [1/s]
    gauge: float  # nominal strain (or rotation) = lambda / gauge
    stress_per_force: float  # nominal stress = load * stress_per_force
    area: float  # cross-section b t that energies are divided by [m^2]
    t_ramp: float  # half-cosine ramp of the loading velocity [s]
    span: float = 0.0  # bending span S [m]

    @property
    def modules(self):
        return self.lattice.modules


def _modules(size_mm: float, L: float) -> int:
    n = size_mm * 1e-3 / L
    if abs(n - round(n)) > 1e-6 or round(n) < 1:
        raise SimInputError(f"size = {size_mm} mm: expected a positive multiple of the module L = {L * 1e3:g} mm")
    return int(round(n))


def rig_modules(test: str, size, material: LdemMaterial | None = None) -> tuple[int, int, int]:
    """The lattice's modules (nx, ny, nz) of `test` at `size`, without building it: a plate one
    module thick, a cube, or a beam of Table 4."""
    L = (material or LdemMaterial()).L
    if test == "bending":
        length_mm, _, depth_mm, thick_mm = BEAMS_MM[size]
        return tuple(_modules(d, L) for d in (length_mm, depth_mm, thick_mm))
    n = _modules(float(size), L)
    return (n, n, 1) if test == "tension" else (n, n, n)


def _probe(nodes, axis: int, sign: float, scale: float = 1.0):
    w = np.zeros(3)
    w[axis] = sign * scale
    return np.asarray(nodes, dtype=np.int32), w


def _ramp(length: float, mat: LdemMaterial) -> float:
    """Two fundamental periods 2 (2 l / c) of a bar of length l held at both ends."""
    return 4.0 * length / mat.c_bar


def tension(size_mm: float, material: LdemMaterial | None = None, *, boundary_area: str = "full",
            mass_rule: str = "paper", strain_rate: float = DEFAULT_RATES["tension"], top_x: str = "free") -> Rig:
    """Square plate b x b, one module thick (Kosteski et al. 2024 Fig. 5a): plane strain (every z held), the
    bottom face fixed, the top face pulled in y; its x free (seed: only a displacement is applied
    there) or, top_x="held", clamped like the bottom."""
    if top_x not in GRIPS:
        raise SimInputError(f"top_x = {top_x!r}: expected one of {', '.join(GRIPS)}")
    mat = material or LdemMaterial()
    n = _modules(size_mm, mat.L)
    lat = build_lattice(rig_modules("tension", size_mm, mat), mat, boundary_area=boundary_area, mass_rule=mass_rule)
    free = np.ones((lat.n_nodes, 3))
    drive = np.zeros((lat.n_nodes, 3))
    free[:, 2] = 0.0
    bottom, top = lat.nodes_where(1, 0), lat.nodes_where(1, 2 * n)
    free[bottom, :2] = 0.0
    free[top, 1] = 0.0
    if top_x == "held":
        free[top, 0] = 0.0
    drive[top, 1] = 1.0
    b = n * mat.L
    probes = {"top": _probe(top, 1, 1.0), "bottom": _probe(bottom, 1, -1.0)}
    return Rig("tension", f"{size_mm:g}", float(size_mm), lat, Constraints(free, drive, probes),
               rate=strain_rate * b, strain_rate=strain_rate, gauge=b, stress_per_force=1.0 / (b * mat.L),
               area=b * mat.L, t_ramp=_ramp(b, mat))


def bending(size: str, material: LdemMaterial | None = None, *, boundary_area: str = "full",
            mass_rule: str = "paper", strain_rate: float = DEFAULT_RATES["bending"]) -> Rig:
    """Three-point bending (Kosteski et al. 2024 Table 4, Fig. 6): x along the beam, y its depth b, z its
    thickness t. Bottom-face lines at x = (length -/+ S)/2 are held in y (the left one also in x,
    one of its nodes in z: no rigid motion), the top-face line at mid-length is pushed down.
    The characteristic size is the depth b."""
    if size not in BEAMS_MM:
        raise SimInputError(f"beam size = {size!r}: expected one of {', '.join(BEAMS_MM)}")
    mat = material or LdemMaterial()
    length_mm, span_mm, depth_mm, thick_mm = BEAMS_MM[size]
    nx, ny, nz = rig_modules("bending", size, mat)
    ns = _modules(span_mm, mat.L)
    if (nx - ns) % 2 or nx % 2:
        raise SimInputError(f"beam {size}: span and length must leave whole modules either side")
    lat = build_lattice((nx, ny, nz), mat, boundary_area=boundary_area, mass_rule=mass_rule)
    g = lat.grid
    bottom, top = g[:, 1] == 0, g[:, 1] == 2 * ny
    left = np.flatnonzero(bottom & (g[:, 0] == nx - ns)).astype(np.int32)
    right = np.flatnonzero(bottom & (g[:, 0] == nx + ns)).astype(np.int32)
    load = np.flatnonzero(top & (g[:, 0] == nx)).astype(np.int32)
    free = np.ones((lat.n_nodes, 3))
    drive = np.zeros((lat.n_nodes, 3))
    free[left, :2] = 0.0
    free[left[0], 2] = 0.0
    free[right, 1] = 0.0
    free[load, 1] = 0.0
    drive[load, 1] = -1.0
    S, depth, thick = ns * mat.L, ny * mat.L, nz * mat.L
    supports = np.concatenate([left, right])
    probes = {"load": _probe(load, 1, -1.0), "supports": _probe(supports, 1, 1.0)}
    omega1 = (math.pi / S) ** 2 * mat.c_bar * depth / math.sqrt(12.0)  # first bending mode, simply supported
    rate = strain_rate * S * S / (6.0 * depth)  # extreme-fibre strain 6 b delta / S^2
    return Rig("bending", size, float(depth_mm), lat, Constraints(free, drive, probes), rate=rate,
               strain_rate=strain_rate, gauge=S / 2.0, stress_per_force=3.0 * S / (2.0 * thick * depth**2),
               area=depth * thick, t_ramp=2.0 * (2.0 * math.pi / omega1), span=S)


def compression(size_mm: float, platens: str = "constrained", material: LdemMaterial | None = None, *,
                boundary_area: str = "full", mass_rule: str = "paper",
                strain_rate: float = DEFAULT_RATES["compression"]) -> Rig:
    """Cube b^3 between platens (Kosteski et al. 2024 Sec. 5.3, Fig. 7): bottom face held in y, top face pushed
    down in y; "constrained" platens also hold x and z of both faces, "free" ones leave them free
    (one bottom node pinned in x, z and another in z stop rigid motion)."""
    if platens not in PLATENS:
        raise SimInputError(f"platens = {platens!r}: expected one of {', '.join(PLATENS)}")
    mat = material or LdemMaterial()
    n = _modules(size_mm, mat.L)
    lat = build_lattice(rig_modules("compression", size_mm, mat), mat, boundary_area=boundary_area,
                        mass_rule=mass_rule)
    bottom, top = lat.nodes_where(1, 0), lat.nodes_where(1, 2 * n)
    free = np.ones((lat.n_nodes, 3))
    drive = np.zeros((lat.n_nodes, 3))
    free[bottom, 1] = 0.0
    free[top, 1] = 0.0
    drive[top, 1] = -1.0
    if platens == "constrained":
        free[bottom] = 0.0
        free[top] = 0.0
    else:
        g = lat.grid
        centre = np.flatnonzero((g[:, 1] == 0) & (g[:, 0] == 2 * (n // 2)) & (g[:, 2] == 2 * (n // 2)))
        edge = np.flatnonzero((g[:, 1] == 0) & (g[:, 0] == 2 * n) & (g[:, 2] == 2 * (n // 2)))
        free[centre, 0] = free[centre, 2] = 0.0
        free[edge, 2] = 0.0
    b = n * mat.L
    probes = {"top": _probe(top, 1, -1.0), "bottom": _probe(bottom, 1, 1.0)}
    return Rig("compression", f"{size_mm:g}", float(size_mm), lat, Constraints(free, drive, probes),
               rate=strain_rate * b, strain_rate=strain_rate, gauge=b, stress_per_force=1.0 / (b * b),
               area=b * b, t_ramp=_ramp(b, mat))


def make_rig(test: str, size, material: LdemMaterial | None = None, *, platens: str = "constrained",
             boundary_area: str = "full", mass_rule: str = "paper", strain_rate: float | None = None,
             top_x: str = "free") -> Rig:
    """The rig of `test` at `size` (mm for tension/compression, small/medium/large for bending)."""
    if test not in TESTS:
        raise SimInputError(f"test = {test!r}: expected one of {', '.join(TESTS)}")
    rate = DEFAULT_RATES[test] if strain_rate is None else float(strain_rate)
    if not rate > 0:
        raise SimInputError(f"strain rate = {rate}: expected a positive number")
    kw = dict(boundary_area=boundary_area, mass_rule=mass_rule, strain_rate=rate)
    if test == "tension":
        return tension(float(size), material, top_x=top_x, **kw)
    if test == "bending":
        return bending(str(size), material, **kw)
    return compression(float(size), platens, material, **kw)


def load_of(rig: Rig, probes: dict) -> float:
    """The load carried through the specimen: the mean of the two opposite reactions."""
    names = list(rig.constraints.probes)
    return 0.5 * (probes[names[0]] + probes[names[1]])
