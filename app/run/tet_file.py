"""The tets of a frame -> DIR/tets/NNNN.vtu (with `fissure run --export vtu`): the tet mesh at that
instant with point data `velocity` and cell data `fragment`, `material`, `damage` (the share of the
tet's six edges that are broken), `degradation`, `plastic_flow`, `plastic_strain` (the accumulated equivalent plastic strain), `fibre`, `chip`, `stress` (the
Cauchy stress it carries, 9 components, Pa) and `von_mises`, for ParaView
(the VTU export lists them beside the surface, app.export.vtu)."""
from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from fissure.render.atomic import atomic_path

if TYPE_CHECKING:  # (sim.world imports taichi: the exports read these files without it)
    from fissure.sim.world import TetState

TET_VTU = "tets/{:04d}.vtu"


def von_mises(stress: np.ndarray) -> np.ndarray:
    """[m] sqrt(3/2 s:s) of the deviator s of each [3, 3] stress."""
    dev = stress - np.trace(stress, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
    return np.sqrt(1.5 * np.einsum("mij,mij->m", dev, dev))


def write_tets(path, state: "TetState") -> None:
    import meshio

    cells = {"fragment": state.fragment.astype(np.int32), "material": state.material.astype(np.int32),
             "damage": state.damage.astype(np.float32), "degradation": state.degradation.astype(np.float32),
             "plastic_flow": state.plastic_flow.astype(np.float32),
             "plastic_strain": state.plastic_strain.astype(np.float32), "fibre": state.fibre.astype(np.float32),
             "chip": state.chip.astype(np.int32), "stress": state.stress.reshape(-1, 9).astype(np.float32),
             "von_mises": von_mises(state.stress).astype(np.float32)}
    mesh = meshio.Mesh(state.positions.astype(np.float32), [("tetra", state.tets.astype(np.int64))],
                       point_data={"velocity": state.velocities.astype(np.float32)},
                       cell_data={k: [v] for k, v in cells.items()})
    with atomic_path(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu")
