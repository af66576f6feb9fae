"""Host side (numpy, scipy) of the two-level preconditioner: node aggregates, the coarse layout
and the coarse factorisation.

Aggregates are cubes of a regular grid over the rest positions, each split into the connected
pieces of the current topology inside it, so that separated fragments never share an aggregate.
Each aggregate carries the 6 rigid-body modes of its free nodes (3 translations, 3 rotations
about its centroid in the current configuration), orthonormalised, so the coarse space is
P = blockdiag(Q_G) with Q_G^T Q_G = I (rank-deficient aggregates drop the rotations they cannot
represent: a lone node has none, a line of nodes two).

The coarse matrix A_c = P^T H P couples two aggregates only where a tet holds free nodes of both,
so it is block diagonal over connected groups of aggregates ("coarse components": the fragments).
It is factorised once per refresh as a sparse matrix on the host and solved there in every CG
iteration (CoarseFactor).
Everything here is ordered deterministically (sorts and bincount sums in index order)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scipy import sparse
from scipy.sparse.linalg import splu

from fissure.sim.model.graph import component_labels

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
    node_order = np.argsort(agg, kind="stable")
    agg_offsets = np.zeros(n_agg + 1, np.int64)
    np.cumsum(np.bincount(agg, minlength=n_agg), out=agg_offsets[1:])
    i32 = lambda a: np.ascontiguousarray(a, dtype=np.int32)  # noqa: E731
    return CoarseLayout(
        n_aggregates=n_agg, node_aggregate=i32(agg), agg_offsets=i32(agg_offsets), agg_nodes=i32(node_order),
        block_aggs=i32(np.stack([blocks // n_agg, blocks % n_agg], axis=1)), block_offsets=i32(block_offsets),
        block_tets=i32(pairs[:, 2]), comp_first=i32(comp),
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


def coarse_matrix(blocks: np.ndarray, layout: CoarseLayout) -> sparse.csc_matrix:
    """A_c = P^T H P as a sparse matrix from its assembled 6x6 blocks (G <= H): block (G, H)
    at rows 6G.., columns 6H.., its transpose at (H, G); a diagonal block is symmetrised (f32
    assembly rounds its two triangles differently)."""
    G, H = layout.block_aggs[:, 0].astype(np.int64), layout.block_aggs[:, 1].astype(np.int64)
    B = np.array(blocks, dtype=np.float64).reshape(-1, MODES, MODES)
    diagonal = G == H
    B[diagonal] = 0.5 * (B[diagonal] + B[diagonal].transpose(0, 2, 1))
    k = np.arange(MODES)
    rows = np.broadcast_to((MODES * G)[:, None, None] + k[None, :, None], B.shape)
    cols = np.broadcast_to((MODES * H)[:, None, None] + k[None, None, :], B.shape)
    off = ~diagonal
    r = np.concatenate([rows.reshape(-1), cols[off].reshape(-1)])
    c = np.concatenate([cols.reshape(-1), rows[off].reshape(-1)])
    v = np.concatenate([B.reshape(-1), B[off].reshape(-1)])
    return sparse.csc_matrix((v, (r, c)), shape=(layout.coarse_dim, layout.coarse_dim))


class CoarseFactor:
    """A sparse LU factorisation of A_c (SuperLU, minimum-degree ordering of A + A^T, no
    pivoting: A_c is symmetric positive definite on its live modes, as it holds the mass term).
    Modes with a zero diagonal (dropped rotations, aggregates without free nodes) have zero rows
    and columns: they are left out and get a zero solution. A sparse factor keeps the coarse space
    affordable with thousands of aggregates (a crack's damaged zone, sim.solver.coarse), where a
    dense inverse would cost the cube of its size.

    A_c is assembled in the run's precision, whose rounding (relative `eps` of each product) can
    exceed a light, loosely held node's own entries and leave A_c slightly indefinite; each
    diagonal entry is raised by ROUNDING_SHIFT * eps times its row's absolute sum, a bound on that
    rounding, and by 16 times more until every pivot is positive (else no factor: block Jacobi)."""

    ROUNDING_SHIFT = 64.0
    TRIES = 3

    def __init__(self, A: sparse.csc_matrix, eps: float):
        self.live = np.flatnonzero(A.diagonal() > 0)
        self.dim = A.shape[0]
        A = A[self.live][:, self.live].tocsc()
        row_sum = np.asarray(abs(A).sum(axis=1)).reshape(-1)
        shift = self.ROUNDING_SHIFT * eps
        for _ in range(self.TRIES):
            self.lu = splu(A + sparse.diags(shift * row_sum, format="csc"), permc_spec="MMD_AT_PLUS_A",
                           diag_pivot_thresh=0.0, options={"SymmetricMode": True})
            if (self.lu.U.diagonal() > 0).all():
                return
            shift *= 16.0
        raise RuntimeError("the coarse matrix is not positive definite")

    @classmethod
    def of(cls, A: sparse.csc_matrix, eps: float) -> "CoarseFactor | None":
        """The factor, or None when A_c is not finite or not positive definite."""
        if not np.isfinite(A.data).all():
            return None
        try:
            return cls(A, eps)
        except RuntimeError:  # not positive definite, or SuperLU's "Factor is exactly singular"
            return None

    def solve(self, r: np.ndarray, out: np.ndarray) -> None:
        """out = A_c^-1 r, zero on the dead modes (r and out may be longer than A_c)."""
        out.fill(0.0)
        out[self.live] = self.lu.solve(np.asarray(r[: self.dim], dtype=np.float64)[self.live])
