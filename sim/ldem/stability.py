"""Stable time step of central differences on the lattice: dt_crit = 2 / omega_max, omega_max^2 the
largest eigenvalue of M^-1 K of the undamaged lattice (damage only softens bars in tension and
compression stays at the undamaged stiffness, so this bounds the whole run)."""
from __future__ import annotations

import math

import numpy as np

from fissure.sim.ldem.lattice import Lattice


def stiffness_matvec(lat: Lattice, x: np.ndarray) -> np.ndarray:
    """K x for the undamaged lattice (x: n x 3): each bar adds k e e^T (x_j - x_i) to node i and
    the opposite to j, k = E A / L, e the unit rest direction."""
    i, j = lat.bars[:, 0], lat.bars[:, 1]
    off = lat.type_offset[lat.bar_type].astype(np.float64)
    e = off / np.linalg.norm(off, axis=1, keepdims=True)
    k = lat.material.E * lat.bar_area() / lat.bar_length()
    t = k * np.einsum("bk,bk->b", e, x[j] - x[i])
    f = t[:, None] * e
    n = lat.n_nodes
    return np.stack([np.bincount(j, f[:, c], n) - np.bincount(i, f[:, c], n) for c in range(3)], 1)


def max_frequency(lat: Lattice, iterations: int = 120, seed: int = 7) -> float:
    """omega_max by power iteration on the symmetric M^-1/2 K M^-1/2, started from a seeded
    random vector; the Rayleigh quotient converges from below, so a 2% margin is added."""
    rng = np.random.default_rng(seed)
    s = 1.0 / np.sqrt(lat.mass)[:, None]
    x = rng.standard_normal((lat.n_nodes, 3))
    lam = 0.0
    for _ in range(iterations):
        x /= np.linalg.norm(x)
        y = s * stiffness_matvec(lat, s * x)
        lam = float(np.sum(x * y))
        x = y
    return math.sqrt(max(lam, 0.0) * 1.02)


def critical_dt(lat: Lattice, clip: int = 12) -> float:
    """2 / omega_max. The top of the spectrum is set by the local bar pattern (interior, faces,
    edges, corners), which a lattice of at most `clip` modules per side already contains with the
    same rules, so large lattices are measured on such a clipped copy."""
    if max(lat.modules) > clip:
        from fissure.sim.ldem.lattice import build_lattice

        small = tuple(min(m, clip) for m in lat.modules)
        lat = build_lattice(small, lat.material, boundary_area=lat.boundary_area, mass_rule=lat.mass_rule)
    return 2.0 / max_frequency(lat)
