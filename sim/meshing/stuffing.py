"""The lattice mesher: a body-centred-cubic lattice made to conform to a closed surface.

Labelle & Shewchuk 2007, isosurface stuffing (SIGGRAPH 2007): lay a BCC lattice (cube corners,
"black", and cube centres, "red"; each lattice tet has one black-black and one red-red edge of
length h and four black-red edges of length h*sqrt(3)/2) over the shape; find the cut points
where lattice edges cross the surface; warp every lattice node that a cut point on one of its
edges lies within alpha of (alpha = 0.24999 of a long edge, 0.41189 of a short one) onto the
nearest such cut point, which puts it on the surface; then fill each lattice tet by a stencil
chosen by the signs of its corners (+ inside, 0 on the surface, - outside): the whole tet, one
tet, a pyramid of two, or a prism of three. Quadrilateral faces shared by neighbouring tets are
split by a rule that sees only the face (its two inside corners, by colour and parity), so the
pieces always conform. Nodes that no tet touching the surface uses are then jittered, seeded, by
up to `jitter * h` per axis, as in sim.model.mesh.box_bcc, so cracks do not follow lattice planes.

What is measured (tests/test_shapes.py) is what is promised: no inverted, zero-volume or folded
tet leaves stuff() (it raises MeshError instead); the dihedral angle range is asserted there for
every built-in shape over resolutions, seeds and placements. The alphas are the paper's; the
rule that splits shared quadrilaterals is this module's own (the paper's parity rule was not
copied), so the paper's bounds, 10.7..164.8 degrees, are measured here (11.1..164.2 over 260
random placements), not proven for it.

The shape is given as an `implicit`: `bounds` (lo, hi), `classify(points)` (+1 inside, 0 on,
-1 outside, int8) and `cut(inside_points, outside_points)` (a surface point on each segment);
SDFImplicit wraps a sim.meshing.sdf shape, sim.meshing.surface.TriangleSurface a closed triangle mesh."""
from __future__ import annotations

import numpy as np

from fissure.sim.errors import MeshError
from fissure.sim.meshing.stuffing_stencils import lattice_tet_stencils
from fissure.sim.model.graph import OUTWARD_FACES
from fissure.sim.model.mesh import DEGENERATE_VOLUME_RATIO, signed_volumes, split_pinched_nodes

