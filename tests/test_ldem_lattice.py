"""LDEM lattice and material (numpy only): Kosteski et al. 2024 DOF counts, eqs. 10, 13-16, masses, incidence."""
import math

import numpy as np
import pytest

from fissure.sim.errors import SimInputError
from fissure.sim.ldem import FRACTURE_AREA_RATIO, LdemMaterial, build_lattice
from fissure.sim.ldem.stability import stiffness_matvec


@pytest.mark.parametrize("modules,dof", [
    ((10, 10, 1), 1026), ((150, 150, 1), 204306), ((10, 10, 10), 6993),
    # Kosteski et al. 2024 quotes these arrays as nodes per side: 3x5x40, 14x20x160, 40x40x40 nodes
    ((2, 4, 39), 2736), ((13, 19, 159), 252219), ((39, 39, 39), 369957),
])
def test_dof_counts_of_seed_001(modules, dof):
    assert build_lattice(modules).dof == dof


def test_every_interior_node_has_6_longitudinal_and_8_diagonal_bars():
    lat = build_lattice((4, 4, 4))
    diag = lat.bar_is_diag()
    n = lat.n_nodes
    n_long = np.bincount(lat.bars[~diag].ravel(), minlength=n)
    n_diag = np.bincount(lat.bars[diag].ravel(), minlength=n)
    g = lat.grid
    interior = np.all((g >= 2) & (g <= 6), axis=1)  # all 14 neighbours inside the block
    assert interior.sum() > 20
    assert np.all(n_long[interior] == 6) and np.all(n_diag[interior] == 8)
    lengths = np.linalg.norm(lat.X[lat.bars[:, 1]] - lat.X[lat.bars[:, 0]], axis=1)
    assert np.allclose(lengths[~diag], lat.material.L)
    assert np.allclose(lengths[diag], lat.material.L * math.sqrt(3) / 2)
    # 8 diagonals per module
    assert diag.sum() == 8 * 4**3


@pytest.mark.parametrize("nu", [0.05, 0.15, 0.2, 0.25, 0.3, 0.4])
def test_eq10_areas_equal_hayashis_phi_delta_form(nu):
    mat = LdemMaterial(nu=nu)
    delta = 9 * nu / (4 - 8 * nu)
    phi = (9 + 8 * delta) / (2 * (9 + 12 * delta))
    assert mat.area_long == pytest.approx(phi * mat.L**2, rel=1e-12)
    assert mat.area_diag == pytest.approx(2 * delta / math.sqrt(3) * phi * mat.L**2, rel=1e-12)


def test_eq13_critical_strain_of_table2():
    # sqrt(1300 / (75e9 * 1.465)) = 1.08773e-4; Table 2 prints 1.0878e-4 (its last digit rounded)
    mat = LdemMaterial()
    assert mat.eps_p(1300.0) == pytest.approx(1.0878e-4, rel=1e-4)
    assert mat.eps_p(1300.0) == pytest.approx(math.sqrt(1300.0 / (75e9 * 1.465)), rel=1e-15)


def test_eq15_shape_parameter_makes_the_triangle_hold_eq14_energy():
    mat = LdemMaterial()
    for length, area in ((mat.L, mat.area_long), (mat.L_diag, mat.area_diag)):
        kr = mat.k_r(length)
        ep = mat.eps_p(mat.Gf_mean)
        triangle = 0.5 * kr * ep * ep * mat.E  # area under the bilinear law, per unit volume
        assert triangle == pytest.approx(mat.Gf_mean * FRACTURE_AREA_RATIO / (length * area) * area, rel=1e-12)
        assert kr > 1
    assert mat.k_r(mat.L) == pytest.approx(1.465 * 0.3474 * 2 / 0.005, rel=1e-12)


def test_eq16_equivalent_density_and_interior_mass():
    mat = LdemMaterial()
    assert mat.rho_eq == pytest.approx(mat.rho / 6.0, rel=1e-12)  # at nu = 0.25: 6 A_l L + 8 A_d L_d = 6 L^3
    lat = build_lattice((4, 4, 4))
    interior = np.all((lat.grid > 0) & (lat.grid < 8), axis=1)
    assert np.allclose(lat.mass[interior], mat.rho * mat.L**3 / 2)


def test_mass_deficit_rule_adds_the_missing_longitudinal_bars():
    mat = LdemMaterial()
    lat = build_lattice((3, 3, 3), mass_rule="paper")
    bars_only = build_lattice((3, 3, 3), mass_rule="bars")
    diag = lat.bar_is_diag()
    n_long = np.bincount(lat.bars[~diag].ravel(), minlength=lat.n_nodes)
    added = lat.mass - bars_only.mass
    assert np.allclose(added, 0.5 * (6 - n_long) * mat.rho_eq * mat.area_long * mat.L)
    # the body corner has 3 longitudinal bars and 1 diagonal
    corner = np.flatnonzero(np.all(lat.grid == 0, axis=1))[0]
    expect = 0.5 * mat.rho_eq * (3 * mat.area_long * mat.L + mat.area_diag * mat.L_diag) + 1.5 * mat.rho_eq * mat.area_long * mat.L
    assert lat.mass[corner] == pytest.approx(expect, rel=1e-12)
    assert build_lattice((3, 3, 3), mass_rule="volume").mass.sum() == pytest.approx(mat.rho * (3 * mat.L) ** 3, rel=1e-12)


