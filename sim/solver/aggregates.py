"""Host side (numpy) of the two-level preconditioner: node aggregates, the coarse layout and the
coarse inverse.

Aggregates are cubes of a regular grid over the rest positions, each split into the connected
pieces of the current topology inside it, so that separated fragments never share an aggregate.
Each aggregate carries the 6 rigid-body modes of its free nodes (3 translations, 3 rotations
about its centroid in the current configuration), orthonormalised, so the coarse space is
P = blockdiag(Q_G) with Q_G^T Q_G = I (rank-deficient aggregates drop the rotations they cannot
represent: a lone node has none, a line of nodes two).

The coarse matrix A_c = P^T H P couples two aggregates only where a tet holds free nodes of both,
so it is block diagonal over connected groups of aggregates ("coarse components": the fragments).
Each component's block is inverted densely on the host and applied on the device as a mat-vec.
Everything here is ordered deterministically (sorts and bincount sums in index order)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sim.model.graph import component_labels

MODES = 6  # rigid-body modes per aggregate
LOCAL_PAIRS = [(a, b) for a in range(4) for b in range(a, 4)]


def aggregate_grid(rest_free: np.ndarray, length_scale: float, target: int, min_cells: float = 2.2):
    """Origin and per-axis cube size: about `target` cubes over the bounding box of the free
    nodes, but no smaller than `min_cells` mean edge lengths (smaller ones cost coarse size and
    gain little: one-cell aggregates barely beat block Jacobi)."""
    lo = rest_free.min(axis=0)
    extent = np.maximum(rest_free.max(axis=0) - lo, 1e-12)
    edge = max(min_cells * length_scale, float(np.prod(extent) / max(target, 1)) ** (1.0 / 3.0))
    counts = np.maximum(1, np.rint(extent / edge)).astype(np.int64)
    return lo, extent / counts, counts


def _tet_edges(T: np.ndarray):
    return T[:, [0, 0, 0, 1, 1, 2]].reshape(-1), T[:, [1, 2, 3, 2, 3, 3]].reshape(-1)


def node_aggregates(rest: np.ndarray, T: np.ndarray, origin, cube, counts, strong=None,
                    small_fragment: int = 64) -> np.ndarray:
    """Raw aggregate label per node (label = lowest node id of the aggregate).

    A fragment (connected piece of the mesh) with at most `small_fragment` nodes is one
    aggregate: its rigid motion is exactly a coarse mode, however it straddles the grid. A larger
    one is cut into grid cubes of the rest positions, each split by connectivity through the
    edges of `strong` tets (default all) inside the cube: leaving damaged tets out keeps pieces
    hanging by a crack in separate aggregates (their relative rigid motion is nearly free, which
    one rigid aggregate cannot represent)."""
    n = len(rest)
    ijk = np.clip(np.floor((rest - origin) / cube).astype(np.int64), 0, counts - 1)
    cell = (ijk[:, 0] * counts[1] + ijk[:, 1]) * counts[2] + ijk[:, 2]
    fragment = component_labels(n, *_tet_edges(T))
    small = np.bincount(fragment, minlength=n)[fragment] <= small_fragment
    cell = np.where(small, -1 - fragment, cell)  # one "cube" per small fragment
    a, b = _tet_edges(T if strong is None else T[strong])
    inside = (cell[a] == cell[b]) & ~small[a]
    labels = component_labels(n, a[inside], b[inside])
    return np.where(small, fragment, labels)


@dataclass
class CoarseLayout:
    """Aggregates numbered so that each coarse component is a contiguous run."""

    n_aggregates: int
    node_aggregate: np.ndarray  # int32 [n] aggregate of every node (free or not)
    agg_offsets: np.ndarray  # int32 [A + 1] CSR aggregate -> nodes
    agg_nodes: np.ndarray  # int32 [n] nodes sorted by (aggregate, id)
    block_aggs: np.ndarray  # int32 [B, 2] coarse blocks (G <= H), sorted
    block_offsets: np.ndarray  # int32 [B + 1] CSR block -> tets
    block_tets: np.ndarray  # int32 tets (then m + stencil) holding free nodes of both G and H, ascending per block
    comp_first: np.ndarray  # int32 [A] first aggregate of the aggregate's component
    comp_size: np.ndarray  # int32 [A] aggregates in that component
    comp_base: np.ndarray  # int64 [A] offset of the component's dense inverse in the flat buffer
    inverse_size: int  # total floats of all dense component inverses

    @property
    def n_blocks(self) -> int:
        return len(self.block_aggs)

    @property
    def coarse_dim(self) -> int:
        return MODES * self.n_aggregates


def _tet_pairs(T: np.ndarray, free_agg: np.ndarray, n_agg: int) -> np.ndarray:
    """Unique (G, H, tet) rows, G <= H, for every pair of free vertices of a tet, sorted."""
    g = np.sort(free_agg[T].astype(np.int64), axis=1)
    m = len(T)
    # the first occurrence of each free aggregate in a tet's sorted list: pairs of those are the
    # tet's distinct (G, H) pairs, so (G, H, tet) keys are unique without a global unique()
    first = (g >= 0) & np.concatenate([np.ones((m, 1), bool), g[:, 1:] != g[:, :-1]], axis=1)
    keys = []
    for a, b in LOCAL_PAIRS:
        t = np.flatnonzero(first[:, a] & first[:, b])
        keys.append((g[t, a] * n_agg + g[t, b]) * m + t)
    key = np.sort(np.concatenate(keys))
    return np.stack([key // m // n_agg, key // m % n_agg, key % m], axis=1)


def coarse_layout(raw_labels: np.ndarray, T: np.ndarray, free: np.ndarray, stencils=None) -> CoarseLayout:
    """The layout of aggregates `raw_labels` over the tets T and, where given, the stencils
    [P, 4] of the stencil terms (contact pairs between pieces): entry m + p of the block lists is
    stencil p, so pieces pressed together are one coarse component and A_c stays P^T H P."""
    uniq, agg = np.unique(raw_labels, return_inverse=True)
    agg = agg.reshape(-1)
    n_agg = len(uniq)
    if stencils is not None and len(stencils):
        T = np.concatenate([T, np.asarray(stencils, dtype=T.dtype)])
    pairs = _tet_pairs(T, np.where(free, agg, -1), n_agg)
    off = pairs[pairs[:, 0] != pairs[:, 1]]
    comp = component_labels(n_agg, off[:, 0], off[:, 1])
    # renumber: components contiguous (ordered by their lowest aggregate), aggregates in order
    order = np.lexsort((np.arange(n_agg), comp))
    new_of = np.empty(n_agg, np.int64)
    new_of[order] = np.arange(n_agg)
    agg = new_of[agg]
    comp = new_of[comp[order]]  # component label per new aggregate = its first new aggregate
    pairs = _tet_pairs(T, np.where(free, agg, -1), n_agg)  # sorted by (G, H, tet)
    block_key = pairs[:, 0] * n_agg + pairs[:, 1]
    diag_key = np.arange(n_agg, dtype=np.int64) * (n_agg + 1)
    blocks = np.union1d(block_key, diag_key)
    block_offsets = np.searchsorted(block_key, np.r_[blocks, n_agg * n_agg])
    comp_size = np.bincount(comp, minlength=n_agg)[comp]
    starts = np.r_[True, comp[1:] != comp[:-1]]
    dims = MODES * comp_size[starts].astype(np.int64)
    bases = np.concatenate([[0], np.cumsum(dims**2)])
    node_order = np.argsort(agg, kind="stable")
    agg_offsets = np.zeros(n_agg + 1, np.int64)
    np.cumsum(np.bincount(agg, minlength=n_agg), out=agg_offsets[1:])
    i32 = lambda a: np.ascontiguousarray(a, dtype=np.int32)  # noqa: E731
    return CoarseLayout(
        n_aggregates=n_agg, node_aggregate=i32(agg), agg_offsets=i32(agg_offsets), agg_nodes=i32(node_order),
        block_aggs=i32(np.stack([blocks // n_agg, blocks % n_agg], axis=1)), block_offsets=i32(block_offsets),
        block_tets=i32(pairs[:, 2]), comp_first=i32(comp), comp_size=i32(comp_size),
        comp_base=bases[np.cumsum(starts) - 1].astype(np.int64), inverse_size=int(bases[-1]),
    )


def rigid_basis(x: np.ndarray, free: np.ndarray, layout: CoarseLayout, rank_tol: float = 1e-6):
    """Orthonormal rigid modes of every aggregate at positions x.

    Node i of aggregate G (free) has Q_i y = s_G y_t + (W_G y_r) x (x_i - c_G): s_G = 1/sqrt(n_G),
    W_G = principal axes of G's inertia tensor J scaled by 1/sqrt(eigenvalue), axes with an
    eigenvalue below rank_tol * max dropped (zero columns). Returns per node (s_i, r_i = x_i - c_G;
    both 0 for non-free nodes) and per aggregate W_G [A, 3, 3]."""
    A = layout.n_aggregates
    agg = layout.node_aggregate
    w = free.astype(np.float64)
    count = np.bincount(agg, weights=w, minlength=A)
    centre = np.stack([np.bincount(agg, weights=w * x[:, k], minlength=A) for k in range(3)], axis=1)
    centre /= np.maximum(count, 1.0)[:, None]
    r = np.where(free[:, None], x - centre[agg], 0.0)
    rr = np.einsum("ni,nj->nij", r, r).reshape(len(x), 9)
    outer = np.stack([np.bincount(agg, weights=rr[:, k], minlength=A) for k in range(9)], axis=1).reshape(A, 3, 3)
    J = np.trace(outer, axis1=1, axis2=2)[:, None, None] * np.eye(3) - outer
    lam, axes = np.linalg.eigh(J)
    keep = lam > rank_tol * np.maximum(lam[:, -1:], 1e-300)
    W = np.where(keep[:, None, :], axes / np.sqrt(np.where(keep, lam, 1.0))[:, None, :], 0.0)
    s = np.where(free, 1.0 / np.sqrt(np.maximum(count[agg], 1.0)), 0.0)
    return s, r, W


def _block_entries(layout: CoarseLayout):
    """Flat positions (in the component buffers) of every entry of every 6x6 block and of its
    transpose: block b's entry (k, l) sits at row 6(G - g0) + k, column 6(H - g0) + l."""
    G, H = layout.block_aggs[:, 0].astype(np.int64), layout.block_aggs[:, 1].astype(np.int64)
    g0 = layout.comp_first[G].astype(np.int64)
    dim = MODES * layout.comp_size[G].astype(np.int64)
    base = layout.comp_base[G]
    k = np.arange(MODES)
    rows = (MODES * (G - g0))[:, None, None] + k[None, :, None]
    cols = (MODES * (H - g0))[:, None, None] + k[None, None, :]
    return base[:, None, None] + rows * dim[:, None, None] + cols, base[:, None, None] + cols * dim[:, None, None] + rows