ALPHA_LONG = 0.24999  # Labelle & Shewchuk 2007: with these, dihedral angles in [10.7, 164.8] degrees
ALPHA_SHORT = 0.41189
LOCAL_EDGES = ((0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
# jitter (a fraction of h per axis) above which jittered lattice tets can fold (measured: none
# up to 0.25 on spheres, folds at 0.27); 0.15 keeps every dihedral angle within 16..147 degrees
MAX_JITTER = 0.25
# tets per unit of surface area / h^2 beyond 12 per cell volume (fitted on the built-in shapes
# at 8..24 cells across; see tets_estimate)
SURFACE_TETS = 2.7


class SDFImplicit:
    """A sim.meshing.sdf shape seen by the mesher: signs from its SDF, cut points by regula falsi."""

    def __init__(self, shape):
        self.shape = shape
        self.bounds = shape.bounds

    def classify(self, points: np.ndarray) -> np.ndarray:
        return -np.sign(self.shape.sdf(points)).astype(np.int8)

    def cut(self, inside: np.ndarray, outside: np.ndarray) -> np.ndarray:
        return sdf_cut(self.shape.sdf, inside, outside)


def sdf_cut(sdf, inside: np.ndarray, outside: np.ndarray, iterations: int = 60) -> np.ndarray:
    """The zero of `sdf` on each segment inside -> outside (sdf < 0 at the first end, > 0 at the
    second): Illinois regula falsi (Dowell & Jarratt 1971), the bracket kept throughout."""
    d = outside - inside
    scale = float(np.linalg.norm(d, axis=1).max()) if len(d) else 1.0
    t_lo, t_hi = np.zeros(len(d)), np.ones(len(d))
    f_lo, f_hi = sdf(inside), sdf(outside)
    side = np.zeros(len(d), dtype=np.int8)
    t = np.full(len(d), 0.5)
    active = np.arange(len(d))
    for _ in range(iterations):
        if not len(active):
            break
        a, b, fa, fb = t_lo[active], t_hi[active], f_lo[active], f_hi[active]
        ti = (a * fb - b * fa) / (fb - fa)
        ti = np.where(np.isfinite(ti) & (ti > a) & (ti < b), ti, (a + b) / 2)
        f = sdf(inside[active] + ti[:, None] * d[active])
        t[active] = ti
        low = f < 0
        s = side[active]
        # Illinois: halve the value kept at the end that survives twice running
        f_hi[active] = np.where(low, np.where(s == -1, fb / 2, fb), f)
        f_lo[active] = np.where(low, f, np.where(s == 1, fa / 2, fa))
        t_lo[active] = np.where(low, ti, a)
        t_hi[active] = np.where(low, b, ti)
        side[active] = np.where(low, -1, 1)
        done = (np.abs(f) <= 1e-12 * scale) | ((b - a) <= 1e-14)
        active = active[~done]
    return inside + t[:, None] * d


# ---------------------------------------------------------------------------------------------
# the lattice


class Lattice:
    """A BCC lattice over a box: black nodes (cube corners) first, then red (cube centres)."""

    def __init__(self, lo, hi, h: float):
        lo, hi = np.asarray(lo, dtype=np.float64), np.asarray(hi, dtype=np.float64)
        self.h = h
        # cells per axis: even, covering the box with at least a cell to spare on each side
        self.n = 2 * np.ceil((hi - lo) / (2 * h)).astype(int) + 2
        self.origin = (lo + hi) / 2 - h * self.n / 2
        n = self.n
        self.black_id = np.arange(np.prod(n + 1)).reshape(n + 1)
        self.red_id = np.arange(np.prod(n)).reshape(n) + self.black_id.size
        ijk = np.stack(np.meshgrid(*[np.arange(k + 1) for k in n], indexing="ij"), -1).reshape(-1, 3)
        cjk = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
        self.X = np.concatenate([self.origin + ijk * h, self.origin + (cjk + 0.5) * h])
        self.red = np.zeros(len(self.X), dtype=bool)
        self.red[self.black_id.size:] = True
        self.parity = (np.concatenate([ijk.sum(axis=1), cjk.sum(axis=1)]) % 2).astype(np.int8)

    def tets(self) -> np.ndarray:
        """[m, 4] lattice tets (red, red, black, black): for every face shared by two cubes, the
        two cube centres with each edge of the face. Faces on the lattice's outer boundary have
        none (the lattice overhangs the shape, so they would be outside anyway)."""
        n, out = self.n, []
        for axis in range(3):
            u, w = [a for a in range(3) if a != axis]
            shape = [0, 0, 0]
            shape[axis], shape[u], shape[w] = n[axis] - 1, n[u], n[w]
            f = np.stack(np.meshgrid(*[np.arange(k) for k in shape], indexing="ij"), -1).reshape(-1, 3)
            f[:, axis] += 1  # the face's plane index, between cells f-1 and f along axis
            below = f.copy()
            below[:, axis] -= 1
            r_lo = self.red_id[below[:, 0], below[:, 1], below[:, 2]]
            r_hi = self.red_id[f[:, 0], f[:, 1], f[:, 2]]
            quad = []
            for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
                q = f.copy()
                q[:, u] += du
                q[:, w] += dw
                quad.append(self.black_id[q[:, 0], q[:, 1], q[:, 2]])
            for e in range(4):
                out.append(np.stack([r_lo, r_hi, quad[e], quad[(e + 1) % 4]], axis=1))
        return np.concatenate(out).astype(np.int64)


def tets_estimate(volume: float, area: float, cell_size: float) -> int:
    """About how many tets stuff() makes of a shape of this volume and surface area: 12 per
    lattice cube inside, plus the extra pieces of the cut tets along the surface."""
    return int(round(12.0 * volume / cell_size**3 + SURFACE_TETS * area / cell_size**2))


def cell_size_for(implicit, volume: float, area: float, target: int, tolerance: float = 0.05,
                  tries: int = 8) -> float:
    """A cell size at which stuff() makes within `tolerance` of `target` tets: the closed form's
    answer, corrected by exact counts (count_tets; the count falls as h**-3, so each step scales
    h by (count / target)**(1/3))."""
    h = (12.0 * volume / target) ** (1 / 3)
    for _ in range(20):  # solve 12 V / h^3 + k A / h^2 = target (the estimate falls with h)
        h *= (tets_estimate(volume, area, h) / target) ** (1 / 3)
    best = None
    for _ in range(tries):
        n = count_tets(implicit, h)
        if best is None or abs(n / target - 1) < abs(best[1] / target - 1):
            best = (h, n)
        if abs(n / target - 1) <= tolerance:
            break
        h *= (n / target) ** (1 / 3)
    return best[0]


# ---------------------------------------------------------------------------------------------
# stuffing


def stuff(implicit, cell_size: float, jitter: float = 0.15, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(X [n, 3], T [m, 4]) filling the implicit's inside; T positively oriented.
    Labelle & Shewchuk 2007, isosurface stuffing (module docstring)."""
    if not cell_size > 0:
        raise MeshError(f"stuffing: cell_size {cell_size} must be positive")
    if not 0.0 <= jitter < MAX_JITTER:
        raise MeshError(f"stuffing: jitter {jitter} must be in [0, {MAX_JITTER}) (more can fold tets)")
    lattice, lattice_tets, X, sign, tets, cuts = _warped_lattice(implicit, cell_size)
    X = _jitter_interior(X, sign, lattice_tets, jitter * cell_size, seed)
    T = lattice_tet_stencils(implicit, lattice, X, sign, tets, cuts)
    X = np.concatenate([X, cuts.points])
    X, T = split_pinched_nodes(*_compact(X, T))
    return X, _checked(X, _orient(X, T), cell_size)


def count_tets(implicit, cell_size: float) -> int:
    """Exactly how many tets stuff() makes at this cell size (any jitter and seed), without
    making them: the lattice, its signs and its warp, then the stencils' sizes."""
    lattice, _, X, sign, tets, _ = _warped_lattice(implicit, cell_size)
    s = sign[tets]
    pos, zero, neg = (s > 0).sum(axis=1), (s == 0).sum(axis=1), (s < 0).sum(axis=1)
    all_zero = tets[zero == 4]
    kept_flat = int(np.count_nonzero(implicit.classify(X[all_zero].mean(axis=1)) > 0)) if len(all_zero) else 0
    pieces = np.select([(neg == 0) & (pos > 0), (pos == 1) & (neg > 0), (pos == 2) & (zero == 1) & (neg == 1),
                        (pos >= 2) & (neg > 0) & (zero == 0)], [1, 1, 2, 3], 0)
    return int(pieces.sum()) + kept_flat


def _warped_lattice(implicit, cell_size: float):
    """The lattice over the implicit's bounds, warped to it: (lattice, all lattice tets, node
    positions, node signs after warping, the lattice tets that make output, the cut points
    left on edges that still cross the surface)."""
    lattice = Lattice(*implicit.bounds, cell_size)
    sign = implicit.classify(lattice.X).astype(np.int8)
    lattice_tets = lattice.tets()
    tets = lattice_tets[np.any(sign[lattice_tets] > 0, axis=1) | np.all(sign[lattice_tets] == 0, axis=1)]
    if not len(tets):
        raise MeshError(f"stuffing: the shape holds no lattice node at cell_size {cell_size:g} (make the cell smaller)")
    mixed = tets[np.any(sign[tets] < 0, axis=1) & np.any(sign[tets] > 0, axis=1)]
    edges = _unique_edges(mixed, len(lattice.X))  # only tets with corners on both sides have crossing edges
    cuts = _cut_points(implicit, lattice, sign, edges)
    X, sign = _warp(lattice, sign, edges, cuts)
    remaining = cuts.take(np.flatnonzero(sign[cuts.inner] * sign[cuts.outer] < 0))
    s = sign[tets]
    tets = tets[np.any(s > 0, axis=1) | np.all(s == 0, axis=1)]
    return lattice, lattice_tets, X, sign, tets, remaining


def placed(X: np.ndarray, T: np.ndarray, frame: np.ndarray, center) -> tuple[np.ndarray, np.ndarray]:
    """A mesh made in a shape's own frame, in the world: x_world = x_local @ frame + center
    (frame rows: the world directions of local x, y, z); tets re-oriented where the frame is a
    reflection."""
    X = X @ np.asarray(frame, dtype=np.float64) + np.asarray(center, dtype=np.float64)
    return X, _orient(X, T)


def _edge_keys(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    return np.minimum(a, b) * n + np.maximum(a, b)


def _unique_edges(tets: np.ndarray, n: int) -> np.ndarray:
    """[k, 2] sorted vertex pairs of the tets' edges, ordered by key."""
    keys = np.unique(np.concatenate([_edge_keys(tets[:, i], tets[:, j], n) for i, j in LOCAL_EDGES]))
    return np.stack([keys // n, keys % n], axis=1)


class _Cuts:
    """The crossing edges (inside end, outside end), their keys (sorted) and cut points."""

    def __init__(self, inner, outer, keys, points):
        self.inner, self.outer, self.keys, self.points = inner, outer, keys, points

    def take(self, index):
        return _Cuts(self.inner[index], self.outer[index], self.keys[index], self.points[index])

    def lookup(self, a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
        """Positions in this list of the cut points on edges (a, b), which must be here."""
        key = _edge_keys(a, b, n)
        at = np.searchsorted(self.keys, key)
        if np.any(at >= len(self.keys)) or np.any(self.keys[np.minimum(at, len(self.keys) - 1)] != key):
            raise MeshError("stuffing: a stencil needs a cut point on an edge that does not cross the surface")
        return at


def _cut_points(implicit, lattice: Lattice, sign, edges) -> _Cuts:
    a, b = edges[:, 0], edges[:, 1]
    crossing = sign[a] * sign[b] < 0
    a, b = a[crossing], b[crossing]
    inner = np.where(sign[a] > 0, a, b)
    outer = np.where(sign[a] > 0, b, a)
    points = implicit.cut(lattice.X[inner], lattice.X[outer]) if len(inner) else np.zeros((0, 3))
    return _Cuts(inner, outer, _edge_keys(a, b, len(lattice.X)), points)


def _warp(lattice: Lattice, sign, edges, cuts: _Cuts):
    """Move every node that a cut point violates (lies within alpha of it, along one of its
    edges) onto the nearest such cut point and make it a surface node (sign 0)."""
    X = lattice.X.copy()
    sign = sign.copy()
    if not len(cuts.keys):
        return X, sign
    length = np.linalg.norm(lattice.X[cuts.outer] - lattice.X[cuts.inner], axis=1)
    alpha = np.where(lattice.red[cuts.inner] == lattice.red[cuts.outer], ALPHA_LONG, ALPHA_SHORT) * length
    d_inner = np.linalg.norm(cuts.points - lattice.X[cuts.inner], axis=1)
    d_outer = np.linalg.norm(cuts.points - lattice.X[cuts.outer], axis=1)
    which = np.arange(len(cuts.keys))
    node = np.concatenate([cuts.inner[d_inner < alpha], cuts.outer[d_outer < alpha]])
    dist = np.concatenate([d_inner[d_inner < alpha], d_outer[d_outer < alpha]])
    cut = np.concatenate([which[d_inner < alpha], which[d_outer < alpha]])
    order = np.lexsort((cut, dist, node))  # per node: nearest, then lowest edge key
    node, cut = node[order], cut[order]
    first = np.ones(len(node), dtype=bool)
    first[1:] = node[1:] != node[:-1]
    X[node[first]] = cuts.points[cut[first]]
    sign[node[first]] = 0
    return X, sign


def _jitter_interior(X, sign, lattice_tets, amplitude: float, seed: int):
    """Jitter the inside nodes that no lattice tet with a surface or outside corner uses (the
    nodes of the stencils stay where stuffing put them)."""
    if amplitude == 0:
        return X
    near = np.zeros(len(X), dtype=bool)
    near[lattice_tets[np.any(sign[lattice_tets] <= 0, axis=1)]] = True
    free = (sign > 0) & ~near
    d = np.random.default_rng(seed).uniform(-1.0, 1.0, size=X.shape) * amplitude
    X = X.copy()
    X[free] += d[free]
    return X


def _compact(X, T):
    used, T = np.unique(T, return_inverse=True)
    return X[used], T.reshape(-1, 4)


def _orient(X, T):
    T = T.copy()
    flip = signed_volumes(X, T) < 0
    T[flip, 2], T[flip, 3] = T[flip, 3], T[flip, 2].copy()
    return T


def _checked(X, T, h: float) -> np.ndarray:
    """Refuse (MeshError) a zero-volume tet, or two tets on the same side of a face (a fold)."""
    vol = signed_volumes(X, T)
    tiny = vol <= DEGENERATE_VOLUME_RATIO * h**3
    if tiny.any():
        raise MeshError(f"stuffing: {int(tiny.sum())} tets of (near-)zero volume (smallest {vol.min():.3g} m^3)")
    faces = T[:, OUTWARD_FACES].reshape(-1, 3)
    # a directed face (its vertices in outward order, rotated to start at the smallest) may
    # occur once: a second tet with the same outward face lies on the same side of it
    k = np.argmin(faces, axis=1)
    rolled = np.stack([np.take_along_axis(faces, ((k + j) % 3)[:, None], 1)[:, 0] for j in range(3)], axis=1)
    n = np.int64(len(X))
    if n < 2_000_000:  # one int64 key per directed face
        keys = np.sort((rolled[:, 0] * n + rolled[:, 1]) * n + rolled[:, 2])
        repeated = int(np.count_nonzero(keys[1:] == keys[:-1]))
    else:
        repeated = int((np.unique(rolled, axis=0, return_counts=True)[1] > 1).sum())
    if repeated:
        raise MeshError(f"stuffing: {repeated} faces have two tets on the same side (a fold)")
    return T
