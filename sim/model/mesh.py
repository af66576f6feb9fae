"""Tetrahedral meshes: the BCC box mesher, loading with meshio, validation.

A TetMesh is plain numpy: rest positions X[n,3], tets T[m,4] (positive orientation,
det[x1-x0, x2-x0, x3-x0] > 0), a material id per tet and, where an object has fibres, a unit
fibre direction per tet."""
from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from fissure.sim.errors import MeshError

# Volumes below this fraction of (mean edge length)^3 count as degenerate.
DEGENERATE_VOLUME_RATIO = 1e-8


@dataclass
class TetMesh:
    X: np.ndarray  # float64 [n, 3] rest positions
    T: np.ndarray  # int32 [m, 4]
    tet_material: np.ndarray  # int32 [m]
    warnings: list[str] = field(default_factory=list)
    tet_fibre: np.ndarray | None = None  # float64 [m, 3] unit fibre directions (None: no fibres)
    cell_fibre: np.ndarray | None = None  # float64 [m, 3] the file's `fibre` cell data, as read
    impurity: list = field(default_factory=list)  # sim.model.impurity.Binding: layers and their tets
    object_nodes: np.ndarray | None = None  # int64 [objects + 1]: object k's nodes are [k], [k + 1] (merge)
    thinnest: object | None = None  # sim.model.thickness.Thinnest of one object's mesh (None: not measured)

    @property
    def n_vertices(self) -> int:
        return len(self.X)

    @property
    def n_tets(self) -> int:
        return len(self.T)

    def volumes(self) -> np.ndarray:
        return signed_volumes(self.X, self.T)

    def centroids(self) -> np.ndarray:
        return self.X[self.T].mean(axis=1)


def signed_volumes(X: np.ndarray, T: np.ndarray) -> np.ndarray:
    d = X[T[:, 1:]] - X[T[:, :1]]
    return np.linalg.det(d) / 6.0


def merge(meshes: list[TetMesh]) -> TetMesh:
    """Concatenate meshes of separate objects (no shared vertices)."""
    offset = np.cumsum([0] + [m.n_vertices for m in meshes])
    X = np.concatenate([m.X for m in meshes])
    T = np.concatenate([m.T + o for m, o in zip(meshes, offset)]).astype(np.int32)
    mat = np.concatenate([m.tet_material for m in meshes]).astype(np.int32)
    fibre = None
    if any(m.tet_fibre is not None for m in meshes):
        fibre = np.concatenate([np.zeros((m.n_tets, 3)) if m.tet_fibre is None else m.tet_fibre for m in meshes])
    tet_offset = np.cumsum([0] + [m.n_tets for m in meshes])
    impurity = [b.shifted(int(o)) for m, o in zip(meshes, tet_offset) for b in m.impurity]
    return TetMesh(X, T, mat, [w for m in meshes for w in m.warnings], tet_fibre=fibre, impurity=impurity,
                   object_nodes=offset.astype(np.int64))


# ---------------------------------------------------------------------------------------------
# BCC box mesher


def _grid_index(shape):
    return np.arange(np.prod(shape)).reshape(shape)


def box_bcc_tet_count(size, cell_size: float) -> int:
    """The number of tets box_bcc makes, without making them: 4 per cube face."""
    n = np.maximum(1, np.rint(np.asarray(size, dtype=np.float64) / cell_size)).astype(object)  # exact big ints
    return int(4 * sum((n[a] + 1) * n[(a + 1) % 3] * n[(a + 2) % 3] for a in range(3)))


