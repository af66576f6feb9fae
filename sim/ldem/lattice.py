"""Riera's cubic lattice as an edge graph: nodes with lumped mass, bars (edges) of two kinds.

The builder takes the number of cubic *modules* per side (nx, ny, nz). Nodes: the corner grid
(nx+1)(ny+1)(nz+1) and the centre grid nx ny nz, so 10x10x1 modules -> 342 nodes -> 1,026 DOF
(Kosteski et al. 2024 Sec. 5.1). Kosteski et al. 2024 quotes its beam and large-cube arrays as *node* counts per side
(3x5x40 -> 2,736 DOF is 2x4x39 modules); pass modules here.

Coordinates are kept in half-module units on an integer grid: corner nodes at even, centre nodes
at odd coordinates. Longitudinal bars join nodes 2 apart along an axis on either grid, diagonal
bars join a centre node to the 8 corners of its module (Kosteski et al. 2024 Fig. 1a).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.errors import SimInputError
from fissure.sim.ldem.material import LdemMaterial

# Bar directions in half-module units, oriented so the second node follows the first in the
# node order (lexicographic in x, y, z): 3 longitudinal, then 4 diagonal.
DIRECTIONS = np.array(
    [(2, 0, 0), (0, 2, 0), (0, 0, 2), (1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1)], dtype=np.int64
)
N_LONG = 3
# Face-bar area factors for boundary_area="continuum": a corner-grid bar in one boundary plane
# represents half the material of an interior one, in two (an edge of the block) a quarter.
AREA_FACTORS = (1.0, 0.5, 0.25)
BOUNDARY_AREAS = ("full", "continuum")
MASS_RULES = ("paper", "volume", "bars")


@dataclass(frozen=True)
class Lattice:
    modules: tuple[int, int, int]
    material: LdemMaterial
    boundary_area: str
    mass_rule: str
    grid: np.ndarray  # (n, 3) int64 node coordinates in half-module units
    X: np.ndarray  # (n, 3) float64 rest positions [m]
    bars: np.ndarray  # (nb, 2) int32 node pairs, first < second
    bar_type: np.ndarray  # (nb,) int32 index into the type table
    type_offset: np.ndarray  # (nt, 3) int64 direction in half-module units
    type_length: np.ndarray  # (nt,) rest length [m]
    type_area: np.ndarray  # (nt,) cross-section [m^2] (eq. 10, times a boundary factor)
    type_is_diag: np.ndarray  # (nt,) bool
    mass: np.ndarray  # (n,) lumped node mass [kg]
    own_ptr: np.ndarray  # (n+1,) int32: bars own_ptr[i]:own_ptr[i+1] have node i as first end
    in_ptr: np.ndarray  # (n+1,) int32: node i is the second end of bars in_bar[in_ptr[i]:in_ptr[i+1]]
    in_bar: np.ndarray  # (nb,) int32, ascending per node (fixed gathering order)

    @property
    def n_nodes(self) -> int:
        return len(self.X)

    @property
    def n_bars(self) -> int:
        return len(self.bars)

    @property
    def dof(self) -> int:
        return 3 * self.n_nodes

    @property
    def size(self) -> np.ndarray:
        """Specimen extents [m]."""
        return np.array(self.modules, dtype=np.float64) * self.material.L

    def bar_length(self) -> np.ndarray:
        return self.type_length[self.bar_type]

    def bar_area(self) -> np.ndarray:
        return self.type_area[self.bar_type]

    def bar_is_diag(self) -> np.ndarray:
        return self.type_is_diag[self.bar_type]

    def bar_midpoints(self) -> np.ndarray:
        return 0.5 * (self.X[self.bars[:, 0]] + self.X[self.bars[:, 1]])

    def nodes_where(self, axis: int, half_coord: int) -> np.ndarray:
        """Indices of the nodes on the plane grid[:, axis] == half_coord, in node order."""
        return np.flatnonzero(self.grid[:, axis] == half_coord).astype(np.int32)


def _node_grid(nx: int, ny: int, nz: int) -> np.ndarray:
    corner = np.stack(np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), np.arange(nz + 1), indexing="ij"), -1)
    centre = np.stack(np.meshgrid(np.arange(nx), np.arange(ny), np.arange(nz), indexing="ij"), -1)
    grid = np.concatenate([2 * corner.reshape(-1, 3), 2 * centre.reshape(-1, 3) + 1])
    # Lexicographic order interleaves the two grids slab by slab: neighbours stay close in memory.
    order = np.lexsort((grid[:, 2], grid[:, 1], grid[:, 0]))
    return grid[order]


def _bars(grid: np.ndarray, shape: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    lookup = -np.ones(tuple(shape), dtype=np.int64)
    lookup[grid[:, 0], grid[:, 1], grid[:, 2]] = np.arange(len(grid))
    firsts, seconds, dirs = [], [], []
    for d, off in enumerate(DIRECTIONS):
        other = grid + off
        inside = np.all((other >= 0) & (other < shape), axis=1)
        idx = np.flatnonzero(inside)
        partner = lookup[other[idx, 0], other[idx, 1], other[idx, 2]]
        keep = partner >= 0
        firsts.append(idx[keep])
        seconds.append(partner[keep])
        dirs.append(np.full(keep.sum(), d))
    first, second, direction = (np.concatenate(a) for a in (firsts, seconds, dirs))
    order = np.lexsort((direction, first))
    return np.stack([first[order], second[order]], 1), direction[order]


def _boundary_class(grid: np.ndarray, bars: np.ndarray, direction: np.ndarray, shape: np.ndarray) -> np.ndarray:
    """How many boundary planes a corner-grid longitudinal bar lies in (0, 1 or 2)."""
    a = grid[bars[:, 0]]
    cls = np.zeros(len(bars), dtype=np.int64)
    is_long = direction < N_LONG
    corner_grid = (a[:, 0] % 2) == 0
    for axis in range(3):
        on_plane = (a[:, axis] == 0) | (a[:, axis] == shape[axis] - 1)
        cls += (is_long & corner_grid & (direction != axis) & on_plane).astype(np.int64)
    return cls


def _csr(n: int, bars: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Node -> bar incidence in two parts. Bars are sorted by first node, so a node's own bars are
    one contiguous range (own_ptr); the bars it ends are listed by index (in_ptr, in_bar)."""
    own_ptr = np.concatenate([[0], np.cumsum(np.bincount(bars[:, 0], minlength=n))])
    order = np.lexsort((np.arange(len(bars)), bars[:, 1]))
    in_ptr = np.concatenate([[0], np.cumsum(np.bincount(bars[:, 1], minlength=n))])
    return own_ptr.astype(np.int32), in_ptr.astype(np.int32), order.astype(np.int32)


