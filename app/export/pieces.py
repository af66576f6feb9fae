"""A frame's fragments as separate meshes, each with its faces grouped by material and by outer or
crack side: what OBJ, glTF and USD write a node, group or prim of."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.render.fragfile import FragmentFrame


@dataclass
class Piece:
    """One fragment: its own vertices (indices into the frame's), its triangles over them, sorted
    by (material, crack), with their material and crack flag."""

    fragment: int
    vertices: np.ndarray  # i64[n] the frame's vertex ids
    faces: np.ndarray  # i32[k, 3] into `vertices`
    material: np.ndarray  # u16[k]
    crack: np.ndarray  # u8[k]

    @property
    def name(self) -> str:
        return piece_name(self.fragment)

    def groups(self):
        """(material, crack, face slice) of each run of faces of one material and side."""
        if not len(self.faces):
            return
        key = self.material.astype(np.int64) * 2 + self.crack
        starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
        ends = np.r_[starts[1:], len(key)]
        for a, b in zip(starts, ends):
            yield int(self.material[a]), int(self.crack[a]), slice(int(a), int(b))


def piece_name(fragment: int) -> str:
    """The name of a piece in every export: its fragment id, which a piece keeps from frame to
    frame (the id of its lowest tet's fragment)."""
    return f"piece_{fragment}"


def pieces(frame: FragmentFrame) -> list[Piece]:
    """The frame's fragments that have triangles, by fragment id."""
    out = []
    face_fragment = frame.face_fragment
    for fid in np.unique(face_fragment):
        mine = np.flatnonzero(face_fragment == fid)
        order = mine[np.lexsort((frame.face_crack[mine], frame.face_material[mine]))]  # stable within a group
        used, local = np.unique(frame.faces[order], return_inverse=True)
        out.append(Piece(int(fid), used, local.reshape(-1, 3).astype(np.int32), frame.face_material[order],
                         frame.face_crack[order]))
    return out


def velocities(frame: FragmentFrame) -> np.ndarray:
    """The frame's vertex velocities (zero for a file written before they were recorded)."""
    return frame.velocities if frame.velocities is not None else np.zeros_like(frame.positions)