def box_bcc(size, center=(0.0, 0.0, 0.0), cell_size=0.05, jitter=0.15, seed=0, material=0) -> TetMesh:
    """Body-centred-cubic tets of an axis-aligned box, conforming exactly to its faces.

    Nodes: cube corners, cube centres, and the centres of cube faces on the box surface. Every
    cube face gives 4 tets (the two points either side of it - two cube centres, or a cube centre
    and the boundary face centre - with each edge of the face). Interior nodes are jittered by
    `jitter * cell_size` (seeded) so that cracks do not follow lattice planes; nodes on the box
    surface move only within their face, along their edge, or not at all at box corners."""
    size = np.asarray(size, dtype=np.float64)
    center = np.asarray(center, dtype=np.float64)
    if np.any(size <= 0) or cell_size <= 0:
        raise MeshError(f"box: size {size.tolist()} and cell_size {cell_size} must be positive")
    if not 0.0 <= jitter < 0.3:
        raise MeshError(f"box: jitter {jitter} must be in [0, 0.3)")
    n = np.maximum(1, np.rint(size / cell_size).astype(int))
    h = size / n
    lo = center - size / 2

    corner_id = _grid_index(n + 1)
    cell_id = _grid_index(n) + corner_id.size
    ijk = np.stack(np.meshgrid(*[np.arange(k + 1) for k in n], indexing="ij"), -1).reshape(-1, 3)
    cjk = np.stack(np.meshgrid(*[np.arange(k) for k in n], indexing="ij"), -1).reshape(-1, 3)
    points = [lo + ijk * h, lo + (cjk + 0.5) * h]
    next_id = corner_id.size + cell_id.size
    tets = []

    for axis in range(3):
        u, w = [a for a in range(3) if a != axis]
        # faces normal to `axis`: indexed by (i along axis in 0..n[axis], cell coords in u, w)
        fshape = [0, 0, 0]
        fshape[axis], fshape[u], fshape[w] = n[axis] + 1, n[u], n[w]
        fidx = np.stack(np.meshgrid(*[np.arange(k) for k in fshape], indexing="ij"), -1).reshape(-1, 3)
        a = fidx[:, axis]
        below = np.where(a > 0, 0, -1)
        above = np.where(a < n[axis], 0, -1)
        c_lo, c_hi = fidx.copy(), fidx.copy()
        c_lo[:, axis] -= 1
        side_lo = _cells_or_face_centres(c_lo, below, fidx, cell_id, axis, lo, h, n, next_id, points)
        next_id += int((below < 0).sum())
        side_hi = _cells_or_face_centres(c_hi, above, fidx, cell_id, axis, lo, h, n, next_id, points)
        next_id += int((above < 0).sum())
        # the 4 face corners in cyclic order around the face
        quad = []
        for du, dw in ((0, 0), (1, 0), (1, 1), (0, 1)):
            q = fidx.copy()
            q[:, u] += du
            q[:, w] += dw
            quad.append(corner_id[q[:, 0], q[:, 1], q[:, 2]])
        for e in range(4):
            tets.append(np.stack([side_lo, side_hi, quad[e], quad[(e + 1) % 4]], axis=1))

    X = np.concatenate(points)
    T = np.concatenate(tets).astype(np.int32)
    X = _jitter_inside_box(X, lo, size, h, jitter, seed)
    T = _orient_positive(X, T)
    return TetMesh(X, T, np.full(len(T), material, dtype=np.int32))


def _cells_or_face_centres(cells, missing, fidx, cell_id, axis, lo, h, n, next_id, points):
    """Node on one side of each face: the neighbouring cube centre, or (on the box surface) a new
    node at the face centre."""
    ids = np.empty(len(fidx), dtype=np.int64)
    inside = missing == 0
    c = cells[inside]
    ids[inside] = cell_id[c[:, 0], c[:, 1], c[:, 2]]
    out = ~inside
    ids[out] = next_id + np.arange(out.sum())
    centre = lo + (fidx[out] + 0.5) * h
    centre[:, axis] = lo[axis] + fidx[out][:, axis] * h[axis]
    points.append(centre)
    return ids


def _jitter_inside_box(X, lo, size, h, jitter, seed):
    if jitter == 0:
        return X
    rng = np.random.default_rng(seed)
    d = rng.uniform(-1.0, 1.0, size=X.shape) * (jitter * h)
    hi = lo + size
    tol = 1e-9 * h
    on_plane = (np.abs(X - lo) < tol) | (np.abs(X - hi) < tol)
    d[on_plane] = 0.0  # surface nodes stay on their face / edge / corner
    return X + d


def _orient_positive(X, T):
    vol = signed_volumes(X, T)
    flip = vol < 0
    T = T.copy()
    T[flip, 2], T[flip, 3] = T[flip, 3], T[flip, 2].copy()
    return T