def _masses(grid, bars, bar_type, type_area, type_length, type_is_diag, mat: LdemMaterial, rule: str, modules):
    n = len(grid)
    bar_mass = mat.rho_eq * type_area[bar_type] * type_length[bar_type]
    mass = 0.5 * (np.bincount(bars[:, 0], bar_mass, n) + np.bincount(bars[:, 1], bar_mass, n))
    if rule == "bars":
        return mass
    if rule == "paper":
        # Kosteski et al. 2024 Sec. 4.1: m_bar = 0.5 n rho_eq A_l L for the n missing longitudinal bars.
        is_long = ~type_is_diag[bar_type]
        n_long = np.bincount(bars[is_long, 0], minlength=n) + np.bincount(bars[is_long, 1], minlength=n)
        return mass + 0.5 * (6 - n_long) * mat.rho_eq * mat.area_long * mat.L
    # "volume": the module's mass rho L^3, half to its centre node, 1/16 to each corner.
    m_module = mat.rho * mat.L**3
    out = np.full(n, 0.5 * m_module)
    corner = (grid[:, 0] % 2) == 0
    c = grid[corner] // 2
    adjacent = np.ones(corner.sum())
    for axis in range(3):
        adjacent *= np.where((c[:, axis] == 0) | (c[:, axis] == modules[axis]), 1.0, 2.0)
    out[corner] = adjacent * m_module / 16.0
    return out


