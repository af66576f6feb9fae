"""The edge view of a tet (Mandal et al. 2022 suppl. Sec. 2): strain and nodal forces through its
six edges.

For a non-degenerate tet the six squared edge lengths determine C = F^T F exactly: each current
edge is F D_e for its rest vector D_e, so l_e^2 = D_e^T C D_e is linear in the six entries of C
(suppl. eq. 2-6 with the stretch ratio scaled by D_e^2). Conversely any energy Psi(C) is a
function of edge lengths, and its nodal forces are a sum of tensions along the six edges.

Theorem 2.2 (the fibre invariant I4 = a^T S a from edge lengths) holds, but not by the
supplement's eq. 9-11: an edge's stretch |F q| = sqrt(q^T C q) is not linear in the entries of
S (for q = e_1 it is |S e_1|, not S_11), so no linear solve recovers S. It does follow from
Theorem 2.1: for a non-inverted tet S is the unique symmetric positive definite square root of
C, so S = C^(1/2) of the six edge lengths. For an inverted tet the lengths cannot tell F from its
mirror image, so the sign of I4 needs the tet's orientation as well (its signed volume)."""
from __future__ import annotations

import numpy as np

from fissure.sim.model.graph import LOCAL_EDGES

# order of the unknown entries of the symmetric C
C_ENTRIES = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def rest_edge_vectors(X4: np.ndarray) -> np.ndarray:
    """D_e = X_b - X_a for the six local edges (a, b) of a tet; X4 is [4, 3]."""
    return X4[LOCAL_EDGES[:, 1]] - X4[LOCAL_EDGES[:, 0]]


def edge_matrix(D: np.ndarray) -> np.ndarray:
    """M with M c = l^2 for c = (C00, C11, C22, C01, C02, C12): rows (D0^2, D1^2, D2^2, 2 D0 D1,
    2 D0 D2, 2 D1 D2) (Mandal et al. 2022 eq. 4, Lambda = C . Q, per edge)."""
    return np.stack([D[:, 0] ** 2, D[:, 1] ** 2, D[:, 2] ** 2, 2 * D[:, 0] * D[:, 1], 2 * D[:, 0] * D[:, 2],
                     2 * D[:, 1] * D[:, 2]], axis=1)


def _unpack(c: np.ndarray) -> np.ndarray:
    C = np.empty(c.shape[:-1] + (3, 3))
    for k, (i, j) in enumerate(C_ENTRIES):
        C[..., i, j] = c[..., k]
        C[..., j, i] = c[..., k]
    return C


def C_from_edge_lengths(X4: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """Right Cauchy-Green tensor from the six current edge lengths (Mandal et al. 2022 Theorem 2.1, exact
    6x6 solve in place of the least-squares pseudo-inverse of eq. 6)."""
    M = edge_matrix(rest_edge_vectors(X4))
    return _unpack(np.linalg.solve(M, np.asarray(lengths, dtype=np.float64) ** 2))


def S_from_edge_lengths(X4: np.ndarray, lengths: np.ndarray) -> np.ndarray:
    """The stretch S of the polar decomposition F = R S of a non-inverted tet from its six edge
    lengths: S = C^(1/2) (module docstring)."""
    w, Q = np.linalg.eigh(C_from_edge_lengths(X4, lengths))
    return (Q * np.sqrt(np.maximum(w, 0.0))) @ Q.T


def edge_dual_tensors(X4: np.ndarray) -> np.ndarray:
    """G_e = dC / d(l_e^2), so that C = sum_e l_e^2 G_e ([6, 3, 3])."""
    Minv = np.linalg.inv(edge_matrix(rest_edge_vectors(X4)))
    return _unpack(Minv.T)


def edge_tensions(X4: np.ndarray, x4: np.ndarray, S: np.ndarray, volume: float) -> np.ndarray:
    """Tension per edge, tau_e = V (S : G_e) l_e, with S the second Piola-Kirchhoff stress: the
    nodal force on vertex a is sum over its edges e = (a, b) of tau_e (x_b - x_a) / l_e, because
    dE/d(l_e^2) = V/2 S : G_e."""
    G = edge_dual_tensors(X4)
    lengths = np.linalg.norm(rest_edge_vectors(x4), axis=1)
    return volume * np.einsum("ij,eij->e", S, G) * lengths


def forces_from_tensions(x4: np.ndarray, tensions: np.ndarray) -> np.ndarray:
    """Nodal forces [4, 3] of edge tensions (positive tension pulls the two ends together)."""
    d = rest_edge_vectors(x4)
    u = d / np.linalg.norm(d, axis=1, keepdims=True)
    f = np.zeros((4, 3))
    np.add.at(f, LOCAL_EDGES[:, 0], tensions[:, None] * u)
    np.add.at(f, LOCAL_EDGES[:, 1], -tensions[:, None] * u)
    return f