def test_continuum_boundary_areas_give_every_section_the_continuum_bar_area():
    """The plane y = 1.25 modules (half-unit 2.5) is crossed by corner-grid y-bars (rows 2->4),
    centre-grid y-bars (1->3) and diagonals (2->3): per module column one A_l of each grid and
    4 diagonals, as in the bulk. With full areas the corner grid carries (nx+1)(nz+1) A_l."""
    mat = LdemMaterial()
    nx, nz = 3, 5
    for rule, corner_area in (("continuum", nx * nz), ("full", (nx + 1) * (nz + 1))):
        lat = build_lattice((nx, 4, nz), boundary_area=rule)
        off = lat.type_offset[lat.bar_type]
        ys = lat.grid[lat.bars, 1]
        crosses = (ys.min(axis=1) < 2.5) & (ys.max(axis=1) > 2.5)
        corner_grid = (lat.grid[lat.bars[:, 0], 0] % 2) == 0
        long_y = crosses & (off[:, 1] == 2)
        area = lat.bar_area()
        assert area[long_y & corner_grid].sum() == pytest.approx(corner_area * mat.area_long, rel=1e-12)
        assert area[long_y & ~corner_grid].sum() == pytest.approx(nx * nz * mat.area_long, rel=1e-12)
        assert (crosses & lat.bar_is_diag()).sum() == 4 * nx * nz


def test_node_bar_incidence_lists_every_bar_once_per_end():
    lat = build_lattice((3, 2, 2))
    own = np.repeat(np.arange(lat.n_nodes), np.diff(lat.own_ptr))
    assert np.array_equal(own, lat.bars[:, 0])
    ends = np.repeat(np.arange(lat.n_nodes), np.diff(lat.in_ptr))
    assert np.array_equal(lat.bars[lat.in_bar, 1], ends)
    for i in range(lat.n_nodes):
        seg = lat.in_bar[lat.in_ptr[i]:lat.in_ptr[i + 1]]
        assert np.all(np.diff(seg) > 0)
    assert np.all(lat.bars[:, 0] < lat.bars[:, 1])


def test_homogenised_stiffness_is_isotropic_with_E_and_nu():
    """Affine strain on the unit cell (per module: one corner-grid and one centre-grid bar along
    each axis, 8 diagonals): the bar virial stress is the continuum's C : eps with E and
    nu = 0.25, the exact-equivalence case of eq. 10."""
    mat = LdemMaterial()
    E, nu, L = mat.E, mat.nu, mat.L
    lam, mu = E * nu / ((1 + nu) * (1 - 2 * nu)), E / (2 * (1 + nu))
    d0 = [2 * L * np.eye(3)[k] / 2 for k in range(3)] * 2
    d0 += [np.array(s) * L / 2 for s in ((1, 1, 1), (1, 1, -1), (1, -1, 1), (1, -1, -1))] * 2
    area = [mat.area_long] * 6 + [mat.area_diag] * 8
    rng = np.random.default_rng(0)
    for _ in range(3):
        strain = rng.standard_normal((3, 3))
        strain = 0.5 * (strain + strain.T)
        sigma = np.zeros((3, 3))
        for d, a in zip(d0, area):
            length = np.linalg.norm(d)
            e = d / length
            sigma += E * a * (e @ strain @ e) * length * np.outer(e, e) / L**3
        expect = lam * np.trace(strain) * np.eye(3) + 2 * mu * strain
        assert np.allclose(sigma, expect, rtol=1e-12, atol=1e-12 * E)


def test_affine_field_leaves_interior_nodes_in_equilibrium():
    lat = build_lattice((5, 5, 5))
    u = lat.X @ np.array([[1e-4, 2e-5, 0], [-2e-5, 3e-5, 1e-5], [0, 1e-5, -4e-5]])
    f = stiffness_matvec(lat, u)
    interior = np.all((lat.grid >= 2) & (lat.grid <= 8), axis=1)
    assert interior.sum() == 4**3 + 3**3  # corner nodes 1..4, centre nodes 1..3 per axis
    assert np.max(np.abs(f[interior])) < 1e-9 * np.max(np.abs(f))


def test_bad_builder_arguments_raise():
    with pytest.raises(SimInputError):
        build_lattice((0, 2, 2))
    with pytest.raises(SimInputError):
        build_lattice((2, 2, 2), boundary_area="half")
    with pytest.raises(SimInputError):
        build_lattice((2, 2, 2), mass_rule="lumped")
    with pytest.raises(SimInputError):
        LdemMaterial(nu=0.5)


@pytest.mark.parametrize("modules", [(1, 1, 1), (10, 10, 1), (3, 5, 7), (2, 4, 39)])
def test_lattice_counts_without_building_it(modules):
    """The LDEM memory guard counts nodes and bars from the modules alone, before building."""
    from fissure.sim.ldem.lattice import lattice_counts

    lattice = build_lattice(modules)
    assert lattice_counts(modules) == (lattice.n_nodes, lattice.n_bars)
