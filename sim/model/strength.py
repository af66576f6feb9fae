"""Strengths (host, numpy): what it takes to break an edge (sim.fracture.edges compares an edge's load,
the largest normal traction on the tet faces it bounds, each divided by that face's relative
strength, with the edge's strength).

Edge strength: s_k = s0 x W_k x I_k per material, s0 the material's `strength`, W_k a seeded
Weibull factor of mean 1 (correlated over the material's length) and I_k the impurity factor of
the layers that cover the edge (sim.model.impurity; v_l their values at the edge's rest midpoint):

    without the random graph   I_k = prod_l (1 + (strength_scale_l - 1) v_l)     (every edge alike)
    with the random graph      I_k = prod_l (strength_scale_l if r_kl < v_l else 1)

with r_kl uniform in [0, 1), seeded and correlated over the material's length like W (r = Phi(g)
of a Gaussian field). Both have the same mean; the random graph makes the impurity a density of
weak edges rather than a uniform weakening, so the edges that break first form connected weak
paths through the impurity (docs/impurities.md). An edge between materials takes the weakest.

Direction dependence (materials with fibres and `strength_across` != `strength`). A face whose
normal makes the angle beta with the local fibre holds, relative to `strength` s_a,

    c(beta) = s(beta) / s_a,   s(beta) = s_c^w s_a^(1 - w),   w = sin^n beta,   n = strength_exponent

with s_c = `strength_across`: a face across the fibres (beta = 0, cutting them) holds s_a, a face
along them (beta = 90 deg, between fibres) holds s_c. The law is log-linear in sin^n beta:
monotone and flat near both ends. Why not Hankinson's s_a s_c / (s_a sin^n + s_c cos^n)? Under a
uniaxial pull at psi to the fibres a face whose normal is at phi to the pull carries
sigma cos^2 phi, so the faces along the fibres (sigma sin^2 psi against s_c) must give before the
faces across the pull (sigma against s(psi)) for the crack to run along the fibres, as wood does
beyond ~15 degrees off-axis: that needs s(psi) > s_c / sin^2 psi. Hankinson with n = 2 never
meets it (its crack runs across the pull), and with n > 2 it exceeds s_a between the ends. With
n = 8 and s_a = 10 s_c, s(45 deg) = 8.7 s_c: at 45 degrees off-axis the most loaded face relative
to its strength lies within about 5 degrees of the fibres (docs/materials.md tabulates other
angles)."""
from __future__ import annotations

import math

import numpy as np

from fissure.sim.errors import SimInputError
from fissure.sim.model.graph import LOCAL_EDGES, OUTWARD_FACES, EdgeGraph
from fissure.sim.model.material import Material
from fissure.sim.model.mesh import TetMesh
from fissure.sim.model.random_field import gaussian_field, weibull_field


def strength_at_angle(s_along: float, s_across: float, exponent: float, cos_beta: np.ndarray) -> np.ndarray:
    """s(beta) of the module docstring, from |cos beta| between a face normal and the fibre."""
    w = np.clip(1.0 - np.asarray(cos_beta) ** 2, 0.0, 1.0) ** (0.5 * exponent)
    return s_across**w * s_along ** (1.0 - w)


def face_strength_scale(mesh: TetMesh, materials: list[Material]) -> np.ndarray | None:
    """c_f for every tet face (4t + f, the face opposite vertex f; rest space), or None when no
    material depends on direction."""
    if not any(m.direction_dependent for m in materials):
        return None
    if mesh.tet_fibre is None:
        raise SimInputError("strength_across needs fibre directions (the mesh has none)")
    X, T = mesh.X, mesh.T
    P = X[T[:, OUTWARD_FACES]]  # [m, 4, 3 vertices, 3]
    n = np.cross(P[:, :, 1] - P[:, :, 0], P[:, :, 2] - P[:, :, 0])
    n /= np.linalg.norm(n, axis=2, keepdims=True)
    cos = np.abs(np.einsum("tfi,ti->tf", n, mesh.tet_fibre))
    scale = np.ones((mesh.n_tets, 4))
    for mid, mat in enumerate(materials):
        if mat.direction_dependent:
            tets = mesh.tet_material == mid
            scale[tets] = strength_at_angle(mat.strength, mat.strength_across, mat.strength_exponent,
                                            cos[tets]) / mat.strength
    return scale.reshape(-1)


