"""The edge graph of a tet mesh: unique edges, tet->edges, faces and their adjacency, CSR
incidence lists for gathering (node->tet slots, edge->tet slots).

Local conventions (fixed; kernels rely on them):
- tet local edges e = 0..5 are the vertex pairs LOCAL_EDGES (12, 13, 14, 23, 24, 34 of Mandal et al. 2022
  eq. 18, zero-based);
- tet local face f = 0..3 is the face opposite vertex f, with vertices OUTWARD_FACES[f] ordered
  counter-clockwise seen from outside a positively oriented tet;
- a "slot" is a flat index into per-tet arrays: node slot t*4 + a, edge slot t*6 + e."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOCAL_EDGES = np.array([(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)], dtype=np.int32)
OUTWARD_FACES = np.array([(1, 2, 3), (0, 3, 2), (0, 1, 3), (0, 2, 1)], dtype=np.int32)
# local edges of each local face (the face opposite vertex f uses the edges not touching f)
FACE_LOCAL_EDGES = np.array(
    [[e for e, (a, b) in enumerate(LOCAL_EDGES) if f not in (a, b)] for f in range(4)], dtype=np.int32
)


@dataclass
class CSR:
    """Row i's entries are items[offsets[i]:offsets[i+1]], in ascending order (fixed order keeps
    gathered sums deterministic)."""

    offsets: np.ndarray  # int32 [rows + 1]
    items: np.ndarray  # int32 [nnz]

    def row(self, i: int) -> np.ndarray:
        return self.items[self.offsets[i] : self.offsets[i + 1]]

    @property
    def rows(self) -> int:
        return len(self.offsets) - 1


def csr_from_pairs(rows: np.ndarray, items: np.ndarray, n_rows: int) -> CSR:
    order = np.lexsort((items, rows))
    counts = np.bincount(rows, minlength=n_rows)
    offsets = np.zeros(n_rows + 1, dtype=np.int32)
    np.cumsum(counts, out=offsets[1:])
    return CSR(offsets, items[order].astype(np.int32))


def padded_offsets(csr: CSR, rows: int) -> np.ndarray:
    """The CSR's offsets for a capacity of `rows` rows (the rows past its own are empty)."""
    offsets = np.full(rows + 1, csr.offsets[-1], dtype=np.int32)
    offsets[: len(csr.offsets)] = csr.offsets
    return offsets


def component_labels(n: int, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Connected components of the undirected graph on n items with edges (a_k, b_k): each item
    gets its component's smallest index (hooking to the minimum neighbour label plus pointer
    jumping). Used for fragments, corner groups at split vertices and preconditioner aggregates."""
    a = np.asarray(a, dtype=np.int64)
    b = np.asarray(b, dtype=np.int64)
    label = np.arange(n, dtype=np.int64)
    while True:
        lo = np.minimum(label[a], label[b])
        new = label.copy()
        np.minimum.at(new, a, lo)
        np.minimum.at(new, b, lo)
        np.minimum.at(new, label, new)  # hook roots to the smallest label seen by their members
        while True:  # pointer jumping
            jumped = new[new]
            if np.array_equal(jumped, new):
                break
            new = jumped
        if np.array_equal(new, label):
            return label
        label = new


def _unique_rows(keys: np.ndarray):
    """Unique sorted rows of an int array, plus the inverse map."""
    uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
    return uniq.astype(np.int32), inverse.reshape(-1).astype(np.int32)


@dataclass
class EdgeGraph:
    n_nodes: int
    edges: np.ndarray  # int32 [k, 2], i < j
    tet_edges: np.ndarray  # int32 [m, 6] edge id of each local edge
    faces: np.ndarray  # int32 [f, 3] sorted vertex ids
    tet_faces: np.ndarray  # int32 [m, 4] face id opposite each local vertex
    face_tets: np.ndarray  # int32 [f, 2] (t0, t1), t1 = -1 on the boundary; t0 < t1 otherwise
    face_edges: np.ndarray  # int32 [f, 3] edge ids
    node_tets: CSR  # node -> node slots t*4 + a
    edge_tets: CSR  # edge -> edge slots t*6 + e

    @classmethod
    def from_tets(cls, T: np.ndarray, n_nodes: int) -> "EdgeGraph":
        T = np.asarray(T, dtype=np.int32)
        m = len(T)
        e_pairs = np.sort(T[:, LOCAL_EDGES], axis=2).reshape(-1, 2)
        edges, tet_edges = _unique_rows(e_pairs)
        tet_edges = tet_edges.reshape(m, 6)

        f_tris = np.sort(T[:, OUTWARD_FACES], axis=2).reshape(-1, 3)
        faces, tet_faces = _unique_rows(f_tris)
        tet_faces = tet_faces.reshape(m, 4)
        face_tets = _face_tets(tet_faces, len(faces))
        face_edges = _face_edges(tet_edges, tet_faces, faces, face_tets)

        slots = np.arange(4 * m, dtype=np.int32)
        node_tets = csr_from_pairs(T.reshape(-1), slots, n_nodes)
        edge_slots = np.arange(6 * m, dtype=np.int32)
        edge_tets = csr_from_pairs(tet_edges.reshape(-1), edge_slots, len(edges))
        return cls(n_nodes, edges, tet_edges, faces, tet_faces, face_tets, face_edges, node_tets, edge_tets)

    @property
    def n_edges(self) -> int:
        return len(self.edges)

    @property
    def n_faces(self) -> int:
        return len(self.faces)

    @property
    def n_tets(self) -> int:
        return len(self.tet_edges)

    def boundary_faces(self) -> np.ndarray:
        return np.flatnonzero(self.face_tets[:, 1] < 0).astype(np.int32)

    def euler_characteristic(self) -> int:
        """V - E + F - T; 1 for a mesh of a ball."""
        used = np.unique(self.edges).size
        return used - self.n_edges + self.n_faces - self.n_tets


def _face_tets(tet_faces: np.ndarray, n_faces: int) -> np.ndarray:
    flat = tet_faces.reshape(-1)
    tets = np.repeat(np.arange(len(tet_faces), dtype=np.int32), 4)
    order = np.lexsort((tets, flat))
    flat, tets = flat[order], tets[order]
    counts = np.bincount(flat, minlength=n_faces)
    if counts.max() > 2:
        raise ValueError("non-manifold tet mesh: a face is shared by more than two tets")
    out = np.full((n_faces, 2), -1, dtype=np.int32)
    first = np.zeros(n_faces + 1, dtype=np.int64)
    np.cumsum(counts, out=first[1:])
    out[:, 0] = tets[first[:-1]]
    two = counts == 2
    out[two, 1] = tets[first[:-1][two] + 1]
    return out


def _face_edges(tet_edges, tet_faces, faces, face_tets) -> np.ndarray:
    t0 = face_tets[:, 0]
    local = np.argmax(tet_faces[t0] == np.arange(len(faces))[:, None], axis=1)
    return tet_edges[t0[:, None], FACE_LOCAL_EDGES[local]].astype(np.int32)
