"""How many cells a tet mesh has through its thinnest part: linear tets lock in bending, and a part
only a few cells thick is too stiff (docs/physics.md "Locking": a cantilever of 2 cells through
its thickness is 16 % too stiff, of 4 cells 5 %). Host numpy and scipy's k-d tree."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


# a part thicker than this many cells counts as thick (the probe goes no further)
PROBE_CELLS = 8.0
# fewer cells than this through a part that bends: it locks by several per cent (fissure check warns)
LOCKING_CELLS = 4.0
# a face seen from another is "across" it when their outward normals are within 45 degrees of opposite
_ACROSS = -np.cos(np.radians(45.0))
_OPPOSITE = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])


@dataclass(frozen=True)
class Thinnest:
    thickness: float  # m (inf: thicker than PROBE_CELLS cells everywhere)
    cells: float  # thickness / cell
    where: np.ndarray  # f64[3] the boundary face centroid it was measured from


def boundary_faces(X: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centroids [K, 3], outward unit normals [K, 3]) of the faces that only one tet has."""
    faces = T[:, _OPPOSITE].reshape(-1, 3).astype(np.int64)
    s = np.sort(faces, axis=1)
    n = np.int64(max(len(X), 1))
    key = (s[:, 0] * n + s[:, 1]) * n + s[:, 2] if len(X) < 2 ** 21 else None
    if key is None:  # (too many vertices for one int64 key)
        _, inverse, counts = np.unique(s, axis=0, return_inverse=True, return_counts=True)
        outer = np.flatnonzero(counts[inverse.reshape(-1)] == 1)
    else:
        order = np.argsort(key, kind="stable")
        k = key[order]
        single = np.ones(len(k), dtype=bool)
        single[1:] &= k[1:] != k[:-1]
        single[:-1] &= k[:-1] != k[1:]
        outer = np.sort(order[single])
    P = X[faces[outer]]
    normal = np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0])
    off = X[T.reshape(-1)[outer]]  # face 4 t + k is the one opposite vertex k of tet t
    normal[np.einsum("ij,ij->i", normal, P[:, 0] - off) < 0] *= -1.0
    return P.mean(axis=1), normal / np.linalg.norm(normal, axis=1, keepdims=True)


def thinnest_part(X: np.ndarray, T: np.ndarray, cell: float) -> Thinnest:
    """The least thickness of the mesh: from each boundary face, probe straight in along its
    inward normal in half-cell steps until the nearest boundary face to the probe is within
    three quarters of a cell of it, lies behind the face within three quarters of a cell of its
    normal's line, and faces the other way; the thickness there is the distance between the two
    faces along the normal. Faces across a notch or a corner (normals less than 135 degrees
    apart) and faces across a gap (in front of the face) do not count."""
    centre, normal = boundary_faces(np.asarray(X, dtype=np.float64), np.asarray(T))
    if len(centre) == 0:
        return Thinnest(float("inf"), float("inf"), np.zeros(3))
    tree = cKDTree(centre)
    thickness = np.full(len(centre), np.inf)
    open_ = np.ones(len(centre), dtype=bool)
    for s in np.arange(0.5, PROBE_CELLS + 0.25, 0.5) * cell:
        ids = np.flatnonzero(open_)
        if not len(ids):
            break
        dist, j = tree.query(centre[ids] - s * normal[ids], distance_upper_bound=0.75 * cell)
        j = np.minimum(j, len(centre) - 1)  # (a probe with no face that near: dist inf, j = len)
        back = centre[ids] - centre[j]
        depth = np.einsum("ij,ij->i", back, normal[ids])
        aside = np.linalg.norm(back - depth[:, None] * normal[ids], axis=1)
        # across the material (behind the face, near its normal's line), facing the other way
        hit = ((dist < 0.75 * cell) & (depth > 0.0) & (aside < 0.75 * cell)
               & (np.einsum("ij,ij->i", normal[ids], normal[j]) < _ACROSS))
        thickness[ids[hit]] = depth[hit]
        open_[ids[hit]] = False
    k = int(np.argmin(thickness))
    return Thinnest(float(thickness[k]), float(thickness[k] / cell), centre[k])