def component_matrices(blocks: np.ndarray, layout: CoarseLayout) -> np.ndarray:
    """Flat buffer of the dense A_c block of every coarse component (layout.comp_base order)."""
    flat = np.zeros(layout.inverse_size)
    direct, transposed = _block_entries(layout)
    blocks = np.asarray(blocks, dtype=np.float64).reshape(-1, MODES, MODES)
    flat[transposed] = blocks
    flat[direct] = blocks  # diagonal blocks: the assembled block wins over its transpose
    return flat


def _components_by_dim(layout: CoarseLayout):
    """(dim, flat index array [k, dim*dim]) for each component size present."""
    first = layout.comp_first
    starts = np.flatnonzero(np.r_[True, first[1:] != first[:-1]])
    dims = MODES * layout.comp_size[starts].astype(np.int64)
    for dim in np.unique(dims):
        bases = layout.comp_base[starts[dims == dim]]
        yield int(dim), bases[:, None] + np.arange(dim * dim)


def invert_components(blocks: np.ndarray, layout: CoarseLayout) -> np.ndarray:
    """Flat buffer of the dense inverses of all component blocks (layout.comp_base order).
    Modes with a zero diagonal (dropped rotations, aggregates without free nodes) get a zero
    row and column in the inverse; the rest of A_c is SPD (it contains the mass term)."""
    flat = component_matrices(blocks, layout)
    out = np.zeros_like(flat)
    for dim, idx in _components_by_dim(layout):
        stack = flat[idx].reshape(-1, dim, dim)
        diag = np.arange(dim)
        dead = stack[:, diag, diag] <= 0
        stack[:, diag, diag] = np.where(dead, 1.0, stack[:, diag, diag])
        inv = np.linalg.inv(stack)
        inv = 0.5 * (inv + inv.transpose(0, 2, 1))
        keep = ~dead
        inv *= keep[:, :, None] & keep[:, None, :]
        out[idx] = inv.reshape(len(idx), -1)
    return out