# ---------------------------------------------------------------------------------------------
# Loading and validation

MESH_SUFFIXES = (".msh", ".vtu", ".vtk")


def load_tet_mesh(path, scale=1.0, translate=(0.0, 0.0, 0.0), material=0) -> TetMesh:
    """Read a tet mesh with meshio (.msh/.vtu/.vtk) and validate it."""
    path = Path(path)
    name = str(path)
    if path.suffix.lower() not in MESH_SUFFIXES:
        raise MeshError(f"{name}: unsupported mesh format '{path.suffix}' (expected one of {', '.join(MESH_SUFFIXES)})")
    if not path.is_file():
        raise MeshError(f"{name}: no such mesh file")
    m = read_mesh_file(path)
    blocks = [c.data for c in m.cells if c.type == "tetra"]
    if not blocks:
        kinds = sorted({c.type for c in m.cells}) or ["none"]
        raise MeshError(f"{name}: no tetrahedra (cell types: {', '.join(kinds)})")
    X = np.asarray(m.points, dtype=np.float64)
    if X.ndim != 2 or X.shape[1] not in (2, 3):
        raise MeshError(f"{name}: points have shape {X.shape}, expected [n, 3]")
    if X.shape[1] == 2:
        X = np.concatenate([X, np.zeros((len(X), 1))], axis=1)
    T = np.concatenate(blocks).astype(np.int64)
    X = X * float(scale) + np.asarray(translate, dtype=np.float64)
    mesh = validate_tets(X, T, name, material=material)
    mesh.cell_fibre = _tet_cell_vectors(m, "fibre", name)
    return mesh


def read_mesh_file(path):
    """The meshio.Mesh of a file; one MeshError line naming it if meshio cannot read it."""
    import meshio

    name = str(path)
    said = io.StringIO()
    try:  # (meshio prints its own complaint about some files, then exits: kept off the terminal)
        with contextlib.redirect_stdout(said), contextlib.redirect_stderr(said):
            return meshio.read(path)
    except SystemExit:
        raise MeshError(f"{name}: cannot read mesh: not a {Path(path).suffix.lower()} file meshio can read") from None
    except Exception as err:  # meshio raises many types; all mean "unreadable"
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise MeshError(f"{name}: cannot read mesh: {reason}") from None


def _tet_cell_vectors(m, key: str, name: str) -> np.ndarray | None:
    """A 3-vector cell-data array over the file's tet blocks, or None if the file has none."""
    if key not in m.cell_data:
        return None
    rows = [np.asarray(d, dtype=np.float64) for c, d in zip(m.cells, m.cell_data[key]) if c.type == "tetra"]
    data = np.concatenate(rows) if rows else np.zeros((0, 3))
    if data.ndim != 2 or data.shape[1] != 3:
        raise MeshError(f"{name}: cell data '{key}' has shape {data.shape}, expected one 3-vector per tet")
    return data


def validate_tets(X, T, source: str, material=0) -> TetMesh:
    """Check a tet mesh; fix inverted tets (with a warning), reject everything else with a
    one-line MeshError naming `source`."""
    X = np.asarray(X, dtype=np.float64)
    T = np.asarray(T)
    if X.ndim != 2 or X.shape[1] != 3:
        raise MeshError(f"{source}: vertices have shape {X.shape}, expected [n, 3]")
    if T.ndim != 2 or T.shape[1] != 4 or len(T) == 0:
        raise MeshError(f"{source}: no tets (tet array has shape {T.shape}, expected [m, 4] with m > 0)")
    if not np.all(np.isfinite(X)):
        bad = int(np.argwhere(~np.isfinite(X))[0, 0])
        raise MeshError(f"{source}: vertex {bad} has a non-finite coordinate {X[bad].tolist()}")
    if T.min() < 0 or T.max() >= len(X):
        t = int(np.argwhere((T < 0) | (T >= len(X)))[0, 0])
        raise MeshError(f"{source}: tet {t} has vertex index out of range {T[t].tolist()} (have {len(X)} vertices)")
    s = np.sort(T, axis=1)
    rep = np.any(s[:, 1:] == s[:, :-1], axis=1)
    if rep.any():
        t = int(np.argmax(rep))
        raise MeshError(f"{source}: tet {t} repeats a vertex {T[t].tolist()}")
    used = np.zeros(len(X), dtype=bool)
    used[T.ravel()] = True
    if not used.all():
        raise MeshError(f"{source}: {int((~used).sum())} vertices are used by no tet (first: {int(np.argmin(used))})")
    T = T.astype(np.int32)
    vol = signed_volumes(X, T)
    edge = np.linalg.norm(X[T[:, 1]] - X[T[:, 0]], axis=1).mean()
    tiny = np.abs(vol) <= DEGENERATE_VOLUME_RATIO * edge**3
    if tiny.any():
        t = int(np.argmax(tiny))
        raise MeshError(f"{source}: tet {t} has (near-)zero volume {vol[t]:.3g} ({int(tiny.sum())} such tets)")
    warnings = []
    inverted = vol < 0
    if inverted.any():
        warnings.append(f"{source}: {int(inverted.sum())} inverted tets re-oriented")
        T = _orient_positive(X, T)
    return TetMesh(X, T, np.full(len(T), material, dtype=np.int32), warnings)