def build_lattice(modules, material: LdemMaterial | None = None, *, boundary_area: str = "full",
                  mass_rule: str = "paper") -> Lattice:
    """The lattice of nx x ny x nz cubic modules of side material.L.

    boundary_area: "full" gives every bar its eq. 10 area (Kosteski et al. 2024 uses one section per bar
    kind); "continuum" halves corner-grid bars in a boundary face and quarters those on an edge,
    so every cross-section carries exactly the continuum's bar area.
    mass_rule: "paper" (half of each bar's mass to each end, plus the deficit of the missing
    longitudinal bars, Kosteski et al. 2024 eq. 16 and Sec. 4.1), "volume" (rho L^3 per module: 1/2 to the
    centre, 1/16 to each corner) or "bars" (no deficit correction)."""
    mat = material or LdemMaterial()
    try:
        nx, ny, nz = (int(m) for m in modules)
    except (TypeError, ValueError):
        raise SimInputError(f"modules = {modules!r}: expected three positive integers") from None
    if min(nx, ny, nz) < 1:
        raise SimInputError(f"modules = {modules!r}: expected three positive integers")
    if boundary_area not in BOUNDARY_AREAS:
        raise SimInputError(f"boundary_area = {boundary_area!r}: expected one of {', '.join(BOUNDARY_AREAS)}")
    if mass_rule not in MASS_RULES:
        raise SimInputError(f"mass_rule = {mass_rule!r}: expected one of {', '.join(MASS_RULES)}")

    return _from_grid(_node_grid(nx, ny, nz), (nx, ny, nz), mat, boundary_area, mass_rule)


def lattice_counts(modules) -> tuple[int, int]:
    """(nodes, bars) of the lattice of nx x ny x nz modules, without building it: the corner and centre
    grids, the longitudinal bars of each, and 8 diagonals a module."""
    nx, ny, nz = (int(m) for m in modules)
    corner, centre = (nx + 1) * (ny + 1) * (nz + 1), nx * ny * nz
    corner_bars = nx * (ny + 1) * (nz + 1) + (nx + 1) * ny * (nz + 1) + (nx + 1) * (ny + 1) * nz
    centre_bars = (nx - 1) * ny * nz + nx * (ny - 1) * nz + nx * ny * (nz - 1)
    return corner + centre, corner_bars + centre_bars + 8 * centre


def single_bar(diagonal: bool = False, material: LdemMaterial | None = None) -> Lattice:
    """Two nodes and one bar (longitudinal along x, or a diagonal): for checking the bar law
    on its own. Masses are the bar's halves."""
    grid = np.array([[0, 0, 0], [1, 1, 1] if diagonal else [2, 0, 0]], dtype=np.int64)
    return _from_grid(grid, (1, 1, 1), material or LdemMaterial(), "full", "bars")


def _from_grid(grid: np.ndarray, modules, mat: LdemMaterial, boundary_area: str, mass_rule: str) -> Lattice:
    nx, ny, nz = modules
    shape = np.array([2 * nx + 1, 2 * ny + 1, 2 * nz + 1])
    bars, direction = _bars(grid, shape)
    cls = _boundary_class(grid, bars, direction, shape) if boundary_area == "continuum" else np.zeros(len(bars), np.int64)
    bar_type = (direction * len(AREA_FACTORS) + cls).astype(np.int32)

    type_dir = np.repeat(np.arange(len(DIRECTIONS)), len(AREA_FACTORS))
    type_cls = np.tile(np.arange(len(AREA_FACTORS)), len(DIRECTIONS))
    type_is_diag = type_dir >= N_LONG
    type_offset = DIRECTIONS[type_dir]
    type_length = np.where(type_is_diag, mat.L_diag, mat.L)
    type_area = np.where(type_is_diag, mat.area_diag, mat.area_long) * np.array(AREA_FACTORS)[type_cls]

    mass = _masses(grid, bars, bar_type, type_area, type_length, type_is_diag, mat, mass_rule, modules)
    own_ptr, in_ptr, in_bar = _csr(len(grid), bars)
    return Lattice(
        modules=(nx, ny, nz), material=mat, boundary_area=boundary_area, mass_rule=mass_rule,
        grid=grid, X=grid.astype(np.float64) * (mat.L / 2.0), bars=bars.astype(np.int32), bar_type=bar_type,
        type_offset=type_offset, type_length=type_length, type_area=type_area, type_is_diag=type_is_diag,
        mass=mass, own_ptr=own_ptr, in_ptr=in_ptr, in_bar=in_bar,
    )