def slot_fibre_alignment(mesh: TetMesh) -> np.ndarray | None:
    """cos^2 of the angle between each tet edge (slot 6t + e, rest space) and the tet's fibre;
    None without fibres (sim.fracture.edges degrades the fibres by it)."""
    if mesh.tet_fibre is None:
        return None
    d = mesh.X[mesh.T[:, LOCAL_EDGES[:, 1]]] - mesh.X[mesh.T[:, LOCAL_EDGES[:, 0]]]
    cos = np.einsum("tei,ti->te", d, mesh.tet_fibre) / np.linalg.norm(d, axis=2)
    return (cos**2).reshape(-1)


def edge_strengths(mesh: TetMesh, graph: EdgeGraph, materials: list[Material], seed: int,
                   random_graph: bool = True) -> np.ndarray:
    """Per-edge strength s_k (module docstring)."""
    X = mesh.X
    mids = 0.5 * (X[graph.edges[:, 0]] + X[graph.edges[:, 1]])
    strength = np.full(graph.n_edges, np.inf)
    edge_of_slot = np.repeat(np.arange(graph.n_edges), np.diff(graph.edge_tets.offsets))
    slot_tet = graph.edge_tets.items // 6
    tet_mat = mesh.tet_material[slot_tet]
    covered = [_edges_of_tets(b.tets, slot_tet, edge_of_slot, mesh.n_tets) for b in mesh.impurity]
    for mid, mat in enumerate(materials):
        edges = np.unique(edge_of_slot[tet_mat == mid])
        if edges.size == 0:
            continue
        factor = weibull_field(mids[edges], 1.0, shape=mat.weibull_shape,
                               corr_length=mat.strength_correlation_length, seed=seed + 7919 * mid)
        for i, (binding, under) in enumerate(zip(mesh.impurity, covered)):
            factor *= _impurity_factor(binding.layer, mids, edges, under, mat.strength_correlation_length,
                                       seed + 104729 + 7919 * mid + 31 * i, random_graph)
        strength[edges] = np.minimum(strength[edges], mat.strength * factor)
    return strength


def _edges_of_tets(tets: np.ndarray, slot_tet: np.ndarray, edge_of_slot: np.ndarray, n_tets: int) -> np.ndarray:
    """Boolean mask over edges: the edges of these tets."""
    in_set = np.zeros(n_tets, dtype=bool)
    in_set[tets] = True
    mask = np.zeros(int(edge_of_slot.max()) + 1 if len(edge_of_slot) else 0, dtype=bool)
    mask[edge_of_slot[in_set[slot_tet]]] = True
    return mask


def _impurity_factor(layer, mids: np.ndarray, edges: np.ndarray, under: np.ndarray, corr_length: float,
                     seed: int, random_graph: bool) -> np.ndarray:
    """I_k of one layer for `edges` (1 where the layer does not cover an edge)."""
    out = np.ones(len(edges))
    if layer.strength_scale == 1.0:
        return out
    sel = under[edges]
    if not sel.any():
        return out
    v = layer.values(mids[edges[sel]])
    if random_graph:
        g = gaussian_field(mids[edges[sel]], corr_length, seed)
        r = 0.5 * (1.0 + np.vectorize(math.erf)(g / math.sqrt(2.0)))  # Phi(g): uniform, correlated
        out[sel] = np.where(r < v, layer.strength_scale, 1.0)
    else:
        out[sel] = 1.0 + (layer.strength_scale - 1.0) * v
    return out
