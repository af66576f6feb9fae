"""One instant of a World as an exporter needs it (numpy only)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class FrameState:
    """What an exporter needs of one instant (all numpy, current node numbering)."""

    time: float
    positions: np.ndarray  # [n, 3]
    rest: np.ndarray  # [n, 3]
    velocities: np.ndarray  # [n, 3]
    masses: np.ndarray  # [n]
    triangles: np.ndarray  # [K, 3] node ids
    crack: np.ndarray  # [K] bool
    triangle_fragment: np.ndarray  # [K]
    triangle_material: np.ndarray  # [K] material id of the tet each triangle bounds
    tet_fragment: np.ndarray  # [m]
    n_fragments: int
    broken_edges: int
    plastic_tets: int = 0  # tets that have flowed plastically so far
    triangle_tet: np.ndarray | None = None  # [K] the tet each triangle bounds
    tets: np.ndarray | None = None  # [m, 4] current node ids
    rest_tets: np.ndarray | None = None  # [m, 4] rest node ids (the mesh as built)


@dataclass
class TetState:
    """The tets of one instant with their fracture and plastic state, for an exporter (numpy,
    current node numbering)."""

    time: float
    positions: np.ndarray  # [n, 3]
    velocities: np.ndarray  # [n, 3]
    tets: np.ndarray  # [m, 4] current node ids
    fragment: np.ndarray  # [m]
    material: np.ndarray  # [m] material id
    damage: np.ndarray  # [m] the share of the tet's six edges that are broken
    degradation: np.ndarray  # [m] the stiffness factor f_e in [0, 1] (1: intact)
    plastic_flow: np.ndarray  # [m] accumulated dt * von Mises stress of its flowing steps, Pa s (0: never flowed)
    plastic_strain: np.ndarray  # [m] accumulated equivalent (von Mises) plastic strain (0: never flowed)
    fibre: np.ndarray  # [m, 3] unit fibre direction (0 where the material has none)
    chip: np.ndarray  # [m] bool: a loose failed tet moving as a rigid chip
    stress: np.ndarray  # [m, 3, 3] Cauchy stress the tet carries (Pa; degraded, viscous stress included)
