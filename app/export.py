"""Simulation frame state -> the per-frame fragment file (render.fragfile format)."""
from __future__ import annotations

import numpy as np

from render.fragfile import FragmentFrame
from sim.world import FrameState


def fragment_frame(state: FrameState, frame: int) -> FragmentFrame:
    """One vertex per (node, crack flag, material) used by the surface, so crack faces get their
    own vertices (interior colour), each material its own where materials meet on the surface,
    and every vertex has one fragment id."""
    tri = state.triangles
    crack = np.repeat(state.crack.astype(np.int64), 3)
    material = np.repeat(state.triangle_material.astype(np.int64), 3)
    n_mat = int(material.max()) + 1 if len(material) else 1
    keys = (tri.reshape(-1).astype(np.int64) * n_mat + material) * 2 + crack
    uniq, inverse = np.unique(keys, return_inverse=True)
    node = uniq // 2 // n_mat
    vertex_fragment = np.zeros(len(uniq), dtype=np.int32)
    vertex_fragment[inverse] = np.repeat(state.triangle_fragment, 3)
    return FragmentFrame(
        positions=state.positions[node], rest=state.rest[node], fragment=vertex_fragment,
        crack=(uniq % 2).astype(np.uint8), faces=inverse.reshape(-1, 3).astype(np.int32),
        frame=frame, time=state.time, material=(uniq // 2 % n_mat).astype(np.uint16),
    )
