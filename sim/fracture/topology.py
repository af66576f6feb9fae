"""Crack topology on the host (numpy): separated faces, node splitting, fragments, surfaces.

A face separates when all three of its edges are broken, except that no crumb (a piece smaller
than a lattice cell) is cut loose unless its material asks for debris (keep_attached). At every vertex, the tet corners that
meet there form groups connected through non-separated faces containing the vertex; each group
gets its own node (docs/physics.md, "Topology: cracks, crumbs and fragments"). Splitting only refines groups (faces never re-glue), so
for every old node the group holding its lowest corner keeps the id and the others get new ids
appended in order: deterministic, and unaffected nodes keep their ids.

A corner is a flat index t*4 + a (the node slot of sim.model.body)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fissure.sim.model.graph import OUTWARD_FACES, EdgeGraph, component_labels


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


CRUMB_TETS = 12  # pieces of at most this many tets, about one cell of the BCC lattice, are crumbs


def keep_attached(graph: EdgeGraph, sep: np.ndarray, before: np.ndarray, may_come_loose: np.ndarray,
                  anchor: np.ndarray | None = None, firmly_held: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Faces to keep glued so that no crumb (a fragment of at most CRUMB_TETS tets) is cut loose
    unless its material lets it, and the tets a constraint lets go of; returns (keep per face,
    released per tet).

    A crumb that `sep` would cut off keeps one of the faces that separate now (not those of
    `before`, the separation so far, so faces never re-glue): the one to the largest neighbouring
    piece (ties: the lower face id); repeated while gluing crumbs to crumbs leaves crumbs. The
    caller decides again at every change from the faces it has not separated yet, so a face kept
    earlier stays glued only while it is still the choice. A
    piece smaller than a cell of the mesh is not resolved by it - it comes from a crack that ran
    along parallel layers of faces one element apart, broken in the same pass - so it stays on
    the piece it is best attached to; a material's `debris` share lets some come loose on purpose
    (may_come_loose per tet: a crumb may when its lowest tet may). A crumb held by constraints
    (`anchor` per tet: which constraint motion holds one of its nodes, -1 for none) joins
    only a piece held by them, too: glued to another it would tie that piece to a constraint
    through bonds that have all broken. When no neighbour is, it stays where its constraint holds
    it if one of its tets is held firmly (`firmly_held` per tet: a face of it in the constraint);
    else the constraint lets go of it (released) and it joins its largest neighbour like any
    crumb. A crack along a clamp's edge cuts off tets that the clamp holds by a corner or an edge
    only, and left on the clamp they would hang there as one-tet fragments."""
    ft = graph.face_tets
    internal = ft[:, 1] >= 0
    a, b = ft[:, 0], np.maximum(ft[:, 1], 0)
    keep = np.zeros(len(sep), dtype=bool)
    anchor = np.full(graph.n_tets, -1, dtype=np.int64) if anchor is None else anchor.copy()
    firm = np.zeros(graph.n_tets, dtype=bool) if firmly_held is None else firmly_held
    released = np.zeros(graph.n_tets, dtype=bool)
    for _ in range(8):
        frag = fragments(graph, sep & ~keep)
        sizes = np.bincount(frag)
        lowest = np.full(len(sizes), graph.n_tets, dtype=np.int64)
        np.minimum.at(lowest, frag, np.arange(graph.n_tets))
        crumb = (sizes <= CRUMB_TETS) & ~may_come_loose[lowest]
        held_by = np.zeros(len(sizes), dtype=np.int64)  # bit c: held by constraint c
        np.bitwise_or.at(held_by, frag, np.where(anchor >= 0, np.left_shift(1, np.clip(anchor, 0, 62)), 0))
        open_now = internal & sep & ~before & ~keep & (frag[a] != frag[b])
        owner = np.concatenate([frag[a], frag[b]])
        other = np.concatenate([frag[b], frag[a]])
        face = np.tile(np.arange(len(sep)), 2)
        candidate = np.tile(open_now, 2) & crumb[owner]
        admissible = held_by[owner] & held_by[other] == held_by[owner]
        stranded = np.zeros(len(sizes), dtype=bool)  # held crumbs with no neighbour held alike
        stranded[owner[candidate]] = True
        stranded[owner[candidate & admissible]] = False
        stranded &= np.bincount(frag, weights=firm, minlength=len(sizes)) == 0  # not firmly held
        if stranded.any():
            let_go = stranded[frag]
            released |= let_go & (anchor >= 0)
            anchor[let_go] = -1
            continue
        pick = candidate & admissible
        if not pick.any():
            break
        owner, other, face = owner[pick], other[pick], face[pick]
        order = np.lexsort((face, -sizes[other], owner))  # per crumb: largest neighbour, lowest face
        first = np.ones(len(order), dtype=bool)
        first[1:] = owner[order][1:] != owner[order][:-1]
        keep[face[order][first]] = True
    return keep, released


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


def nodes_only_in(T: np.ndarray, tets: np.ndarray, n_nodes: int) -> np.ndarray:
    """Per node: whether every tet that uses it is one of `tets` (a mask)."""
    uses = np.bincount(T.reshape(-1), minlength=n_nodes)
    inside = np.bincount(T.reshape(-1), weights=np.repeat(tets, 4).astype(np.float64), minlength=n_nodes)
    return (uses > 0) & (inside == uses)


def node_states_after_split(T_new: np.ndarray, T_cur: np.ndarray, by_parent: np.ndarray, now: np.ndarray, merge: bool) -> np.ndarray:
    """A node's state (x or v) after a split: its parent's, and where `merge` (faces may have
    re-glued, joining nodes) the mean over its corners of their nodes' states now."""
    if not merge:
        return by_parent
    new, cur = T_new.reshape(-1), T_cur.reshape(-1)
    corners = np.bincount(new, minlength=len(by_parent)).astype(np.float64)
    used = corners > 0
    out = by_parent.copy()
    for c in range(3):
        out[used, c] = (np.bincount(new, weights=now[cur, c], minlength=len(by_parent)) / np.maximum(corners, 1))[used]
    return out
