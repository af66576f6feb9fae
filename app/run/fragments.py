"""Simulation frame state -> the per-frame fragment file (render.fragfile format)."""
from __future__ import annotations

import numpy as np

from fissure.render.fragfile import FragmentFrame
from fissure.sim.world import FrameState


def fragment_frame(state: FrameState, frame: int, embedded=None) -> FragmentFrame:
    """The tets' surface, or with `embedded` (sim.meshing.embedded.EmbeddedSurface) the objects' own
    surfaces carried by the tets. From the tets: one vertex per node the surface uses. A node
    belongs to one fragment (nodes split by the face-connected groups of tets around them,
    sim.fracture.topology), so each fragment is a closed surface over its own vertices; crack flag
    and material go on the triangles. A vertex's velocity is its nodes', gathered as its position."""
    if embedded is not None:
        e = embedded.frame(state.positions, state.tets, state.rest_tets, state.triangles, state.triangle_tet,
                           state.crack, state.triangle_fragment, state.triangle_material, state.velocities)
        return FragmentFrame(positions=e.positions, rest=e.rest, fragment=e.fragment, faces=e.faces,
                             face_crack=e.face_crack, face_material=e.face_material, frame=frame, time=state.time,
                             velocities=e.velocities)
    used, faces = np.unique(state.triangles.reshape(-1), return_inverse=True)
    vertex_fragment = np.zeros(len(used), dtype=np.int32)
    vertex_fragment[faces] = np.repeat(state.triangle_fragment, 3)
    return FragmentFrame(
        positions=state.positions[used], rest=state.rest[used], fragment=vertex_fragment,
        faces=faces.reshape(-1, 3).astype(np.int32), face_crack=state.crack.astype(np.uint8),
        face_material=state.triangle_material.astype(np.uint16), frame=frame, time=state.time,
        velocities=state.velocities[used])
