"""Simulation frame state -> the per-frame fragment file (render.fragfile format)."""
from __future__ import annotations

import numpy as np

from render.fragfile import FragmentFrame
from sim.world import FrameState


def fragment_frame(state: FrameState, frame: int) -> FragmentFrame:
    """One vertex per (node, crack flag) used by the surface, so crack faces get their own
    vertices (interior colour) and every vertex has one fragment id."""
    tri = state.triangles
    crack = np.repeat(state.crack.astype(np.int64), 3)
    keys = tri.reshape(-1).astype(np.int64) * 2 + crack
    uniq, inverse = np.unique(keys, return_inverse=True)
    node = uniq // 2
    vertex_fragment = np.zeros(len(uniq), dtype=np.int32)
    vertex_fragment[inverse] = np.repeat(state.triangle_fragment, 3)
    return FragmentFrame(
        positions=state.positions[node], rest=state.rest[node], fragment=vertex_fragment,
        crack=(uniq % 2).astype(np.uint8), faces=inverse.reshape(-1, 3).astype(np.int32),
        frame=frame, time=state.time,
    )
