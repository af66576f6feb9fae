"""Quality of a tet mesh: dihedral angles, edge lengths, volumes (numpy, any orientation)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# the vertex pairs of a tet's 6 edges and, for each, the two vertices off it (whose opposite
# faces meet along the edge)
_EDGES = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)])
_OFF = np.array([(2, 3), (1, 3), (1, 2), (0, 3), (0, 2), (0, 1)])


@dataclass(frozen=True)
class Quality:
    n_tets: int
    n_vertices: int
    min_dihedral: float  # degrees
    max_dihedral: float  # degrees
    shortest_edge: float  # m
    longest_edge: float  # m
    min_volume: float  # m^3 (signed: < 0 means an inverted tet)
    volume: float  # m^3, the sum over tets

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def face_normals(X: np.ndarray, T: np.ndarray) -> np.ndarray:
    """[m, 4, 3] unit normals of the face opposite each vertex, pointing away from that vertex."""
    P = X[T]
    normals = np.empty(P.shape)
    for k in range(4):
        a, b, c = (P[:, j] for j in range(4) if j != k)
        n = np.cross(b - a, c - a)
        away = np.einsum("ij,ij->i", n, a - P[:, k]) < 0
        n[away] *= -1.0
        normals[:, k] = n
    length = np.linalg.norm(normals, axis=2, keepdims=True)
    return normals / np.where(length > 0, length, 1.0)


def dihedral_angles(X: np.ndarray, T: np.ndarray) -> np.ndarray:
    """[m, 6] interior dihedral angles (degrees) at the tet edges (01, 02, 03, 12, 13, 23): pi
    minus the angle between the outward normals of the two faces that meet there."""
    n = face_normals(X, T)
    cos = -np.einsum("mij,mij->mi", n[:, _OFF[:, 0]], n[:, _OFF[:, 1]])
    return np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


def edge_lengths(X: np.ndarray, T: np.ndarray) -> np.ndarray:
    """[m, 6] lengths of the tet edges (01, 02, 03, 12, 13, 23)."""
    P = X[T]
    return np.linalg.norm(P[:, _EDGES[:, 1]] - P[:, _EDGES[:, 0]], axis=2)


def mesh_quality(X: np.ndarray, T: np.ndarray) -> Quality:
    from fissure.sim.model.mesh import signed_volumes

    if len(T) == 0:
        return Quality(0, len(X), float("nan"), float("nan"), float("nan"), float("nan"), float("nan"), 0.0)
    angles = dihedral_angles(X, T)
    lengths = edge_lengths(X, T)
    vol = signed_volumes(X, T)
    return Quality(n_tets=len(T), n_vertices=len(X), min_dihedral=float(angles.min()),
                   max_dihedral=float(angles.max()), shortest_edge=float(lengths.min()),
                   longest_edge=float(lengths.max()), min_volume=float(vol.min()), volume=float(vol.sum()))
