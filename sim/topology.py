"""Crack topology on the host (numpy): separated faces, node splitting, fragments, surfaces.

A face separates when all three of its edges are broken. At every vertex, the tet corners that
meet there form groups connected through non-separated faces containing the vertex; each group
gets its own node (DESIGN "Separation"). Splitting only refines groups (faces never re-glue), so
for every old node the group holding its lowest corner keeps the id and the others get new ids
appended in order: deterministic, and unaffected nodes keep their ids.

A corner is a flat index t*4 + a (the node slot of sim.body)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.graph import OUTWARD_FACES, EdgeGraph, component_labels


@dataclass
class CornerLinks:
    """For every corner (t, a), the neighbouring corner of the same reference vertex across each
    of the three faces of t that contain it (-1 on the boundary), and that face's id."""

    neighbour: np.ndarray  # int64 [4m, 3]
    face: np.ndarray  # int64 [4m, 3]

    @classmethod
    def build(cls, T_ref: np.ndarray, graph: EdgeGraph) -> "CornerLinks":
        m = len(T_ref)
        neighbour = np.full((4 * m, 3), -1, dtype=np.int64)
        face_of = np.zeros((4 * m, 3), dtype=np.int64)
        for a in range(4):
            faces_with_a = [f for f in range(4) if f != a]  # face f is opposite vertex f
            for slot, f in enumerate(faces_with_a):
                fid = graph.tet_faces[:, f]
                ft = graph.face_tets[fid]
                t = np.arange(m)
                other = np.where(ft[:, 0] == t, ft[:, 1], ft[:, 0])
                corner = 4 * t + a
                face_of[corner, slot] = fid
                ok = other >= 0
                v = T_ref[t[ok], a]
                local = np.argmax(T_ref[other[ok]] == v[:, None], axis=1)
                neighbour[corner[ok], slot] = 4 * other[ok] + local
        return cls(neighbour, face_of)


def separated_faces(graph: EdgeGraph, broken: np.ndarray, tet_failed: np.ndarray | None = None) -> np.ndarray:
    """Internal faces whose three edges are all broken, or that touch a failed tet.

    A failed tet (degradation down to the failure level) carries no load but may keep an edge or
    two that nothing stretches any more - typically edges parallel to a mode-I crack. Without this
    rule such tets would glue mechanically separated pieces together forever; with it they come
    loose as debris and the crack completes."""
    sep = np.all(broken[graph.face_edges], axis=1)
    if tet_failed is not None:
        ft = graph.face_tets
        sep |= tet_failed[ft[:, 0]] | (tet_failed[np.maximum(ft[:, 1], 0)] & (ft[:, 1] >= 0))
    return sep & (graph.face_tets[:, 1] >= 0)


def split_nodes(T_cur: np.ndarray, n_nodes: int, T_ref: np.ndarray, ref_node_corners, links: CornerLinks,
                face_separated: np.ndarray, vertices: np.ndarray):
    """Re-split the corners of the given reference vertices by face connectivity.

    Returns (T_new, parent) where parent[j] is the old node each new node j >= n_nodes copies.
    `ref_node_corners` is the reference node->corner CSR (EdgeGraph.node_tets)."""
    corners = _corners_of(ref_node_corners, np.unique(vertices))
    if corners.size == 0:
        return T_cur, np.zeros(0, dtype=np.int64)
    labels = _corner_groups(corners, links, face_separated)
    flatT = T_cur.reshape(-1).copy()
    old = flatT[corners]
    # one new node per (old node, group) pair beyond the group that keeps the old id
    order = np.lexsort((labels, old))
    o_sorted, l_sorted = old[order], labels[order]
    new_group = np.ones(len(order), dtype=bool)
    new_group[1:] = (o_sorted[1:] != o_sorted[:-1]) | (l_sorted[1:] != l_sorted[:-1])
    first_of_node = np.ones(len(order), dtype=bool)
    first_of_node[1:] = o_sorted[1:] != o_sorted[:-1]
    # groups sorted by (old, label) and label = lowest corner: the first group of a node keeps it
    extra = new_group & ~first_of_node
    group_index = np.cumsum(new_group) - 1
    group_keeps = first_of_node[new_group]
    group_old = o_sorted[new_group]
    new_ids = np.where(group_keeps, group_old, 0)
    n_extra = int(extra.sum())
    new_ids[~group_keeps] = n_nodes + np.arange(n_extra)
    flatT[corners[order]] = new_ids[group_index]
    parent = group_old[~group_keeps]
    return flatT.reshape(T_cur.shape), parent


def _corners_of(csr, vertices: np.ndarray) -> np.ndarray:
    starts = csr.offsets[vertices]
    ends = csr.offsets[vertices + 1]
    lens = ends - starts
    idx = np.repeat(starts - np.cumsum(np.r_[0, lens[:-1]]), lens) + np.arange(lens.sum())
    return csr.items[idx].astype(np.int64)


def _corner_groups(corners: np.ndarray, links: CornerLinks, face_separated: np.ndarray) -> np.ndarray:
    """Label of each corner = lowest corner index of its group (min-label propagation)."""
    nb = links.neighbour[corners]
    ok = (nb >= 0) & ~face_separated[links.face[corners]]
    pos = np.full(len(links.neighbour), -1, dtype=np.int64)
    pos[corners] = np.arange(len(corners))
    src = np.repeat(np.arange(len(corners)), 3)[ok.reshape(-1)]
    dst = pos[nb[ok]]
    return corners[component_labels(len(corners), src, dst)]


def fragments(graph: EdgeGraph, face_separated: np.ndarray) -> np.ndarray:
    """Fragment id per tet: connected components through glued internal faces, numbered in order
    of their lowest tet."""
    glued = (graph.face_tets[:, 1] >= 0) & ~face_separated
    t0, t1 = graph.face_tets[glued, 0], graph.face_tets[glued, 1]
    roots = component_labels(graph.n_tets, t0, t1)
    _, ids = np.unique(roots, return_inverse=True)
    return ids.reshape(-1).astype(np.int32)


@dataclass
class Surface:
    """Boundary triangles of all fragments: current node ids (outward CCW), the tet each belongs
    to, and whether it is a crack face."""

    triangles: np.ndarray  # int32 [K, 3] node ids
    tet: np.ndarray  # int32 [K]
    crack: np.ndarray  # bool [K]


def surface(graph: EdgeGraph, T_cur: np.ndarray, face_separated: np.ndarray) -> Surface:
    """Outer boundary faces plus both sides of every separated face."""
    ft = graph.face_tets
    outer = ft[:, 1] < 0
    tets = np.concatenate([ft[outer, 0], ft[face_separated, 0], ft[face_separated, 1]])
    fids = np.concatenate([np.flatnonzero(outer), np.flatnonzero(face_separated), np.flatnonzero(face_separated)])
    crack = np.concatenate([np.zeros(outer.sum(), bool), np.ones(2 * face_separated.sum(), bool)])
    local = np.argmax(graph.tet_faces[tets] == fids[:, None], axis=1)
    tri = T_cur[tets[:, None], OUTWARD_FACES[local]]
    order = np.argsort(tets, kind="stable")
    return Surface(tri[order].astype(np.int32), tets[order].astype(np.int32), crack[order])
