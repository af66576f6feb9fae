"""LDEM: Riera's cubic truss lattice with a bilinear softening law and Weibull G_f (Kosteski et al. 2024).

The same edge-graph idea as the tet model: nodes with lumped mass, bars (edges) carrying tension,
strength (eps_p from G_f) and damage (kappa), forces gathered per node over CSR lists.

    material.LdemMaterial     constants (Kosteski et al. 2024 Table 2) and eqs. 10, 12, 13, 15, 16
    lattice.build_lattice     modules -> nodes, bars, masses, node->bar incidence
    solver.LdemSolver         device state, central differences with C = D_f M, energies
    rigs.tension/bending/compression   Kosteski et al. 2024 Sec. 5 boundary conditions
    run.run_specimen          one quasi-static test until the load drops under 2% of its peak
    analysis                  sigma_u, eps_u, eps_c, energies at the peak, fractal exponents
"""
from fissure.sim.ldem.lattice import Lattice, build_lattice, single_bar
from fissure.sim.ldem.material import FRACTURE_AREA_RATIO, LdemMaterial

__all__ = ["FRACTURE_AREA_RATIO", "Lattice", "LdemMaterial", "build_lattice", "single_bar"]