FACE_CORNERS = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])  # the face opposite each corner


def _shared_faces(T: np.ndarray):
    """The faces two tets share, as two [k, 3] arrays of corner indices (4 t + a), each row's
    corners in ascending node order, so row i of both lists names the same three nodes."""
    corner_node = T.reshape(-1).astype(np.int64)
    face_corners = (4 * np.arange(len(T))[:, None, None] + FACE_CORNERS[None]).reshape(-1, 3)
    face_corners = np.take_along_axis(face_corners, np.argsort(corner_node[face_corners], axis=1), axis=1)
    keys = corner_node[face_corners]
    order = np.lexsort(keys.T[::-1])
    keys, face_corners = keys[order], face_corners[order]
    same = np.all(keys[1:] == keys[:-1], axis=1)
    return face_corners[:-1][same], face_corners[1:][same]


def split_pinched_nodes(X: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A node whose tets fall into groups joined only through the node or an edge (a thin wall
    meshed a cell thick pinches) becomes one node per face-connected group: each piece is then
    its own closed surface over its own vertices, as the fracture's node splitting keeps it.
    Returns (X, T); the first group of each node (by its lowest corner) keeps the node's id."""
    from fissure.sim.model.graph import component_labels

    m = len(T)
    corner_node = T.reshape(-1).astype(np.int64)
    a, b = _shared_faces(T)  # a shared face links the two corners of each of its nodes
    groups = component_labels(4 * m, a.reshape(-1), b.reshape(-1))
    first = np.full(len(X), np.iinfo(np.int64).max)
    np.minimum.at(first, corner_node, groups)
    extra = groups != first[corner_node]
    if not extra.any():
        return X, T
    pairs = np.unique(np.stack([corner_node[extra], groups[extra]], axis=1), axis=0)
    new_id = len(X) + np.arange(len(pairs))
    where = np.searchsorted(pairs[:, 0] * (4 * m) + pairs[:, 1], corner_node[extra] * (4 * m) + groups[extra])
    flat = corner_node.copy()
    flat[extra] = new_id[where]
    return np.concatenate([X, X[pairs[:, 0]]]), flat.reshape(T.shape).astype(T.dtype)


def face_connected_pieces(T: np.ndarray) -> int:
    """How many pieces the tets make when only shared faces hold them together."""
    from fissure.sim.model.graph import component_labels

    a, b = _shared_faces(T)
    return len(np.unique(component_labels(len(T), a[:, 0] // 4, b[:, 0] // 4)))


def outer_faces(T: np.ndarray) -> np.ndarray:
    """[K, 3] node ids of the faces that only one tet of T has (the boundary), in no set order."""
    faces = np.concatenate([T[:, [1, 2, 3]], T[:, [0, 2, 3]], T[:, [0, 1, 3]], T[:, [0, 1, 2]]])
    _, first, count = np.unique(np.sort(faces, axis=1), axis=0, return_index=True, return_counts=True)
    return faces[first[count == 1]]
