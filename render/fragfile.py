"""Fragment files: one binary little-endian PLY per frame holding every fragment of that frame.
This is the only thing render reads from a simulation, so the reader is strict: anything that is
not exactly the format below raises FrameFileError naming the file and the problem.

    ply
    format binary_little_endian 1.0
    comment fissure frame <frame> time <t seconds>
    comment fissure fragment file version 4
    element vertex N
    property float32 x / y / z        current position
    property float32 rx / ry / rz     rest position (solid texturing)
    property float32 vx / vy / vz     velocity (m/s)
    property int32 fragment           fragment id, 0..F-1
    property uint8 crack              1: the vertex of crack faces (interior colour)
    property uint16 material          material id (the material's position in the scene file)
    property int32 weld               the vertex of the fragment's surface this one is a copy of
    element face K
    property list uint8 int32 vertex_indices
    end_header

Triangles are counter-clockwise seen from outside, and a triangle's three vertices belong to one
fragment. Each fragment is a closed surface that shares no vertex with another: the simulation
writes one vertex per node, or the objects' embedded surface (app.run.fragments, docs/cli.md).

A triangle's crack flag and material are its vertices' (the three agree): the file holds a vertex
per (surface vertex, crack flag, material) of the triangles, in the order of that key, and `weld`
names the surface vertex, so the reader gives back the surface as it was written (vertices shared
across a crack's rim and between materials), bit for bit. The flags are on the vertices, and the
faces carry nothing but their indices, because meshio (5.3) reads no scalar face property of a
binary PLY; with the standard type names meshio and plyfile both read the file.

Files of the earlier versions are read too: version 3 (`float`/`int` vertices x..rz and
fragment, no velocity; faces with `uchar crack` and `ushort material`), version 2 (`crack` and
`material` on the vertices, no weld) and version 1 (`crack` only). Their velocities are None. In
versions 1 and 2 a triangle takes its first vertex's crack flag and material.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fissure.render.atomic import write_bytes
from fissure.render.errors import FrameFileError

VERSION = 4
_XYZ = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
_REST = [("rx", "<f4"), ("ry", "<f4"), ("rz", "<f4")]
_VELOCITY = [("vx", "<f4"), ("vy", "<f4"), ("vz", "<f4")]
VERTEX_DTYPE = np.dtype(_XYZ + _REST + _VELOCITY + [("fragment", "<i4"), ("crack", "u1"), ("material", "<u2"),
                                                    ("weld", "<i4")])
FACE_DTYPE = np.dtype([("count", "u1"), ("vertex_indices", "<i4", (3,))])
VERTEX_DTYPE_V3 = np.dtype(_XYZ + _REST + [("fragment", "<i4")])
FACE_DTYPE_V3 = np.dtype([("count", "u1"), ("vertex_indices", "<i4", (3,)), ("crack", "u1"), ("material", "<u2")])
VERTEX_DTYPE_V2 = np.dtype(VERTEX_DTYPE_V3.descr + [("crack", "u1"), ("material", "<u2")])
VERTEX_DTYPE_V1 = np.dtype(VERTEX_DTYPE_V3.descr + [("crack", "u1")])
FACE_DTYPE_V1 = FACE_DTYPE
_PLY_TYPES = {"<f4": "float32", "<i4": "int32", "|u1": "uint8", "<u2": "uint16"}  # standard names (version 4)
_PLY_TYPES_V3 = {"<f4": "float", "<i4": "int", "|u1": "uchar", "<u2": "ushort"}  # versions 1 to 3
_LIST_PROPERTY = "property list uint8 int32 vertex_indices"
_LIST_PROPERTY_V3 = "property list uchar int vertex_indices"


def _properties(dtype, names=_PLY_TYPES) -> list[str]:
    return [f"property {names[dtype[name].str]} {name}" for name in dtype.names
            if name not in ("count", "vertex_indices")]


@dataclass(frozen=True)
class _Layout:
    vertex: np.dtype
    face: np.dtype
    vertex_properties: list
    face_properties: list


# vertex property count -> layout (the counts differ from version to version)
_LAYOUTS = {
    len(VERTEX_DTYPE.names): _Layout(VERTEX_DTYPE, FACE_DTYPE, _properties(VERTEX_DTYPE), [_LIST_PROPERTY]),
    len(VERTEX_DTYPE_V3.names): _Layout(VERTEX_DTYPE_V3, FACE_DTYPE_V3, _properties(VERTEX_DTYPE_V3, _PLY_TYPES_V3),
                                        [_LIST_PROPERTY_V3, *_properties(FACE_DTYPE_V3, _PLY_TYPES_V3)]),
    len(VERTEX_DTYPE_V2.names): _Layout(VERTEX_DTYPE_V2, FACE_DTYPE_V1, _properties(VERTEX_DTYPE_V2, _PLY_TYPES_V3),
                                        [_LIST_PROPERTY_V3]),
    len(VERTEX_DTYPE_V1.names): _Layout(VERTEX_DTYPE_V1, FACE_DTYPE_V1, _properties(VERTEX_DTYPE_V1, _PLY_TYPES_V3),
                                        [_LIST_PROPERTY_V3]),
}
_COMMENT = re.compile(r"comment fissure frame (-?\d+) time (\S+)")


@dataclass
class FragmentFrame:
    positions: np.ndarray  # f32[N,3] current positions
    rest: np.ndarray  # f32[N,3] rest positions
    fragment: np.ndarray  # i32[N] fragment id per vertex
    faces: np.ndarray  # i32[K,3] counter-clockwise seen from outside
    face_crack: np.ndarray | None = None  # u8[K] 1 = crack face (None: all 0)
    face_material: np.ndarray | None = None  # u16[K] material id per face (None: all 0)
    frame: int = 0
    time: float = 0.0
    velocities: np.ndarray | None = None  # f32[N,3] m/s (None: not known, files before version 4)

    def __post_init__(self):
        self.positions = _as_array(self.positions, np.float32, (-1, 3), "positions")
        self.rest = _as_array(self.rest, np.float32, (-1, 3), "rest")
        if self.velocities is not None:
            self.velocities = _as_array(self.velocities, np.float32, (-1, 3), "velocities")
        self.fragment = _as_array(self.fragment, np.int32, (-1,), "fragment")
        self.faces = _as_array(self.faces, np.int32, (-1, 3), "faces")
        k = len(self.faces)
        crack = np.zeros(k) if self.face_crack is None else self.face_crack
        material = np.zeros(k) if self.face_material is None else self.face_material
        if np.any(np.asarray(material) < 0) or np.any(np.asarray(material) > 65535):
            raise ValueError("FragmentFrame.face_material: ids must be in 0..65535")
        self.face_crack = _as_array(crack, np.uint8, (-1,), "face_crack")
        self.face_material = _as_array(material, np.uint16, (-1,), "face_material")
        self.frame = int(self.frame)
        self.time = float(self.time)
        n = len(self.positions)
        v = n if self.velocities is None else len(self.velocities)
        if not len(self.rest) == len(self.fragment) == v == n or not len(self.face_crack) == len(self.face_material) == k:
            raise ValueError(
                f"FragmentFrame: {n} positions but {len(self.rest)} rest, {len(self.fragment)} fragment, {v} velocity "
                f"entries; "
                f"{k} faces but {len(self.face_crack)} face_crack, {len(self.face_material)} face_material entries")

    @property
    def n_fragments(self) -> int:
        return int(self.fragment.max()) + 1 if len(self.fragment) else 0

    @property
    def face_fragment(self) -> np.ndarray:
        """i32[K] the fragment of each triangle (its vertices')."""
        return self.fragment[self.faces[:, 0]] if len(self.faces) else np.zeros(0, np.int32)


def _as_array(value, dtype, shape, name) -> np.ndarray:
    arr = np.ascontiguousarray(value, dtype=dtype)
    if arr.size == 0:
        return arr.reshape(tuple(0 if s == -1 else s for s in shape))
    if arr.ndim != len(shape) or (len(shape) == 2 and arr.shape[1] != shape[1]):
        raise ValueError(f"FragmentFrame.{name}: shape {arr.shape}, expected {shape} (-1 = any)")
    return arr


_SINGULAR = {"positions": "position", "velocities": "velocity"}


def frame_problem(frame: FragmentFrame) -> str | None:
    """The first thing that makes `frame` not a valid fragment frame, or None."""
    n = len(frame.positions)
    for name in ("positions", "rest"):
        bad = np.flatnonzero(~np.isfinite(getattr(frame, name)).all(axis=1))
        if len(bad):
            return f"vertex {bad[0]} has a non-finite {_SINGULAR.get(name, name)} value"
    if n and frame.fragment.min() < 0:
        return f"vertex {int(np.argmin(frame.fragment))} has fragment id {frame.fragment.min()}, expected >= 0"
    if len(frame.faces):
        lo, hi = int(frame.faces.min()), int(frame.faces.max())
        if lo < 0 or hi >= n:
            face = int(np.flatnonzero(((frame.faces < 0) | (frame.faces >= n)).any(axis=1))[0])
            return f"face {face} has vertex index {lo if lo < 0 else hi} out of range 0..{n - 1}"
        if frame.face_crack.max() > 1:
            face = int(np.argmax(frame.face_crack))
            return f"face {face} has crack = {frame.face_crack.max()}, expected 0 or 1"
        frag = frame.fragment[frame.faces]
        mixed = np.flatnonzero((frag != frag[:, :1]).any(axis=1))
        if len(mixed):
            return f"face {int(mixed[0])} joins vertices of fragments {sorted(set(frag[mixed[0]].tolist()))}, expected one"
    return None


def encode_fragments(frame: FragmentFrame) -> bytes:
    problem = frame_problem(frame)
    if problem:
        raise ValueError(f"FragmentFrame (frame {frame.frame}): {problem}")
    weld, crack, material, faces = _split_vertices(frame)
    header = "\n".join(
        ["ply", "format binary_little_endian 1.0",
         f"comment fissure frame {frame.frame} time {frame.time!r}",
         f"comment fissure fragment file version {VERSION}",
         f"element vertex {len(weld)}", *_properties(VERTEX_DTYPE),
         f"element face {len(faces)}", _LIST_PROPERTY, "end_header", ""])
    vertices = np.empty(len(weld), VERTEX_DTYPE)
    velocities = frame.velocities if frame.velocities is not None else np.zeros_like(frame.positions)
    for i, axis in enumerate("xyz"):
        vertices[axis] = frame.positions[weld, i]
        vertices["r" + axis] = frame.rest[weld, i]
        vertices["v" + axis] = velocities[weld, i]
    vertices["fragment"] = frame.fragment[weld]
    vertices["crack"], vertices["material"], vertices["weld"] = crack, material, weld
    rows = np.empty(len(faces), FACE_DTYPE)
    rows["count"] = 3
    rows["vertex_indices"] = faces
    return header.encode("ascii") + vertices.tobytes() + rows.tobytes()


def _split_vertices(frame: FragmentFrame):
    """(weld [V], crack [V], material [V], faces [K, 3] into them): a vertex per (surface vertex,
    crack flag, material) of the triangles, in the order of that key, then the vertices no
    triangle uses (crack 0, material 0), so that every surface vertex is written."""
    n_mat = int(frame.face_material.max()) + 1 if len(frame.faces) else 1
    corner = (frame.faces.astype(np.int64) * n_mat + frame.face_material[:, None]) * 2 + frame.face_crack[:, None]
    keys, inverse = np.unique(corner.reshape(-1), return_inverse=True)
    unused = np.setdiff1d(np.arange(len(frame.positions)), keys // 2 // n_mat)
    weld = np.concatenate([keys // 2 // n_mat, unused]).astype(np.int32)
    crack = np.concatenate([keys % 2, np.zeros(len(unused), np.int64)]).astype(np.uint8)
    material = np.concatenate([keys // 2 % n_mat, np.zeros(len(unused), np.int64)]).astype(np.uint16)
    return weld, crack, material, inverse.reshape(-1, 3).astype(np.int32)


def write_fragments(path, frame: FragmentFrame) -> None:
    """Write `frame` to `path` atomically (temporary name, then rename)."""
    write_bytes(path, encode_fragments(frame))


def read_fragments(path) -> FragmentFrame:
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as err:
        raise FrameFileError(path, f"cannot read ({err.strerror or err})") from None
    return decode_fragments(data, path)


def decode_fragments(data: bytes, path="<bytes>") -> FragmentFrame:
    frame_no, time, n, k, layout, body = _parse_header(data, path)
    vdtype, fdtype = layout.vertex, layout.face
    vbytes = n * vdtype.itemsize
    if len(body) < vbytes:
        raise FrameFileError(path, f"truncated: {len(body)} bytes after the header, {n} vertices need {vbytes}")
    vertices = np.frombuffer(body, vdtype, count=n)
    face_bytes = body[vbytes:]
    whole = min(k, len(face_bytes) // fdtype.itemsize)
    faces = np.frombuffer(face_bytes, fdtype, count=whole)
    not_triangles = np.flatnonzero(faces["count"] != 3)
    if len(not_triangles):
        i = int(not_triangles[0])
        raise FrameFileError(path, f"face {i} has {faces['count'][i]} vertices, expected triangles (3)")
    expected = k * fdtype.itemsize
    if len(face_bytes) != expected:
        what = "truncated" if len(face_bytes) < expected else "trailing data"
        raise FrameFileError(path, f"{what}: {len(face_bytes)} bytes of faces, {k} triangles need {expected}")
    index = faces["vertex_indices"].reshape(-1, 3)
    if "crack" in fdtype.names:  # version 3
        crack, material = faces["crack"], faces["material"]
    else:  # on the vertices (a triangle's agree); bad indices are reported below
        first = np.clip(index[:, 0], 0, max(n - 1, 0))
        crack = vertices["crack"][first] if n else np.zeros(len(index), np.uint8)
        material = vertices["material"][first] if n and "material" in vdtype.names else None
    velocities = np.stack([vertices["v" + a] for a in "xyz"], axis=1) if "vx" in vdtype.names else None
    positions = np.stack([vertices[a] for a in "xyz"], axis=1)
    rest = np.stack([vertices["r" + a] for a in "xyz"], axis=1)
    fragment = vertices["fragment"]
    corners = None  # (version 4: the file's triangles, whose vertices must agree on the flags)
    if "weld" in vdtype.names:  # back to the surface as written
        weld = vertices["weld"]
        copies = {"position": positions, "rest": rest, "velocity": velocities, "fragment": fragment}
        problem = _index_problem(index, n) or _weld_problem(weld) or _copies_problem(copies, weld)
        if problem:
            raise FrameFileError(path, problem)
        corners, index = index, weld[index]
        positions, rest, velocities, fragment = (_welded(a, weld) for a in copies.values())
    frame = FragmentFrame(
        positions=positions, rest=rest, fragment=fragment, faces=index, face_crack=crack, face_material=material,
        frame=frame_no, time=time, velocities=velocities)
    problem = frame_problem(frame) or (_corners_problem(vertices, corners) if corners is not None else None)
    if problem:
        raise FrameFileError(path, problem)
    return frame


def _index_problem(index: np.ndarray, n: int) -> str | None:
    bad = np.flatnonzero(((index < 0) | (index >= n)).any(axis=1))
    if not len(bad):
        return None
    row = index[bad[0]]
    value = row[(row < 0) | (row >= n)][0]
    return f"face {int(bad[0])} has vertex index {value} out of range 0..{n - 1}"


def _corners_problem(vertices: np.ndarray, index: np.ndarray) -> str | None:
    """A triangle's three vertices carry its crack flag and material: they must agree."""
    for name in ("crack", "material"):
        corners = vertices[name][index]
        bad = np.flatnonzero((corners != corners[:, :1]).any(axis=1))
        if len(bad):
            return f"face {int(bad[0])} has vertices of {name} {corners[bad[0]].tolist()}, expected one"
    return None


def _weld_problem(weld: np.ndarray) -> str | None:
    """Every surface vertex 0..max must have a copy in the file."""
    if not len(weld):
        return None
    if weld.min() < 0:
        return f"vertex {int(np.argmin(weld))} has weld = {weld.min()}, expected >= 0"
    missing = np.flatnonzero(np.bincount(weld) == 0)
    if len(missing):
        return f"no vertex has weld = {missing[0]} (weld ids must run 0..{weld.max()} without a gap)"
    return None


def _copies_problem(copies: dict, weld: np.ndarray) -> str | None:
    """The copies of a surface vertex must be finite and agree (as the writer makes them)."""
    if not len(weld):
        return None
    for name, values in copies.items():
        if values.dtype.kind == "f":
            bad = np.flatnonzero(~np.isfinite(values).all(axis=1))
            if len(bad):
                return f"vertex {bad[0]} has a non-finite {name} value"
        differs = np.flatnonzero((_welded(values, weld)[weld] != values).reshape(len(weld), -1).any(axis=1))
        if len(differs):
            return f"vertex {differs[0]} differs in {name} from another copy of surface vertex {weld[differs[0]]}"
    return None


def _welded(values: np.ndarray, weld: np.ndarray) -> np.ndarray:
    """values per file vertex -> per surface vertex (copies agree: the last one is kept)."""
    out = np.zeros((int(weld.max()) + 1 if len(weld) else 0,) + values.shape[1:], values.dtype)
    out[weld] = values
    return out


def _parse_header(data: bytes, path):
    """-> (frame, time, n_vertices, n_faces, layout, bytes after the header)."""
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise FrameFileError(path, "not a PLY file (expected 'ply' ... 'end_header')")
    try:
        lines = data[:end].decode("ascii").splitlines()
    except UnicodeDecodeError:
        raise FrameFileError(path, "header is not ASCII") from None
    comments = [line for line in lines if line.startswith("comment")]
    lines = [line.strip() for line in lines[1:] if not line.startswith("comment")]
    if not lines or lines[0] != "format binary_little_endian 1.0":
        got = lines[0] if lines else "nothing"
        raise FrameFileError(path, f"format line is '{got}', expected 'format binary_little_endian 1.0'")
    n = _element_count(lines, 1, "vertex", path)
    count = next((i for i, line in enumerate(lines[2:]) if not line.startswith("property")), len(lines) - 2)
    layout = _LAYOUTS.get(count, _LAYOUTS[len(VERTEX_DTYPE.names)])
    want, face_properties = layout.vertex_properties, layout.face_properties
    given = lines[2:2 + len(want)]
    if given != want:
        i = next(i for i, w in enumerate(want) if i >= len(given) or given[i] != w)
        got = f"'{given[i]}'" if i < len(given) else "end of header"
        raise FrameFileError(path, f"vertex property {i + 1} is {got}, expected '{want[i]}'")
    at = 2 + len(want)
    k = _element_count(lines, at, "face", path)
    if lines[at + 1:] != face_properties:
        raise FrameFileError(path, f"face properties {lines[at + 1:]}, expected {face_properties}")
    stamp = next((m for m in map(_COMMENT.fullmatch, comments) if m), None)
    if stamp is None:
        raise FrameFileError(path, "no 'comment fissure frame <frame> time <t>' line in the header")
    try:
        time = float(stamp.group(2))
    except ValueError:
        raise FrameFileError(path, f"time = {stamp.group(2)}: expected a number") from None
    return int(stamp.group(1)), time, n, k, layout, data[end + len(b"end_header\n"):]


def _element_count(lines, at, name, path) -> int:
    parts = lines[at].split() if at < len(lines) else []
    if len(parts) != 3 or parts[:2] != ["element", name] or not parts[2].isdigit():
        got = lines[at] if at < len(lines) else "end of header"
        raise FrameFileError(path, f"header line '{got}', expected 'element {name} <count>'")
    return int(parts[2])
